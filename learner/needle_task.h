// The needle world's tasks (sim::Env) behind the learner's GoalTask interface.
//
// Channel 0 is NeedleReach's goal (achieved: tip_pos, desired: g1 = needle_point, both slices of
// the observation); channel 1 is NeedlePickAndPlace's (achieved: needle_point, desired: g2, the
// place goal, constant over an episode). ScriptedAction is sim's waypoint Planner for the task.
//
// Thread safety: not thread-safe (owns an ODE world); IsSuccess is pure.
#ifndef NEEDLERL_LEARNER_NEEDLE_TASK_H_
#define NEEDLERL_LEARNER_NEEDLE_TASK_H_

#include <memory>
#include <string>

#include "base/status.h"
#include "learner/task.h"

namespace needlerl::learner {

struct NeedleTaskOptions {
  bool pick_and_place = false;     // false: NeedleReach (channel 0); true: NeedlePickAndPlace
  double success_threshold_m = 0;  // 0: the task's default
  int max_steps = 0;               // 0: the task's default
  std::string grasp = "assisted";  // NeedlePickAndPlace's grasp mode (sim::GraspModeNames)
};

// A NeedleReach or NeedlePickAndPlace task, or an invalid_argument error (an unknown grasp mode).
Result<std::unique_ptr<GoalTask>> MakeNeedleTask(const NeedleTaskOptions& options);

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_NEEDLE_TASK_H_
