// The bodies of World (world.h): ODE's set-up, the needle and the jaws built and placed, the jaw
// drive, the needle's speed bound and sleep, and the full-solver substep. The contacts are in
// world_contacts.cc, the assisted grasp in world_grasp.cc, the solver's shortcuts in world_fast.cc.
#include "sim/world.h"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <mutex>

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

void EnsureOdeForThisThread() {
  static std::once_flag init_once;
  std::call_once(init_once, [] {
    dInitODE2(0);
    // ODE reports recoverable solver trouble ("LCP internal error" when a pinched needle makes
    // the contact set degenerate) through its message handler; the step still completes and the
    // state is checked for finiteness, so these warnings are dropped rather than printed.
    dSetMessageHandler([](int, const char*, va_list) {});
  });
  thread_local bool allocated = false;
  if (!allocated) {
    dAllocateODEDataForThread(dAllocateMaskAll);
    allocated = true;
  }
}

bool Finite(const dReal* v, int n) {
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(v[i])) return false;
  }
  return true;
}

}  // namespace

void ToOde(const Eigen::Matrix3d& r, dMatrix3 out) {
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) out[i * 4 + j] = r(i, j);
    out[i * 4 + 3] = 0.0;
  }
}

Eigen::Matrix3d FromOde(const dReal* r) {
  Eigen::Matrix3d m;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) m(i, j) = r[i * 4 + j];
  }
  return m;
}

void SetPose(dBodyID body, const Eigen::Vector3d& p, const Eigen::Matrix3d& r) {
  dMatrix3 m;
  ToOde(r, m);
  dBodySetPosition(body, p.x(), p.y(), p.z());
  dBodySetRotation(body, m);
}

double TipPadFloorM() {
  // A jaw turned by `half` about the hinge axis reaches L cos(half) + t |sin(half)| below the
  // hinge with its outer tip corner when over-closed (half < 0), and L cos(half) with its inner
  // one otherwise; the deepest reach over [kJawLower, kJawUpper] is at the closed limit (or zero).
  const double half = std::min(0.0, kJawLower / 2);
  const double reach = kJawLength * std::cos(half) + kJawThickness * std::abs(std::sin(half));
  return std::max(reach, kJawLength) - kJawLength;
}

Eigen::Vector3d HingePoint(const Eigen::Isometry3d& tip) {
  return tip.translation() - kJawLength * tip.linear().col(2);
}

Eigen::Isometry3d BodyPose(dBodyID body) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = FromOde(dBodyGetRotation(body));
  t.translation() = Vec(dBodyGetPosition(body));
  return t;
}

World::World() {
  EnsureOdeForThisThread();
  threading_.reset(dThreadingAllocateSelfThreadedImplementation());
  world_.reset(dWorldCreate());
  dWorldSetStepThreadingImplementation(
      world_.get(), dThreadingImplementationGetFunctions(threading_.get()), threading_.get());
  space_.reset(dSimpleSpaceCreate(nullptr));
  needle_space_.reset(dSimpleSpaceCreate(nullptr));
  contacts_.reset(dJointGroupCreate(0));
  dxWorld* w = world_.get();
  dWorldSetGravity(w, 0.0, 0.0, -kGravityMPerS2);
  dWorldSetERP(w, 0.2);
  dWorldSetCFM(w, 1e-9);
  dWorldSetContactSurfaceLayer(w, 1e-5);
  dWorldSetContactMaxCorrectingVel(w, 0.05);
  dWorldSetAutoDisableFlag(w, 0);
  BuildSupports();
  BuildNeedle();
  BuildJaws();
}

World::~World() = default;

void World::BuildNeedle() {
  // Capsule ends on a circle of radius r_nodes so that the chords straddle the true arc: the
  // chord midpoints lie as far inside the arc radius as the ends lie outside it.
  const double step = kPi / kNeedleSegments;
  const double r_nodes = 2.0 * kArcRadius / (1.0 + std::cos(step / 2));
  for (int i = 0; i <= kNeedleSegments; ++i) {
    needle_nodes_[i] = r_nodes * Eigen::Vector3d(std::cos(i * step), std::sin(i * step), 0.0);
  }
  needle_com_.setZero();
  for (int i = 0; i < kNeedleSegments; ++i) {
    needle_com_ += (needle_nodes_[i] + needle_nodes_[i + 1]) / (2.0 * kNeedleSegments);
  }
  needle_ = dBodyCreate(world_.get());
  dMass total;
  dMassSetZero(&total);
  for (int i = 0; i < kNeedleSegments; ++i) {
    const Eigen::Vector3d axis = needle_nodes_[i + 1] - needle_nodes_[i];
    const Eigen::Vector3d mid = (needle_nodes_[i] + needle_nodes_[i + 1]) / 2.0 - needle_com_;
    dMatrix3 r;
    dRFromZAxis(r, axis.x(), axis.y(), axis.z());
    dMass m;
    dMassSetCapsuleTotal(&m, kNeedleMass / kNeedleSegments, 3, kWireRadius, axis.norm());
    dMassRotate(&m, r);
    dMassTranslate(&m, mid.x(), mid.y(), mid.z());
    dMassAdd(&total, &m);
    dGeomID g = dCreateCapsule(needle_space_.get(), kWireRadius, axis.norm());
    needle_geoms_[i] = g;
    dGeomSetBody(g, needle_);
    dGeomSetOffsetPosition(g, mid.x(), mid.y(), mid.z());
    dGeomSetOffsetRotation(g, r);
  }
  // The segments are symmetric about the centre of mass up to rounding; ODE wants it at zero.
  total.c[0] = total.c[1] = total.c[2] = 0.0;
  dBodySetMass(needle_, &total);
  dBodySetAutoDisableFlag(needle_, 0);
}

void World::BuildJaws() {
  wrist_ = dBodyCreate(world_.get());
  dBodySetKinematic(wrist_);
  for (int i = 0; i < 2; ++i) {
    jaw_[i] = dBodyCreate(world_.get());
    dMass m;
    dMassSetBoxTotal(&m, kJawMass, kJawWidth, kJawThickness, kJawLength);
    dBodySetMass(jaw_[i], &m);
    dBodySetAutoDisableFlag(jaw_[i], 0);
    jaw_geom_[i] = dCreateBox(space_.get(), kJawWidth, kJawThickness, kJawLength);
    dGeomSetBody(jaw_geom_[i], jaw_[i]);
  }
  // Hinges are made with both jaws at zero angle, so hinge angles are jaw angles. Jaw 1 hangs
  // on the wrist; jaw 0 hangs on jaw 1, so hinge 0 measures the jaw opening directly.
  const Eigen::Isometry3d tip = ToolDownPose(Eigen::Vector3d(0.0, 0.0, 0.05), kPi);
  PoseJaws(tip, 0.0);
  const Eigen::Vector3d hinge = HingePoint(tip);
  const Eigen::Vector3d x_tip = tip.linear().col(0);
  for (int i = 0; i < 2; ++i) {
    hinge_[i] = dJointCreateHinge(world_.get(), nullptr);
    dJointAttach(hinge_[i], jaw_[i], i == 0 ? jaw_[1] : wrist_);
    dJointSetHingeAnchor(hinge_[i], hinge.x(), hinge.y(), hinge.z());
    const Eigen::Vector3d axis = i == 0 ? -x_tip : x_tip;  // positive angles open
    dJointSetHingeAxis(hinge_[i], axis.x(), axis.y(), axis.z());
    // Stops at the jaw limits. While a powered hinge sits on a stop ODE applies the motor torque
    // explicitly; a fudge factor of 0 removes the part that would fling these light jaws away
    // from the stop, and the part pushing into the stop is taken by the stop itself.
    const double scale = i == 0 ? 1.0 : 0.5;
    dJointSetHingeParam(hinge_[i], dParamHiStop, kJawUpper * scale);
    dJointSetHingeParam(hinge_[i], dParamLoStop, kJawLower * scale);
    dJointSetHingeParam(hinge_[i], dParamFudgeFactor, 0.0);
  }
}

void World::PoseJaws(const Eigen::Isometry3d& tip, double jaw_rad) {
  const Eigen::Matrix3d r_tip = tip.linear();
  const Eigen::Vector3d hinge = HingePoint(tip);
  SetPose(wrist_, hinge, r_tip);
  dBodySetLinearVel(wrist_, 0, 0, 0);
  dBodySetAngularVel(wrist_, 0, 0, 0);
  const double half = jaw_rad / 2;
  for (int i = 0; i < 2; ++i) {
    // Jaw 0 opens towards +y_tip, jaw 1 towards -y_tip; inner faces meet on the axis at zero.
    const double side = i == 0 ? 1.0 : -1.0;
    const Eigen::Matrix3d r =
        r_tip * Eigen::AngleAxisd(-side * half, Eigen::Vector3d::UnitX()).toRotationMatrix();
    const Eigen::Vector3d centre =
        hinge + r * Eigen::Vector3d(0.0, side * kJawThickness / 2, kJawLength / 2);
    SetPose(jaw_[i], centre, r);
    dBodySetLinearVel(jaw_[i], 0, 0, 0);
    dBodySetAngularVel(jaw_[i], 0, 0, 0);
  }
}

void World::PlaceArm(const Eigen::Isometry3d& tip, double jaw_rad) {
  ReleaseNeedle(Release::kReset);
  dBodyEnable(jaw_[0]);
  dBodyEnable(jaw_[1]);
  jaws_enabled_ = true;
  grasp_slipping_ = false;
  grasp_events_ = {};
  PoseJaws(tip, jaw_rad);
  touching_ = {false, false};
}

void World::PlaceNeedle(double x_m, double y_m, double yaw_rad, double height_m, double tilt_rad) {
  const Eigen::Matrix3d r = (Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(tilt_rad, Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  // Flat, the capsule ends touch the pad top: the wire's centre line lies at z = wire radius.
  const Eigen::Vector3d centre(x_m, y_m, kWireRadius + height_m);
  SetPose(needle_, centre + r * needle_com_, r);
  dBodySetLinearVel(needle_, 0, 0, 0);
  dBodySetAngularVel(needle_, 0, 0, 0);
  dBodyEnable(needle_);
  still_substeps_ = 0;
}

void World::MarkNeedleRest() { rest_point_z_ = NeedlePoint().z(); }

Eigen::Quaterniond World::NeedleOrientation() const {
  const dReal* q = dBodyGetQuaternion(needle_);
  return Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
}

Eigen::Vector3d World::NeedleCentre() const {
  const Eigen::Matrix3d r = FromOde(dBodyGetRotation(needle_));
  return Vec(dBodyGetPosition(needle_)) - r * needle_com_;
}

Eigen::Vector3d World::NeedlePoint() const {
  const Eigen::Matrix3d r = FromOde(dBodyGetRotation(needle_));
  return Vec(dBodyGetPosition(needle_)) + r * (Eigen::Vector3d(0.0, kArcRadius, 0.0) - needle_com_);
}

double World::NeedleMinZ() const {
  const Eigen::Matrix3d r = FromOde(dBodyGetRotation(needle_));
  const Eigen::Vector3d p = Vec(dBodyGetPosition(needle_));
  double min_z = INFINITY;
  for (const Eigen::Vector3d& node : needle_nodes_) {
    min_z = std::min(min_z, (p + r * (node - needle_com_)).z());
  }
  return min_z - kWireRadius;
}

double World::JawAngle() const { return dJointGetHingeAngle(hinge_[0]); }

void World::DriveJaws() {
  // Opening (hinge 0): towards 40 deg, or shut with a bounded torque.
  const double opening = dJointGetHingeAngle(hinge_[0]);
  const double target = jaw_closing_ ? kJawLower : kJawOpenRad;
  const double torque = jaw_closing_ ? kJawCloseTorqueNm : kJawOpenTorqueNm;
  const double vel =
      std::clamp(kJawGainPerS * (target - opening), -kJawSpeedRadPerS, kJawSpeedRadPerS);
  dJointSetHingeParam(hinge_[0], dParamVel, vel);
  dJointSetHingeParam(hinge_[0], dParamFMax, torque);
  // Symmetry (hinge 1): jaw 1 is servoed to half the opening, so both jaws stay symmetric about
  // the tool axis, as the dVRK's position-controlled wrist yaw keeps them.
  const double half_error = opening / 2 - dJointGetHingeAngle(hinge_[1]);
  const double rate = dJointGetHingeAngleRate(hinge_[0]) / 2 + kJawServoGainPerS * half_error;
  dJointSetHingeParam(hinge_[1], dParamVel, rate);
  dJointSetHingeParam(hinge_[1], dParamFMax, kJawServoTorqueNm);
}

void World::ClampNeedleSpeed() {
  const Eigen::Vector3d v = Vec(dBodyGetLinearVel(needle_));
  const Eigen::Vector3d w = Vec(dBodyGetAngularVel(needle_));
  if (v.norm() > kNeedleMaxSpeedMPerS) {
    const Eigen::Vector3d c = v * (kNeedleMaxSpeedMPerS / v.norm());
    dBodySetLinearVel(needle_, c.x(), c.y(), c.z());
  }
  if (w.norm() > kNeedleMaxSpinRadPerS) {
    const Eigen::Vector3d c = w * (kNeedleMaxSpinRadPerS / w.norm());
    dBodySetAngularVel(needle_, c.x(), c.y(), c.z());
  }
}

void World::UpdateSleep() {
  if (!needle_awake() || grasp_joint_ != nullptr || touching_[0] || touching_[1]) {
    still_substeps_ = 0;
    return;
  }
  const Eigen::Vector3d v = Vec(dBodyGetLinearVel(needle_));
  const Eigen::Vector3d w = Vec(dBodyGetAngularVel(needle_));
  if (v.norm() < kSleepLinearMPerS && w.norm() < kSleepAngularRadPerS) {
    if (++still_substeps_ >= kSleepSubsteps) {
      dBodySetLinearVel(needle_, 0, 0, 0);
      dBodySetAngularVel(needle_, 0, 0, 0);
      dBodyDisable(needle_);
      still_substeps_ = 0;
    }
  } else {
    still_substeps_ = 0;
  }
}

bool World::Substep(const Eigen::Isometry3d& from, const Eigen::Isometry3d& to, GraspRule rule) {
  EnsureOdeForThisThread();  // an Env may be built in one thread and stepped in another
  // Shortcuts: nothing can touch the sleeping needle (no solver), the needle is held by the grasp
  // joint clear of the pad for the whole substep (no solver; the tool stays down, so only the
  // wrist's descent lowers the needle), or held near the pad (solver without the jaws). The last
  // two never recompute the jaws' contacts, and the first moves the jaws by their velocity law,
  // not the solver's (a difference of rounding, which a marginal friction lift can amplify), so
  // kRechecked takes none: it is the full solver's result bit for bit. Otherwise the full
  // dynamics run.
  const bool shortcuts = shortcuts_ && rule != GraspRule::kRechecked;
  const bool held = shortcuts && grasp_joint_ != nullptr && jaw_closing_;
  const bool needle_was_awake = needle_awake();
  const bool skip_free = shortcuts && grasp_joint_ == nullptr && !needle_was_awake;
  if (!held && !jaws_enabled_) {
    dBodyEnable(jaw_[0]);
    dBodyEnable(jaw_[1]);
    jaws_enabled_ = true;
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
    DynamicSubstep(from, to, rule, /*collided=*/skip_free);
  }
  for (dBodyID b : {needle_, jaw_[0], jaw_[1]}) {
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
  SetPose(wrist_, h0, from.linear());
  const Eigen::Vector3d v = (h1 - h0) / kSubstepS;
  const Eigen::AngleAxisd turn(to.linear() * from.linear().transpose());
  const Eigen::Vector3d w = turn.axis() * (turn.angle() / kSubstepS);
  dBodySetLinearVel(wrist_, v.x(), v.y(), v.z());
  dBodySetAngularVel(wrist_, w.x(), w.y(), w.z());
}

void World::StepSolver() {
  dWorldStep(world_.get(), kSubstepS);
  // The hold-force bound: past it the joint breaks. The holding force is what the grasp (the
  // joint and the jaws' contacts) exerts on the needle, so the jaws' squeeze, which the joint
  // takes up while the jaws are simulated, cancels out.
  if (grasp_joint_ != nullptr) {
    Eigen::Vector3d hold = Vec(grasp_feedback_.f1);
    for (int i = 0; i < jaw_feedback_count_; ++i) hold += Vec(jaw_feedback_[i].f1);
    if (hold.norm() > kGraspHoldForceN) ReleaseNeedle(Release::kOverload);
  }
  ClampNeedleSpeed();
  UpdateSleep();
}

void World::DynamicSubstep(const Eigen::Isometry3d& from, const Eigen::Isometry3d& to,
                           GraspRule rule, bool collided) {
  if (!collided) Collide(/*with_jaws=*/true);
  DriveJaws();
  UpdateGraspJoint(rule);
  MoveWrist(from, to);
  StepSolver();
}

}  // namespace needlerl::sim
