// The stage-2 parts of the Trainer (see trainer.h): the frozen prior, the ε schedule, the demo
// buffer, the lift criterion, their metrics and their part of the checkpoint.
#include <algorithm>

#include "learner/checkpoint.h"
#include "learner/metric_names.h"
#include "learner/trainer.h"

namespace needlerl::learner {

void Trainer::SetPrior(std::unique_ptr<Td3> prior) {
  prior_ = std::move(prior);
  guidance_ = prior_ ? std::make_unique<PriorCriticGuidance>(*prior_) : nullptr;
}

double Trainer::EpsilonAt(const Config& config, int64_t env_steps) {
  const int64_t horizon = config.epsilon_decay_steps > 0
                              ? config.epsilon_decay_steps
                              : std::max<int64_t>(1, config.total_steps - config.preload_steps);
  const double after_preload = static_cast<double>(env_steps - config.preload_steps);
  return std::clamp(1.0 - after_preload / static_cast<double>(horizon), 0.0, 1.0);
}

bool Trainer::NeedleLifted(const TaskSpec& spec, const Episode& episode) {
  // The needle point's z in each stored observation, against the first one (its rest height).
  const size_t z = spec.achieved_offset[1] + 2;
  const float rest_z = episode.obs[z];
  for (int t = 1; t <= episode.length; ++t) {
    if (episode.obs[static_cast<size_t>(t) * spec.obs_dim + z] - rest_z >= kLiftM) return true;
  }
  return false;
}

void Trainer::StoreEpisode(Episode episode, bool preloaded, int64_t end_step) {
  if (channel_ == 1 && !preloaded) {
    explore_lifts_.emplace_back(end_step, NeedleLifted(spec_, episode));
  }
  if (preloaded && demo_) demo_->Store(episode);
  buffer_.Store(std::move(episode));
}

// Restored episodes come in the logged order; the ones that began before preload_steps steps
// had been collected were preloaded (sim errors store no episode and add no steps).
void Trainer::RestoreEpisode(Episode episode) {
  const bool preloaded = restored_steps_ < config_.preload_steps;
  restored_steps_ += episode.length;
  StoreEpisode(std::move(episode), preloaded, restored_steps_);
}

void Trainer::AddStage2Metrics(std::vector<Metric>& m) {
  if (config_.prior_guidance) m.push_back({env_steps_, metric::kEpsilon, Epsilon()});
  if (actor_count_ > 0 && guidance_) {
    m.push_back({env_steps_, metric::kPriorQ, prior_q_sum_ / actor_count_});
  }
  if (actor_count_ > 0 && demo_) {
    m.push_back({env_steps_, metric::kBcLoss, bc_loss_sum_ / actor_count_});
    if (config_.q_filter) {
      m.push_back({env_steps_, metric::kQFilterKept, q_filter_sum_ / actor_count_});
    }
  }
  if (preload_episodes_ > 0) {
    m.push_back({env_steps_, metric::kPreloadLiftRate,
                 static_cast<double>(preload_lifted_) / static_cast<double>(preload_episodes_)});
  }
  m.push_back({env_steps_, metric::kEvalLiftRate, last_eval_.lift_rate});
  // The lifted share of the agent's own exploring episodes over the last eval_every steps: whether
  // exploration reaches grasps at all, which the deterministic evaluation may not show yet.
  int64_t n = 0, lifted = 0;
  for (auto it = explore_lifts_.rbegin();
       it != explore_lifts_.rend() && it->first > env_steps_ - config_.eval_every; ++it) {
    ++n;
    lifted += it->second;
  }
  if (n > 0) {
    m.push_back(
        {env_steps_, metric::kTrainLiftRate, static_cast<double>(lifted) / static_cast<double>(n)});
  }
}

void Trainer::SaveStage2(RecordWriter& out) const {
  out.Put("stage2.preload_episodes", preload_episodes_);
  out.Put("stage2.preload_lifted", preload_lifted_);
  out.Put("stage2.prior_q_sum", prior_q_sum_);
  out.Put("stage2.bc_loss_sum", bc_loss_sum_);
  out.Put("stage2.q_filter_sum", q_filter_sum_);
  out.Put("stage2.last_eval.lift_rate", last_eval_.lift_rate);
  out.Add("stage2.lift_history", [&](ByteWriter& w) {
    w.Put<uint64_t>(lift_history_.size());
    for (double lift : lift_history_) w.Put(lift);
  });
}

}  // namespace needlerl::learner
