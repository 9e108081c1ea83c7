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
  std::string grasp =
      "assisted_rechecked";          // NeedlePickAndPlace's grasp mode (sim::GraspModeNames)
  bool terminate_on_success = true;  // sim::TaskConfig's: false runs every episode to max_steps
};

// A NeedleReach or NeedlePickAndPlace task, or ParseGraspMode's invalid_argument error (an
// unknown grasp mode, field "grasp").
Result<std::unique_ptr<GoalTask>> MakeNeedleTask(const NeedleTaskOptions& options);

// What the test episodes ask of a policy, to read episode lengths by: over the first `episodes`
// test seeds (learner/seeds.h), the mean of sim::KinematicMinimumSteps from each reset, and the
// scripted planner's mean length (an unsuccessful episode counts max_steps, as in evaluation) and
// success rate, on the task `options` describe. Deterministic: the same options give the same
// numbers. Errors: invalid_argument (an unknown grasp mode, episodes < 1).
struct TestEpisodeReference {
  int episodes = 0;
  double kinematic_minimum_steps = 0;
  double planner_steps = 0;
  double planner_success_rate = 0;
};
Result<TestEpisodeReference> MeasureTestEpisodes(const NeedleTaskOptions& options, int episodes);

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_NEEDLE_TASK_H_
