#include <gtest/gtest.h>

#include "sim/env.h"

namespace needlerl::sim {
namespace {

// Success rate of the scripted planner over seeds [0, episodes).
double PlannerSuccessRate(const TaskConfig& config, int episodes) {
  Env env(config);
  Planner planner(config);
  int successes = 0;
  for (int seed = 0; seed < episodes; ++seed) {
    Observation o = env.Reset(seed);
    planner.Reset();
    for (int t = 0; t < config.max_steps; ++t) {
      const StepResult r = env.Step(planner.Act(o));
      EXPECT_FALSE(r.error.has_value()) << *r.error;
      o = r.observation;
      if (r.terminated) {
        EXPECT_TRUE(r.success);
        EXPECT_EQ(r.reward, 0.0);
        ++successes;
        break;
      }
    }
  }
  return static_cast<double>(successes) / episodes;
}

TEST(Planner, NeedleReachAlwaysSucceeds) {
  EXPECT_EQ(PlannerSuccessRate(DefaultTaskConfig(TaskKind::kNeedleReach), 200), 1.0);
}

TEST(Planner, PickAndPlaceAssistedAtLeast95Percent) {
  const double rate = PlannerSuccessRate(DefaultTaskConfig(TaskKind::kNeedlePickAndPlace), 200);
  RecordProperty("success_rate", std::to_string(rate));
  EXPECT_GE(rate, 0.95);
}

TEST(Planner, PickAndPlaceFrictionSucceedsSometimes) {
  TaskConfig config = DefaultTaskConfig(TaskKind::kNeedlePickAndPlace);
  config.grasp = GraspMode::kFriction;
  const double rate = PlannerSuccessRate(config, 100);
  RecordProperty("success_rate", std::to_string(rate));
  EXPECT_GT(rate, 0.0);
}

}  // namespace
}  // namespace needlerl::sim
