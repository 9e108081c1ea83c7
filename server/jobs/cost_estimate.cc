#include "server/jobs/cost_estimate.h"

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <map>
#include <optional>
#include <vector>

#include "server/store/job_queue.h"
#include "server/store/job_vocab.h"

namespace needlerl::server {

using nlohmann::json;

namespace {

// The learning spec an evaluation is priced on: its checkpoint's trainer's, else its own as a
// stage-1 (NeedleReach) spec.
json EvalLearningSpec(const NewJob& run,
                      const std::function<std::optional<json>(int64_t)>& trained_spec) {
  const json checkpoint = run.spec.value("checkpoint", json());
  if (checkpoint.is_number_integer() && trained_spec) {
    if (std::optional<json> trained = trained_spec(checkpoint.get<int64_t>())) return *trained;
  }
  json own = LearningPart(run.spec);
  own["stage"] = "prior";
  return own;
}

// "1 run(s) like run 0: 3400 updates/s, 38 us per env step (42 preloading), 36 evaluating; 2
// finished here: 310 us per env step outside updates".
std::string BasisText(const json& basis) {
  std::string out;
  for (const json& b : basis) {
    char line[320];
    std::snprintf(line, sizeof line,
                  "%s%lld run(s) like run %lld: %.0f updates/s, %.0f us per env step (%.0f "
                  "preloading), %.0f evaluating",
                  out.empty() ? "" : "; ", static_cast<long long>(b.value("runs", 0)),
                  static_cast<long long>(b.value("first_run", 0)), b.value("updates_per_s", 0.0),
                  b.value("train_step_us", 0.0), b.value("preload_step_us", 0.0),
                  b.value("eval_step_us", 0.0));
    out += line;
    if (b.contains("finished_runs")) {
      std::snprintf(line, sizeof line, "; %lld finished here: %.0f us per env step outside updates",
                    static_cast<long long>(b.value("finished_runs", 0)),
                    b.value("finished_step_us", 0.0));
      out += line;
    }
  }
  return out;
}

// CPU seconds per env step outside updates, from finished runs: their time outside updates
// over their update time (wall time, both stretched alike by a busy host) times the CPU time
// their updates take here, spread over their env steps. Nothing without history.
std::optional<double> LearnedStepSeconds(const RunHistory& h, double update_s) {
  if (h.runs == 0 || h.update_wall_s <= 0 || h.env_steps <= 0 || h.wall_s < h.update_wall_s) {
    return std::nullopt;
  }
  return (h.wall_s - h.update_wall_s) / h.update_wall_s * static_cast<double>(h.updates) *
         update_s / static_cast<double>(h.env_steps);
}

// Wall seconds one finished job spent in updates: each window between evaluations (its steps at
// its perf/env_steps_per_s) times its perf/update_share.
double UpdateWallSeconds(Store& store, int64_t job_id) {
  std::map<int64_t, double> rate, share;
  store.results().ScanMetrics(job_id, "perf/env_steps_per_s", 0, INT64_MAX,
                              [&](int64_t step, double v) { rate[step] = v; });
  store.results().ScanMetrics(job_id, "perf/update_share", 0, INT64_MAX,
                              [&](int64_t step, double v) { share[step] = v; });
  double seconds = 0;
  int64_t window_start = 0;
  for (const auto& [step, steps_per_s] : rate) {
    if (steps_per_s > 0 && share.count(step)) {
      seconds += static_cast<double>(step - window_start) / steps_per_s * share[step];
    }
    window_start = step;
  }
  return seconds;
}

}  // namespace

RunHistory FinishedRunsLike(Store& store, const JobRunner& runner, const std::string& key,
                            int max_runs) {
  RunHistory h;
  const json parsed = json::parse(key, nullptr, false);
  if (!parsed.is_object()) return h;
  JobFilter filter;
  filter.state = std::string(job_state::kSucceeded);
  // The kind that trains the key's stage (a prior's or a target's).
  const std::string stage = parsed.value("stage", "");
  for (const JobKind& kind : kJobKinds) {
    if (kind.counts_steps && kind.stage == stage) filter.kind = std::string(kind.name);
  }
  if (!filter.kind) return h;
  filter.limit = 200;
  for (const Job& job : store.queue().List(filter)) {
    if (h.runs >= max_runs) break;
    const Result<json> normalized = runner.Normalize(LearningPart(job.spec));
    if (!normalized.ok() || learner::RatesKey(*normalized) != key) continue;
    const json& r = job.result;
    if (!r.is_object() || !r.value("wall_s", json()).is_number() ||
        !r.value("updates", json()).is_number_integer() ||
        !r.value("steps", json()).is_number_integer()) {
      continue;
    }
    const double update_wall = UpdateWallSeconds(store, job.id);
    if (update_wall <= 0) continue;
    ++h.runs;
    h.wall_s += r["wall_s"].get<double>();
    h.update_wall_s += update_wall;
    h.updates += r["updates"].get<int64_t>();
    h.env_steps += r["steps"].get<int64_t>();
  }
  return h;
}

double ScheduleSeconds(const std::vector<double>& seconds,
                       const std::vector<std::vector<int>>& depends_on, int slots) {
  std::vector<double> free_at(static_cast<size_t>(std::max(1, slots)), 0.0);
  std::vector<double> end(seconds.size(), 0.0);
  double makespan = 0;
  for (size_t i = 0; i < seconds.size(); ++i) {
    double ready = 0;
    if (i < depends_on.size()) {
      for (int d : depends_on[i]) {
        if (d >= 0 && static_cast<size_t>(d) < i) ready = std::max(ready, end[d]);
      }
    }
    auto slot = std::min_element(free_at.begin(), free_at.end());
    const double start = std::max(*slot, ready);
    end[i] = start + seconds[i];
    *slot = end[i];
    makespan = std::max(makespan, end[i]);
  }
  return makespan;
}

Result<CostEstimator::Measured> CostEstimator::Rates(const json& learning_spec,
                                                     std::string* key_out) {
  const Result<json> normalized = runner_.Normalize(learning_spec);
  if (!normalized.ok()) return normalized.status();
  const std::string key = learner::RatesKey(*normalized);
  *key_out = key;
  std::lock_guard<std::mutex> lock(mu_);
  if (auto it = cache_.find(key); it != cache_.end()) return it->second;
  Result<learner::RunRates> rates = runner_.MeasureRates(*normalized);
  if (!rates.ok()) return rates.status();
  Measured measured{*rates, NowSeconds()};
  cache_.emplace(key, measured);
  return measured;
}

Result<json> CostEstimator::PriceRun(
    const NewJob& run, const std::function<std::optional<json>(int64_t)>& trained_spec,
    std::map<std::string, RunHistory>& histories, std::string* key) {
  const bool eval = InputsOf(run.kind) == KindInputs::kCheckpoint;
  const json learning = eval ? EvalLearningSpec(run, trained_spec) : LearningPart(run.spec);
  Result<Measured> measured = Rates(learning, key);
  if (!measured.ok()) return measured.status();
  const learner::RunRates& rates = measured->rates;
  const learner::RunWork work =
      eval ? learner::EvalWork(run.spec.value("episodes", kDefaultEvalEpisodes), rates.max_steps)
           : learner::WorkOf(run.spec, rates.max_steps);
  json basis = rates.ToJson();
  basis["measured_at"] = measured->measured_at;
  double seconds = learner::CoreSeconds(work, rates);
  std::string priced_from = "calibration";
  // Finished runs of this kind of trainer, when there are any, say what its steps cost.
  if (history_ && !eval && !histories.count(*key)) histories[*key] = history_(*key);
  const RunHistory history = eval ? RunHistory{} : histories[*key];
  if (const std::optional<double> step_s = LearnedStepSeconds(history, rates.update_s)) {
    seconds = static_cast<double>(work.updates) * rates.update_s +
              static_cast<double>(work.env_steps()) * *step_s;
    priced_from = "finished runs";
    basis["finished_runs"] = history.runs;
    basis["finished_step_us"] = *step_s * 1e6;
  }
  return json{{"kind", run.kind},
              {"name", run.name},
              {"spec", run.spec},
              {"env_steps", work.env_steps()},
              {"preload_steps", work.preload_steps},
              {"updates", work.updates},
              {"evaluations", work.evaluations},
              {"eval_steps", work.eval_steps},
              {"core_seconds", seconds},
              {"priced_from", priced_from},
              {"rates", basis}};
}

namespace {

// The answer's "estimate": the runs' core time (`seconds`, each run's) and their wall time on
// `parallel`'s slots as `deps` (each run's sibling dependencies) allow, with what it rests on.
json EstimateJson(const std::vector<double>& seconds, const std::vector<std::vector<int>>& deps,
                  const Parallelism& parallel, const json& basis) {
  double core_seconds = 0;
  for (double s : seconds) core_seconds += s;
  return {{"core_seconds", core_seconds},
          {"core_hours", core_seconds / 3600},
          {"wall_s", ScheduleSeconds(seconds, deps, parallel.slots)},
          {"parallel", parallel.slots},
          {"parallel_unit", parallel.unit},
          {"basis", basis},
          {"basis_text", BasisText(basis)},
          {"assumes",
           "one core per run at the CPU rates measured on this machine; env steps at what finished "
           "runs of the same kind of trainer spent per step here, else at an untrained agent's "
           "(low for variants guided by the prior's critic, whose contacts cost several times more "
           "while the guidance lasts); every evaluation episode at the task's max_steps (an upper "
           "bound); runs start in order as their dependencies allow, on an otherwise idle machine; "
           "dependencies on existing jobs are taken as met"}};
}

}  // namespace

Result<json> CostEstimator::Estimate(
    const ValidatedSpec& spec, const Parallelism& parallel,
    const std::function<std::optional<json>(int64_t)>& trained_spec) {
  // An ablation is its runs; any other job is one.
  std::vector<const NewJob*> runs;
  if (IsStudyKind(spec.root.kind)) {
    for (const NewJob& child : spec.children) runs.push_back(&child);
  } else {
    runs.push_back(&spec.root);
  }
  json entries = json::array(), basis = json::array();
  std::map<std::string, size_t> basis_of;  // rates key -> index in basis
  std::vector<double> seconds;
  std::vector<std::vector<int>> deps;
  int64_t env_steps = 0, updates = 0, eval_steps = 0;
  std::map<std::string, RunHistory> histories;
  for (size_t i = 0; i < runs.size(); ++i) {
    std::string key;
    Result<json> entry = PriceRun(*runs[i], trained_spec, histories, &key);
    if (!entry.ok()) return entry.status().WithMessagePrefix("run " + std::to_string(i) + ": ");
    (*entry)["depends_on_runs"] = runs[i]->sibling_deps;
    seconds.push_back((*entry)["core_seconds"].get<double>());
    deps.push_back(runs[i]->sibling_deps);
    env_steps += (*entry)["env_steps"].get<int64_t>();
    updates += (*entry)["updates"].get<int64_t>();
    eval_steps += (*entry)["eval_steps"].get<int64_t>();
    if (!basis_of.count(key)) {
      basis_of[key] = basis.size();
      json b = (*entry)["rates"];
      b["key"] = json::parse(key);
      b["first_run"] = i;
      b["runs"] = 0;
      basis.push_back(b);
    }
    basis[basis_of[key]]["runs"] = basis[basis_of[key]]["runs"].get<int>() + 1;
    entries.push_back(std::move(*entry));
  }
  const json estimate = EstimateJson(seconds, deps, parallel, basis);
  return json{{"dry_run", true},
              {"stored", false},
              {"spec", spec.root.spec},
              {"runs", entries},
              {"totals",
               {{"runs", runs.size()},
                {"env_steps", env_steps},
                {"updates", updates},
                {"eval_steps", eval_steps}}},
              {"estimate", estimate}};
}

}  // namespace needlerl::server
