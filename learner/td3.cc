#include "learner/td3.h"

#include <xmmintrin.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace needlerl::learner {
Td3Params Td3ParamsFrom(const Config& c) {
  const std::optional<kernels::Precision> precision = kernels::ParsePrecision(c.precision);
  if (!precision) throw std::invalid_argument(CheckConfigField(c, "precision").ToString());
  return {.hidden = std::vector<int>(c.hidden_layers, static_cast<int>(c.hidden_units)),
          .gamma = c.gamma,
          .tau = c.tau,
          .policy_delay = static_cast<int>(c.policy_delay),
          .target_noise = c.target_noise,
          .target_noise_clip = c.target_noise_clip,
          .actor_lr = c.actor_lr,
          .critic_lr = c.critic_lr,
          .action_l2 = c.action_l2,
          .precision = *precision};
}

namespace {

MlpShape ActorShape(const TaskSpec& spec, const Td3Params& p) {
  return {.input_dim = spec.obs_dim + spec.goal_dim,
          .hidden = p.hidden,
          .output_dim = spec.action_dim,
          .output = OutputKind::kTanh,
          .output_scale = spec.action_bound};
}

MlpShape CriticShape(const TaskSpec& spec, const Td3Params& p) {
  return {.input_dim = spec.obs_dim + spec.goal_dim + spec.action_dim,
          .hidden = p.hidden,
          .output_dim = 1,
          .output = OutputKind::kLinear};
}

// Σ over layers of in · out: the multiply-adds of one forward pass of one sample.
double MacsPerSample(const MlpShape& shape) {
  double macs = 0;
  int in = shape.input_dim;
  for (int h : shape.hidden) {
    macs += static_cast<double>(in) * h;
    in = h;
  }
  return macs + static_cast<double>(in) * shape.output_dim;
}

}  // namespace

Td3::Td3(const TaskSpec& spec, const Td3Params& params, uint64_t init_seed)
    : spec_(spec),
      params_(params),
      normalizer_(spec.obs_dim + spec.goal_dim),
      actor_(ActorShape(spec, params)),
      actor_target_(ActorShape(spec, params)),
      critic_{Mlp<float>(CriticShape(spec, params)), Mlp<float>(CriticShape(spec, params))},
      critic_target_{Mlp<float>(CriticShape(spec, params)), Mlp<float>(CriticShape(spec, params))},
      actor_adam_(actor_.params().size(), {.lr = params.actor_lr}),
      critic_adam_{Adam<float>(critic_[0].params().size(), {.lr = params.critic_lr}),
                   Adam<float>(critic_[1].params().size(), {.lr = params.critic_lr})} {
  for (Mlp<float>* net : {&actor_, &actor_target_, &critic_[0], &critic_[1], &critic_target_[0],
                          &critic_target_[1]}) {
    net->set_precision(params.precision);
  }
  Rng rng(init_seed);
  actor_.Init(rng);
  critic_[0].Init(rng);
  critic_[1].Init(rng);
  actor_target_.params() = actor_.params();
  critic_target_[0].params() = critic_[0].params();
  critic_target_[1].params() = critic_[1].params();
}

void Td3::SetThreads(int threads) {
  threads_ = std::max(threads, 1);
  // The critics' products run inside their own parallel jobs, one thread each; the actor's
  // (and the critic's products in the actor step) may split.
  actor_.set_threads(threads_);
  actor_target_.set_threads(threads_);
  for (int i = 0; i < 2; ++i) {
    critic_[i].set_threads(1);
    critic_target_[i].set_threads(1);
  }
}

void Td3::NormalizeInputs(const Matrix& obs, const Matrix& goal, Matrix& out) const {
  const int od = spec_.obs_dim, gd = spec_.goal_dim;
  out.resize(od + gd, obs.cols());
  auto top = out.topRows(od);
  auto bottom = out.bottomRows(gd);
  // The normalizer covers [obs; goal]; normalize each part with its slice of the statistics.
  normalizer_.NormalizeRows(obs, 0, top);
  normalizer_.NormalizeRows(goal, od, bottom);
}

void Td3::Act(std::span<const float> obs, std::span<const float> goal, std::span<float> action) {
  act_raw_.resize(spec_.obs_dim + spec_.goal_dim, 1);
  std::copy(obs.begin(), obs.begin() + spec_.obs_dim, act_raw_.data());
  std::copy(goal.begin(), goal.begin() + spec_.goal_dim, act_raw_.data() + spec_.obs_dim);
  act_in_.resize(act_raw_.rows(), 1);
  normalizer_.Normalize(act_raw_, act_in_);
  const Matrix& a = actor_.Forward(act_in_, act_cache_);
  std::copy(a.data(), a.data() + spec_.action_dim, action.begin());
}

double Td3::Q(std::span<const float> obs, std::span<const float> goal,
              std::span<const float> action) {
  const int in = input_dim();
  act_raw_.resize(in, 1);
  std::copy(obs.begin(), obs.begin() + spec_.obs_dim, act_raw_.data());
  std::copy(goal.begin(), goal.begin() + spec_.goal_dim, act_raw_.data() + spec_.obs_dim);
  q_in_.resize(in + spec_.action_dim, 1);
  act_in_.resize(in, 1);
  normalizer_.Normalize(act_raw_, act_in_);
  q_in_.topRows(in) = act_in_;
  for (int k = 0; k < spec_.action_dim; ++k) {
    q_in_(in + k, 0) = action[k] / static_cast<float>(spec_.action_bound);
  }
  return critic_[0].Forward(q_in_, act_cache_)(0, 0);
}

UpdateStats Td3::Update(const Batch& batch, Rng& noise_rng, ActorLossTerm* extra,
                        const BehaviourCloning* bc) {
  // Denormal floats (tiny gradients squared in Adam, late in a run) cost ~100x on x86: the step
  // flushes them to zero (FTZ, DAZ) and gives the caller its own mode back. Deterministic.
  const unsigned int mxcsr = _mm_getcsr();
  _mm_setcsr(mxcsr | 0x8040u);
  struct Restore {
    unsigned int mxcsr;
    ~Restore() { _mm_setcsr(mxcsr); }
  } restore{mxcsr};
  UpdateStats stats;
  UpdateCritics(batch, noise_rng, stats);
  ++updates_;
  if (updates_ % params_.policy_delay == 0) {
    UpdateActor(batch, extra, bc, stats);
    UpdateTargets();
  }
  return stats;
}

void Td3::UpdateCritics(const Batch& batch, Rng& noise_rng, UpdateStats& stats) {
  const int in = input_dim(), ad = spec_.action_dim, n = static_cast<int>(batch.obs.cols());
  const float bound = static_cast<float>(spec_.action_bound);
  NormalizeInputs(batch.obs, batch.goal, s_);            // in × B
  NormalizeInputs(batch.obs_next, batch.goal, s_next_);  // in × B

  // clipped_noise: N(0, σ·bound) clipped to ±c·bound; a' = clip(π'(s') + clipped_noise, ±bound).
  const Matrix& a_next = actor_target_.Forward(s_next_, actor_target_cache_);  // ad × B
  noise_.resize(ad, n);
  const double sigma = params_.target_noise * spec_.action_bound;
  const double clip = params_.target_noise_clip * spec_.action_bound;
  for (float& v : noise_.reshaped()) {
    v = static_cast<float>(std::clamp(sigma * noise_rng.Normal(), -clip, clip));
  }
  sa_next_.resize(in + ad, n);
  sa_next_.topRows(in) = s_next_;
  sa_next_.bottomRows(ad) = ((a_next + noise_).cwiseMax(-bound).cwiseMin(bound)) / bound;

  // min_q_next_target, and T = clip(r + γ (1 − d) min Q', [−1/(1 − γ), 0]). The two target
  // critics are independent: side by side when there are threads for it.
  ForBothCritics([&](int i) { critic_target_[i].Forward(sa_next_, critic_target_cache_[i]); });
  const Matrix& q1_next = critic_target_cache_[0].act.back();
  const Matrix& q2_next = critic_target_cache_[1].act.back();
  const float gamma = static_cast<float>(params_.gamma);
  const float clip_low = static_cast<float>(-1.0 / (1.0 - params_.gamma));
  target_ = (batch.reward.array() +
             gamma * (1.0f - batch.terminated.array()) * q1_next.array().min(q2_next.array()))
                .max(clip_low)
                .min(0.0f)
                .matrix();

  // Each critic: L = mean (Q(s, a) − T)², dL/dQ = 2 (Q − T) / B; the two side by side likewise.
  sa_.resize(in + ad, n);
  sa_.topRows(in) = s_;
  sa_.bottomRows(ad) = batch.action / bound;
  std::array<double, 2> loss{};
  ForBothCritics([&](int i) {
    const Matrix& q = critic_[i].Forward(sa_, critic_cache_[i]);
    critic_grad_q_[i] = (2.0f / n) * (q - target_);
    loss[i] = (q - target_).squaredNorm() / n;
    critic_[i].Backward(critic_grad_q_[i], critic_cache_[i], /*want_input_grad=*/false);
    critic_adam_[i].Step(critic_[i].params(), critic_[i].grads());
  });
  stats.mean_q = critic_cache_[0].act.back().mean();
  stats.critic_loss = (loss[0] + loss[1]) / 2;
}

void Td3::UpdateActor(const Batch& batch, ActorLossTerm* extra, const BehaviourCloning* bc,
                      UpdateStats& stats) {
  // Behaviour cloning first: its parameter gradient is kept aside in bc_grads_.
  if (bc) BehaviourCloningGradient(*bc, stats);

  const int in = input_dim(), ad = spec_.action_dim, n = static_cast<int>(batch.obs.cols());
  const float bound = static_cast<float>(spec_.action_bound);
  const float q_weight = static_cast<float>(extra ? extra->q_weight() : 1.0);
  const float l2 = static_cast<float>(params_.action_l2);

  // a = π(s); Q1(s, a) through the critic, which is not updated here (and whose products may
  // split over the threads now that no critic job runs beside it).
  critic_[0].set_threads(threads_);
  const Matrix& a = actor_.Forward(s_, actor_cache_);  // ad × B
  sa_pi_.resize(in + ad, n);
  sa_pi_.topRows(in) = s_;
  sa_pi_.bottomRows(ad) = a / bound;
  const Matrix& q = critic_[0].Forward(sa_pi_, critic_pi_cache_);
  double loss = -q_weight * q.mean() + l2 * (a / bound).squaredNorm() / (n * ad);

  // dL/dQ = −w / B; dL/da = dL/d(a/bound) / bound + 2 λ a / (bound² · B · ad).
  grad_q_.setConstant(1, n, -q_weight / n);
  critic_[0].Backward(grad_q_, critic_pi_cache_, /*want_input_grad=*/true,
                      /*want_param_grad=*/false);
  critic_[0].set_threads(1);
  grad_a_ =
      critic_pi_cache_.grad[0].bottomRows(ad) / bound + (2.0f * l2 / (bound * bound * n * ad)) * a;
  if (extra) loss += extra->AddGradient(batch, a, grad_a_);
  actor_.Backward(grad_a_, actor_cache_, /*want_input_grad=*/false);
  if (bc) {
    actor_.grads() += bc_grads_;
    loss += stats.bc_loss;
  }
  actor_adam_.Step(actor_.params(), actor_.grads());
  stats.actor_updated = true;
  stats.actor_loss = loss;
}

void Td3::BehaviourCloningGradient(const BehaviourCloning& bc, UpdateStats& stats) {
  const Batch& demo = *bc.demo;
  const int in = input_dim(), ad = spec_.action_dim, n = static_cast<int>(demo.obs.cols());
  const float bound = static_cast<float>(spec_.action_bound);
  NormalizeInputs(demo.obs, demo.goal, s_demo_);              // s*, in × B
  const Matrix& a_demo = actor_.Forward(s_demo_, bc_cache_);  // A(s*), ad × B
  diff_ = a_demo - demo.action;                               // A(s*) − a*, ad × B
  norms_ = diff_.colwise().norm();                            // 1 × B

  // Q-filter: keep sample j only where the critic prefers the demo action to the actor's.
  int kept = n;
  if (bc.q_filter) {
    sa_demo_.resize(in + ad, n);
    sa_demo_.topRows(in) = s_demo_;
    sa_demo_.bottomRows(ad) = demo.action / bound;
    q_demo_ = critic_[0].Forward(sa_demo_, q_filter_cache_);  // Q1(s*, a*), 1 × B
    sa_demo_.bottomRows(ad) = a_demo / bound;
    const Matrix& q_actor = critic_[0].Forward(sa_demo_, q_filter_cache_);  // Q1(s*, A(s*))
    kept = 0;
    for (int j = 0; j < n; ++j) {
      const bool keep = q_demo_(0, j) > q_actor(0, j);
      kept += keep;
      if (!keep) norms_(0, j) = 0;
    }
  }
  // L = λ/B Σ_j m_j ‖d_j‖; dL/dA_j = λ/B · m_j d_j / ‖d_j‖ (0 where d_j = 0 or m_j = 0).
  const float scale = static_cast<float>(bc.lambda) / n;
  grad_bc_.resize(ad, n);
  for (int j = 0; j < n; ++j) {
    const float norm = norms_(0, j);
    if (norm > 1e-12f) {
      grad_bc_.col(j) = (scale / norm) * diff_.col(j);
    } else {
      grad_bc_.col(j).setZero();
    }
  }
  stats.bc_loss = scale * norms_.sum();
  stats.q_filter_kept = static_cast<double>(kept) / n;
  actor_.Backward(grad_bc_, bc_cache_, /*want_input_grad=*/false);
  bc_grads_ = actor_.grads();
}

void Td3::UpdateTargets() {
  const float tau = static_cast<float>(params_.tau);
  actor_target_.params() = (1.0f - tau) * actor_target_.params() + tau * actor_.params();
  for (int i = 0; i < 2; ++i) {
    critic_target_[i].params() =
        (1.0f - tau) * critic_target_[i].params() + tau * critic_[i].params();
  }
}

double Td3::FlopsPerUpdate(int batch_size) const {
  const MlpShape actor_shape = ActorShape(spec_, params_);
  const MlpShape critic_shape = CriticShape(spec_, params_);
  const double actor = MacsPerSample(actor_shape), critic = MacsPerSample(critic_shape);
  const double actor_first = static_cast<double>(actor_shape.input_dim) * actor_shape.hidden[0];
  const double critic_first = static_cast<double>(critic_shape.input_dim) * critic_shape.hidden[0];
  // Critic step: target actor and two target critics forward; two critics forward, dW of every
  // layer and dX of every layer but the first.
  const double critic_step = actor + 2 * critic + 2 * (3 * critic - critic_first);
  // Actor step: actor forward, dW, dX but the first; critic forward and dX of every layer.
  const double actor_step = actor + (2 * actor - actor_first) + 2 * critic;
  return 2.0 * batch_size * (critic_step + actor_step / params_.policy_delay);
}

double PriorCriticGuidance::AddGradient(const Batch& batch, const MatrixT<float>& actions,
                                        MatrixT<float>& grad_actions) {
  const int in = prior_.input_dim(), ad = prior_.spec().action_dim;
  const int n = static_cast<int>(actions.cols());
  const float bound = static_cast<float>(prior_.spec().action_bound);
  const float eps = static_cast<float>(epsilon_);
  prior_.NormalizeInputs(batch.obs, batch.other_goal, s_);  // s¹, in × B
  sa_.resize(in + ad, n);
  sa_.topRows(in) = s_;
  sa_.bottomRows(ad) = actions / bound;
  const MatrixT<float>& q = prior_.critic(0).Forward(sa_, cache_);
  last_mean_q_ = q.mean();
  if (eps == 0.0f) return 0.0;
  // L = −ε mean Qⁿ: dL/dQ = −ε / B; dL/da = dL/d(a/bound) / bound. The prior stays frozen.
  grad_q_.setConstant(1, n, -eps / n);
  prior_.critic(0).Backward(grad_q_, cache_, /*want_input_grad=*/true, /*want_param_grad=*/false);
  grad_actions += cache_.grad[0].bottomRows(ad) / bound;
  return -eps * last_mean_q_;
}

}  // namespace needlerl::learner
