// The training loop of both stages, its evaluation, and its full state as a checkpoint. The loop
// reads top to bottom: collect an episode → store it → update with the configured update-to-data
// ratio → evaluate every eval_every steps → report metrics → checkpoint.
//
// Stage 1 (channel 0, NeedleReach): vanilla TD3 + HER, preloaded with random (or planner) steps.
// Stage 2 (channel 1, NeedlePickAndPlace): the same loop plus a Stage2 (learner/stage2.h), which
// holds the frozen prior (SetPrior) and its critic's guidance, the ε schedule and the lift
// counters, their metrics and their part of the checkpoint; the trainer holds none for stage 1.
// With bc (either stage), a behaviour-cloning term on the preloaded episodes (Demonstrations).
//
// State: the config is fixed at construction; what the run has done so far is a RunState
// (learner/run_state.h), which the checkpoint writes as a unit, beside the networks, the
// generators and (rebuilt from the episode log) the buffers.
//
// Seeds (learner/seeds.h): training episodes draw from the training range; every evaluation
// reports eval/* on the test range and val/success_rate on the validation range (val_episodes of
// them), the only number a later choice of checkpoint may read.
//
// Everything random goes through the run's four seeded generators (episode seeds, exploration,
// replay sampling, target noise); with one thread, the same config and seed give the same
// metrics, and a run resumed from its checkpoint plus its episode log continues identically.
// Checkpoints and stops happen at episode boundaries.
//
// Thread safety: a Trainer is not thread-safe; it owns its tasks, agent and buffer.
#ifndef NEEDLERL_LEARNER_TRAINER_H_
#define NEEDLERL_LEARNER_TRAINER_H_

#include <array>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "base/status.h"
#include "learner/config.h"
#include "learner/replay.h"
#include "learner/rng.h"
#include "learner/run_state.h"
#include "learner/seeds.h"
#include "learner/stage2.h"
#include "learner/task.h"
#include "learner/td3.h"
#include "learner/variants.h"

namespace needlerl::learner {

struct TrainerHooks {
  std::function<void(const std::vector<Metric>&)> on_metrics;
  std::function<void(int64_t steps_done, int64_t steps_total)> on_progress;
  // A checkpoint (Trainer::SaveCheckpoint bytes) of kind "latest" or "final".
  std::function<void(int64_t step, std::string_view kind, const std::string& bytes)> on_checkpoint;
  std::function<bool()> should_stop;
  // Threads for the updates, polled at every episode boundary (results do not depend on it).
  std::function<int()> update_threads;
  // A finished, stored episode; the job appends it to the episode log.
  std::function<void(const Episode& episode)> on_episode;
};

enum class TrainOutcome { kFinished, kStopped, kDiverged };

// Where a run's update time went, since the trainer was made (not checkpointed).
struct PerfCounters {
  int64_t updates = 0;  // TD3 updates done by TrainUpdates
  double sample_s = 0;  // seconds sampling their batches (HER relabelling included)
  double update_s = 0;  // seconds in Td3::Update
};

struct TrainResult {
  TrainOutcome outcome = TrainOutcome::kFinished;
  std::string message;  // for kDiverged: the step and the quantity
};

class Trainer {
 public:
  // `spec_json` is stored in checkpoints verbatim; `channel` is the goal channel learned.
  // `config` must pass CheckConfig (MakeTrainer, learner/job.h, checks it and returns the error):
  // a precision or preload_source that is none of its values throws std::invalid_argument
  // naming the field and the values.
  Trainer(std::unique_ptr<GoalTask> task, std::unique_ptr<GoalTask> eval_task, const Config& config,
          uint64_t seed, int channel, std::string spec_json);

  // Runs until total_steps, exactly (the last episode is truncated there; kFinished, after a
  // final evaluation and a "final" checkpoint), until
  // should_stop (kStopped, after a "latest" checkpoint) or until a non-finite loss (kDiverged).
  TrainResult Run(const TrainerHooks& hooks);

  // Stage 2: the frozen prior (Stage2::SetPrior). Its task shape must equal this trainer's; call
  // before Run. A stage-1 trainer (channel 0) has no use for one and ignores it.
  void SetPrior(std::unique_ptr<Td3> prior);

  // Deterministic episodes (no noise) on the first `episodes` seeds of the test range (the
  // reported numbers; learner/seeds.h); the first `record` of them are handed to on_record.
  EvalResult Evaluate(int episodes, int record = 0,
                      const std::function<void(const nlohmann::json&)>& on_record = nullptr);
  // The same on the first `episodes` seeds of `range` (kTest or kValidation).
  EvalResult EvaluateOn(SeedRange range, int episodes, int record = 0,
                        const std::function<void(const nlohmann::json&)>& on_record = nullptr);

  // The whole run state. LoadCheckpoint restores it (the spec must match) and returns an error
  // message or std::nullopt; it leaves the replay buffer empty: refill it with RestoreEpisode in
  // the logged order, episodes_stored() of them.
  std::string SaveCheckpoint();
  Status LoadCheckpoint(std::string_view bytes);
  void RestoreEpisode(Episode episode);
  int64_t episodes_stored() const { return state_.episodes_stored; }

  // `updates` TD3 updates, each on a fresh HER batch (and demo batch with BC), exactly as Run
  // does between episodes; an error message names a non-finite loss. Needs a non-empty buffer.
  // needlerl bench learner times this.
  Status TrainUpdates(int updates);
  // Threads of each update (Td3::SetThreads), the prior's guidance included.
  void SetThreads(int threads);
  const PerfCounters& perf() const { return perf_; }

  int64_t env_steps() const { return state_.env_steps; }
  Td3& agent() { return agent_; }
  HerBuffer& buffer() { return buffer_; }
  // BC's buffer of the preloaded episodes (nullptr without bc).
  const HerBuffer* demo_buffer() const { return demos_ ? &demos_->buffer() : nullptr; }
  // (step, success rate) of every evaluation so far.
  const std::vector<std::pair<int64_t, double>>& eval_history() const {
    return state_.eval_history;
  }
  // The job result: peak and final success, steps to the first evaluation at >= 90 % of peak.
  nlohmann::json Summary() const;

  // Stage2's: prior-guidance weight ε after env_steps steps, and now; whether `episode` lifted
  // the needle by kLiftM (stage 2's tasks).
  static double EpsilonAt(const Config& config, int64_t env_steps) {
    return Stage2::EpsilonAt(config, env_steps);
  }
  double Epsilon() const { return EpsilonAt(config_, state_.env_steps); }
  static bool NeedleLifted(const TaskSpec& spec, const Episode& episode) {
    return Stage2::NeedleLifted(spec, episode);
  }

 private:
  Episode CollectEpisode(bool preloading);
  // The exploring action while preloading (config.preload_source) or training, into `a`.
  void ExploreAction(bool preloading, const TaskObservation& o, std::span<float> a);
  void UpdateNormalizer(const Episode& episode);
  // Stores a collected or restored episode that ended at env step `end_step` (and, if it was
  // preloaded, into the demo buffer).
  void StoreEpisode(Episode episode, bool preloaded, int64_t end_step);
  void EmitEvaluation(const TrainerHooks& hooks);
  // Run's steps. Collects an episode and stores it (counting its steps, updating the normalizer,
  // handing it to on_episode); its length, or 0 after a simulator error (counted, not stored).
  int CollectAndStore(bool preloading, const TrainerHooks& hooks);
  // The TD3 updates owed for `length` more steps (updates_per_step each, the fraction carried
  // to the next episode); an error message as TrainUpdates gives one.
  Status UpdateAfter(int length);
  // What perf/ reports covers the time since the last evaluation: when it began and the
  // counters then.
  struct PerfWindow {
    std::chrono::steady_clock::time_point start;
    int64_t env_steps = 0;
    PerfCounters perf;
  };
  // The perf/ metrics of `window`; perf/wall_s counts this run from `run_start`.
  std::vector<Metric> PerfMetrics(const PerfWindow& window,
                                  std::chrono::steady_clock::time_point run_start) const;
  // A "latest" checkpoint whose wall time includes this run so far (from `run_start`).
  void EmitLatestCheckpoint(const TrainerHooks& hooks,
                            std::chrono::steady_clock::time_point run_start);
  // Checkpoint parts (trainer_checkpoint.cc): the spec, seed and channel checked against this
  // trainer's (an error when they differ), then the state; a record's failure is in.status().
  Status ReadCheckpoint(RecordReader& in);
  void ReadState(RecordReader& in);
  // The four generators with their checkpoint tags.
  std::array<std::pair<const char*, Rng*>, 4> Generators();

  std::unique_ptr<GoalTask> task_;
  std::unique_ptr<GoalTask> eval_task_;
  const Config config_;
  const PreloadSource preload_source_;  // config_.preload_source, parsed once
  const uint64_t seed_;
  const int channel_;
  const std::string spec_json_;
  const TaskSpec spec_;
  const double future_p_;
  Td3 agent_;
  HerBuffer buffer_;
  Batch batch_;
  std::unique_ptr<Demonstrations> demos_;  // with bc
  std::unique_ptr<Stage2> stage2_;         // for channel 1
  Rng episode_rng_, explore_rng_, sample_rng_, noise_rng_;
  RunState state_;
  PerfCounters perf_;
};

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_TRAINER_H_
