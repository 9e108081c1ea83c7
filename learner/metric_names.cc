#include "learner/metric_names.h"

namespace needlerl::learner {
namespace {

using namespace metric;  // NOLINT: the names of the table below

constexpr MetricInfo kMetrics[] = {
    {kEvalSuccessRate, "share", "success rate of the deterministic test episodes"},
    {kEvalEpisodeLength, "steps", "mean length of the test episodes"},
    {kEvalReturn, "reward", "mean return of the test episodes"},
    {kEvalLiftRate, "share", "stage 2: test episodes that lifted the needle (point 1 cm up)"},
    {kEvalHoldRate, "share", "stage 2: test episodes still holding the lifted needle at their end"},
    {kEvalSlipRate, "share",
     "stage 2: test episodes in which the lifted needle fell back below 1 cm (dropped or slipped)"},
    {kValSuccessRate, "share", "success rate on the validation seeds (checkpoint choice only)"},
    {kCriticLoss, "loss", "mean TD loss of the two critics since the last evaluation"},
    {kMeanQ, "return", "mean Q of the sampled batches since the last evaluation"},
    {kActorLoss, "loss", "mean actor loss since the last evaluation"},
    {kSimErrors, "episodes", "episodes the simulator failed (not stored)"},
    {kBufferSteps, "steps", "steps held by the replay buffer"},
    {kEpsilon, "weight", "stage 2: the prior critic's guidance weight, 1 -> 0"},
    {kPriorQ, "return", "stage 2: the prior critic's mean Q of the actor's actions"},
    {kBcLoss, "loss", "mean behaviour-cloning loss on the preloaded episodes"},
    {kQFilterKept, "share", "BC samples the Q filter kept"},
    {kTrainLiftRate, "share",
     "stage 2: exploring episodes over the last eval_every steps that "
     "lifted the needle"},
    {kPreloadLiftRate, "share", "stage 2: preloaded episodes that lifted the needle"},
    {kWallS, "s", "wall time since the run (or its resume) started"},
    {kEnvStepsPerS, "1/s", "environment steps per second"},
    {kUpdatesPerS, "1/s", "TD3 updates per second"},
    {kSampleUs, "us", "mean time to sample one batch"},
    {kUpdateShare, "share", "share of the wall time spent in TD3 updates"},
};

}  // namespace

std::span<const MetricInfo> Metrics() { return kMetrics; }

}  // namespace needlerl::learner
