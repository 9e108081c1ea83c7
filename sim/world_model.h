// The fixed part of the needle scene (internal to the sim library): its geometry and materials,
// the conversions between Eigen and ODE, and the owners of ODE's handles. Nothing here changes
// after a World is built; what changes is World's state (world.h) and the grasp's (grasp.h).
//
// Units: SI throughout; the world is not scaled (ODE runs in double precision, and the contact
// parameters are chosen for the millimetre-sized wire directly).
//
// Thread safety: constants and functions of their arguments.
#ifndef NEEDLERL_SIM_WORLD_MODEL_H_
#define NEEDLERL_SIM_WORLD_MODEL_H_

#include <array>
#include <memory>

#include <ode/ode.h>
#include <Eigen/Geometry>

namespace needlerl::sim {

// Needle: a semicircular arc of capsules in one rigid body.
inline constexpr double kArcRadius = 0.020;
inline constexpr double kWireRadius = 0.0006;
inline constexpr double kNeedleMass = 0.01;
inline constexpr double kNeedleFriction = 1.0;
inline constexpr int kNeedleSegments = 13;  // odd, so one capsule is centred on the needle point
// Tray pad: a box whose top face is the plane z = 0.
inline constexpr double kPadSizeX = 0.101, kPadSizeY = 0.170, kPadSizeZ = 0.0052;
// The table under the pad is a plane: its top face is the pad's bottom face.
// Jaws: boxes from the hinge to the tip (length along the tool), width along the hinge axis,
// thickness across the closing direction.
inline constexpr double kJawLength = 0.0102, kJawWidth = 0.002, kJawThickness = 0.001;
inline constexpr double kJawMass = 0.001;
inline constexpr double kGravityMPerS2 = 9.81;
// Physics time step, seconds (1/240 s, the upper bound of sim.md).
inline constexpr double kSubstepS = 1.0 / 240.0;
// Jaw opening drive: velocity = gain * (target - opening), at most kJawSpeedRadPerS.
inline constexpr double kJawOpenRad = 40.0 * 3.14159265358979323846 / 180.0;
inline constexpr double kJawGainPerS = 25.0;
inline constexpr double kJawSpeedRadPerS = 4.0;
// A needle held by the grasp joint this far above the pad moves with the wrist exactly.
inline constexpr double kCarryClearanceM = 0.001;
// The pad's and the table's planes are raised this far above their faces: contacts in that band
// are speculative (world_contacts.cc).
inline constexpr double kSpeculativeM = 0.005;

// Initialises ODE once per process and allocates its data for the calling thread (once each).
void EnsureOdeForThisThread();

// Conversions between Eigen and ODE, and body poses.
void ToOde(const Eigen::Matrix3d& r, dMatrix3 out);
Eigen::Matrix3d FromOde(const dReal* r);
inline Eigen::Vector3d Vec(const dReal* v) { return Eigen::Vector3d(v[0], v[1], v[2]); }
void SetPose(dBodyID body, const Eigen::Vector3d& p, const Eigen::Matrix3d& r);
Eigen::Isometry3d BodyPose(dBodyID body);
// The hinge point (joint 6) of a tip frame: kJawLength back along the tool axis.
Eigen::Vector3d HingePoint(const Eigen::Isometry3d& tip);

struct OdeThreadingDeleter {
  void operator()(dxThreadingImplementation* t) const {
    dThreadingImplementationShutdownProcessing(t);
    dThreadingFreeImplementation(t);
  }
};
struct OdeWorldDeleter {
  void operator()(dxWorld* w) const { dWorldDestroy(w); }
};
struct OdeSpaceDeleter {
  void operator()(dxSpace* s) const { dSpaceDestroy(s); }
};
struct OdeJointGroupDeleter {
  void operator()(dxJointGroup* g) const { dJointGroupDestroy(g); }
};

// The scene as built: ODE's world, spaces and contact group, the pad, the needle and the arm's
// bodies, geoms and hinges, and the needle's geometry. Built once, then never changed: the handles
// stay, the bodies' poses and velocities (the physical state, in ODE) are World's to change.
struct WorldModel {
  WorldModel();
  WorldModel(const WorldModel&) = delete;
  WorldModel& operator=(const WorldModel&) = delete;

  // Poses the wrist and the jaws, at rest, for the tip frame `tip` and total opening jaw_rad.
  void PoseJaws(const Eigen::Isometry3d& tip, double jaw_rad) const;

  // Each world steps on its own (self-threaded) threading implementation: ODE's default one is
  // a single shared object, and two worlds stepping on it in two threads at once abort.
  // Declared before world so that it outlives it.
  std::unique_ptr<dxThreadingImplementation, OdeThreadingDeleter> threading;
  std::unique_ptr<dxWorld, OdeWorldDeleter> world;
  std::unique_ptr<dxSpace, OdeSpaceDeleter> space;         // owns the pad and the jaws
  std::unique_ptr<dxSpace, OdeSpaceDeleter> needle_space;  // the needle's capsules
  std::unique_ptr<dxJointGroup, OdeJointGroupDeleter> contacts;

  dGeomID pad = nullptr;
  dGeomID table = nullptr;
  dGeomID pad_edge = nullptr;  // the pad as a box, for capsules across its outline
  dBodyID needle = nullptr;
  Eigen::Vector3d needle_com;  // centre of mass in the needle frame (arc centre at origin)
  std::array<Eigen::Vector3d, kNeedleSegments + 1> needle_nodes;  // capsule ends, needle frame
  std::array<dGeomID, kNeedleSegments> needle_geoms{};
  dBodyID wrist = nullptr;  // kinematic, at the hinge
  std::array<dBodyID, 2> jaw{};
  std::array<dGeomID, 2> jaw_geom{};
  std::array<dJointID, 2> hinges{};  // hinge 0: jaw 0 on jaw 1 (the opening); 1: jaw 1 on wrist

 private:
  // The pad and the table as raised planes, and the pad's edge box.
  void BuildSupports();
  void BuildNeedle();
  void BuildJaws();
};

}  // namespace needlerl::sim

#endif  // NEEDLERL_SIM_WORLD_MODEL_H_
