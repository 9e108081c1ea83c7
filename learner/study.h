// The study runner: variants × seeds of stage-2 target runs over one prior, summarised per variant
// as the paper's table: the peak of the across-seed mean success curve with its 95 % Student-t CI
// (the paper's "peak average success rate"), the final success, the mean of per-seed peaks, the
// episode length, steps to 90 % of the peak and the lift rates. The server's "ablation" job is the
// same study run as separate jobs and reports this same table; this is the library form (tests,
// benchmarks).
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
#include <vector>

#include <nlohmann/json.hpp>

#include "base/status.h"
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

// A curve of one run: (step, value) at each evaluation, in step order.
using Curve = std::vector<std::pair<int64_t, double>>;

// One point of a curve averaged over seeds: the mean and 95 % CI over the seeds of their k-th
// evaluation, at the mean of those evaluations' steps (rounded). Seeds evaluate at slightly
// different steps (an evaluation waits for the episode boundary), so curves are aligned by
// evaluation index, not step; the mean curve is as long as the shortest seed's.
struct MeanCurvePoint {
  int64_t step = 0;
  MeanCi value;
};
std::vector<MeanCurvePoint> MeanCurve(const std::vector<Curve>& curves);

// A variant's row of the study table. Rates are shares in [0, 1]; their CIs here are Student's t
// as computed (StudyTable writes them cut to [0, 1], ClippedToRate).
struct VariantSummary {
  int runs = 0, succeeded = 0;
  std::vector<uint64_t> seeds;  // of the succeeded runs, in order
  // The peak of the across-seed mean success curve (the paper's "peak average success rate",
  // the earliest evaluation among equals), with the CI over seeds at that evaluation and its
  // step; n = 0 when no run has a success_curve.
  MeanCi peak_of_mean_success;
  int64_t peak_step = -1;
  // The first step of the mean curve at >= 90 % of its peak; -1 when the peak is 0.
  int64_t steps_to_90pct_of_peak = -1;
  // Per seed: the last evaluation's success and episode length, and the best evaluation's
  // success (whose mean is the mean of per-seed peaks, not the peak of the mean).
  MeanCi final_success, mean_of_seed_peak_success, mean_episode_length;
  // Stage 2: lift rates of the last evaluation, the best evaluation, and the preloaded episodes;
  // the last evaluation's hold and slip rates (learner/stage2.h LiftOutcome).
  MeanCi final_lift_rate, peak_lift_rate, preload_lift_rate;
  MeanCi final_hold_rate, final_slip_rate;
};

struct StudyResult {
  std::vector<StudyRun> runs;  // variant-major, seeds in the given order
  std::vector<std::pair<std::string, VariantSummary>> summary;  // in the variants' order
};

// Runs every (variant, seed) target, then summarises. An error (a bad variant, spec or work_dir)
// is returned before anything runs; a run that fails is kept in runs (and not in the summary).
// Errors: invalid_argument (no variant or seed, threads < 1), io_error (work_dir), invalid_spec.
Result<StudyResult> RunStudy(const StudyOptions& options);

// Per variant, in the order of first appearance, over the succeeded runs' results.
std::vector<std::pair<std::string, VariantSummary>> SummarizeStudy(
    const std::vector<StudyRun>& runs);

// The table as JSON, each measure named for what it is: {"variants": {name: {"runs",
// "succeeded", "n_seeds", "seeds", "peak_of_mean_success": {"n", "mean", "ci95": [lo, hi], "step"},
// "steps_to_90pct_of_peak" (null when the peak is 0), "final_success", "mean_of_seed_peak_success",
// "mean_episode_length", "final_lift_rate", "peak_lift_rate", "preload_lift_rate",
// "final_hold_rate", "final_slip_rate": {"n", "mean", "ci95"}}}, "definitions": {measure: what it
// is}}; every rate's ci95 within [0, 1] (ClippedToRate). The server's ablation report is this
// table.
nlohmann::json StudyTable(const std::vector<std::pair<std::string, VariantSummary>>& summary);

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_STUDY_H_
