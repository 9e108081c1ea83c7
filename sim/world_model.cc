// The scene of World as built (world_model.h): ODE's set-up, the pad and the table, the needle's
// capsules and the jaws on their hinges, and the conversions between Eigen and ODE.
#include "sim/world_model.h"

#include <cmath>
#include <cstdarg>
#include <mutex>

#include "sim/kinematics.h"

namespace needlerl::sim {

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

Eigen::Vector3d HingePoint(const Eigen::Isometry3d& tip) {
  return tip.translation() - kJawLength * tip.linear().col(2);
}

Eigen::Isometry3d BodyPose(dBodyID body) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = FromOde(dBodyGetRotation(body));
  t.translation() = Vec(dBodyGetPosition(body));
  return t;
}

WorldModel::WorldModel() {
  EnsureOdeForThisThread();
  threading.reset(dThreadingAllocateSelfThreadedImplementation());
  world.reset(dWorldCreate());
  dWorldSetStepThreadingImplementation(
      world.get(), dThreadingImplementationGetFunctions(threading.get()), threading.get());
  space.reset(dSimpleSpaceCreate(nullptr));
  needle_space.reset(dSimpleSpaceCreate(nullptr));
  contacts.reset(dJointGroupCreate(0));
  dxWorld* w = world.get();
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

void WorldModel::BuildNeedle() {
  // Capsule ends on a circle of radius r_nodes so that the chords straddle the true arc: the
  // chord midpoints lie as far inside the arc radius as the ends lie outside it.
  const double step = kPi / kNeedleSegments;
  const double r_nodes = 2.0 * kArcRadius / (1.0 + std::cos(step / 2));
  for (int i = 0; i <= kNeedleSegments; ++i) {
    needle_nodes[i] = r_nodes * Eigen::Vector3d(std::cos(i * step), std::sin(i * step), 0.0);
  }
  needle_com.setZero();
  for (int i = 0; i < kNeedleSegments; ++i) {
    needle_com += (needle_nodes[i] + needle_nodes[i + 1]) / (2.0 * kNeedleSegments);
  }
  needle = dBodyCreate(world.get());
  dMass total;
  dMassSetZero(&total);
  for (int i = 0; i < kNeedleSegments; ++i) {
    const Eigen::Vector3d axis = needle_nodes[i + 1] - needle_nodes[i];
    const Eigen::Vector3d mid = (needle_nodes[i] + needle_nodes[i + 1]) / 2.0 - needle_com;
    dMatrix3 r;
    dRFromZAxis(r, axis.x(), axis.y(), axis.z());
    dMass m;
    dMassSetCapsuleTotal(&m, kNeedleMass / kNeedleSegments, 3, kWireRadius, axis.norm());
    dMassRotate(&m, r);
    dMassTranslate(&m, mid.x(), mid.y(), mid.z());
    dMassAdd(&total, &m);
    dGeomID g = dCreateCapsule(needle_space.get(), kWireRadius, axis.norm());
    needle_geoms[i] = g;
    dGeomSetBody(g, needle);
    dGeomSetOffsetPosition(g, mid.x(), mid.y(), mid.z());
    dGeomSetOffsetRotation(g, r);
  }
  // The segments are symmetric about the centre of mass up to rounding; ODE wants it at zero.
  total.c[0] = total.c[1] = total.c[2] = 0.0;
  dBodySetMass(needle, &total);
  dBodySetAutoDisableFlag(needle, 0);
}

void WorldModel::BuildJaws() {
  wrist = dBodyCreate(world.get());
  dBodySetKinematic(wrist);
  for (int i = 0; i < 2; ++i) {
    jaw[i] = dBodyCreate(world.get());
    dMass m;
    dMassSetBoxTotal(&m, kJawMass, kJawWidth, kJawThickness, kJawLength);
    dBodySetMass(jaw[i], &m);
    dBodySetAutoDisableFlag(jaw[i], 0);
    jaw_geom[i] = dCreateBox(space.get(), kJawWidth, kJawThickness, kJawLength);
    dGeomSetBody(jaw_geom[i], jaw[i]);
  }
  // Hinges are made with both jaws at zero angle, so hinge angles are jaw angles. Jaw 1 hangs
  // on the wrist; jaw 0 hangs on jaw 1, so hinge 0 measures the jaw opening directly.
  const Eigen::Isometry3d tip = ToolDownPose(Eigen::Vector3d(0.0, 0.0, 0.05), kPi);
  PoseJaws(tip, 0.0);
  const Eigen::Vector3d hinge = HingePoint(tip);
  const Eigen::Vector3d x_tip = tip.linear().col(0);
  for (int i = 0; i < 2; ++i) {
    hinges[i] = dJointCreateHinge(world.get(), nullptr);
    dJointAttach(hinges[i], jaw[i], i == 0 ? jaw[1] : wrist);
    dJointSetHingeAnchor(hinges[i], hinge.x(), hinge.y(), hinge.z());
    const Eigen::Vector3d axis = i == 0 ? -x_tip : x_tip;  // positive angles open
    dJointSetHingeAxis(hinges[i], axis.x(), axis.y(), axis.z());
    // Stops at the jaw limits. While a powered hinge sits on a stop ODE applies the motor torque
    // explicitly; a fudge factor of 0 removes the part that would fling these light jaws away
    // from the stop, and the part pushing into the stop is taken by the stop itself.
    const double scale = i == 0 ? 1.0 : 0.5;
    dJointSetHingeParam(hinges[i], dParamHiStop, kJawUpper * scale);
    dJointSetHingeParam(hinges[i], dParamLoStop, kJawLower * scale);
    dJointSetHingeParam(hinges[i], dParamFudgeFactor, 0.0);
  }
}

void WorldModel::PoseJaws(const Eigen::Isometry3d& tip, double jaw_rad) const {
  const Eigen::Matrix3d r_tip = tip.linear();
  const Eigen::Vector3d hinge = HingePoint(tip);
  SetPose(wrist, hinge, r_tip);
  dBodySetLinearVel(wrist, 0, 0, 0);
  dBodySetAngularVel(wrist, 0, 0, 0);
  const double half = jaw_rad / 2;
  for (int i = 0; i < 2; ++i) {
    // Jaw 0 opens towards +y_tip, jaw 1 towards -y_tip; inner faces meet on the axis at zero.
    const double side = i == 0 ? 1.0 : -1.0;
    const Eigen::Matrix3d r =
        r_tip * Eigen::AngleAxisd(-side * half, Eigen::Vector3d::UnitX()).toRotationMatrix();
    const Eigen::Vector3d centre =
        hinge + r * Eigen::Vector3d(0.0, side * kJawThickness / 2, kJawLength / 2);
    SetPose(jaw[i], centre, r);
    dBodySetLinearVel(jaw[i], 0, 0, 0);
    dBodySetAngularVel(jaw[i], 0, 0, 0);
  }
}

void WorldModel::BuildSupports() {
  // The pad's top face and the table's (as in the reference scene, so a needle pushed off the
  // pad's edge lands on it rather than falling for ever) collide as planes raised kSpeculativeM
  // above the real faces; contacts in that band are speculative (see CollidePair), and each
  // plane's contacts are kept only over its own face (the pad's footprint, or outside it). A
  // plane's contact normal is its face's normal however deep a capsule sinks, where a box's would
  // come from its box-box fallback once the wire's centre line is inside the box. Capsules that
  // cross the pad's outline also collide with the pad as a box (its true size), which supports a
  // wire lying over the pad's edge and stops one on the table at the pad's side.
  pad = dCreatePlane(space.get(), 0.0, 0.0, 1.0, kSpeculativeM);
  table = dCreatePlane(space.get(), 0.0, 0.0, 1.0, -kPadSizeZ + kSpeculativeM);
  pad_edge = dCreateBox(space.get(), kPadSizeX, kPadSizeY, kPadSizeZ);
  dGeomSetPosition(pad_edge, 0.0, 0.0, -kPadSizeZ / 2);
}

}  // namespace needlerl::sim
