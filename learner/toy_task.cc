#include "learner/toy_task.h"

#include <algorithm>
#include <cmath>

namespace needlerl::learner {

PointReachTask::PointReachTask(int channel) : channel_(channel) {
  spec_.obs_dim = 2;
  spec_.goal_dim = 2;
  spec_.action_dim = 2;
  spec_.action_bound = 1.0;
  spec_.max_steps = kMaxSteps;
  spec_.achieved_offset = {0, 0};
  spec_.desired_offset = {-1, -1};
}

TaskObservation PointReachTask::Reset(uint64_t seed) {
  Rng rng(seed);
  x_ = static_cast<float>(rng.Uniform(-1, 1));
  y_ = static_cast<float>(rng.Uniform(-1, 1));
  gx_ = static_cast<float>(rng.Uniform(-1, 1));
  gy_ = static_cast<float>(rng.Uniform(-1, 1));
  steps_ = 0;
  return Observe();
}

TaskObservation PointReachTask::Observe() const {
  TaskObservation o;
  o.obs[0] = x_;
  o.obs[1] = y_;
  o.desired[0] = {gx_, gy_};
  o.desired[1] = {-gx_, -gy_};
  return o;
}

TaskStep PointReachTask::Step(std::span<const float> action) {
  const auto clip = [](float v, float lo, float hi) { return std::clamp(v, lo, hi); };
  x_ = clip(x_ + static_cast<float>(kStepScale) * clip(action[0], -1, 1), -1, 1);
  y_ = clip(y_ + static_cast<float>(kStepScale) * clip(action[1], -1, 1), -1, 1);
  ++steps_;
  TaskStep step;
  step.observation = Observe();
  const std::array<float, 2> p{x_, y_};
  step.success =
      IsSuccess(channel_, p, std::span<const float>(step.observation.desired[channel_]).first(2));
  step.reward = step.success ? 0.0 : -1.0;
  step.terminated = step.success;
  step.truncated = !step.success && steps_ >= kMaxSteps;
  return step;
}

bool PointReachTask::IsSuccess(int /*channel*/, std::span<const float> achieved,
                               std::span<const float> desired) const {
  const double dx = achieved[0] - desired[0], dy = achieved[1] - desired[1];
  return std::sqrt(dx * dx + dy * dy) < kThreshold;
}

}  // namespace needlerl::learner
