// The ODE world of the needle scene (internal to the sim library): the tray pad, the suture
// needle, the PSM's wrist as a kinematic body carrying two jaws on motorised hinges, and the
// grasp. World knows nothing of tasks or actions; Env drives it.
//
// As MuJoCo splits mjModel from mjData, a World is its scene as built (WorldModel, world_model.h:
// geometry, materials, ODE's handles; fixed) and what changes as it steps: the bodies' poses and
// velocities (held by ODE), World::State (the jaw command, contacts, sleep), and the grasp (Grasp,
// grasp.h, made with the mode the World keeps for its life).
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

#include "sim/grasp.h"
#include "sim/world_model.h"

namespace needlerl::sim {

// The lowest tip height (m, task frame) at which no part of either jaw, at any opening the jaws
// can take, lies below the pad's top face, for a tool-down tip frame. The jaws have no contact
// with the pad (the arm is kinematic and would override it), so the pad's reaction on the jaws
// is this floor on the tip, which Env applies with the workspace clip. It is a few hundredths of
// a millimetre: over-closed jaws (-20 deg) swing their outer tip corners slightly past the tip.
double TipPadFloorM();

class World {
 public:
  // A world whose grasp follows `mode` for its whole life.
  explicit World(GraspMode mode);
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
  // Opening the jaws also disarms the grasp (Grasp::OnJawsOpened).
  void SetJawClosing(bool closing);
  // Advances one substep while the tip moves from `from` to `to`. Returns false if the state
  // became non-finite.
  bool Substep(const Eigen::Isometry3d& from, const Eigen::Isometry3d& to);
  // Around each env step's substeps: the reference's grasp is judged once per env step
  // (Grasp::BeginStep, Grasp::EndStep).
  void BeginGraspStep();
  void EndGraspStep();

  // Sets the needle's velocity to NaN (for tests of the error path).
  void CorruptNeedle() { dBodySetLinearVel(model_.needle, NAN, NAN, NAN); }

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
  bool jaw_touching(int jaw) const { return state_.touching[jaw]; }
  bool grasp_joint_active() const { return grasp_.bound(); }
  bool needle_awake() const { return dBodyIsEnabled(model_.needle) != 0; }
  int last_contact_count() const { return state_.contact_count; }
  // Grasp joints made since the last PlaceArm.
  int grasp_binds() const { return grasp_.events().binds; }
  // What the grasp joint did since the last PlaceArm (binds, releases by cause, contacts while
  // bound; see GraspEvents in grasp_mode.h).
  const GraspEvents& grasp_events() const { return grasp_.events(); }

  // For tests: how many substeps of each kind ran (see Substep), and a switch that sends every
  // substep through the full solver (the reference the shortcuts must reproduce).
  struct SubstepCounts {
    int64_t free = 0, dynamic = 0, carry = 0, held = 0;
  };
  const SubstepCounts& substep_counts() const { return counts_; }
  void set_shortcuts_for_testing(bool enabled) { shortcuts_ = enabled; }

 private:
  // The three kinds of substep (world.cc, world_fast.cc).
  // `collided`: this substep's contacts were already made (by JawsTouchSleepingNeedle).
  void DynamicSubstep(const Eigen::Isometry3d& from, const Eigen::Isometry3d& to, bool collided);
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
  // The jaw command and contacts, as the grasp is told them.
  JawContacts Jaws() const { return {state_.jaw_closing, state_.touching}; }
  void UpdateSleep();
  void ClampNeedleSpeed();
  // Collides one needle capsule with the pad or a jaw into `out` (at most kMaxContactsPerPair).
  int CollidePair(dGeomID needle_geom, dGeomID other, dContact* out) const;
  dJointID AddContact(dContact& contact);

  // The scene as built (world_model.h), then the grasp of its needle (grasp.h): the grasp's
  // handles come from the model, so it is declared after it.
  const WorldModel model_;
  Grasp grasp_;

  // What changes as the world steps, besides the bodies' poses and velocities (which ODE holds):
  // the jaw command, the jaws' mode of simulation, the last substep's contacts and the needle's
  // stillness. PlaceArm and PlaceNeedle start an episode's.
  struct State {
    bool jaw_closing = false;
    bool jaws_enabled = true;  // false while held: the jaws are posed, not simulated
    std::array<bool, 2> touching{};
    int contact_count = 0;
    int still_substeps = 0;  // substeps the free needle has been still, towards its sleep
  };
  State state_;

  // Work space of one substep: the pad contacts' candidates (2 per capsule each with the pad,
  // the table and the pad's edge) and the feedback of the jaw contacts (2 jaws x capsules x
  // contacts per pair; their forces on the needle, for the hold-force bound).
  static constexpr int kPadBufferSize = 6 * kNeedleSegments;
  std::array<dContact, kPadBufferSize> pad_buffer_{};
  int pad_count_ = 0;
  std::array<dJointFeedback, 2 * kNeedleSegments * 2> jaw_feedback_{};
  int jaw_feedback_count_ = 0;

  // For tests: the shortcuts switch and the substeps of each kind since construction.
  bool shortcuts_ = true;
  SubstepCounts counts_;
};

}  // namespace needlerl::sim

#endif  // NEEDLERL_SIM_WORLD_H_
