// The study runner: variants × seeds of stage-2 target runs over one prior, summarised per variant
// as the paper's table (mean and 95 % Student-t CI over seeds of peak success, final success and
// mean episode length; also the lift rates). The server's "ablation" job is the same study run as
// separate jobs; this is the library form (tests, benchmarks).
//
// Thread safety: RunStudy runs up to `threads` target runs at once, each on its own thread with
// its own state (RunJob is safe to call concurrently); on_run is called under a lock, from
// whichever thread finished the run. SummarizeStudy is pure.
#ifndef NEEDLERL_LEARNER_STUDY_H_
#define NEEDLERL_LEARNER_STUDY_H_

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>

#include "learner/job.h"
#include "learner/stats.h"

namespace needlerl::learner {

struct StudyRun {
  std::string variant;
  uint64_t seed = 0;
  RunResult result;  // RunJob's: outcome, summary (peak_success, ...) or error
};

struct StudyOptions {
  std::string prior_checkpoint;       // bytes of a NeedleReach prior's checkpoint
  std::vector<std::string> variants;  // e.g. {"ours", "her"}
  std::vector<uint64_t> seeds;        // every variant runs with every seed
  std::string preset = "fast";
  nlohmann::json config = nlohmann::json::object();  // overrides shared by every run
  int threads = 1;                                   // target runs at once (>= 1)
  std::filesystem::path work_dir;                    // episode logs, one per run
  std::function<void(const StudyRun&)> on_run;       // optional: each run as it finishes
};

struct VariantSummary {
  int runs = 0, succeeded = 0;
  MeanCi peak_success, final_success, mean_episode_length, final_lift_rate, preload_lift_rate;
};

struct StudyResult {
  std::vector<StudyRun> runs;  // variant-major, seeds in the given order
  std::vector<std::pair<std::string, VariantSummary>> summary;  // in the variants' order
};

// Runs every (variant, seed) target, then summarises. An error (a bad variant, spec or work_dir)
// is returned before anything runs; a run that fails is kept in runs (and not in the summary).
std::variant<StudyResult, std::string> RunStudy(const StudyOptions& options);

// Per variant, in the order of first appearance, over the succeeded runs' results.
std::vector<std::pair<std::string, VariantSummary>> SummarizeStudy(
    const std::vector<StudyRun>& runs);

// The table as JSON: {"variants": {name: {"runs", "succeeded", "peak_success": {"n", "mean",
// "ci95": [lo, hi]}, "final_success", "mean_episode_length", "final_lift_rate",
// "preload_lift_rate"}}}.
nlohmann::json StudyTable(const std::vector<std::pair<std::string, VariantSummary>>& summary);

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_STUDY_H_
