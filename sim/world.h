// The ODE world of the needle scene (internal to the sim library): the tray pad, the suture
// needle, the PSM's wrist as a kinematic body carrying two jaws on motorised hinges, and the
// optional assisted-grasp joint. World knows nothing of tasks or actions; Env drives it.
//
// Units: SI throughout; the world is not scaled (ODE runs in double precision, and the contact
// parameters below are chosen for the millimetre-sized wire directly).
//
// Collisions: only needle-pad and needle-jaw pairs are ever tested (each needle capsule against
// the pad and each jaw, in a fixed order). The jaws never collide with the pad: callers keep the
// tip at or above TipPadFloorM(), so the jaws stay above the pad's top face.
//
// Thread safety: a World is not thread-safe; different Worlds may step in different threads at
// once. The first World in a process initialises ODE (once, under std::call_once) and each thread
// allocates its ODE data before its first World.
#ifndef NEEDLERL_SIM_WORLD_H_
#define NEEDLERL_SIM_WORLD_H_

#include <array>
#include <cmath>
#include <cstdint>
#include <memory>

#include <ode/ode.h>
#include <Eigen/Geometry>

#include "sim/env.h"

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
// Assisted grasp: rise of the needle point above its resting height before the joint binds, and
// the bound on the joint's holding force (past it the joint breaks).
inline constexpr double kGraspRiseM = 0.005;
inline constexpr double kGraspHoldForceN = 2.0;

// Which assisted-grasp joint a substep may make (sim.md, "Grasping"; Env maps GraspMode to it).
enum class GraspRule {
  kNone,       // friction mode: contacts only, never a joint
  kReference,  // the reference's: both jaws touched while closing, then a 5 mm friction lift
               // binds the needle at its current relative pose, wherever the jaws hold it
  kCentred,    // stricter: binds only with the needle point in the grip and the wire square to
               // the jaws; a friction lift anywhere else is made to slip
  kRechecked,  // the reference's binding, and every substep runs the full solver (no shortcut):
               // the jaws of a bound needle are simulated, their contacts with it collided
               // afresh, and the joint released as soon as no jaw touches the needle (or the jaw
               // opens, or the load passes the bound).
};

// The lowest tip height (m, task frame) at which no part of either jaw, at any opening the jaws
// can take, lies below the pad's top face, for a tool-down tip frame. The jaws have no contact
// with the pad (the arm is kinematic and would override it), so the pad's reaction on the jaws
// is this floor on the tip, which Env applies with the workspace clip. It is a few hundredths of
// a millimetre: over-closed jaws (-20 deg) swing their outer tip corners slightly past the tip.
double TipPadFloorM();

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

class World {
 public:
  World();
  ~World();
  World(const World&) = delete;
  World& operator=(const World&) = delete;

  // Moves the wrist so the tip frame is `tip`, with the jaws at total opening jaw_rad, at rest;
  // removes any grasp joint.
  void PlaceArm(const Eigen::Isometry3d& tip, double jaw_rad);
  // Puts the needle at rest with its arc centre at (x, y), rotated by yaw about z, then tilted by
  // tilt_rad about its x axis, its wire's centre line lifted by height_m above lying flat on the
  // pad (0, 0: flat on the pad).
  void PlaceNeedle(double x_m, double y_m, double yaw_rad, double height_m = 0.0,
                   double tilt_rad = 0.0);
  // Records the needle point's current height as its resting height (for the assisted grasp).
  void MarkNeedleRest();

  // Jaw command: true drives the jaws shut with a bounded torque, false opens them to 40 deg.
  // Opening the jaws also disarms the assisted grasp and ends a slipping one (kCentred).
  void SetJawClosing(bool closing) {
    jaw_closing_ = closing;
    if (!closing) grasp_slipping_ = grasp_armed_ = false;
  }
  // Advances one substep while the tip moves from `from` to `to`; `rule` says which grasp joint
  // may bind the needle. Returns false if the state became non-finite.
  bool Substep(const Eigen::Isometry3d& from, const Eigen::Isometry3d& to, GraspRule rule);
  // The reference's grasp (GraspRule::kReference) is judged once per env step, as in SurRoL's
  // PsmEnv: BeginGraspStep as the step's jaw command is set (both jaws on the needle with the
  // jaw closing activate the grasp), EndGraspStep after the step's substeps (an activated grasp
  // binds once the needle point has risen kGraspRiseM). Other rules ignore both.
  void BeginGraspStep(GraspRule rule);
  void EndGraspStep(GraspRule rule);

  // Sets the needle's velocity to NaN (for tests of the error path).
  void CorruptNeedle() { dBodySetLinearVel(needle_, NAN, NAN, NAN); }

  // The needle point (midpoint of the arc), world frame.
  Eigen::Vector3d NeedlePoint() const;
  // Needle orientation (body frame = needle frame: arc in its x-y plane, point on +y).
  Eigen::Quaterniond NeedleOrientation() const;
  // Arc centre of the needle, world frame.
  Eigen::Vector3d NeedleCentre() const;
  // Lowest point of the needle's surface (m).
  double NeedleMinZ() const;
  // Total jaw opening (rad): the sum of both jaws' angles from the tool axis.
  double JawAngle() const;
  // Contact state after the last substep.
  bool jaw_touching(int jaw) const { return touching_[jaw]; }
  bool grasp_joint_active() const { return grasp_joint_ != nullptr; }
  bool needle_awake() const { return dBodyIsEnabled(needle_) != 0; }
  int last_contact_count() const { return contact_count_; }
  // Grasp joints made since the last PlaceArm.
  int grasp_binds() const { return grasp_events_.binds; }
  // What the grasp joint did since the last PlaceArm (binds, releases by cause, contacts while
  // bound; see GraspEvents in env.h).
  const GraspEvents& grasp_events() const { return grasp_events_; }

  // For tests: how many substeps of each kind ran (see Substep), and a switch that sends every
  // substep through the full solver (the reference the shortcuts must reproduce).
  struct SubstepCounts {
    int64_t free = 0, dynamic = 0, carry = 0, held = 0;
  };
  const SubstepCounts& substep_counts() const { return counts_; }
  void set_shortcuts_for_testing(bool enabled) { shortcuts_ = enabled; }

 private:
  // The pad and the table as raised planes, and the pad's edge box (world_contacts.cc).
  void BuildSupports();
  void BuildNeedle();
  void BuildJaws();
  void PoseJaws(const Eigen::Isometry3d& tip, double jaw_rad);
  // The three kinds of substep (world.cc, world_fast.cc).
  // `collided`: this substep's contacts were already made (by JawsTouchSleepingNeedle).
  void DynamicSubstep(const Eigen::Isometry3d& from, const Eigen::Isometry3d& to, GraspRule rule,
                      bool collided);
  void FreeSubstep(const Eigen::Isometry3d& from, const Eigen::Isometry3d& to);
  void CarrySubstep(const Eigen::Isometry3d& from, const Eigen::Isometry3d& to);
  void HeldSubstep(const Eigen::Isometry3d& from, const Eigen::Isometry3d& to);
  // Moves wrist and jaws to `to` with opening `jaw_rad`, velocities matching the motion.
  void MoveArmKinematically(const Eigen::Isometry3d& to, double jaw_rad);
  // True if a jaw might touch the needle within the next substep (bounding boxes, with margin).
  bool JawsNearNeedle() const;
  // For a sleeping needle: makes this substep's contacts and says whether a jaw touches it.
  bool JawsTouchSleepingNeedle();
  // Creates this substep's contacts (world_contacts.cc): needle-pad, and needle-jaw unless
  // with_jaws is false (then the jaw contact flags keep their values).
  void Collide(bool with_jaws);
  void MoveWrist(const Eigen::Isometry3d& from, const Eigen::Isometry3d& to);
  void StepSolver();
  void AddPadContacts();
  void DriveJaws();
  // Assisted grasp, every full-solver substep (world_grasp.cc): releases a joint whose jaw opened
  // or lost all contact; under kCentred, binds or makes slip a needle lifted kGraspRiseM.
  void UpdateGraspJoint(GraspRule rule);
  bool NeedleRisen() const;  // the needle point kGraspRiseM above its resting height
  static bool ReferenceBinding(GraspRule rule);  // kReference or kRechecked
  void BindNeedle();
  // Removes the grasp joint, if any, counting why in grasp_events_.
  enum class Release { kReset, kOpened, kContactLost, kOverload };
  void ReleaseNeedle(Release why);
  bool GripsNeedlePoint() const;
  double DistanceToGrip(const Eigen::Vector3d& point) const;
  void UpdateSleep();
  void ClampNeedleSpeed();
  // Collides one needle capsule with the pad or a jaw into `out` (at most kMaxContactsPerPair).
  int CollidePair(dGeomID needle_geom, dGeomID other, dContact* out) const;
  dJointID AddContact(dContact& contact);

  // Each world steps on its own (self-threaded) threading implementation: ODE's default one is
  // a single shared object, and two worlds stepping on it in two threads at once abort.
  // Declared before world_ so that it outlives it.
  std::unique_ptr<dxThreadingImplementation, OdeThreadingDeleter> threading_;
  std::unique_ptr<dxWorld, OdeWorldDeleter> world_;
  std::unique_ptr<dxSpace, OdeSpaceDeleter> space_;         // owns the pad and the jaws
  std::unique_ptr<dxSpace, OdeSpaceDeleter> needle_space_;  // the needle's capsules
  std::unique_ptr<dxJointGroup, OdeJointGroupDeleter> contacts_;

  dGeomID pad_ = nullptr;
  dGeomID table_ = nullptr;
  dGeomID pad_edge_ = nullptr;  // the pad as a box, for capsules across its outline
  dBodyID needle_ = nullptr;
  Eigen::Vector3d needle_com_;  // centre of mass in the needle frame (arc centre at origin)
  std::array<Eigen::Vector3d, kNeedleSegments + 1> needle_nodes_;
  std::array<dGeomID, kNeedleSegments> needle_geoms_{};  // capsule ends, needle frame
  dBodyID wrist_ = nullptr;                              // kinematic, at the hinge
  std::array<dBodyID, 2> jaw_{};
  std::array<dGeomID, 2> jaw_geom_{};
  std::array<dJointID, 2> hinge_{};
  dJointID grasp_joint_ = nullptr;
  dJointFeedback grasp_feedback_{};
  // Forces of this substep's jaw contacts on the needle (2 jaws x capsules x contacts per pair).
  std::array<dJointFeedback, 2 * kNeedleSegments * 2> jaw_feedback_{};
  int jaw_feedback_count_ = 0;
  Eigen::Isometry3d grasp_relative_ = Eigen::Isometry3d::Identity();  // needle in wrist frame

  bool jaw_closing_ = false;
  bool jaws_enabled_ = true;  // false while held: the jaws are posed, not simulated
  // The reference's activation: both jaws have touched the needle since the jaw began closing
  // (cleared when it opens or a joint is released), so a later 5 mm rise binds it.
  bool grasp_armed_ = false;
  // kCentred only: a grasp judged off the needle point. The jaw contacts are frictionless until
  // the jaws open, so the needle slides out.
  bool grasp_slipping_ = false;
  GraspEvents grasp_events_;
  bool shortcuts_ = true;
  SubstepCounts counts_;
  std::array<bool, 2> touching_{};
  int contact_count_ = 0;
  int still_substeps_ = 0;
  // 2 per capsule each with the pad, the table and the pad's edge.
  static constexpr int kPadBufferSize = 6 * kNeedleSegments;
  std::array<dContact, kPadBufferSize> pad_buffer_{};  // support candidates of one substep
  int pad_count_ = 0;
  double rest_point_z_ = 0.0;
};

}  // namespace needlerl::sim

#endif  // NEEDLERL_SIM_WORLD_H_
