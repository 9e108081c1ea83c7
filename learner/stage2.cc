// Stage 2 (see stage2.h): the frozen prior and its guidance, the ε schedule, the demonstrations,
// the lift criterion, their metrics and their part of the checkpoint.
#include "learner/stage2.h"

#include <algorithm>

#include "learner/checkpoint.h"
#include "learner/metric_names.h"

namespace needlerl::learner {

Demonstrations::Demonstrations(const TaskSpec& spec, const Config& config)
    : buffer_(spec, config.preload_steps + spec.max_steps),
      bc_{.demo = &batch_, .lambda = config.bc_lambda, .q_filter = config.q_filter} {}

const BehaviourCloning* Demonstrations::Sample(const GoalTask& task, int channel, int batch_size,
                                               double future_p, Rng& rng) {
  if (buffer_.num_episodes() == 0) return nullptr;
  buffer_.Sample(task, channel, batch_size, future_p, rng, batch_);
  return &bc_;
}

Stage2::Stage2(const Config& config) : config_(config) {}

void Stage2::SetPrior(std::unique_ptr<Td3> prior) {
  prior_ = std::move(prior);
  guidance_ = prior_ ? std::make_unique<PriorCriticGuidance>(*prior_) : nullptr;
}

void Stage2::SetThreads(int threads) {
  if (!prior_) return;
  prior_->SetThreads(threads);
  prior_->critic(0).set_threads(prior_->threads());  // used only outside the critic jobs
}

bool Stage2::PriorAct(std::span<const float> obs, std::span<const float> g1, std::span<float> a) {
  if (!prior_) return false;
  prior_->Act(obs, g1, a);
  return true;
}

ActorLossTerm* Stage2::Guidance(int64_t env_steps) {
  if (!guidance_) return nullptr;
  guidance_->set_epsilon(config_.prior_guidance ? EpsilonAt(config_, env_steps) : 0.0);
  return guidance_.get();
}

void Stage2::OnActorUpdate(const UpdateStats& stats) {
  if (guidance_) prior_q_sum_ += guidance_->last_mean_q();
  bc_loss_sum_ += stats.bc_loss;
  q_filter_sum_ += stats.q_filter_kept;
}

void Stage2::OnPreloadEpisode(const TaskSpec& spec, const Episode& episode) {
  ++preload_episodes_;
  preload_lifted_ += NeedleLifted(spec, episode);
}

void Stage2::OnAgentEpisode(const TaskSpec& spec, const Episode& episode, int64_t end_step) {
  explore_lifts_.emplace_back(end_step, NeedleLifted(spec, episode));
}

double Stage2::EpsilonAt(const Config& config, int64_t env_steps) {
  const int64_t horizon = config.epsilon_decay_steps > 0
                              ? config.epsilon_decay_steps
                              : std::max<int64_t>(1, config.total_steps - config.preload_steps);
  const double after_preload = static_cast<double>(env_steps - config.preload_steps);
  return std::clamp(1.0 - after_preload / static_cast<double>(horizon), 0.0, 1.0);
}

bool Stage2::NeedleLifted(const TaskSpec& spec, const Episode& episode) {
  // The needle point's z in each stored observation, against the first one (its rest height).
  const size_t z = spec.achieved_offset[1] + 2;
  const float rest_z = episode.obs[z];
  for (int t = 1; t <= episode.length; ++t) {
    if (episode.obs[static_cast<size_t>(t) * spec.obs_dim + z] - rest_z >= kLiftM) return true;
  }
  return false;
}

void Stage2::AddMetrics(const RunState& run, std::vector<Metric>& m) const {
  const int64_t step = run.env_steps, actors = run.stats.actor_count;
  if (config_.prior_guidance) m.push_back({step, metric::kEpsilon, EpsilonAt(config_, step)});
  if (actors > 0 && guidance_) m.push_back({step, metric::kPriorQ, prior_q_sum_ / actors});
  if (actors > 0 && config_.bc) {
    m.push_back({step, metric::kBcLoss, bc_loss_sum_ / actors});
    if (config_.q_filter) m.push_back({step, metric::kQFilterKept, q_filter_sum_ / actors});
  }
  if (preload_episodes_ > 0) {
    m.push_back({step, metric::kPreloadLiftRate,
                 static_cast<double>(preload_lifted_) / static_cast<double>(preload_episodes_)});
  }
  m.push_back({step, metric::kEvalLiftRate, run.last_eval.lift_rate});
  m.push_back({step, metric::kEvalHoldRate, run.last_eval.hold_rate});
  m.push_back({step, metric::kEvalSlipRate, run.last_eval.slip_rate});
  // The lifted share of the agent's own exploring episodes over the last eval_every steps: whether
  // exploration reaches grasps at all, which the deterministic evaluation may not show yet.
  int64_t n = 0, lifted = 0;
  for (auto it = explore_lifts_.rbegin();
       it != explore_lifts_.rend() && it->first > step - config_.eval_every; ++it) {
    ++n;
    lifted += it->second;
  }
  if (n > 0) {
    m.push_back(
        {step, metric::kTrainLiftRate, static_cast<double>(lifted) / static_cast<double>(n)});
  }
}

void Stage2::AddSummary(const RunState& run, nlohmann::json& summary) const {
  double peak_lift = 0;
  for (double lift : lift_history_) peak_lift = std::max(peak_lift, lift);
  summary["final_lift_rate"] = run.last_eval.lift_rate;
  summary["final_hold_rate"] = run.last_eval.hold_rate;
  summary["final_slip_rate"] = run.last_eval.slip_rate;
  summary["peak_lift_rate"] = peak_lift;
  summary["preload_lift_rate"] =
      preload_episodes_ > 0 ? static_cast<double>(preload_lifted_) / preload_episodes_ : 0.0;
  summary["preload_source"] = config_.preload_source;
}

template <typename Self, typename Run, typename Field>
void Stage2::Fields(Self& self, Run& run, Field&& field) {
  field("stage2.preload_episodes", self.preload_episodes_);
  field("stage2.preload_lifted", self.preload_lifted_);
  field("stage2.prior_q_sum", self.prior_q_sum_);
  field("stage2.bc_loss_sum", self.bc_loss_sum_);
  field("stage2.q_filter_sum", self.q_filter_sum_);
  field("stage2.last_eval.lift_rate", run.last_eval.lift_rate);
  field("stage2.lift_history", self.lift_history_);
}

// Records added after version 2's first checkpoints: written always, read where present.
constexpr char kHoldRateTag[] = "stage2.last_eval.hold_rate";
constexpr char kSlipRateTag[] = "stage2.last_eval.slip_rate";

void Stage2::Save(const RunState& run, RecordWriter& out) const {
  Fields(*this, run, FieldWriter{out});
  out.Put(kHoldRateTag, run.last_eval.hold_rate);
  out.Put(kSlipRateTag, run.last_eval.slip_rate);
}

void Stage2::Read(RecordReader& in, RunState& run) {
  Fields(*this, run, FieldReader{in});
  if (in.Has(kHoldRateTag)) run.last_eval.hold_rate = in.Get<double>(kHoldRateTag);
  if (in.Has(kSlipRateTag)) run.last_eval.slip_rate = in.Get<double>(kSlipRateTag);
}

}  // namespace needlerl::learner
