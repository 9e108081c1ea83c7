// Every metric a run emits, in one table: its name (as stored, queried and plotted), its unit
// and what it measures. The trainer, the evaluation job, the server's checkpoint choice and the
// study export name metrics by these constants; /info lists the table.
//
// Thread safety: constant data.
#ifndef NEEDLERL_LEARNER_METRIC_NAMES_H_
#define NEEDLERL_LEARNER_METRIC_NAMES_H_

#include <span>
#include <string_view>

namespace needlerl::learner {

namespace metric {
// Evaluations: deterministic episodes on the test seeds (learner/seeds.h) every eval_every steps.
inline constexpr char kEvalSuccessRate[] = "eval/success_rate";
inline constexpr char kEvalEpisodeLength[] = "eval/mean_episode_length";
inline constexpr char kEvalReturn[] = "eval/mean_return";
inline constexpr char kEvalLiftRate[] = "eval/lift_rate";
inline constexpr char kEvalHoldRate[] = "eval/hold_rate";
inline constexpr char kEvalSlipRate[] = "eval/slip_rate";
// The same on the validation seeds: what a checkpoint is chosen on, never reported.
inline constexpr char kValSuccessRate[] = "val/success_rate";
// Training, averaged over the updates since the last evaluation.
inline constexpr char kCriticLoss[] = "train/critic_loss";
inline constexpr char kMeanQ[] = "train/mean_q";
inline constexpr char kActorLoss[] = "train/actor_loss";
inline constexpr char kSimErrors[] = "train/sim_errors";
inline constexpr char kBufferSteps[] = "buffer/steps";
// Stage 2.
inline constexpr char kEpsilon[] = "train/epsilon";
inline constexpr char kPriorQ[] = "train/prior_q";
inline constexpr char kBcLoss[] = "train/bc_loss";
inline constexpr char kQFilterKept[] = "train/q_filter_kept";
inline constexpr char kTrainLiftRate[] = "train/lift_rate";
inline constexpr char kPreloadLiftRate[] = "preload/lift_rate";
// Speed.
inline constexpr char kWallS[] = "perf/wall_s";
inline constexpr char kEnvStepsPerS[] = "perf/env_steps_per_s";
inline constexpr char kUpdatesPerS[] = "perf/updates_per_s";
inline constexpr char kSampleUs[] = "perf/sample_us";
inline constexpr char kUpdateShare[] = "perf/update_share";
}  // namespace metric

struct MetricInfo {
  std::string_view name, unit, doc;
};

// Every metric above, in that order.
std::span<const MetricInfo> Metrics();

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_METRIC_NAMES_H_
