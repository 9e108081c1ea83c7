// The grasp is the task's bottleneck: only jaws that straddle the wire at the needle point and
// close there lift it.
#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "sim/env.h"
#include "sim/kinematics.h"

namespace needlerl::sim {
namespace {

double WrapPi(double a) {
  a = std::fmod(a + kPi, 2 * kPi);
  if (a < 0) a += 2 * kPi;
  return a - kPi;
}

// Drives the tip towards `target` and the yaw towards yaw_rad for `steps` steps.
Observation MoveTo(Env& env, Observation o, const Eigen::Vector3d& target, double yaw_rad,
                   bool open, int steps) {
  for (int t = 0; t < steps; ++t) {
    Action a{};
    for (int i = 0; i < 3; ++i) a[i] = std::clamp((target[i] - o.obs[i]) / 0.02, -0.5, 0.5);
    a[3] = std::clamp(WrapPi(yaw_rad - o.obs[5]) / (kPi / 3), -0.5, 0.5);
    a[4] = open ? 0.5 : -0.5;
    o = env.Step(a).observation;
  }
  return o;
}

struct GraspTrial {
  double along_wire_m = 0.0;  // offset of the grasp from the needle point along the wire
  double yaw_offset_rad = 0.0;
  double tip_dz_m = 0.0;  // tip height relative to the needle point when the jaws close
};

// Hovers, descends with the jaws open, closes, lifts the tip to z = 0.03 m; returns how far the
// needle point rose.
double NeedleRise(GraspMode mode, uint64_t seed, const GraspTrial& trial) {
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
  o = MoveTo(env, o, grip, yaw, false, 3);
  o = MoveTo(env, o, Eigen::Vector3d(at.x(), at.y(), 0.03), yaw, false, 5);
  return o.obs[9] - point.z();
}

// Jaw tips at the pad surface: the wire is held by the last 0.6 mm of the jaws.
constexpr double kShallow = -0.0004;
// The planner's grasp: jaw tips 0.4 mm below the pad top (the jaws do not collide with the pad).
constexpr double kDeep = -0.001;

TEST(Grasp, AtTheNeedlePointLiftsIt) {
  for (uint64_t seed = 0; seed < 12; ++seed) {
    EXPECT_GT(NeedleRise(GraspMode::kAssisted, seed, {0.0, 0.0, kShallow}), 0.025) << seed;
    EXPECT_GT(NeedleRise(GraspMode::kAssisted, seed, {0.0, 0.0, kDeep}), 0.025) << seed;
    EXPECT_GT(NeedleRise(GraspMode::kFriction, seed, {0.0, 0.0, kDeep}), 0.025) << seed;
  }
}

TEST(Grasp, FiveMillimetresOffAlongTheWireRarelyLifts) {
  // Friction alone rarely holds a needle pinched away from its point (it swings and slips out),
  // and the assisted joint binds only with the needle point inside the grip. Whether a given
  // off-centre pinch holds depends on the exact contact, so this is a rate, not a rule.
  int trials = 0, lifted = 0;
  for (uint64_t seed = 0; seed < 12; ++seed) {
    for (double off : {0.005, -0.005}) {
      for (GraspMode mode : {GraspMode::kAssisted, GraspMode::kFriction}) {
        ++trials;
        if (NeedleRise(mode, seed, {off, 0.0, kShallow}) > 0.01) ++lifted;
      }
    }
  }
  EXPECT_LE(lifted, trials / 10) << lifted << " of " << trials << " off-centre grasps lifted";
}

TEST(Grasp, JawsAcrossTheWrongAxisDoNotLift) {
  for (uint64_t seed = 0; seed < 8; ++seed) {
    for (GraspMode mode : {GraspMode::kAssisted, GraspMode::kFriction}) {
      for (double dz : {kShallow, kDeep}) {
        EXPECT_LT(NeedleRise(mode, seed, {0.0, kPi / 2, dz}), 0.003)
            << "seed " << seed << " " << GraspModeName(mode);
      }
    }
  }
}

}  // namespace
}  // namespace needlerl::sim
