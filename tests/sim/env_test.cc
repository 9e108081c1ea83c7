#include "sim/env.h"

#include <algorithm>
#include <cmath>
#include <thread>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "sim/kinematics.h"
#include "sim/rng.h"
#include "sim/world.h"

namespace needlerl::sim {
namespace {

Action RandomAction(Rng& rng) {
  Action a;
  for (double& v : a) v = rng.Uniform(-0.6, 0.6);  // a little beyond the bound: clipped
  return a;
}

// Runs `steps` random actions from `seed`; returns every observation, flattened.
std::vector<double> RandomRollout(uint64_t seed, int steps, TaskKind task) {
  Env env(DefaultTaskConfig(task));
  Rng rng(seed + 1000);
  std::vector<double> out;
  const Observation first = env.Reset(seed);
  out.insert(out.end(), first.obs.begin(), first.obs.end());
  for (int t = 0; t < steps; ++t) {
    const StepResult r = env.Step(RandomAction(rng));
    out.insert(out.end(), r.observation.obs.begin(), r.observation.obs.end());
    out.insert(out.end(), r.observation.goal_place.begin(), r.observation.goal_place.end());
  }
  return out;
}

TEST(EnvNames, RoundTrip) {
  for (TaskKind t : {TaskKind::kNeedleReach, TaskKind::kNeedlePickAndPlace}) {
    EXPECT_EQ(ParseTaskName(TaskName(t)), t);
  }
  for (GraspMode g : {GraspMode::kAssisted, GraspMode::kFriction, GraspMode::kAssistedCentred,
                      GraspMode::kAssistedRechecked}) {
    EXPECT_EQ(ParseGraspMode(GraspModeName(g)).value(), g);
  }
  EXPECT_FALSE(ParseTaskName("NeedlePick").has_value());
}

TEST(EnvNames, AnUnknownGraspModeIsAnErrorNamingTheChoices) {
  const Result<GraspMode> glue = ParseGraspMode("glue");
  ASSERT_FALSE(glue.ok());
  EXPECT_EQ(glue.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(glue.status().field(), "grasp");
  EXPECT_EQ(glue.status().message(),
            "must be one of \"assisted\", \"friction\", \"assisted_centred\", "
            "\"assisted_rechecked\", got \"glue\"");
  EXPECT_FALSE(ParseGraspMode("").ok());
  EXPECT_FALSE(ParseGraspMode("Assisted").ok());  // names are exact
}

TEST(EnvLayout, SeventeenContiguousValues) {
  int offset = 0;
  for (const ObsField& f : ObservationLayout()) {
    EXPECT_EQ(f.offset, offset) << f.name;
    offset += f.size;
  }
  EXPECT_EQ(offset, kObsDim);
  EXPECT_EQ(ObservationLayout().front().name, "tip_pos");
  EXPECT_EQ(ObservationLayout().back().name, "needle_quat");
}

TEST(EnvGoals, ThresholdBoundaries) {
  const TaskConfig reach = DefaultTaskConfig(TaskKind::kNeedleReach);
  const TaskConfig place = DefaultTaskConfig(TaskKind::kNeedlePickAndPlace);
  EXPECT_EQ(reach.max_steps, 50);
  EXPECT_EQ(place.max_steps, 100);
  const Vec3 origin = {0.0, 0.0, 0.0};
  // L1: 0.0003 + 0.0003 + 0.0001 = 0.0007 < 0.0008.
  EXPECT_TRUE(IsSuccess(reach, {0.0003, -0.0003, 0.0001}, origin));
  EXPECT_EQ(ComputeReward(reach, {0.0003, -0.0003, 0.0001}, origin), 0.0);
  // Each axis within 0.0008 but the L1 sum is not.
  EXPECT_FALSE(IsSuccess(reach, {0.0005, 0.0005, 0.0}, origin));
  EXPECT_EQ(ComputeReward(reach, {0.0005, 0.0005, 0.0}, origin), -1.0);
  // The threshold itself is not success (strict), just inside it is.
  EXPECT_FALSE(IsSuccess(place, {0.005, 0.0, 0.0}, origin));
  EXPECT_TRUE(IsSuccess(place, {0.0049999, 0.0, 0.0}, origin));
  EXPECT_TRUE(IsSuccess(place, {0.1, 0.2, 0.034}, {0.1 + 0.002, 0.2 - 0.002, 0.034}));
  // L2 norm as a task parameter: 0.003-0.004 triangle has length 0.005.
  TaskConfig l2 = place;
  l2.norm = GoalNorm::kL2;
  EXPECT_TRUE(IsSuccess(l2, {0.003, 0.0039, 0.0}, origin));
  EXPECT_FALSE(IsSuccess(l2, {0.003, 0.0041, 0.0}, origin));
  EXPECT_FALSE(IsSuccess(place, {0.003, 0.0039, 0.0}, origin));  // L1 = 0.0069
}

TEST(EnvReset, StartPoseAndSettledNeedle) {
  Env env(DefaultTaskConfig(TaskKind::kNeedlePickAndPlace));
  for (uint64_t seed = 0; seed < 20; ++seed) {
    const Observation o = env.Reset(seed);
    EXPECT_NEAR(o.obs[0], -0.05, 1e-9);
    EXPECT_NEAR(o.obs[1], 0.05, 1e-9);
    EXPECT_NEAR(o.obs[2], 0.0387, 1e-9);
    EXPECT_NEAR(o.obs[3], kPi, 1e-6);  // tool down
    EXPECT_NEAR(o.obs[4], 0.0, 1e-6);
    EXPECT_NEAR(o.obs[5], kPi, 1e-6);
    EXPECT_GE(o.obs[13], 0.0);  // quaternion w >= 0
    const double qn = o.obs[13] * o.obs[13] + o.obs[14] * o.obs[14] + o.obs[15] * o.obs[15] +
                      o.obs[16] * o.obs[16];
    EXPECT_NEAR(qn, 1.0, 1e-9);
    // Needle point 0.020 m from an arc centre within 0.01 of the origin, on the pad.
    EXPECT_LT(std::hypot(o.obs[7], o.obs[8]), 0.0142 + 0.020);
    EXPECT_NEAR(o.obs[9], 0.0006, 1e-4);
    EXPECT_NEAR(env.needle_min_z_m(), 0.0, 1e-4);
    EXPECT_DOUBLE_EQ(o.goal_place[2], 0.034);
    EXPECT_LE(std::abs(o.goal_place[0]), 0.05);
    EXPECT_EQ(o.achieved(TaskKind::kNeedlePickAndPlace), o.achieved_needle);
    EXPECT_EQ(o.desired(TaskKind::kNeedleReach), o.goal_needle);
    for (int i = 0; i < 3; ++i) EXPECT_DOUBLE_EQ(o.obs[10 + i], o.obs[7 + i] - o.obs[i]);
  }
}

TEST(EnvStep, NeedleLeftAloneDoesNotDrift) {
  Env env(DefaultTaskConfig(TaskKind::kNeedlePickAndPlace));
  for (uint64_t seed : {1u, 2u, 3u}) {
    const Observation start = env.Reset(seed);
    // The arm moves about above the needle, never touching it.
    for (int t = 0; t < 100; ++t) {
      const double s = t % 20 < 10 ? 0.3 : -0.3;
      const StepResult r = env.Step({s, -s, 0.0, s, t % 2 ? 0.5 : -0.5});
      double drift = 0.0;
      for (int i = 7; i < 10; ++i) drift += std::pow(r.observation.obs[i] - start.obs[i], 2);
      EXPECT_LT(std::sqrt(drift), 1e-4) << "seed " << seed << " step " << t;
      EXPECT_GT(env.needle_min_z_m(), -1e-4);
    }
  }
}

// How far the needle's wire dips below the surface under it (the pad's top face over the pad,
// the table's off it), sampled along the arc from the observed needle point and orientation (m;
// negative when it dips below).
double NeedleClearance(const Observation& o) {
  const Eigen::Vector3d point(o.obs[7], o.obs[8], o.obs[9]);
  const Eigen::Matrix3d r =
      Eigen::Quaterniond(o.obs[13], o.obs[14], o.obs[15], o.obs[16]).toRotationMatrix();
  const Eigen::Vector3d centre = point - kArcRadius * r.col(1);
  double clearance = INFINITY;
  for (int i = 0; i <= 64; ++i) {
    const double a = kPi * i / 64;
    const Eigen::Vector3d p =
        centre + kArcRadius * (std::cos(a) * r.col(0) + std::sin(a) * r.col(1));
    const bool over_pad = std::abs(p.x()) <= kPadSizeX / 2 && std::abs(p.y()) <= kPadSizeY / 2;
    clearance = std::min(clearance, p.z() - kWireRadius - (over_pad ? 0.0 : -kPadSizeZ));
  }
  return clearance;
}

// Random actions, 50 ordinary seeds of 100 steps for each task (and PickAndPlace in both grasp
// modes), each with its own action stream; half of them push down every third step so that the
// jaws often meet the needle and the pad.
TEST(EnvStep, RandomActionsStayFiniteWithinLimitsAndAbovePad) {
  // The pad's contacts are soft, the needle's arc is a chain of capsules whose ends lie 0.07 mm
  // outside the true arc, and a jaw's first touch on a resting needle can tip it for a substep
  // before its pad contacts follow (seen up to 0.19 mm, over 100 seeds of pushing down); a needle
  // through the pad would be a wire's width or more below it.
  constexpr double kSinkToleranceM = 0.00025;
  const std::pair<TaskKind, GraspMode> runs[] = {
      {TaskKind::kNeedleReach, GraspMode::kAssisted},
      {TaskKind::kNeedlePickAndPlace, GraspMode::kAssisted},
      {TaskKind::kNeedlePickAndPlace, GraspMode::kFriction}};
  for (int run = 0; run < 3; ++run) {
    const auto [task, grasp] = runs[run];
    TaskConfig config = DefaultTaskConfig(task);
    config.grasp = grasp;
    Env env(config);
    double worst = INFINITY;
    for (uint64_t seed = 0; seed < 50; ++seed) {
      env.Reset(seed);
      Rng rng(seed + 5000 + 1000 * run);
      for (int t = 0; t < 100; ++t) {
        Action a = RandomAction(rng);
        if (seed % 2 == 1 && t % 3 == 0) a[2] = -0.5;
        const StepResult r = env.Step(a);
        SCOPED_TRACE(testing::Message() << TaskName(task) << " " << GraspModeName(grasp) << " seed "
                                        << seed << " step " << t);
        ASSERT_TRUE(r.status.ok()) << r.status.ToString();
        for (double v : r.observation.obs) ASSERT_TRUE(std::isfinite(v));
        EXPECT_TRUE(WithinJointLimits(env.joint_positions()));
        for (int i = 0; i < 2; ++i) {
          EXPECT_GE(r.observation.obs[i], -0.05 - 1e-9);
          EXPECT_LE(r.observation.obs[i], 0.05 + 1e-9);
        }
        EXPECT_GE(r.observation.obs[2], TipPadFloorM() - 1e-9);  // the jaws stay above the pad
        EXPECT_LE(r.observation.obs[2], 0.064 + 1e-9);
        EXPECT_GE(env.jaw_angle_rad(), kJawLower - 0.02);
        EXPECT_LE(env.jaw_angle_rad(), kJawUpper + 0.02);
        const double clearance = NeedleClearance(r.observation);
        ASSERT_GT(clearance, -kSinkToleranceM) << "the needle was pressed into the pad";
        worst = std::min(worst, clearance);
      }
    }
    RecordProperty(
        std::string(TaskName(task)) + "_" + std::string(GraspModeName(grasp)) + "_deepest_sink_m",
        std::to_string(-worst));
  }
}

TEST(EnvStep, NonFiniteActionsAreIgnoredAndClipped) {
  Env a(DefaultTaskConfig(TaskKind::kNeedleReach));
  Env b(DefaultTaskConfig(TaskKind::kNeedleReach));
  a.Reset(3);
  b.Reset(3);
  const StepResult ra = a.Step({NAN, 7.0, -INFINITY, 0.0, 1.0});
  const StepResult rb = b.Step({0.0, 0.5, 0.0, 0.0, 0.5});
  EXPECT_TRUE(ra.status.ok());
  EXPECT_EQ(ra.observation.obs, rb.observation.obs);
  EXPECT_NEAR(ra.observation.obs[1], 0.05, 1e-9);  // y clipped at the workspace edge
}

TEST(EnvStep, NonFiniteStateEndsEpisodeWithError) {
  Env env(DefaultTaskConfig(TaskKind::kNeedlePickAndPlace));
  env.Reset(42);
  env.Step({0.1, 0.0, 0.0, 0.0, -0.5});
  env.CorruptStateForTesting();
  const StepResult r = env.Step({0.0, 0.0, 0.0, 0.0, -0.5});
  ASSERT_FALSE(r.status.ok());
  EXPECT_EQ(r.status.code(), ErrorCode::kDiverged);
  EXPECT_NE(r.status.message().find("seed 42"), std::string::npos) << r.status.message();
  EXPECT_NE(r.status.message().find("step 2"), std::string::npos) << r.status.message();
  EXPECT_EQ(env.Step({}).status, r.status);  // stays over until Reset
  env.Reset(42);
  EXPECT_TRUE(env.Step({}).status.ok());
}

TEST(EnvStep, TruncatedAtMaxStepsNotTerminated) {
  Env env(DefaultTaskConfig(TaskKind::kNeedleReach));
  env.Reset(5);
  StepResult r;
  for (int t = 0; t < 50; ++t) {
    r = env.Step({});
    EXPECT_EQ(r.reward, -1.0);
    EXPECT_FALSE(r.terminated);
    EXPECT_EQ(r.truncated, t == 49) << t;
  }
  EXPECT_EQ(env.step_count(), 50);
}

TEST(EnvStep, WithoutTerminationAnEpisodeRunsOnPastSuccess) {
  // The reference's protocol: the planner reaches the place goal and stays there; every step in
  // the goal rewards 0, none terminates, and the episode ends truncated at max_steps.
  TaskConfig config = DefaultTaskConfig(TaskKind::kNeedlePickAndPlace);
  config.terminate_on_success = false;
  Env env(config);
  Planner planner(config);
  Observation o = env.Reset(3);
  planner.Reset();
  int first_success = -1, successes = 0;
  StepResult r;
  for (int t = 0; t < config.max_steps; ++t) {
    r = env.Step(planner.Act(o));
    o = r.observation;
    EXPECT_FALSE(r.terminated) << t;
    EXPECT_EQ(r.reward, r.success ? 0.0 : -1.0);
    EXPECT_EQ(r.truncated, t == config.max_steps - 1) << t;
    if (r.success && first_success < 0) first_success = t;
    successes += r.success;
  }
  ASSERT_GE(first_success, 0);
  EXPECT_LT(first_success, 30);
  EXPECT_TRUE(r.success);  // still in the goal at the end
  EXPECT_EQ(successes, config.max_steps - first_success);
  EXPECT_EQ(env.step_count(), config.max_steps);
}

TEST(EnvDeterminism, SameSeedSameActionsBitIdentical) {
  const std::vector<double> a = RandomRollout(11, 60, TaskKind::kNeedlePickAndPlace);
  const std::vector<double> b = RandomRollout(11, 60, TaskKind::kNeedlePickAndPlace);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, RandomRollout(12, 60, TaskKind::kNeedlePickAndPlace));
}

TEST(EnvDeterminism, OneEnvResetTwiceMatchesItself) {
  Env env(DefaultTaskConfig(TaskKind::kNeedlePickAndPlace));
  Planner planner(env.config());
  std::vector<double> runs[2];
  for (auto& run : runs) {
    Observation o = env.Reset(9);
    planner.Reset();
    for (int t = 0; t < 40; ++t) {
      o = env.Step(planner.Act(o)).observation;
      run.insert(run.end(), o.obs.begin(), o.obs.end());
    }
  }
  EXPECT_EQ(runs[0], runs[1]);
}

// Planner episodes from seeds [first, first + episodes): every observation, flattened. The
// planner's grasps keep the full solver busy (contacts, hinges, the grasp joint).
std::vector<double> PlannerRollouts(uint64_t first, int episodes) {
  Env env(DefaultTaskConfig(TaskKind::kNeedlePickAndPlace));
  Planner planner(env.config());
  std::vector<double> out;
  for (uint64_t seed = first; seed < first + episodes; ++seed) {
    Observation o = env.Reset(seed);
    planner.Reset();
    for (int t = 0; t < 30; ++t) {
      o = env.Step(planner.Act(o)).observation;
      out.insert(out.end(), o.obs.begin(), o.obs.end());
    }
  }
  return out;
}

TEST(EnvDeterminism, TwoThreadsAtOnceMatchSerialRuns) {
  const std::vector<double> serial_a = RandomRollout(21, 60, TaskKind::kNeedlePickAndPlace);
  const std::vector<double> serial_b = PlannerRollouts(100, 20);
  std::vector<double> threaded_a, threaded_b, threaded_c;
  std::thread ta([&] { threaded_a = RandomRollout(21, 60, TaskKind::kNeedlePickAndPlace); });
  std::thread tb([&] { threaded_b = PlannerRollouts(100, 20); });
  std::thread tc([&] { threaded_c = PlannerRollouts(100, 20); });
  ta.join();
  tb.join();
  tc.join();
  EXPECT_EQ(threaded_a, serial_a);
  EXPECT_EQ(threaded_b, serial_b);
  EXPECT_EQ(threaded_c, serial_b);
}

TEST(EnvRecording, KeepsGoalsAndEveryStep) {
  Env env(DefaultTaskConfig(TaskKind::kNeedlePickAndPlace));
  env.StartRecording();
  const Observation o = env.Reset(4);
  for (int t = 0; t < 5; ++t) env.Step({0.1, 0.0, 0.0, 0.0, 0.5});
  const nlohmann::json rec = env.StopRecording();
  EXPECT_EQ(rec["task"], "NeedlePickAndPlace");
  EXPECT_EQ(rec["grasp"], "assisted_rechecked");
  EXPECT_EQ(rec["seed"], 4);
  EXPECT_DOUBLE_EQ(rec["dt_s"].get<double>(), 0.2);
  EXPECT_EQ(rec["goal_place"].get<Vec3>(), o.goal_place);
  ASSERT_EQ(rec["steps"].size(), 6u);  // the reset state and five steps
  for (const char* key :
       {"tip_pos", "tip_yaw", "jaw_angle", "needle_pos", "needle_quat", "reward", "success"}) {
    EXPECT_TRUE(rec["steps"][5].contains(key)) << key;
  }
  EXPECT_NEAR(rec["steps"][5]["tip_pos"][0].get<double>(), -0.05 + 5 * 0.002, 1e-9);
  env.Step({});
  EXPECT_TRUE(env.StopRecording().empty() || env.StopRecording()["steps"].empty());
}

}  // namespace
}  // namespace needlerl::sim
