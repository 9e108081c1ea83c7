// The answer of a dry run (POST /api/v1/jobs?dry_run=true): what a validated submission would
// run and what it would cost on this daemon's machine, storing nothing. A submission expands to
// its runs (an ablation: its own prior, if it trains one, then its variants × seeds; any other
// job: itself); each run's work (learner/cost_model.h: env steps, updates, evaluation steps at
// most) is priced at this CPU's rates for its trainer, measured the first time a dry run needs
// them (about a second per distinct stage, network, batch, precision and variant) and kept for
// the daemon's life. The wall time schedules the runs, each on one core, in submission order as
// their dependencies allow, on `parallel` slots: the daemon's workers, or Slurm jobs at once.
//
// The calibration sees an untrained agent act. How a trained one acts changes what its physics
// steps cost, and no calibration of a second foresees it: on the smoke study, a run guided by
// its prior's critic (ours, guidance_only) spends 7-10x the CPU per env step while the guidance
// lasts (ODE contacts, most likely), so ours costs twice what her does at the same updates. When
// this daemon has finished runs of the same kind of trainer, a run's time outside its updates is
// priced as theirs was ("priced_from": "finished runs"); else from the calibration alone
// ("calibration"), a low estimate for guided variants.
//
//   {"dry_run": true, "stored": false,
//    "spec": the normalized spec, as POST would store it,
//    "runs": [{"kind", "name", "spec", "depends_on_runs": [index...], "env_steps",
//              "preload_steps", "updates", "evaluations", "eval_steps", "core_seconds",
//              "priced_from", "rates"}],
//    "totals": {"runs", "env_steps", "updates", "eval_steps"},
//    "estimate": {"core_seconds", "core_hours", "wall_s", "parallel", "parallel_unit",
//                 "basis": [{"key", "runs", "measured_at", rates..., "finished_runs",
//                 "finished_step_us"}], "basis_text", "assumes"}}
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
#include "server/jobs/runner.h"
#include "server/jobs/spec.h"

namespace needlerl::server {

// What finished runs of one kind of trainer (one learner::RatesKey) took on this daemon: their
// wall time in all and inside TD3 updates (from their perf/ metrics), their updates and env
// steps.
struct RunHistory {
  int runs = 0;
  double wall_s = 0, update_wall_s = 0;
  int64_t updates = 0, env_steps = 0;
};
// The history of the newest (at most `max_runs`) succeeded prior and target jobs of `store`
// whose trainer has rates key `key`.
RunHistory FinishedRunsLike(Store& store, const JobRunner& runner, const std::string& key,
                            int max_runs = 5);

// How many runs go at once, and what a slot is ("worker(s)", "Slurm job(s)").
struct Parallelism {
  int slots = 1;
  std::string unit = "worker(s)";
};

class CostEstimator {
 public:
  // `history` (may be empty) gives the finished runs of a rates key: when there are some, a
  // run's time outside its updates is priced as theirs was (the wall-time ratio of the two,
  // which a busy host stretches alike, times this CPU's measured update time); else at the
  // calibration's rates.
  explicit CostEstimator(const JobRunner& runner,
                         std::function<RunHistory(const std::string& key)> history = nullptr)
      : runner_(runner), history_(std::move(history)) {}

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
  // One run's entry of "runs" (its work and core seconds), and its rates key in `key`;
  // `histories` keeps the history of each key this estimate has looked up.
  Result<nlohmann::json> PriceRun(
      const NewJob& run, const std::function<std::optional<nlohmann::json>(int64_t)>& trained_spec,
      std::map<std::string, RunHistory>& histories, std::string* key);

  const JobRunner& runner_;
  const std::function<RunHistory(const std::string&)> history_;
  std::mutex mu_;
  std::map<std::string, Measured> cache_;  // GUARDED_BY(mu_), by learner::RatesKey
};

// The makespan of runs of `seconds` each on `slots` slots, each run starting (in index order)
// on the slot free soonest once the runs it depends on (earlier indices) have ended.
double ScheduleSeconds(const std::vector<double>& seconds,
                       const std::vector<std::vector<int>>& depends_on, int slots);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_COST_ESTIMATE_H_
