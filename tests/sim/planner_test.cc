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
      EXPECT_TRUE(r.status.ok()) << r.status.ToString();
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

TEST(KinematicMinimum, CountsReachCloseAndCarryAtTheBound) {
  TaskConfig config = DefaultTaskConfig(TaskKind::kNeedlePickAndPlace);
  Observation o;
  const double tip[3] = {-0.05, 0.05, 0.0387}, point[3] = {0.0, 0.02, 0.0006};
  for (int i = 0; i < 3; ++i) {
    o.obs[i] = tip[i];
    o.obs[7 + i] = point[i];
  }
  o.obs[5] = 3.14159265358979;  // jaw yaw pi: across a wire along x (needle yaw 0), no turn
  o.obs[13] = 1.0;              // needle quaternion: identity
  o.goal_place = {0.0, 0.0, 0.034};
  // Reach: 5 cm in x is the longest axis (5 steps); close: 1; carry (0, -2, 3.34) cm to within
  // 5 mm L1: after 3 steps 0.34 mm of z is left.
  EXPECT_EQ(KinematicMinimumSteps(config, o), 5 + 1 + 3);
  // Turned 90 deg to the wire, the 3 steps of yaw fit in the reach.
  o.obs[5] = 3.14159265358979 / 2;
  EXPECT_EQ(KinematicMinimumSteps(config, o), 9);
  // Under L2 the carry's 2 cm of y and 3.34 of z: after 2 steps (0, 0, 1.34) cm, after 3 within.
  config.norm = GoalNorm::kL2;
  EXPECT_EQ(KinematicMinimumSteps(config, o), 9);
  o.goal_place = {0.0, 0.02, 0.025};  // 2.44 cm straight up: 2 steps to within 5 mm
  EXPECT_EQ(KinematicMinimumSteps(config, o), 5 + 1 + 2);
  // NeedleReach: the tip onto the needle point to within 0.8 mm: 5 steps.
  EXPECT_EQ(KinematicMinimumSteps(DefaultTaskConfig(TaskKind::kNeedleReach), o), 5);
}

TEST(KinematicMinimum, NeverAboveThePlannersLength) {
  // The planner acts the same strategy with waypoints in sequence, so each of its successful
  // episodes takes at least the bound (measured: 17.8 steps against 10.0 on seeds 0-49).
  const TaskConfig config = DefaultTaskConfig(TaskKind::kNeedlePickAndPlace);
  Env env(config);
  Planner planner(config);
  double planner_steps = 0, minimum_steps = 0;
  for (uint64_t seed = 0; seed < 50; ++seed) {
    Observation o = env.Reset(seed);
    planner.Reset();
    const int minimum = KinematicMinimumSteps(config, o);
    int steps = 0;
    bool success = false;
    for (; steps < config.max_steps && !success;) {
      const StepResult r = env.Step(planner.Act(o));
      o = r.observation;
      ++steps;
      success = r.success;
    }
    ASSERT_TRUE(success) << "seed " << seed;
    EXPECT_LE(minimum, steps) << "seed " << seed;
    EXPECT_GE(minimum, 6) << "seed " << seed;
    planner_steps += steps;
    minimum_steps += minimum;
  }
  std::printf("planner %.2f steps, kinematic minimum %.2f steps (mean of 50)\n", planner_steps / 50,
              minimum_steps / 50);
  RecordProperty("kinematic_minimum_mean_x100", static_cast<int>(minimum_steps * 2));
}

}  // namespace
}  // namespace needlerl::sim
