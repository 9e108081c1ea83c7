// The grasp is the task's bottleneck: only jaws that straddle the wire at the needle point and
// close there lift it.
#include <algorithm>
#include <cmath>
#include <functional>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "sim/env.h"
#include "sim/kinematics.h"
#include "sim/world.h"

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
  double along_wire_m = 0.0;  // offset of the grasp from the needle point along the wire
  double yaw_offset_rad = 0.0;
  double tip_dz_m = 0.0;  // tip height relative to the needle point when the jaws close
};

struct Rise {
  double peak_m = 0.0;   // highest rise of the needle point after an env step, from closing on
  double final_m = 0.0;  // its rise with the tip lifted to z = 0.03 m
};

// Hovers, descends with the jaws open, closes, lifts the tip to z = 0.03 m; returns how far the
// needle point rose.
Rise NeedleRise(GraspMode mode, uint64_t seed, const GraspTrial& trial) {
  TaskConfig config = DefaultTaskConfig(TaskKind::kNeedlePickAndPlace);
  config.grasp = mode;
  Env env(config);
  Observation o = env.Reset(seed);
  const Eigen::Vector3d point(o.obs[7], o.obs[8], o.obs[9]);
  const Eigen::Quaterniond q(o.obs[13], o.obs[14], o.obs[15], o.obs[16]);
  const Eigen::Vector3d tangent = q * Eigen::Vector3d::UnitX();
  const double psi = std::atan2(tangent.y(), tangent.x());
  const double yaw =
      (std::abs(WrapPi(psi - o.obs[5])) <= kPi / 2 ? psi : psi + kPi) + trial.yaw_offset_rad;
  const Eigen::Vector3d at = point + trial.along_wire_m * tangent;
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
  return rise;
}

// Tip heights relative to the needle point (0.6 mm above the pad) when closing: the jaw tips
// 0.2 mm above the pad top, and at the pad top (the tip is floored there; the planner's grasp).
constexpr double kShallow = -0.0004;
constexpr double kDeep = -kWireRadius;
constexpr int kSeeds = 20;

TEST(Grasp, AtTheNeedlePointLiftsIt) {
  for (uint64_t seed = 0; seed < kSeeds; ++seed) {
    EXPECT_GT(NeedleRise(GraspMode::kAssisted, seed, {0.0, 0.0, kShallow}).final_m, 0.025) << seed;
    EXPECT_GT(NeedleRise(GraspMode::kAssisted, seed, {0.0, 0.0, kDeep}).final_m, 0.025) << seed;
  }
}

TEST(Grasp, AssistedGraspAwayFromTheNeedlePointNeverLifts) {
  // The assisted joint binds only jaws closed on the needle point across the wire; a friction
  // lift anywhere else slips once the needle point has risen the grasp rise (5 mm).
  const GraspTrial off[] = {
      {0.005, 0.0, 0.0}, {-0.005, 0.0, 0.0}, {0.003, 0.0, 0.0}, {0.0, kPi / 2, 0.0}};
  for (uint64_t seed = 0; seed < kSeeds; ++seed) {
    for (GraspTrial trial : off) {
      for (double dz : {kShallow, kDeep}) {
        trial.tip_dz_m = dz;
        const Rise rise = NeedleRise(GraspMode::kAssisted, seed, trial);
        SCOPED_TRACE(testing::Message() << "seed " << seed << " along " << trial.along_wire_m
                                        << " yaw offset " << trial.yaw_offset_rad << " dz " << dz);
        EXPECT_LT(rise.peak_m, 0.006);
        EXPECT_LT(rise.final_m, 0.002);
      }
    }
  }
}

TEST(Grasp, FrictionLiftsMostlyAtTheNeedlePoint) {
  // Contacts only: whether an off-centre pinch holds depends on the exact contact, so these are
  // rates. Measured over 20 seeds at the deep grasp: centre 20, 5 mm off 3 and 2, across 0.
  const auto lifts = [](const GraspTrial& trial) {
    int lifted = 0;
    for (uint64_t seed = 0; seed < kSeeds; ++seed) {
      if (NeedleRise(GraspMode::kFriction, seed, trial).final_m > 0.01) ++lifted;
    }
    return lifted;
  };
  const int centre = lifts({0.0, 0.0, kDeep});
  const int plus5 = lifts({0.005, 0.0, kDeep});
  const int minus5 = lifts({-0.005, 0.0, kDeep});
  const int across = lifts({0.0, kPi / 2, kDeep});
  RecordProperty("centre_lifts_of_20", centre);
  RecordProperty("plus_5mm_lifts_of_20", plus5);
  RecordProperty("minus_5mm_lifts_of_20", minus5);
  RecordProperty("across_lifts_of_20", across);
  EXPECT_GT(centre, 0);
  EXPECT_GT(centre, plus5);
  EXPECT_GT(centre, minus5);
  EXPECT_GT(centre, across);
}

}  // namespace
}  // namespace needlerl::sim
