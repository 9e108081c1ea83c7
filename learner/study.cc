#include "learner/study.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <mutex>
#include <thread>

#include "learner/run_spec.h"

namespace needlerl::learner {
namespace {

// The normalized spec of one run, or an error naming the run.
Result<nlohmann::json> StudyRunSpec(const StudyOptions& o, const std::string& variant,
                                    uint64_t seed) {
  const nlohmann::json spec = {{"stage", StageName(Stage::kTarget)},
                               {"preset", o.preset},
                               {"seed", seed},
                               {"variant", variant},
                               {"config", o.config}};
  Result<nlohmann::json> normalized = NormalizeSpec(spec);
  if (!normalized.ok()) {
    return InvalidSpecError("", "study run " + variant + "/seed" + std::to_string(seed) + ": " +
                                    normalized.status().ToString());
  }
  return normalized;
}

MeanCi Measure(const std::vector<const RunResult*>& results, const char* key) {
  std::vector<double> values;
  for (const RunResult* r : results) {
    if (r->result.contains(key) && r->result[key].is_number()) {
      values.push_back(r->result[key].get<double>());
    }
  }
  return MeanWithCi(values);
}

nlohmann::json CiJson(const MeanCi& ci) {
  return {{"n", ci.n}, {"mean", ci.mean}, {"ci95", {ci.low, ci.high}}};
}

// A rate's mean and CI, the CI cut to [0, 1].
nlohmann::json RateJson(const MeanCi& ci) { return CiJson(ClippedToRate(ci)); }

// A run's success_curve ([[step, success], ...]), empty when it has none.
Curve SuccessCurve(const RunResult& r) {
  Curve curve;
  const nlohmann::json& points = r.result.is_object() && r.result.contains("success_curve")
                                     ? r.result["success_curve"]
                                     : nlohmann::json::array();
  for (const nlohmann::json& p : points) {
    if (p.is_array() && p.size() == 2 && p[0].is_number() && p[1].is_number()) {
      curve.emplace_back(p[0].get<int64_t>(), p[1].get<double>());
    }
  }
  return curve;
}

// The peak of the across-seed mean success curve and the first step at 90 % of it.
void MeasureMeanCurve(const std::vector<const RunResult*>& results, VariantSummary& s) {
  std::vector<Curve> curves;
  for (const RunResult* r : results) {
    Curve curve = SuccessCurve(*r);
    if (!curve.empty()) curves.push_back(std::move(curve));
  }
  const std::vector<MeanCurvePoint> mean = MeanCurve(curves);
  for (const MeanCurvePoint& p : mean) {
    if (s.peak_of_mean_success.n == 0 || p.value.mean > s.peak_of_mean_success.mean) {
      s.peak_of_mean_success = p.value;
      s.peak_step = p.step;
    }
  }
  if (s.peak_of_mean_success.mean <= 0) return;
  for (const MeanCurvePoint& p : mean) {
    if (p.value.mean >= 0.9 * s.peak_of_mean_success.mean) {
      s.steps_to_90pct_of_peak = p.step;
      return;
    }
  }
}

}  // namespace

Result<StudyResult> RunStudy(const StudyOptions& options) {
  if (options.variants.empty() || options.seeds.empty()) {
    return InvalidArgumentError("study: needs at least one variant and one seed");
  }
  if (options.threads < 1) return InvalidArgumentError("study: threads must be >= 1");
  std::error_code ec;
  std::filesystem::create_directories(options.work_dir, ec);
  if (ec) return IoError("study: work_dir " + options.work_dir.string() + ": " + ec.message());

  // Every run's spec is checked before the first one starts.
  StudyResult out;
  std::vector<nlohmann::json> specs;
  for (const std::string& variant : options.variants) {
    for (uint64_t seed : options.seeds) {
      Result<nlohmann::json> spec = StudyRunSpec(options, variant, seed);
      if (!spec.ok()) return spec.status();
      specs.push_back(std::move(spec).value());
      out.runs.push_back({variant, seed, {}});
    }
  }

  // A shared cursor over the runs; each worker thread takes the next one.
  std::atomic<size_t> next{0};
  std::mutex report_mutex;
  const auto worker = [&] {
    for (size_t i = next++; i < specs.size(); i = next++) {
      StudyRun& run = out.runs[i];
      const auto log =
          options.work_dir / (run.variant + "_seed" + std::to_string(run.seed) + ".episodes");
      std::filesystem::remove(log, ec);
      run.result = RunJob(
          {.spec = specs[i], .episode_log = log, .prior_checkpoint = options.prior_checkpoint}, {});
      std::lock_guard<std::mutex> lock(report_mutex);
      if (options.on_run) options.on_run(run);
    }
  };
  const int threads = std::min<int>(options.threads, static_cast<int>(specs.size()));
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();
  out.summary = SummarizeStudy(out.runs);
  return out;
}

std::vector<std::pair<std::string, VariantSummary>> SummarizeStudy(
    const std::vector<StudyRun>& runs) {
  std::vector<std::pair<std::string, VariantSummary>> out;
  std::vector<std::vector<const RunResult*>> succeeded;
  for (const StudyRun& run : runs) {
    size_t v = 0;
    while (v < out.size() && out[v].first != run.variant) ++v;
    if (v == out.size()) {
      out.push_back({run.variant, {}});
      succeeded.emplace_back();
    }
    ++out[v].second.runs;
    if (run.result.outcome != RunOutcome::kSucceeded) continue;
    succeeded[v].push_back(&run.result);
    out[v].second.seeds.push_back(run.seed);
  }
  for (size_t v = 0; v < out.size(); ++v) {
    VariantSummary& s = out[v].second;
    s.succeeded = static_cast<int>(succeeded[v].size());
    MeasureMeanCurve(succeeded[v], s);
    s.final_success = Measure(succeeded[v], "final_success");
    s.mean_of_seed_peak_success = Measure(succeeded[v], "peak_success");
    s.mean_episode_length = Measure(succeeded[v], "mean_episode_length");
    s.final_lift_rate = Measure(succeeded[v], "final_lift_rate");
    s.peak_lift_rate = Measure(succeeded[v], "peak_lift_rate");
    s.preload_lift_rate = Measure(succeeded[v], "preload_lift_rate");
    s.final_hold_rate = Measure(succeeded[v], "final_hold_rate");
    s.final_slip_rate = Measure(succeeded[v], "final_slip_rate");
  }
  return out;
}

std::vector<MeanCurvePoint> MeanCurve(const std::vector<Curve>& curves) {
  std::vector<MeanCurvePoint> out;
  if (curves.empty()) return out;
  size_t length = curves[0].size();
  for (const Curve& c : curves) length = std::min(length, c.size());
  for (size_t k = 0; k < length; ++k) {
    std::vector<double> values;
    double step_sum = 0;
    for (const Curve& c : curves) {
      step_sum += static_cast<double>(c[k].first);
      values.push_back(c[k].second);
    }
    out.push_back(
        {std::llround(step_sum / static_cast<double>(curves.size())), MeanWithCi(values)});
  }
  return out;
}

nlohmann::json StudyTable(const std::vector<std::pair<std::string, VariantSummary>>& summary) {
  nlohmann::json variants = nlohmann::json::object();
  for (const auto& [name, s] : summary) {
    nlohmann::json peak = RateJson(s.peak_of_mean_success);
    peak["step"] = s.peak_step;
    variants[name] = {{"runs", s.runs},
                      {"succeeded", s.succeeded},
                      {"n_seeds", s.succeeded},
                      {"seeds", s.seeds},
                      {"peak_of_mean_success", peak},
                      {"steps_to_90pct_of_peak", s.steps_to_90pct_of_peak < 0
                                                     ? nlohmann::json(nullptr)
                                                     : nlohmann::json(s.steps_to_90pct_of_peak)},
                      {"final_success", RateJson(s.final_success)},
                      {"mean_of_seed_peak_success", RateJson(s.mean_of_seed_peak_success)},
                      {"mean_episode_length", CiJson(s.mean_episode_length)},
                      {"final_lift_rate", RateJson(s.final_lift_rate)},
                      {"peak_lift_rate", RateJson(s.peak_lift_rate)},
                      {"preload_lift_rate", RateJson(s.preload_lift_rate)},
                      {"final_hold_rate", RateJson(s.final_hold_rate)},
                      {"final_slip_rate", RateJson(s.final_slip_rate)}};
  }
  static const nlohmann::json kDefinitions = {
      {"peak_of_mean_success",
       "the highest point of the across-seed mean success curve (the paper's peak average "
       "success rate), its 95 % Student-t CI over seeds at that evaluation, and its step"},
      {"steps_to_90pct_of_peak", "the first step of the mean curve at >= 90 % of its peak"},
      {"final_success", "success at each seed's last evaluation: mean and 95 % CI over seeds"},
      {"mean_of_seed_peak_success", "each seed's best evaluation: mean and 95 % CI over seeds"},
      {"mean_episode_length", "at each seed's last evaluation: mean and 95 % CI over seeds"},
      {"final_lift_rate", "share of evaluation episodes lifting the needle, last evaluation"},
      {"peak_lift_rate", "each seed's highest evaluation lift rate"},
      {"preload_lift_rate", "share of preloaded episodes that lifted the needle"},
      {"final_hold_rate",
       "share of evaluation episodes still holding the lifted needle at their end, last "
       "evaluation"},
      {"final_slip_rate",
       "share of evaluation episodes whose lifted needle fell back below 1 cm, last evaluation"},
      {"seed_range", "every number is measured on test episodes (learner/seeds.h)"},
      {"rate_intervals",
       "a rate's 95 % interval is cut to [0 %, 100 %]: with few seeds Student's t reaches past "
       "both ends"}};
  return {{"variants", variants}, {"definitions", kDefinitions}};
}

}  // namespace needlerl::learner
