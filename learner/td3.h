// TD3 (twin critics, target policy smoothing, delayed actor updates, Polyak-averaged targets) on
// goal-conditioned inputs s = normalize([obs; goal]).
//
// Networks (column per sample): actor  s (in × B) → a (action_dim × B), tanh scaled to the bound;
// critics [s; a / bound] ((in + action_dim) × B) → Q (1 × B), linear. in = obs_dim + goal_dim.
//
// Critic target: T = r + γ (1 − terminated) min(Q1', Q2')(s', π'(s') + clipped_noise), clipped to
// [−1/(1 − γ), 0]. Actor loss: −w · mean Q1(s, π(s)) + action_l2 · mean (π(s)/bound)², plus an
// optional extra term on the same batch (stage 2's prior-critic guidance) through ActorLossTerm,
// plus an optional behaviour-cloning term on a separate demo batch (BehaviourCloning).
//
// Thread safety: not thread-safe. After the first Update at a given batch size, Update and Act
// allocate nothing.
#ifndef NEEDLERL_LEARNER_TD3_H_
#define NEEDLERL_LEARNER_TD3_H_

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "learner/config.h"
#include "learner/mlp.h"
#include "learner/replay.h"
#include "learner/rng.h"
#include "learner/task.h"

namespace needlerl::learner {

// The networks' and the update's settings. A run's come from its Config (Td3ParamsFrom); the
// defaults here are Config's (the one place that declares them), except the precision: fp32
// unless set, the exact arithmetic the unit tests compare against.
struct Td3Params {
  std::vector<int> hidden = std::vector<int>(DefaultConfig().hidden_layers,
                                             static_cast<int>(DefaultConfig().hidden_units));
  double gamma = DefaultConfig().gamma;
  double tau = DefaultConfig().tau;  // target ← (1 − τ) target + τ online
  int policy_delay = static_cast<int>(DefaultConfig().policy_delay);  // critic updates per actor
                                                                      // (and target) update
  double target_noise = DefaultConfig().target_noise;  // σ of the target smoothing noise, in
                                                       // action bounds
  double target_noise_clip = DefaultConfig().target_noise_clip;  // its clip, in action bounds
  double actor_lr = DefaultConfig().actor_lr;
  double critic_lr = DefaultConfig().critic_lr;
  double action_l2 = DefaultConfig().action_l2;  // weight of the action magnitude penalty
  kernels::Precision precision = kernels::Precision::kFp32;  // of every network's products
};
// The Td3Params of `config` (its network, learning and smoothing fields). A precision that is
// not one of config.precision's values throws std::invalid_argument naming the field and the
// values (CheckConfigField): never a default in its place.
Td3Params Td3ParamsFrom(const Config& config);

// An extra actor-loss term: given the batch and the actor's actions (action_dim × B), adds its
// dL/da into grad_actions and returns its loss value. q_weight scales the TD3 term −mean Q1.
class ActorLossTerm {
 public:
  virtual ~ActorLossTerm() = default;
  virtual double q_weight() const { return 1.0; }
  virtual double AddGradient(const Batch& batch, const MatrixT<float>& actions,
                             MatrixT<float>& grad_actions) = 0;
};

// Stage 2's prior-critic guidance: with weight ε, the actor also climbs the frozen prior critic
// Qⁿ(s¹, A(s²)), where s¹ = (obs, g1) is normalized by the prior's own normalizer (batch.obs and
// batch.other_goal); the TD3 term gets weight 1 − ε. The prior must outlive this object.
class PriorCriticGuidance : public ActorLossTerm {
 public:
  explicit PriorCriticGuidance(class Td3& prior) : prior_(prior) {}
  void set_epsilon(double epsilon) { epsilon_ = epsilon; }
  double epsilon() const { return epsilon_; }
  double q_weight() const override { return 1.0 - epsilon_; }
  // Adds dL/da of L = −ε · mean Qⁿ(s¹, a) and returns that L (with ε = 0 the prior critic is
  // still evaluated, for last_mean_q, but adds nothing).
  double AddGradient(const Batch& batch, const MatrixT<float>& actions,
                     MatrixT<float>& grad_actions) override;
  // mean Qⁿ(s¹, a) of the last AddGradient.
  double last_mean_q() const { return last_mean_q_; }

 private:
  class Td3& prior_;
  double epsilon_ = 1.0;
  double last_mean_q_ = 0;
  MatrixT<float> s_, sa_, grad_q_;
  MlpCache<float> cache_;
};

// Behaviour cloning at each actor update: L_bc = λ · (1/B) Σ_j m_j ‖a*_j − A(s*_j)‖₂ over a demo
// batch (s*, a*) of B samples, s* = normalize([obs; goal]) by this agent's normalizer; m_j = 1,
// or with q_filter m_j = [Q1(s*_j, a*_j) > Q1(s*_j, A(s*_j))] (the Q-filter of Nair et al.).
// The action distance is in action units (not divided by the bound).
struct BehaviourCloning {
  const Batch* demo = nullptr;
  double lambda = 1.0;
  bool q_filter = false;
};

struct UpdateStats {
  double critic_loss = 0;  // mean of the two critics' MSE
  double mean_q = 0;       // mean Q1(s, a) over the batch
  bool actor_updated = false;
  double actor_loss = 0;     // valid when actor_updated; includes the BC term
  double bc_loss = 0;        // L_bc, valid when actor_updated with BehaviourCloning
  double q_filter_kept = 1;  // share of demo samples with m_j = 1, likewise
};

class Td3 {
 public:
  using Matrix = MatrixT<float>;
  Td3(const TaskSpec& spec, const Td3Params& params, uint64_t init_seed);

  // The deterministic action π(obs, goal) (action_dim values) into `action`.
  void Act(std::span<const float> obs, std::span<const float> goal, std::span<float> action);
  // Q1(s, a) for one (obs, goal, action), for diagnostics and stage 2's frozen prior critic.
  double Q(std::span<const float> obs, std::span<const float> goal, std::span<const float> action);

  // One TD3 step on `batch`: both critics, and every policy_delay-th call the actor (with the
  // optional extra term and behaviour cloning) and targets.
  UpdateStats Update(const Batch& batch, Rng& noise_rng, ActorLossTerm* extra = nullptr,
                     const BehaviourCloning* bc = nullptr);

  // Threads of each Update (>= 1): with two or more, the twin critics (and their targets) update
  // side by side and the large products are split; the result does not depend on it.
  void SetThreads(int threads);
  int threads() const { return threads_; }

  // Floating-point operations of one Update at batch size B, averaged over policy_delay calls.
  double FlopsPerUpdate(int batch_size) const;

  const TaskSpec& spec() const { return spec_; }
  const Td3Params& params() const { return params_; }
  int input_dim() const { return spec_.obs_dim + spec_.goal_dim; }
  int64_t updates() const { return updates_; }
  void set_updates(int64_t n) { updates_ = n; }

  Normalizer<float>& normalizer() { return normalizer_; }
  Mlp<float>& actor() { return actor_; }
  Mlp<float>& actor_target() { return actor_target_; }
  Mlp<float>& critic(int i) { return critic_[i]; }
  Mlp<float>& critic_target(int i) { return critic_target_[i]; }
  Adam<float>& actor_adam() { return actor_adam_; }
  Adam<float>& critic_adam(int i) { return critic_adam_[i]; }

  // Writes normalize([obs; goal]) (in × B) into `out`; obs is obs_dim × B, goal goal_dim × B.
  void NormalizeInputs(const Matrix& obs, const Matrix& goal, Matrix& out) const;

 private:
  void UpdateCritics(const Batch& batch, Rng& noise_rng, UpdateStats& stats);
  void UpdateActor(const Batch& batch, ActorLossTerm* extra, const BehaviourCloning* bc,
                   UpdateStats& stats);
  // Writes dL_bc/dθ into bc_grads_ and fills stats.bc_loss and stats.q_filter_kept.
  void BehaviourCloningGradient(const BehaviourCloning& bc, UpdateStats& stats);
  void UpdateTargets();
  // step(0) and step(1): side by side on two threads when this agent has them, else in turn.
  template <typename F>
  void ForBothCritics(const F& step) {
    if (threads_ > 1) {
      kernels::RunParallel(2, step);
    } else {
      step(0);
      step(1);
    }
  }

  TaskSpec spec_;
  Td3Params params_;
  Normalizer<float> normalizer_;
  Mlp<float> actor_, actor_target_;
  std::array<Mlp<float>, 2> critic_, critic_target_;
  Adam<float> actor_adam_;
  std::array<Adam<float>, 2> critic_adam_;
  int64_t updates_ = 0;
  int threads_ = 1;

  // Work buffers, sized on first use.
  Matrix raw_, s_, s_next_, sa_, sa_next_, a_next_, noise_, target_, grad_q_, grad_a_, sa_pi_;
  std::array<Matrix, 2> critic_grad_q_;
  MlpCache<float> actor_cache_, actor_target_cache_, critic_pi_cache_, act_cache_;
  std::array<MlpCache<float>, 2> critic_cache_, critic_target_cache_;
  Matrix act_in_, act_raw_, q_in_;
  Matrix s_demo_, sa_demo_, q_demo_, diff_, norms_, grad_bc_;
  MlpCache<float> bc_cache_, q_filter_cache_;
  VectorT<float> bc_grads_;
};

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_TD3_H_
