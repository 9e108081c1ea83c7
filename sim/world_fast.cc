// The substeps of World that skip all or part of the solver: free motion of the arm while nothing
// can touch the sleeping needle, carrying the needle on the assisted-grasp joint clear of the pad,
// and holding it on that joint near the pad. They reproduce what the full solver would compute
// (the jaws follow their velocity law; a needle bound rigidly to the kinematic wrist moves with
// it; jaws gripping a bound needle do not move relative to it) at a fraction of the cost.
#include <algorithm>

#include "sim/kinematics.h"
#include "sim/world.h"

namespace needlerl::sim {
namespace {

// A jaw moves less than this in one substep (0.25 mm at the fastest arm and jaw motion).
constexpr double kNearMarginM = 0.002;

bool BoxesOverlap(const dReal* a, const dReal* b, double margin) {
  for (int i = 0; i < 3; ++i) {
    if (a[2 * i] - margin > b[2 * i + 1] || b[2 * i] - margin > a[2 * i + 1]) return false;
  }
  return true;
}

// Places `body` at `after` with the velocities that carried it there from `before` in a substep.
void SetMotion(dBodyID body, const Eigen::Isometry3d& before, const Eigen::Isometry3d& after) {
  SetPose(body, after.translation(), after.linear());
  const Eigen::Vector3d v = (after.translation() - before.translation()) / kSubstepS;
  const Eigen::AngleAxisd turn(after.linear() * before.linear().transpose());
  const Eigen::Vector3d w = turn.axis() * (turn.angle() / kSubstepS);
  dBodySetLinearVel(body, v.x(), v.y(), v.z());
  dBodySetAngularVel(body, w.x(), w.y(), w.z());
}

}  // namespace

bool World::JawsNearNeedle() const {
  dReal needle[6] = {INFINITY, -INFINITY, INFINITY, -INFINITY, INFINITY, -INFINITY};
  for (dGeomID g : model_.needle_geoms) {
    dReal box[6];
    dGeomGetAABB(g, box);
    for (int i = 0; i < 3; ++i) {
      needle[2 * i] = std::min(needle[2 * i], box[2 * i]);
      needle[2 * i + 1] = std::max(needle[2 * i + 1], box[2 * i + 1]);
    }
  }
  for (dGeomID jaw : model_.jaw_geom) {
    dReal box[6];
    dGeomGetAABB(jaw, box);
    if (BoxesOverlap(box, needle, kNearMarginM)) return true;
  }
  return false;
}

bool World::JawsTouchSleepingNeedle() {
  if (!JawsNearNeedle()) {
    dJointGroupEmpty(model_.contacts.get());
    state_.contact_count = 0;
    state_.touching = {false, false};
    return false;
  }
  Collide(/*with_jaws=*/true);  // wakes the needle if a jaw touches it
  return state_.touching[0] || state_.touching[1];
}

void World::MoveArmKinematically(const Eigen::Isometry3d& to, double jaw_rad) {
  const Eigen::Isometry3d wrist_before = BodyPose(model_.wrist);
  const std::array<Eigen::Isometry3d, 2> jaw_before = {BodyPose(model_.jaw[0]),
                                                       BodyPose(model_.jaw[1])};
  model_.PoseJaws(to, jaw_rad);
  SetMotion(model_.wrist, wrist_before, BodyPose(model_.wrist));
  for (int i = 0; i < 2; ++i) SetMotion(model_.jaw[i], jaw_before[i], BodyPose(model_.jaw[i]));
}

void World::FreeSubstep(const Eigen::Isometry3d& from, const Eigen::Isometry3d& to) {
  dJointGroupEmpty(model_.contacts.get());
  state_.touching = {false, false};
  state_.contact_count = 0;
  // Unloaded, the jaw motor achieves its commanded velocity exactly (see DriveJaws).
  const double opening = JawAngle();
  const double target = state_.jaw_closing ? kJawLower : kJawOpenRad;
  const double rate =
      std::clamp(kJawGainPerS * (target - opening), -kJawSpeedRadPerS, kJawSpeedRadPerS);
  MoveArmKinematically(to, opening + rate * kSubstepS);
}

void World::CarrySubstep(const Eigen::Isometry3d& from, const Eigen::Isometry3d& to) {
  // The jaws keep their grip; the needle keeps its pose relative to the wrist. The joint's load is
  // what changes the needle's momentum against gravity; past the hold-force bound the joint
  // breaks after the substep, as it does in the solver (Grasp::LimitLoad), and the needle is free.
  dJointGroupEmpty(model_.contacts.get());
  state_.contact_count = 0;
  const Eigen::Vector3d v_before = Vec(dBodyGetLinearVel(model_.needle));
  MoveArmKinematically(to, JawAngle());
  SetMotion(model_.needle, BodyPose(model_.needle),
            BodyPose(model_.wrist) * grasp_.relative_pose());
  const Eigen::Vector3d dv = Vec(dBodyGetLinearVel(model_.needle)) - v_before;
  const Eigen::Vector3d load =
      kNeedleMass * (dv / kSubstepS + Eigen::Vector3d(0.0, 0.0, kGravityMPerS2));
  if (grasp_.LimitLoad(load)) ClampNeedleSpeed();
}

void World::HeldSubstep(const Eigen::Isometry3d& from, const Eigen::Isometry3d& to) {
  // The needle is bound to the wrist but may touch the pad, so the solver runs for it, its joint
  // and its pad contacts. The jaws keep their grip on it: they are posed, not simulated.
  if (state_.jaws_enabled) {
    dBodyDisable(model_.jaw[0]);
    dBodyDisable(model_.jaw[1]);
    state_.jaws_enabled = false;
  }
  const double opening = JawAngle();
  Collide(/*with_jaws=*/false);
  MoveWrist(from, to);
  StepSolver();
  MoveArmKinematically(to, opening);
}

}  // namespace needlerl::sim
