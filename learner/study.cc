#include "learner/study.h"

#include <atomic>
#include <mutex>
#include <thread>

namespace needlerl::learner {
namespace {

// The normalized spec of one run, or an error naming the run.
std::variant<nlohmann::json, std::string> RunSpec(const StudyOptions& o, const std::string& variant,
                                                  uint64_t seed) {
  const nlohmann::json spec = {{"stage", "target"},
                               {"preset", o.preset},
                               {"seed", seed},
                               {"variant", variant},
                               {"config", o.config}};
  auto normalized = NormalizeSpec(spec);
  if (auto* e = std::get_if<SpecError>(&normalized)) {
    return "study run " + variant + "/seed" + std::to_string(seed) + ": " + e->field + ": " +
           e->message;
  }
  return std::get<nlohmann::json>(normalized);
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

}  // namespace

std::variant<StudyResult, std::string> RunStudy(const StudyOptions& options) {
  if (options.variants.empty() || options.seeds.empty()) {
    return std::string("study: needs at least one variant and one seed");
  }
  if (options.threads < 1) return std::string("study: threads must be >= 1");
  std::error_code ec;
  std::filesystem::create_directories(options.work_dir, ec);
  if (ec) return "study: work_dir " + options.work_dir.string() + ": " + ec.message();

  // Every run's spec is checked before the first one starts.
  StudyResult out;
  std::vector<nlohmann::json> specs;
  for (const std::string& variant : options.variants) {
    for (uint64_t seed : options.seeds) {
      auto spec = RunSpec(options, variant, seed);
      if (auto* e = std::get_if<std::string>(&spec)) return *e;
      specs.push_back(std::get<nlohmann::json>(std::move(spec)));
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
    if (run.result.outcome == RunOutcome::kSucceeded) succeeded[v].push_back(&run.result);
  }
  for (size_t v = 0; v < out.size(); ++v) {
    VariantSummary& s = out[v].second;
    s.succeeded = static_cast<int>(succeeded[v].size());
    s.peak_success = Measure(succeeded[v], "peak_success");
    s.final_success = Measure(succeeded[v], "final_success");
    s.mean_episode_length = Measure(succeeded[v], "mean_episode_length");
    s.final_lift_rate = Measure(succeeded[v], "final_lift_rate");
    s.preload_lift_rate = Measure(succeeded[v], "preload_lift_rate");
  }
  return out;
}

nlohmann::json StudyTable(const std::vector<std::pair<std::string, VariantSummary>>& summary) {
  nlohmann::json variants = nlohmann::json::object();
  for (const auto& [name, s] : summary) {
    variants[name] = {{"runs", s.runs},
                      {"succeeded", s.succeeded},
                      {"peak_success", CiJson(s.peak_success)},
                      {"final_success", CiJson(s.final_success)},
                      {"mean_episode_length", CiJson(s.mean_episode_length)},
                      {"final_lift_rate", CiJson(s.final_lift_rate)},
                      {"preload_lift_rate", CiJson(s.preload_lift_rate)}};
  }
  return {{"variants", variants}};
}

}  // namespace needlerl::learner
