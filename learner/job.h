// The learner's front door for the server: validate a training spec, and run one training or
// evaluation job to completion (or until asked to stop), reporting through hooks.
//
// The learner knows nothing of HTTP or SQLite: the server stores what the hooks hand it and gives
// back, on resume, the bytes of the last checkpoint and the same episode log file.
//
// Thread safety: RunJob may be called from several threads at once on different requests; each
// call owns all its state (envs, networks, RNGs). Hooks are called on the calling thread.
#ifndef NEEDLERL_LEARNER_JOB_H_
#define NEEDLERL_LEARNER_JOB_H_

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <variant>

#include <nlohmann/json.hpp>

#include "base/status.h"
#include "learner/run_spec.h"
#include "learner/task.h"

namespace needlerl::learner {

// Validates the learning part of a job spec and returns it normalized, every default filled in:
//   {"stage": "prior" | "target" | "eval",
//    "preset": "paper" | "fast" | "smoke",          (default "fast")
//    "seed": integer >= 0,                          (default 0)
//    "variant": "ours" | "her" | ...,               (target only; default "ours"; a preset
//                                                    of config.preload_source, prior_guidance
//                                                    and bc, which config may override)
//    "task": "NeedleReach" | "PointReach2D",        (prior/eval; default "NeedleReach"; the 2-D
//                                                    toy task is for tests)
//            "NeedlePickAndPlace"                   (target; the only choice)
//    "config": {field: value, ...}}                 (every hyperparameter, preset + overrides;
//                                                    fields and ranges in learner/config.h)
// Unknown fields, wrong types and out-of-range values are errors: an invalid_spec Status whose
// field is the field at fault (a dotted path, e.g. "config.batch_size") and whose message says
// what was expected ("must be an integer in [1, 65536], got -5"). "eval" runs with the spec
// stored in RunRequest::eval_checkpoint; its own spec needs only {"stage": "eval"}.
// ParseRunSpec(spec)'s ToJson (learner/run_spec.h).
Result<nlohmann::json> NormalizeSpec(const nlohmann::json& spec);

struct MetricPoint {
  int64_t step;
  std::string name;  // e.g. "eval/success_rate", "train/critic_loss"
  double value;
};

struct RunHooks {
  // A batch of new metric points (called at least at every evaluation).
  std::function<void(std::span<const MetricPoint>)> on_metrics;
  // Progress in environment steps.
  std::function<void(int64_t steps_done, int64_t steps_total)> on_progress;
  // A full checkpoint at `step`; kind is "latest" (periodic, and when stopped) or "final".
  // The run continues only after this returns, so the caller may write it durably.
  std::function<void(int64_t step, std::string_view kind, const std::string& bytes)> on_checkpoint;
  // Polled at every episode boundary (at most max_steps env steps apart; checkpoints are taken
  // only there); true asks the run to write a "latest" checkpoint and return
  // kStopped (cancel, or daemon shutdown).
  std::function<bool()> should_stop;
  // Threads for the TD3 updates, polled at every episode boundary (default 1). Results do not
  // depend on it, so a daemon may change it as other jobs start and end.
  std::function<int()> update_threads;
  // A recorded episode (sim's recording JSON) for the replay view.
  std::function<void(const nlohmann::json& episode)> on_recorded_episode;
  // A write of the run's own (the episode log) failed with `error` (storage_full or
  // storage_unwritable when the disk is full or read-only, else io_error; the log is left as it
  // was). True: the caller waited until the storage may take it, and the write is tried again;
  // false (or no hook): the run fails with `error`.
  std::function<bool(const Status& error)> on_write_error;
};

struct RunRequest {
  nlohmann::json spec;  // output of NormalizeSpec
  // Append-only log of the collected episodes; with resume_checkpoint, the run rebuilds its
  // replay buffer from it (exact resume). Must be the same path on every attempt of a job.
  std::filesystem::path episode_log;
  // Bytes of this job's last checkpoint: its spec must be this run's, as text or, written by a
  // build that lacked a field added since, as the run its text parses to.
  std::optional<std::string> resume_checkpoint;
  std::optional<std::string> prior_checkpoint;  // target: bytes of the prior's checkpoint
  std::optional<std::string> eval_checkpoint;   // eval: bytes of the checkpoint to evaluate
  int eval_episodes = 100;                      // eval only
  int record_episodes = 3;                      // eval only: how many to hand on_recorded_episode
};

enum class RunOutcome { kSucceeded, kStopped, kFailed };

struct RunResult {
  RunOutcome outcome = RunOutcome::kFailed;
  // On success: {"peak_success", "final_success", "steps_to_90pct_peak", "mean_episode_length",
  // "steps", "wall_s", ...}.
  nlohmann::json result;
  // On failure, why: invalid_spec (its field named), diverged, io_error, checkpoint_corrupt or
  // internal. OK otherwise.
  Status error;
};

// Runs a prior, target or eval job. A target job needs request.prior_checkpoint: the checkpoint
// of a stage-"prior" NeedleReach job whose task shapes match NeedlePickAndPlace's (else the run
// fails with reason "invalid_spec" and a message saying which); its variant's preload source,
// guidance and BC are in its normalized config (learner/config.h).
RunResult RunJob(const RunRequest& request, const RunHooks& hooks);

// The trainer of a parsed spec, or an invalid_spec error (a config that fails CheckConfig, an
// unknown grasp mode). `spec_json` is what its checkpoints record and are checked against
// (default: run.ToJson()'s text).
Result<std::unique_ptr<class Trainer>> MakeTrainer(const RunSpec& run, std::string spec_json = "");
// MakeTrainer of ParseRunSpec(spec), recording spec's own text; for benchmarks and tests that
// drive a Trainer directly.
Result<std::unique_ptr<class Trainer>> MakeTrainer(const nlohmann::json& spec);

// Whether a prior with task shape `prior` can guide a target of shape `target`: OK, or an
// invalid_spec error naming both shapes.
Status CheckPriorShape(const TaskSpec& prior, const TaskSpec& target);

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_JOB_H_
