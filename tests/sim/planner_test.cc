#include <cstdio>

#include <gtest/gtest.h>

#include "sim/env.h"

namespace needlerl::sim {
namespace {

// The learner's lift criterion (learner/stage2.h kLiftM).
constexpr double kLiftM = 0.010;

// Shares of the scripted planner's episodes over seeds [0, episodes) that succeeded, lifted the
// needle point kLiftM above its rest, still held it up at the end, and dropped it below that
// after lifting it (the planner then tries again).
struct PlannerRates {
  double success = 0, lifted = 0, held = 0, slipped = 0;
};

PlannerRates MeasurePlanner(const TaskConfig& config, int episodes) {
  Env env(config);
  Planner planner(config);
  PlannerRates rates;
  for (int seed = 0; seed < episodes; ++seed) {
    Observation o = env.Reset(seed);
    planner.Reset();
    const double rest_z = o.obs[9];
    bool lifted = false, up = false, slipped = false;
    for (int t = 0; t < config.max_steps; ++t) {
      const StepResult r = env.Step(planner.Act(o));
      EXPECT_FALSE(r.error.has_value()) << *r.error;
      o = r.observation;
      up = o.obs[9] - rest_z >= kLiftM;
      slipped = slipped || (lifted && !up);
      lifted = lifted || up;
      if (r.terminated) {
        EXPECT_TRUE(r.success);
        EXPECT_EQ(r.reward, 0.0);
        rates.success += 1;
        break;
      }
    }
    rates.lifted += lifted;
    rates.held += lifted && up;
    rates.slipped += slipped;
  }
  for (double* r : {&rates.success, &rates.lifted, &rates.held, &rates.slipped}) *r /= episodes;
  return rates;
}

double PlannerSuccessRate(const TaskConfig& config, int episodes) {
  return MeasurePlanner(config, episodes).success;
}

TEST(Planner, NeedleReachAlwaysSucceeds) {
  EXPECT_EQ(PlannerSuccessRate(DefaultTaskConfig(TaskKind::kNeedleReach), 200), 1.0);
}

TEST(Planner, PickAndPlaceAssistedAtLeast95Percent) {
  const double rate = PlannerSuccessRate(DefaultTaskConfig(TaskKind::kNeedlePickAndPlace), 200);
  RecordProperty("success_rate", std::to_string(rate));
  EXPECT_GE(rate, 0.95);
}

TEST(Planner, PickAndPlaceByFrictionAloneLiftsAndCarries) {
  // No joint ever binds: the needle is lifted and carried by the jaws' squeeze and the wire's
  // friction. Measured over these 100 seeds: success 1.0, lifted 1.0, held at the end 1.0,
  // slipped (and grasped again) 0.02.
  TaskConfig config = DefaultTaskConfig(TaskKind::kNeedlePickAndPlace);
  config.grasp = GraspMode::kFriction;
  const PlannerRates rates = MeasurePlanner(config, 100);
  std::printf("friction planner: success %.2f lifted %.2f held %.2f slipped %.2f\n", rates.success,
              rates.lifted, rates.held, rates.slipped);
  RecordProperty("success_rate", std::to_string(rates.success));
  RecordProperty("slip_rate", std::to_string(rates.slipped));
  EXPECT_GE(rates.lifted, 0.95);
  EXPECT_GE(rates.held, 0.9);
  EXPECT_GE(rates.success, 0.9);
}

TEST(Planner, PickAndPlaceRecheckedAtLeast95Percent) {
  TaskConfig config = DefaultTaskConfig(TaskKind::kNeedlePickAndPlace);
  config.grasp = GraspMode::kAssistedRechecked;
  const PlannerRates rates = MeasurePlanner(config, 100);
  RecordProperty("success_rate", std::to_string(rates.success));
  EXPECT_GE(rates.success, 0.95);
  EXPECT_EQ(rates.slipped, 0.0);  // carried gently, a bound needle keeps its contacts
}

}  // namespace
}  // namespace needlerl::sim
