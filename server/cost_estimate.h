// The answer of a dry run (POST /api/v1/jobs?dry_run=true): what a validated submission would
// run and what it would cost on this daemon's machine, storing nothing. A submission expands to
// its runs (an ablation: its own prior, if it trains one, then its variants × seeds; any other
// job: itself); each run's work (learner/cost_model.h: env steps, updates, evaluation steps at
// most) is priced at this CPU's rates for its trainer, measured the first time a dry run needs
// them (about a second per distinct stage, network, batch, precision and variant) and kept for
// the daemon's life. The wall time schedules the runs, each on one core, in submission order as
// their dependencies allow, on `parallel` slots: the daemon's workers, or Slurm jobs at once.
//
//   {"dry_run": true, "stored": false,
//    "spec": the normalized spec, as POST would store it,
//    "runs": [{"kind", "name", "spec", "depends_on_runs": [index...], "env_steps",
//              "preload_steps", "updates", "evaluations", "eval_steps", "core_seconds"}],
//    "totals": {"runs", "env_steps", "updates", "eval_steps"},
//    "estimate": {"core_seconds", "core_hours", "wall_s", "parallel", "parallel_unit",
//                 "basis": [{"key", "runs", "measured_at", rates...}], "basis_text", "assumes"}}
//
// Thread safety: thread-safe; one measurement runs at a time (the cache behind a mutex).
#ifndef NEEDLERL_SERVER_COST_ESTIMATE_H_
#define NEEDLERL_SERVER_COST_ESTIMATE_H_

#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "base/status.h"
#include "learner/cost_model.h"
#include "server/runner.h"
#include "server/spec.h"

namespace needlerl::server {

// How many runs go at once, and what a slot is ("worker(s)", "Slurm job(s)").
struct Parallelism {
  int slots = 1;
  std::string unit = "worker(s)";
};

class CostEstimator {
 public:
  explicit CostEstimator(const JobRunner& runner) : runner_(runner) {}

  // The dry run's answer (above) for `spec`. `trained_spec` gives the normalized learning spec of
  // the job that wrote a checkpoint (an evaluation is priced at its trainer's rates), or nothing
  // when the checkpoint is unknown. An error when a run's rates cannot be measured.
  Result<nlohmann::json> Estimate(
      const ValidatedSpec& spec, const Parallelism& parallel,
      const std::function<std::optional<nlohmann::json>(int64_t checkpoint_id)>& trained_spec);

 private:
  struct Measured {
    learner::RunRates rates;
    double measured_at = 0;  // Unix seconds
  };
  // The rates of a learning spec (normalized here; its learner::RatesKey in `key`): from the
  // cache, else measured now and kept.
  Result<Measured> Rates(const nlohmann::json& learning_spec, std::string* key);
  // One run's entry of "runs" (its work and core seconds), and its rates key in `key`.
  Result<nlohmann::json> PriceRun(
      const NewJob& run, const std::function<std::optional<nlohmann::json>(int64_t)>& trained_spec,
      std::string* key);

  const JobRunner& runner_;
  std::mutex mu_;
  std::map<std::string, Measured> cache_;  // GUARDED_BY(mu_), by learner::RatesKey
};

// The makespan of runs of `seconds` each on `slots` slots, each run starting (in index order)
// on the slot free soonest once the runs it depends on (earlier indices) have ended.
double ScheduleSeconds(const std::vector<double>& seconds,
                       const std::vector<std::vector<int>>& depends_on, int slots);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_COST_ESTIMATE_H_
