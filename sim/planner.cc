// The scripted waypoint controller of sim.md: yaw to the needle, hover above the needle point
// with the jaw open, descend, close, lift and carry the needle point to the place goal (or, for
// NeedleReach, bring the tip onto the needle point).
#include <algorithm>
#include <cmath>

#include "sim/env.h"
#include "sim/kinematics.h"
#include "sim/world.h"

namespace needlerl::sim {
namespace {

enum Phase { kHover = 0, kDescend, kClose, kLift, kCarry };

constexpr double kHoverM = 0.008;  // hover height above the needle point
// Tip height relative to the needle point when closing: the jaw tips at the wire's underside,
// which for a needle lying on the pad is the pad top (the tip is floored there, TipPadFloorM).
constexpr double kGraspDzM = -kWireRadius;
constexpr double kLiftZM = 0.034;   // lift straight up to the place height first
constexpr double kReachedM = 2e-4;  // waypoint tolerance (max norm)
constexpr double kYawReachedRad = 0.01;
constexpr int kCloseSteps = 1;
constexpr double kLostM = 0.012;  // needle point this far from the tip: the grasp was lost

double WrapPi(double a) {
  a = std::fmod(a + kPi, 2 * kPi);
  if (a < 0) a += 2 * kPi;
  return a - kPi;
}

Eigen::Vector3d Slice3(const Observation& o, int offset) {
  return Eigen::Vector3d(o.obs[offset], o.obs[offset + 1], o.obs[offset + 2]);
}

// Yaw of the needle's wire tangent at the needle point (its frame's x axis) in the world.
double NeedleYaw(const Observation& o) {
  const Eigen::Quaterniond q(o.obs[13], o.obs[14], o.obs[15], o.obs[16]);
  const Eigen::Vector3d x = q.normalized() * Eigen::Vector3d::UnitX();
  return std::atan2(x.y(), x.x());
}

// The fewest steps of at most kMoveM per axis after which `delta` is within `threshold_m` (L1 or
// L2 of what is left on each axis), or, with threshold_m = 0, covered exactly.
int StepsToWithin(const Eigen::Vector3d& delta, double threshold_m, GoalNorm norm) {
  constexpr double kMoveM = 0.01;
  if (threshold_m <= 0) {
    return static_cast<int>(std::ceil(delta.cwiseAbs().maxCoeff() / kMoveM - 1e-9));
  }
  for (int k = 0;; ++k) {
    const Eigen::Vector3d left = (delta.cwiseAbs().array() - k * kMoveM).max(0.0).matrix();
    const double d = norm == GoalNorm::kL1 ? left.sum() : left.norm();
    if (d < threshold_m) return k;
  }
}

}  // namespace

int KinematicMinimumSteps(const TaskConfig& config, const Observation& o) {
  const Eigen::Vector3d tip = Slice3(o, 0), point = Slice3(o, 7);
  if (config.task == TaskKind::kNeedleReach) {
    return StepsToWithin(point - tip, config.success_threshold_m, config.norm);
  }
  Eigen::Vector3d grasp = point + Eigen::Vector3d(0.0, 0.0, kGraspDzM);
  grasp.z() = std::max(grasp.z(), TipPadFloorM());
  const double psi = NeedleYaw(o);
  const double turn =
      std::min(std::abs(WrapPi(psi - o.obs[5])), std::abs(WrapPi(psi + kPi - o.obs[5])));
  const int reach = std::max(StepsToWithin(grasp - tip, 0.0, config.norm),
                             static_cast<int>(std::ceil(turn / (kPi / 6) - 1e-9)));
  const Eigen::Vector3d place(o.goal_place[0], o.goal_place[1], o.goal_place[2]);
  return reach + 1 + StepsToWithin(place - point, config.success_threshold_m, config.norm);
}

Planner::Planner(const TaskConfig& config) : config_(config) {}

void Planner::Reset() {
  phase_ = kHover;
  phase_steps_ = 0;
  yaw_target_rad_ = 0.0;
}

Action Planner::Act(const Observation& o) {
  const Eigen::Vector3d tip = Slice3(o, 0);
  const Eigen::Vector3d point = Slice3(o, 7);
  const Eigen::Vector3d place(o.goal_place[0], o.goal_place[1], o.goal_place[2]);
  const double yaw = o.obs[5];
  // The jaws close across the wire: jaw yaw = needle yaw or needle yaw + pi, whichever is nearer.
  if (phase_ == kHover) {
    const double psi = NeedleYaw(o);
    const double d = WrapPi(psi - yaw);
    yaw_target_rad_ = std::abs(d) <= kPi / 2 ? psi : psi + kPi;
  }
  const double dyaw = WrapPi(yaw_target_rad_ - yaw);
  const bool reach = config_.task == TaskKind::kNeedleReach;
  if (phase_ >= kLift && (point - tip).norm() > kLostM) phase_ = kHover;  // dropped: retry

  Eigen::Vector3d target = tip;
  bool open = true;
  switch (phase_) {
    case kHover:
      target = point + Eigen::Vector3d(0.0, 0.0, kHoverM);
      break;
    case kDescend:
      target = point + Eigen::Vector3d(0.0, 0.0, reach ? 0.0 : kGraspDzM);
      target.z() = std::max(target.z(), TipPadFloorM());  // where the env's floor stops the tip
      break;
    case kClose:
      target = tip;
      open = false;
      break;
    case kLift:
      target = Eigen::Vector3d(tip.x(), tip.y(), kLiftZM);
      open = false;
      break;
    default:
      target = tip + (place - point);
      open = false;
      break;
  }
  const Eigen::Vector3d err = target - tip;
  const bool at_waypoint = err.cwiseAbs().maxCoeff() < kReachedM;
  ++phase_steps_;
  const int before = phase_;
  if (phase_ == kHover && at_waypoint && std::abs(dyaw) < kYawReachedRad) {
    phase_ = kDescend;
  } else if (phase_ == kDescend && at_waypoint && !reach) {
    phase_ = kClose;
  } else if (phase_ == kClose && phase_steps_ > kCloseSteps) {
    phase_ = kLift;
  } else if (phase_ == kLift && at_waypoint) {
    phase_ = kCarry;
  }
  if (phase_ != before) phase_steps_ = 0;

  Action a{};
  for (int i = 0; i < 3; ++i) a[i] = std::clamp(err[i] / 0.02, -kActionBound, kActionBound);
  a[3] = std::clamp(dyaw / (kPi / 3), -kActionBound, kActionBound);
  a[4] = open ? kActionBound : -kActionBound;
  return a;
}

}  // namespace needlerl::sim
