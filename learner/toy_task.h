// PointReach2D: a point in the square [-1, 1]² moved by 2-D velocity actions toward a goal, a
// minimal goal-reaching task for testing the learner without the simulator.
//
// Observation: the point (x, y). Both channels' achieved goal is the point; channel 0's desired
// goal is drawn per episode, channel 1's is its mirror image (−g). Success: ‖p − g‖₂ < 0.1.
//
// Thread safety: not thread-safe; IsSuccess is pure.
#ifndef NEEDLERL_LEARNER_TOY_TASK_H_
#define NEEDLERL_LEARNER_TOY_TASK_H_

#include "learner/rng.h"
#include "learner/task.h"

namespace needlerl::learner {

class PointReachTask : public GoalTask {
 public:
  static constexpr double kStepScale = 0.1;  // displacement per step at full action
  static constexpr double kThreshold = 0.1;  // success radius
  static constexpr int kMaxSteps = 30;

  // `channel` is the goal this instance's episodes end on (0 or 1).
  explicit PointReachTask(int channel = 0);
  const TaskSpec& spec() const override { return spec_; }
  int channel() const override { return channel_; }
  TaskObservation Reset(uint64_t seed) override;
  TaskStep Step(std::span<const float> action) override;
  bool IsSuccess(int channel, std::span<const float> achieved,
                 std::span<const float> desired) const override;

 private:
  TaskObservation Observe() const;
  TaskSpec spec_;
  int channel_;
  float x_ = 0, y_ = 0, gx_ = 0, gy_ = 0;
  int steps_ = 0;
};

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_TOY_TASK_H_
