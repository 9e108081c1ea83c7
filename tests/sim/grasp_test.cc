// The grasp is the task's bottleneck, and it comes from the physics (sim.md, "Grasping"): these
// tests measure how often a scripted grasp lifts the needle, correct or off by a given amount, in
// both assisted modes, and how often random actions do, and check the ordering of the rates
// rather than decree that an off grasp never lifts.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <string>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "sim/env.h"
#include "sim/kinematics.h"
#include "sim/rng.h"
#include "sim/world.h"
#include "tests/sim/lift.h"

namespace needlerl::sim {
namespace {

double WrapPi(double a) {
  a = std::fmod(a + kPi, 2 * kPi);
  if (a < 0) a += 2 * kPi;
  return a - kPi;
}

// Drives the tip towards `target` and the yaw towards yaw_rad for `steps` steps, calling
// `after` with each observation.
Observation MoveTo(
    Env& env, Observation o, const Eigen::Vector3d& target, double yaw_rad, bool open, int steps,
    const std::function<void(const Observation&)>& after = [](const Observation&) {}) {
  for (int t = 0; t < steps; ++t) {
    Action a{};
    for (int i = 0; i < 3; ++i) a[i] = std::clamp((target[i] - o.obs[i]) / 0.02, -0.5, 0.5);
    a[3] = std::clamp(WrapPi(yaw_rad - o.obs[5]) / (kPi / 3), -0.5, 0.5);
    a[4] = open ? 0.5 : -0.5;
    o = env.Step(a).observation;
    after(o);
  }
  return o;
}

struct GraspTrial {
  double along_wire_m = 0.0;  // grasp this far along the arc from the needle point, square to it
  double yaw_offset_rad = 0.0;
  double tip_dz_m = 0.0;  // tip height relative to the needle point when the jaws close
  // Instead: along the wire's tangent at the needle point, square to the wire there (5 mm along
  // it the jaws' centre line is 0.6 mm off the wire's).
  bool along_tangent = false;
};

struct Rise {
  double peak_m = 0.0;   // highest rise of the needle point after an env step, from closing on
  double final_m = 0.0;  // its rise with the tip lifted to z = 0.03 m
  bool bound = false;    // an assisted-grasp joint was made
};

// The planner's grasp with an offset: hovers above the grasp point with the jaws open and square
// to the wire there (plus yaw_offset_rad), descends, closes, lifts the tip to z = 0.03 m; returns
// how far the needle point rose.
Rise NeedleRise(GraspMode mode, uint64_t seed, const GraspTrial& trial) {
  TaskConfig config = DefaultTaskConfig(TaskKind::kNeedlePickAndPlace);
  config.grasp = mode;
  Env env(config);
  Observation o = env.Reset(seed);
  const Eigen::Vector3d point(o.obs[7], o.obs[8], o.obs[9]);
  const Eigen::Quaterniond q(o.obs[13], o.obs[14], o.obs[15], o.obs[16]);
  // In the needle frame the arc centre is the origin and the needle point is (0, r, 0); the
  // point s along the arc is at angle pi/2 - s/r, its tangent (sin, -cos) (x at the point).
  const double phi = kPi / 2 - trial.along_wire_m / kArcRadius;
  const Eigen::Vector3d centre = point - q * Eigen::Vector3d(0.0, kArcRadius, 0.0);
  Eigen::Vector3d at =
      centre + q * Eigen::Vector3d(kArcRadius * std::cos(phi), kArcRadius * std::sin(phi), 0.0);
  Eigen::Vector3d tangent = q * Eigen::Vector3d(std::sin(phi), -std::cos(phi), 0.0);
  if (trial.along_tangent) {
    tangent = q * Eigen::Vector3d::UnitX();
    at = point + trial.along_wire_m * tangent;
  }
  const double psi = std::atan2(tangent.y(), tangent.x());
  const double yaw =
      (std::abs(WrapPi(psi - o.obs[5])) <= kPi / 2 ? psi : psi + kPi) + trial.yaw_offset_rad;
  const Eigen::Vector3d grip = at + Eigen::Vector3d(0.0, 0.0, trial.tip_dz_m);
  o = MoveTo(env, o, at + Eigen::Vector3d(0.0, 0.0, 0.008), yaw, true, 12);
  o = MoveTo(env, o, grip, yaw, true, 3);
  Rise rise;
  const auto track = [&](const Observation& now) {
    rise.peak_m = std::max(rise.peak_m, now.obs[9] - point.z());
  };
  o = MoveTo(env, o, grip, yaw, false, 3, track);
  o = MoveTo(env, o, Eigen::Vector3d(at.x(), at.y(), 0.03), yaw, false, 5, track);
  rise.final_m = o.obs[9] - point.z();
  rise.bound = env.grasp_binds() > 0;
  return rise;
}

// Tip heights relative to the needle point (0.6 mm above the pad) when closing: the jaw tips
// 0.2 mm above the pad top, and at the pad top (the tip is floored there; the planner's grasp).
constexpr double kShallow = -0.0004;
constexpr double kDeep = -kWireRadius;

TEST(Grasp, AtTheNeedlePointLiftsIt) {
  for (GraspMode mode : {GraspMode::kAssisted, GraspMode::kAssistedCentred}) {
    for (uint64_t seed = 0; seed < 20; ++seed) {
      SCOPED_TRACE(testing::Message() << GraspModeName(mode) << " seed " << seed);
      EXPECT_GT(NeedleRise(mode, seed, {0.0, 0.0, kShallow}).final_m, 0.025);
      EXPECT_GT(NeedleRise(mode, seed, {0.0, 0.0, kDeep}).final_m, 0.025);
    }
  }
}

struct Rates {
  int lifted = 0;  // the needle point rose kLiftM at some step
  int held = 0;    // ... and was still kLiftM up with the tip at 3 cm
  int bound = 0;   // an assisted-grasp joint was made
};

constexpr int kCaseSeeds = 50;

// Rates of one off-grasp case over kCaseSeeds seeds; offsets alternate in sign with the seed.
Rates Measure(GraspMode mode, double along_m, double yaw_rad, bool tangent) {
  Rates r;
  for (uint64_t seed = 0; seed < kCaseSeeds; ++seed) {
    const double sign = seed % 2 == 0 ? 1.0 : -1.0;
    const Rise rise =
        NeedleRise(mode, 1000 + seed, {sign * along_m, sign * yaw_rad, kDeep, tangent});
    r.lifted += rise.peak_m >= kLiftM;
    r.held += rise.final_m >= kLiftM;
    r.bound += rise.bound;
  }
  return r;
}

TEST(Grasp, OffGraspsLiftLessThanTheCorrectOne) {
  struct Case {
    const char* name;
    double along_m;
    double yaw_rad;
    bool tangent = false;
  };
  // The last is for comparison with the old bottleneck test (5 mm along the tangent).
  const Case cases[] = {{"correct", 0.0, 0.0},          {"1mm_along", 0.001, 0.0},
                        {"3mm_along", 0.003, 0.0},      {"5mm_along", 0.005, 0.0},
                        {"15deg_off", 0.0, 15 * kDeg},  {"45deg_off", 0.0, 45 * kDeg},
                        {"wrong_axis", 0.0, 90 * kDeg}, {"5mm_tangent", 0.005, 0.0, true}};
  constexpr int kCases = sizeof(cases) / sizeof(cases[0]);
  std::printf("grasp case    mode              lift  held  bind  (of %d seeds)\n", kCaseSeeds);
  for (GraspMode mode : {GraspMode::kAssisted, GraspMode::kAssistedCentred}) {
    Rates r[kCases];
    for (int c = 0; c < kCases; ++c) {
      r[c] = Measure(mode, cases[c].along_m, cases[c].yaw_rad, cases[c].tangent);
      std::printf("%-13s %-16s %5.2f %5.2f %5.2f\n", cases[c].name,
                  std::string(GraspModeName(mode)).c_str(), r[c].lifted / double(kCaseSeeds),
                  r[c].held / double(kCaseSeeds), r[c].bound / double(kCaseSeeds));
      RecordProperty(std::string(GraspModeName(mode)) + "_" + cases[c].name + "_lifted_of_50",
                     r[c].lifted);
      RecordProperty(std::string(GraspModeName(mode)) + "_" + cases[c].name + "_bound_of_50",
                     r[c].bound);
    }
    SCOPED_TRACE(GraspModeName(mode));
    // The correct grasp lifts most, and nearly always; the farthest off (the jaws along the wire)
    // lifts least. (Measured, the reference's rule lifts as well 5 mm along the wire as at the
    // needle point, square to the wire; so only these two ends of the ordering are asserted.)
    for (int c = 1; c < kCases; ++c) EXPECT_GE(r[0].lifted, r[c].lifted) << cases[c].name;
    EXPECT_GE(r[0].lifted, kCaseSeeds * 9 / 10);
    for (int c = 0; c < kCases; ++c) EXPECT_LE(r[6].lifted, r[c].lifted) << cases[c].name;
    EXPECT_LT(r[6].lifted, r[0].lifted);
    if (mode == GraspMode::kAssistedCentred) {
      // The centred rule never binds the needle point outside the grip (1.6 mm) or a skewed wire.
      EXPECT_EQ(r[2].bound, 0);
      EXPECT_EQ(r[3].bound, 0);
      EXPECT_EQ(r[5].bound, 0);
      EXPECT_EQ(r[6].bound, 0);
    }
  }
}

TEST(Grasp, RandomActionsRarelyLiftTheNeedle) {
  // Uniform random actions, as the preload of her: they lift the needle by kLiftM in well under
  // 5 % of episodes.
  constexpr int kEpisodes = 200;
  Env env(DefaultTaskConfig(TaskKind::kNeedlePickAndPlace));
  Rng rng(7);
  int lifted = 0, bound = 0;
  for (int e = 0; e < kEpisodes; ++e) {
    Observation o = env.Reset(5000 + e);
    const double rest_z = o.obs[9];
    bool lift = false;
    for (int t = 0; t < env.config().max_steps; ++t) {
      Action a;
      for (double& v : a) v = rng.Uniform(-kActionBound, kActionBound);
      const StepResult r = env.Step(a);
      ASSERT_TRUE(r.status.ok()) << r.status.ToString();
      lift = lift || r.observation.obs[9] - rest_z >= kLiftM;
      if (r.terminated) break;
    }
    lifted += lift;
    bound += env.grasp_binds() > 0;
  }
  std::printf("random actions (assisted): lifted %d, bound %d of %d episodes\n", lifted, bound,
              kEpisodes);
  RecordProperty("random_lifted_of_200", lifted);
  RecordProperty("random_bound_of_200", bound);
  EXPECT_LT(lifted, kEpisodes / 50);  // < 2 %
}

TEST(Grasp, FrictionLiftsMostlyAtTheNeedlePoint) {
  // Contacts only: whether an off-centre pinch holds depends on the exact contact, so these are
  // rates. Measured over 20 seeds at the deep grasp: centre 20, 5 mm off 3 and 2, across 0.
  const auto lifts = [](const GraspTrial& trial) {
    int lifted = 0;
    for (uint64_t seed = 0; seed < 20; ++seed) {
      if (NeedleRise(GraspMode::kFriction, seed, trial).final_m > 0.01) ++lifted;
    }
    return lifted;
  };
  const int centre = lifts({0.0, 0.0, kDeep});
  const int plus5 = lifts({0.005, 0.0, kDeep, /*along_tangent=*/true});
  const int minus5 = lifts({-0.005, 0.0, kDeep, /*along_tangent=*/true});
  const int across = lifts({0.0, kPi / 2, kDeep});
  RecordProperty("centre_lifts_of_20", centre);
  RecordProperty("plus_5mm_lifts_of_20", plus5);
  RecordProperty("minus_5mm_lifts_of_20", minus5);
  RecordProperty("across_lifts_of_20", across);
  std::printf("friction, of 20: centre %d, +5 mm %d, -5 mm %d, across %d\n", centre, plus5, minus5,
              across);
  EXPECT_GT(centre, 0);
  EXPECT_GT(centre, plus5);
  EXPECT_GT(centre, minus5);
  EXPECT_GT(centre, across);
}

}  // namespace
}  // namespace needlerl::sim
