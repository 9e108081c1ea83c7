// World (world.h): the needle and the arm placed, the jaw drive, the needle's speed bound and
// sleep, the choice of substep and the full-solver one. The scene is built in world_model.cc, the
// contacts are in world_contacts.cc, the grasp in grasp.cc, the solver's shortcuts in
// world_fast.cc.
#include "sim/world.h"

#include <algorithm>
#include <cmath>
#include <span>

#include "sim/kinematics.h"

namespace needlerl::sim {
namespace {

// Jaw drive torques (the velocity law is in world.h).
constexpr double kJawCloseTorqueNm = 0.004;  // ~0.4 N of grip at the jaw tips
constexpr double kJawOpenTorqueNm = 0.02;
constexpr double kJawServoGainPerS = 50.0;  // symmetry servo of the two jaws
constexpr double kJawServoTorqueNm = 0.05;
// Safety bound on the needle's speed. A needle wedged between a jaw (moved kinematically by the
// arm) and the pad would otherwise be shot away by the solver, and a needle falling faster and
// pivoting onto the pad could outrun the speculative band. A free fall reaches it after 1.3 cm,
// so only drops from higher than that are slowed.
constexpr double kNeedleMaxSpeedMPerS = 0.5;
constexpr double kNeedleMaxSpinRadPerS = 60.0;
// The needle sleeps (is disabled) after this many still substeps with no jaw contact.
constexpr int kSleepSubsteps = 24;
constexpr double kSleepLinearMPerS = 2e-4;
constexpr double kSleepAngularRadPerS = 0.02;

bool Finite(const dReal* v, int n) {
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(v[i])) return false;
  }
  return true;
}

}  // namespace

double TipPadFloorM() {
  // A jaw turned by `half` about the hinge axis reaches L cos(half) + t |sin(half)| below the
  // hinge with its outer tip corner when over-closed (half < 0), and L cos(half) with its inner
  // one otherwise; the deepest reach over [kJawLower, kJawUpper] is at the closed limit (or zero).
  const double half = std::min(0.0, kJawLower / 2);
  const double reach = kJawLength * std::cos(half) + kJawThickness * std::abs(std::sin(half));
  return std::max(reach, kJawLength) - kJawLength;
}

World::World(GraspMode mode) : grasp_(mode, model_.world.get(), model_.needle, model_.wrist) {}

World::~World() = default;

void World::PlaceArm(const Eigen::Isometry3d& tip, double jaw_rad) {
  grasp_.Reset();
  dBodyEnable(model_.jaw[0]);
  dBodyEnable(model_.jaw[1]);
  state_.jaws_enabled = true;
  model_.PoseJaws(tip, jaw_rad);
  state_.touching = {false, false};
}

void World::PlaceNeedle(double x_m, double y_m, double yaw_rad, double height_m, double tilt_rad) {
  const Eigen::Matrix3d r = (Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(tilt_rad, Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  // Flat, the capsule ends touch the pad top: the wire's centre line lies at z = wire radius.
  const Eigen::Vector3d centre(x_m, y_m, kWireRadius + height_m);
  SetPose(model_.needle, centre + r * model_.needle_com, r);
  dBodySetLinearVel(model_.needle, 0, 0, 0);
  dBodySetAngularVel(model_.needle, 0, 0, 0);
  dBodyEnable(model_.needle);
  state_.still_substeps = 0;
}

void World::MarkNeedleRest() { grasp_.MarkRest(NeedlePoint().z()); }

void World::SetJawClosing(bool closing) {
  state_.jaw_closing = closing;
  if (!closing) grasp_.OnJawsOpened();
}

void World::BeginGraspStep() { grasp_.BeginStep(Jaws()); }

void World::EndGraspStep() { grasp_.EndStep(Jaws(), NeedlePoint()); }

Eigen::Quaterniond World::NeedleOrientation() const {
  const dReal* q = dBodyGetQuaternion(model_.needle);
  return Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
}

Eigen::Vector3d World::NeedleCentre() const {
  const Eigen::Matrix3d r = FromOde(dBodyGetRotation(model_.needle));
  return Vec(dBodyGetPosition(model_.needle)) - r * model_.needle_com;
}

Eigen::Vector3d World::NeedlePoint() const {
  const Eigen::Matrix3d r = FromOde(dBodyGetRotation(model_.needle));
  return Vec(dBodyGetPosition(model_.needle)) +
         r * (Eigen::Vector3d(0.0, kArcRadius, 0.0) - model_.needle_com);
}

double World::NeedleMinZ() const {
  const Eigen::Matrix3d r = FromOde(dBodyGetRotation(model_.needle));
  const Eigen::Vector3d p = Vec(dBodyGetPosition(model_.needle));
  double min_z = INFINITY;
  for (const Eigen::Vector3d& node : model_.needle_nodes) {
    min_z = std::min(min_z, (p + r * (node - model_.needle_com)).z());
  }
  return min_z - kWireRadius;
}

double World::JawAngle() const { return dJointGetHingeAngle(model_.hinges[0]); }

void World::DriveJaws() {
  // Opening (hinge 0): towards 40 deg, or shut with a bounded torque.
  const double opening = dJointGetHingeAngle(model_.hinges[0]);
  const double target = state_.jaw_closing ? kJawLower : kJawOpenRad;
  const double torque = state_.jaw_closing ? kJawCloseTorqueNm : kJawOpenTorqueNm;
  const double vel =
      std::clamp(kJawGainPerS * (target - opening), -kJawSpeedRadPerS, kJawSpeedRadPerS);
  dJointSetHingeParam(model_.hinges[0], dParamVel, vel);
  dJointSetHingeParam(model_.hinges[0], dParamFMax, torque);
  // Symmetry (hinge 1): jaw 1 is servoed to half the opening, so both jaws stay symmetric about
  // the tool axis, as the dVRK's position-controlled wrist yaw keeps them.
  const double half_error = opening / 2 - dJointGetHingeAngle(model_.hinges[1]);
  const double rate =
      dJointGetHingeAngleRate(model_.hinges[0]) / 2 + kJawServoGainPerS * half_error;
  dJointSetHingeParam(model_.hinges[1], dParamVel, rate);
  dJointSetHingeParam(model_.hinges[1], dParamFMax, kJawServoTorqueNm);
}

void World::ClampNeedleSpeed() {
  const Eigen::Vector3d v = Vec(dBodyGetLinearVel(model_.needle));
  const Eigen::Vector3d w = Vec(dBodyGetAngularVel(model_.needle));
  if (v.norm() > kNeedleMaxSpeedMPerS) {
    const Eigen::Vector3d c = v * (kNeedleMaxSpeedMPerS / v.norm());
    dBodySetLinearVel(model_.needle, c.x(), c.y(), c.z());
  }
  if (w.norm() > kNeedleMaxSpinRadPerS) {
    const Eigen::Vector3d c = w * (kNeedleMaxSpinRadPerS / w.norm());
    dBodySetAngularVel(model_.needle, c.x(), c.y(), c.z());
  }
}

void World::UpdateSleep() {
  if (!needle_awake() || grasp_.bound() || state_.touching[0] || state_.touching[1]) {
    state_.still_substeps = 0;
    return;
  }
  const Eigen::Vector3d v = Vec(dBodyGetLinearVel(model_.needle));
  const Eigen::Vector3d w = Vec(dBodyGetAngularVel(model_.needle));
  if (v.norm() < kSleepLinearMPerS && w.norm() < kSleepAngularRadPerS) {
    if (++state_.still_substeps >= kSleepSubsteps) {
      dBodySetLinearVel(model_.needle, 0, 0, 0);
      dBodySetAngularVel(model_.needle, 0, 0, 0);
      dBodyDisable(model_.needle);
      state_.still_substeps = 0;
    }
  } else {
    state_.still_substeps = 0;
  }
}

bool World::Substep(const Eigen::Isometry3d& from, const Eigen::Isometry3d& to) {
  EnsureOdeForThisThread();  // an Env may be built in one thread and stepped in another
  // Shortcuts: nothing can touch the sleeping needle (no solver), the needle is held by the grasp
  // joint clear of the pad for the whole substep (no solver; the tool stays down, so only the
  // wrist's descent lowers the needle), or held near the pad (solver without the jaws). The last
  // two never recompute the jaws' contacts, and the first moves the jaws by their velocity law,
  // not the solver's (a difference of rounding, which a marginal friction lift can amplify), so
  // kAssistedRechecked takes none: it is the full solver's result bit for bit. Otherwise the full
  // dynamics run.
  const bool shortcuts = shortcuts_ && grasp_.AllowsShortcuts();
  const bool held = shortcuts && grasp_.bound() && state_.jaw_closing;
  const bool needle_was_awake = needle_awake();
  const bool skip_free = shortcuts && !grasp_.bound() && !needle_was_awake;
  if (!held && !state_.jaws_enabled) {
    dBodyEnable(model_.jaw[0]);
    dBodyEnable(model_.jaw[1]);
    state_.jaws_enabled = true;
  }
  const double descent = std::max(0.0, HingePoint(from).z() - HingePoint(to).z());
  if (held && NeedleMinZ() - descent > kCarryClearanceM) {
    ++counts_.carry;
    CarrySubstep(from, to);
  } else if (held) {
    ++counts_.held;
    HeldSubstep(from, to);
  } else if (skip_free && !JawsTouchSleepingNeedle()) {
    ++counts_.free;
    FreeSubstep(from, to);
  } else {
    ++counts_.dynamic;
    DynamicSubstep(from, to, /*collided=*/skip_free);
  }
  for (dBodyID b : {model_.needle, model_.jaw[0], model_.jaw[1]}) {
    if (!Finite(dBodyGetPosition(b), 3) || !Finite(dBodyGetQuaternion(b), 4) ||
        !Finite(dBodyGetLinearVel(b), 3) || !Finite(dBodyGetAngularVel(b), 3)) {
      return false;
    }
  }
  return true;
}

void World::MoveWrist(const Eigen::Isometry3d& from, const Eigen::Isometry3d& to) {
  // The wrist is kinematic: placed at `from` and moving at the velocity that reaches `to`.
  const Eigen::Vector3d h0 = HingePoint(from), h1 = HingePoint(to);
  SetPose(model_.wrist, h0, from.linear());
  const Eigen::Vector3d v = (h1 - h0) / kSubstepS;
  const Eigen::AngleAxisd turn(to.linear() * from.linear().transpose());
  const Eigen::Vector3d w = turn.axis() * (turn.angle() / kSubstepS);
  dBodySetLinearVel(model_.wrist, v.x(), v.y(), v.z());
  dBodySetAngularVel(model_.wrist, w.x(), w.y(), w.z());
}

void World::StepSolver() {
  dWorldStep(model_.world.get(), kSubstepS);
  // The hold-force bound, on what the joint and the jaws' contacts exert on the needle.
  grasp_.LimitSolverLoad(std::span(jaw_feedback_.data(), jaw_feedback_count_));
  ClampNeedleSpeed();
  UpdateSleep();
}

void World::DynamicSubstep(const Eigen::Isometry3d& from, const Eigen::Isometry3d& to,
                           bool collided) {
  if (!collided) Collide(/*with_jaws=*/true);
  DriveJaws();
  grasp_.OnSolverSubstep(Jaws(), NeedlePoint());
  MoveWrist(from, to);
  StepSolver();
}

}  // namespace needlerl::sim
