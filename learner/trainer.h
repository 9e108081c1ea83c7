// The training loop of both stages, its evaluation, and its full state as a checkpoint. The loop
// reads top to bottom: collect an episode → store it → update with the configured update-to-data
// ratio → evaluate every eval_every steps → report metrics → checkpoint.
//
// Stage 1 (channel 0, NeedleReach): vanilla TD3 + HER, preloaded with random (or planner) steps.
// Stage 2 (channel 1, NeedlePickAndPlace; Algorithm 1 of the paper), given a frozen prior
// (SetPrior): the first preload_steps steps are acted by config.preload_source ("prior": the
// prior's actor on (obs, g1) with the exploration noise; "random"; "planner" with planner_noise);
// with prior_guidance the actor loss is −[(1 − ε) Q(s², A(s²)) + ε Qⁿ(s¹, A(s²))], ε = 1 − (steps
// after the preload) / horizon, clipped to [0, 1], horizon = epsilon_decay_steps or, when that is
// 0, total_steps − preload_steps; with bc, a behaviour-cloning term on a separate buffer holding
// the preloaded episodes (HER-sampled like the main one; see BehaviourCloning in td3.h).
//
// Lift: an episode lifted the needle when its needle point rose at least kLiftM above its height
// at the episode's start (the needle's rest height after the reset) at any step. Stage 2 reports
// the share of preloaded episodes that lifted it and, at each evaluation, eval/lift_rate.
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

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "learner/config.h"
#include "learner/replay.h"
#include "learner/rng.h"
#include "learner/seeds.h"
#include "learner/task.h"
#include "learner/td3.h"
#include "learner/variants.h"

namespace needlerl::learner {

class ByteReader;
class RecordReader;
class RecordWriter;

struct Metric {
  int64_t step;
  std::string name;
  double value;
};

// The lift criterion's height, metres (see the header comment).
inline constexpr double kLiftM = 0.010;

struct EvalResult {
  double success_rate = 0;
  double mean_length = 0;
  double mean_return = 0;
  double lift_rate = 0;  // share of episodes that lifted the needle (stage 2; else 0)
};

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
  Trainer(std::unique_ptr<GoalTask> task, std::unique_ptr<GoalTask> eval_task, const Config& config,
          uint64_t seed, int channel, std::string spec_json);

  // Runs until total_steps (kFinished, after a final evaluation and a "final" checkpoint), until
  // should_stop (kStopped, after a "latest" checkpoint) or until a non-finite loss (kDiverged).
  TrainResult Run(const TrainerHooks& hooks);

  // Stage 2: the frozen prior (its actor acts "prior" preloads, its critic guides and is
  // reported as train/prior_q). Its task shape must equal this trainer's; call before Run.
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
  std::optional<std::string> LoadCheckpoint(std::string_view bytes);
  void RestoreEpisode(Episode episode);
  int64_t episodes_stored() const { return episodes_stored_; }

  // `updates` TD3 updates, each on a fresh HER batch (and demo batch with BC), exactly as Run
  // does between episodes; an error message names a non-finite loss. Needs a non-empty buffer.
  // needlerl bench learner times this.
  std::optional<std::string> TrainUpdates(int updates);
  // Threads of each update (Td3::SetThreads), the prior's guidance included.
  void SetThreads(int threads);
  const PerfCounters& perf() const { return perf_; }

  int64_t env_steps() const { return env_steps_; }
  Td3& agent() { return agent_; }
  HerBuffer& buffer() { return buffer_; }
  // BC's buffer of the preloaded episodes (nullptr without bc).
  const HerBuffer* demo_buffer() const { return demo_.get(); }
  // (step, success rate) of every evaluation so far.
  const std::vector<std::pair<int64_t, double>>& eval_history() const { return eval_history_; }
  // The job result: peak and final success, steps to the first evaluation at >= 90 % of peak.
  nlohmann::json Summary() const;

  // Prior-guidance weight ε after env_steps steps (see the header comment), and now.
  static double EpsilonAt(const Config& config, int64_t env_steps);
  double Epsilon() const { return EpsilonAt(config_, env_steps_); }
  // Whether `episode` lifted the needle by kLiftM (stage 2's tasks).
  static bool NeedleLifted(const TaskSpec& spec, const Episode& episode);

 private:
  Episode CollectEpisode(bool preloading);
  // The exploring action while preloading (config.preload_source) or training, into `a`.
  void ExploreAction(bool preloading, const TaskObservation& o, std::span<float> a);
  void UpdateNormalizer(const Episode& episode);
  // Stores a collected or restored episode that ended at env step `end_step` (and, if it was
  // preloaded, into the demo buffer).
  void StoreEpisode(Episode episode, bool preloaded, int64_t end_step);
  void AddStage2Metrics(std::vector<Metric>& metrics);
  void EmitEvaluation(const TrainerHooks& hooks);
  // Run's steps. Collects an episode and stores it (counting its steps, updating the normalizer,
  // handing it to on_episode); its length, or 0 after a simulator error (counted, not stored).
  int CollectAndStore(bool preloading, const TrainerHooks& hooks);
  // The TD3 updates owed for `length` more steps (updates_per_step each, the fraction carried
  // to the next episode); an error message as TrainUpdates gives one.
  std::optional<std::string> UpdateAfter(int length);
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
  // Checkpoint parts (trainer_checkpoint.cc, trainer_transfer.cc). In is a ByteReader (the
  // positional version 1) or a RecordReader (version 2).
  template <typename In>
  std::optional<std::string> ReadCheckpoint(In& in);
  template <typename In>
  void ReadState(In& in);
  void SaveStage2(RecordWriter& out) const;
  void GetLiftHistory(ByteReader& in);

  std::unique_ptr<GoalTask> task_;
  std::unique_ptr<GoalTask> eval_task_;
  Config config_;
  PreloadSource preload_source_;  // config_.preload_source, parsed once
  uint64_t seed_;
  int channel_;
  std::string spec_json_;
  TaskSpec spec_;
  double future_p_;
  Td3 agent_;
  HerBuffer buffer_;
  Batch batch_;
  // Stage 2: the frozen prior and its critic's guidance term; the demo buffer for BC.
  std::unique_ptr<Td3> prior_;
  std::unique_ptr<PriorCriticGuidance> guidance_;
  std::unique_ptr<HerBuffer> demo_;
  Batch demo_batch_;
  BehaviourCloning bc_;
  Rng episode_rng_, explore_rng_, sample_rng_, noise_rng_;

  // Counters.
  int64_t env_steps_ = 0;
  int64_t episodes_stored_ = 0;
  int64_t next_eval_ = 0;
  int64_t next_checkpoint_ = 0;
  double update_credit_ = 0;  // fractional updates carried between episodes
  int64_t sim_errors_ = 0;
  int64_t restored_steps_ = 0;  // steps of the episodes restored so far (which were preloaded)
  int64_t preload_episodes_ = 0, preload_lifted_ = 0;
  // Training statistics since the last evaluation.
  double critic_loss_sum_ = 0, q_sum_ = 0, actor_loss_sum_ = 0;
  int64_t critic_count_ = 0, actor_count_ = 0;
  double prior_q_sum_ = 0, bc_loss_sum_ = 0, q_filter_sum_ = 0;
  double wall_s_ = 0;  // wall time of earlier attempts (resumed runs), not part of determinism
  std::vector<std::pair<int64_t, double>> eval_history_;
  std::vector<double> lift_history_;  // stage 2: eval lift rate of each evaluation
  // Stage 2: (end step, lifted) of every episode the agent acted after the preload. Rebuilt from
  // the episode log on resume, so it is not checkpointed.
  std::vector<std::pair<int64_t, bool>> explore_lifts_;
  EvalResult last_eval_;
  PerfCounters perf_;
};

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_TRAINER_H_
