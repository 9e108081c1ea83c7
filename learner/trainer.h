// The stage-1 training loop (vanilla TD3 + HER from scratch), its evaluation, and its full state
// as a checkpoint. The loop reads top to bottom: collect an episode → store it → update with the
// configured update-to-data ratio → evaluate every eval_every steps → report metrics → checkpoint.
//
// Everything random goes through the run's four seeded generators (episode seeds, exploration,
// replay sampling, target noise); with one thread, the same config and seed give the same
// metrics, and a run resumed from its checkpoint plus its episode log continues identically.
// Checkpoints and stops happen at episode boundaries.
//
// Thread safety: a Trainer is not thread-safe; it owns its tasks, agent and buffer.
#ifndef NEEDLERL_LEARNER_TRAINER_H_
#define NEEDLERL_LEARNER_TRAINER_H_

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
#include "learner/task.h"
#include "learner/td3.h"

namespace needlerl::learner {

struct Metric {
  int64_t step;
  std::string name;
  double value;
};

struct EvalResult {
  double success_rate = 0;
  double mean_length = 0;
  double mean_return = 0;
};

struct TrainerHooks {
  std::function<void(const std::vector<Metric>&)> on_metrics;
  std::function<void(int64_t steps_done, int64_t steps_total)> on_progress;
  // A checkpoint (Trainer::SaveCheckpoint bytes) of kind "latest" or "final".
  std::function<void(int64_t step, std::string_view kind, const std::string& bytes)> on_checkpoint;
  std::function<bool()> should_stop;
  // A finished, stored episode; the job appends it to the episode log.
  std::function<void(const Episode& episode)> on_episode;
};

enum class TrainOutcome { kFinished, kStopped, kDiverged };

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

  // Deterministic episodes (no noise) on the held-out seeds eval_seed_base + i.
  EvalResult Evaluate(int episodes, int record = 0,
                      const std::function<void(const nlohmann::json&)>& on_record = nullptr);

  // The whole run state. LoadCheckpoint restores it (the spec must match) and returns an error
  // message or std::nullopt; it leaves the replay buffer empty: refill it with RestoreEpisode in
  // the logged order, episodes_stored() of them.
  std::string SaveCheckpoint();
  std::optional<std::string> LoadCheckpoint(std::string_view bytes);
  void RestoreEpisode(Episode episode) { buffer_.Store(std::move(episode)); }
  int64_t episodes_stored() const { return episodes_stored_; }

  int64_t env_steps() const { return env_steps_; }
  Td3& agent() { return agent_; }
  HerBuffer& buffer() { return buffer_; }
  // (step, success rate) of every evaluation so far.
  const std::vector<std::pair<int64_t, double>>& eval_history() const { return eval_history_; }
  // The job result: peak and final success, steps to the first evaluation at >= 90 % of peak.
  nlohmann::json Summary() const;

 private:
  Episode CollectEpisode(bool random_actions);
  void UpdateNormalizer(const Episode& episode);
  std::optional<std::string> Train(int updates);
  void EmitEvaluation(const TrainerHooks& hooks);

  std::unique_ptr<GoalTask> task_;
  std::unique_ptr<GoalTask> eval_task_;
  Config config_;
  uint64_t seed_;
  int channel_;
  std::string spec_json_;
  TaskSpec spec_;
  double future_p_;
  Td3 agent_;
  HerBuffer buffer_;
  Batch batch_;
  Rng episode_rng_, explore_rng_, sample_rng_, noise_rng_;

  // Counters.
  int64_t env_steps_ = 0;
  int64_t episodes_stored_ = 0;
  int64_t next_eval_ = 0;
  int64_t next_checkpoint_ = 0;
  double update_credit_ = 0;  // fractional updates carried between episodes
  int64_t sim_errors_ = 0;
  // Training statistics since the last evaluation.
  double critic_loss_sum_ = 0, q_sum_ = 0, actor_loss_sum_ = 0;
  int64_t critic_count_ = 0, actor_count_ = 0;
  double wall_s_ = 0;  // wall time of earlier attempts (resumed runs), not part of determinism
  std::vector<std::pair<int64_t, double>> eval_history_;
  EvalResult last_eval_;
};

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_TRAINER_H_
