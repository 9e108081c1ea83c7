// Stage 2 of the training (channel 1, NeedlePickAndPlace; Algorithm 1 of the paper): what the
// Trainer adds to TD3 + HER when it learns the target task from a frozen prior, as one object the
// Trainer holds for channel 1 only (learner/trainer.h).
//
// Given the prior (SetPrior), the first preload_steps steps are acted by config.preload_source
// ("prior": the prior's actor on (obs, g1) with the exploration noise; "random"; "planner" with
// planner_noise; the Trainer chooses the action, asking Stage2::PriorAct for the prior's); with
// prior_guidance the actor loss is −[(1 − ε) Q(s², A(s²)) + ε Qⁿ(s¹, A(s²))], ε = 1 − (steps after
// the preload) / horizon, clipped to [0, 1], horizon = epsilon_decay_steps or, when that is 0,
// total_steps − preload_steps; with bc, a behaviour-cloning term on a separate buffer holding the
// preloaded episodes (HER-sampled like the main one; Demonstrations below, BehaviourCloning in
// td3.h).
//
// Lift: an episode lifted the needle when its needle point rose at least kLiftM above its height
// at the episode's start (the needle's rest height after the reset) at any step. Stage 2 reports
// the share of preloaded episodes that lifted it, the share of the agent's own exploring episodes
// that did, and, at each evaluation, eval/lift_rate and the hold and slip rates of LiftOutcome.
//
// Checkpoint: Stage2 writes and reads its own records ("stage2.*"), after the Trainer's.
//
// Thread safety: not thread-safe; owned by one Trainer.
#ifndef NEEDLERL_LEARNER_STAGE2_H_
#define NEEDLERL_LEARNER_STAGE2_H_

#include <cstdint>
#include <memory>
#include <span>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "learner/config.h"
#include "learner/replay.h"
#include "learner/rng.h"
#include "learner/run_state.h"
#include "learner/task.h"
#include "learner/td3.h"

namespace needlerl::learner {

class RecordReader;
class RecordWriter;

// The lift criterion's height, metres (see the header comment).
inline constexpr double kLiftM = 0.010;

// One episode's lift, hold and slip, from the needle point's rise above its height at the start,
// observed after every step: lifted (it rose kLiftM at some step), held (lifted, and still kLiftM
// up at the episode's last step: carried to the end, which success ends), slipped (after first
// reaching kLiftM it fell back below at some step: dropped, or slipped in the grasp). An episode
// that drops the needle and lifts it again is both slipped and held.
struct LiftOutcome {
  bool lifted = false, held = false, slipped = false;
  void Observe(double rise_m) {
    const bool up = rise_m >= kLiftM;
    slipped = slipped || (lifted && !up);
    lifted = lifted || up;
    held = lifted && up;
  }
};

// BC's demonstrations: the preloaded episodes (all of them) in a buffer of their own, sampled like
// the main one, and the behaviour-cloning term on a batch of them. The Trainer holds one whenever
// config.bc is set, in either stage (a stage-1 run may clone its planner preload too).
class Demonstrations {
 public:
  Demonstrations(const TaskSpec& spec, const Config& config);
  void Store(const Episode& episode) { buffer_.Store(episode); }
  // Samples a fresh demo batch (as HerBuffer::Sample) and returns the BC term on it; nullptr,
  // drawing nothing, while the buffer is empty.
  const BehaviourCloning* Sample(const GoalTask& task, int channel, int batch_size, double future_p,
                                 Rng& rng);
  const HerBuffer& buffer() const { return buffer_; }

 private:
  HerBuffer buffer_;
  Batch batch_;
  BehaviourCloning bc_;
};

class Stage2 {
 public:
  explicit Stage2(const Config& config);

  // The frozen prior: its actor acts "prior" preloads, its critic guides and is reported as
  // train/prior_q. Its task shape must equal the trainer's.
  void SetPrior(std::unique_ptr<Td3> prior);
  // Threads of the prior's guidance (as Td3::SetThreads).
  void SetThreads(int threads);
  // The prior's action π(obs, g1) into `a`; false (leaving `a`) without a prior.
  bool PriorAct(std::span<const float> obs, std::span<const float> g1, std::span<float> a);
  // The guidance term of the updates after `env_steps` steps, its ε set (0 without
  // prior_guidance: the prior critic is then only evaluated, for train/prior_q); nullptr without
  // a prior.
  ActorLossTerm* Guidance(int64_t env_steps);

  // What the Trainer tells it: an actor update's stats, a collected preload episode, a stored
  // episode the agent acted (collected or restored) that ended at `end_step`, an evaluation.
  void OnActorUpdate(const UpdateStats& stats);
  void OnPreloadEpisode(const TaskSpec& spec, const Episode& episode);
  void OnAgentEpisode(const TaskSpec& spec, const Episode& episode, int64_t end_step);
  void OnEvaluation(const EvalResult& eval) { lift_history_.push_back(eval.lift_rate); }

  // Stage 2's metrics at an evaluation (`run` as after it), then its statistics start again.
  void AddMetrics(const RunState& run, std::vector<Metric>& metrics) const;
  void ResetStatistics() { prior_q_sum_ = bc_loss_sum_ = q_filter_sum_ = 0; }
  // Its part of the job result: lift rates and the preload source.
  void AddSummary(const RunState& run, nlohmann::json& summary) const;

  // Its checkpoint records, after the Trainer's (`run` holds last_eval's lift, hold and slip
  // rates). On Read, the hold and slip rates are optional records (checkpoints before them read
  // as 0).
  void Save(const RunState& run, RecordWriter& out) const;
  void Read(RecordReader& in, RunState& run);

  // Prior-guidance weight ε after env_steps steps (see the header comment).
  static double EpsilonAt(const Config& config, int64_t env_steps);
  // Whether `episode` lifted the needle by kLiftM (stage 2's tasks).
  static bool NeedleLifted(const TaskSpec& spec, const Episode& episode);

 private:
  // The checkpointed fields, each as field(tag, value).
  template <typename Self, typename Run, typename Field>
  static void Fields(Self& self, Run& run, Field&& field);

  const Config config_;
  std::unique_ptr<Td3> prior_;
  std::unique_ptr<PriorCriticGuidance> guidance_;
  int64_t preload_episodes_ = 0, preload_lifted_ = 0;
  // Sums over the actor updates since the last evaluation.
  double prior_q_sum_ = 0, bc_loss_sum_ = 0, q_filter_sum_ = 0;
  std::vector<double> lift_history_;  // eval lift rate of each evaluation
  // (end step, lifted) of every episode the agent acted after the preload. Rebuilt from the
  // episode log on resume, so it is not checkpointed.
  std::vector<std::pair<int64_t, bool>> explore_lifts_;
};

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_STAGE2_H_
