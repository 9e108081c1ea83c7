// The grasp of the needle by the jaws (internal to the sim library; sim.md, "Grasping"): the one
// place that holds the grasp's state and applies its mode's rule. Under kAssisted and
// kAssistedRechecked a fixed joint binds the needle to the jaw frame as the reference's PsmEnv
// does, judged once per env step (BeginStep, EndStep); under kAssistedCentred a lift is judged
// every full-solver substep and either binds or slips; under kFriction the grasp never binds, and
// holding the needle is left to the jaw contacts' friction.
//
// Who calls what: World (world.h) owns one Grasp, made with the task's mode, and tells it what the
// jaws do: a jaw command (OnJawsOpened), the contacts of every full-solver substep
// (OnSolverSubstep), and the load on a bound needle (LimitLoad, LimitSolverLoad: the hold-force
// bound, checked on every simulation path). The contacts ask it for the jaws' friction
// (JawFriction: zero while a centred grasp slips; world_contacts.cc).
//
// Thread safety: not thread-safe; it belongs to one World.
#ifndef NEEDLERL_SIM_GRASP_H_
#define NEEDLERL_SIM_GRASP_H_

#include <array>
#include <span>

#include <ode/ode.h>
#include <Eigen/Geometry>

#include "sim/grasp_mode.h"

namespace needlerl::sim {

// Rise of the needle point above its resting height before an assisted grasp binds, and the bound
// on the grasp's holding force (past it the joint breaks).
inline constexpr double kGraspRiseM = 0.005;
inline constexpr double kGraspHoldForceN = 2.0;

// The jaws as the grasp sees them: the jaw command and which jaw touches the needle.
struct JawContacts {
  bool closing = false;
  std::array<bool, 2> touching{};
};

class Grasp {
 public:
  // The grasp of `needle` by the jaw frame `wrist` (bodies of `world`) under `mode`, for the
  // World's life.
  Grasp(GraspMode mode, dWorldID world, dBodyID needle, dBodyID wrist);
  Grasp(const Grasp&) = delete;
  Grasp& operator=(const Grasp&) = delete;

  GraspMode mode() const { return mode_; }
  // False under kAssistedRechecked, whose every substep runs the full solver.
  bool AllowsShortcuts() const { return mode_ != GraspMode::kAssistedRechecked; }
  // True while the joint binds the needle to the wrist.
  bool bound() const { return joint_ != nullptr; }
  // The needle's pose in the wrist frame, as it was bound.
  const Eigen::Isometry3d& relative_pose() const { return relative_; }
  // What the joint did since the last Reset.
  const GraspEvents& events() const { return events_; }
  // Friction coefficient of the jaws' contacts with the needle: zero while a centred grasp judged
  // off the needle point slips (until the jaws open), the needle's otherwise.
  double JawFriction() const;

  // A new episode: no joint, not armed, not slipping, no events.
  void Reset();
  // Records `needle_point_z` (m) as the needle point's resting height, from which a lift is
  // measured.
  void MarkRest(double needle_point_z) { rest_point_z_ = needle_point_z; }
  // The jaws were commanded open: the grasp is disarmed and a slipping one ends.
  void OnJawsOpened();

  // The reference's grasp (kAssisted, kAssistedRechecked) is judged once per env step, as in
  // SurRoL's PsmEnv: BeginStep as the step's jaw command is set (both jaws on the needle with the
  // jaw closing arm the grasp), EndStep after the step's substeps (an armed grasp binds once the
  // needle point has risen kGraspRiseM; a bound needle no jaw touches is released). Other modes
  // ignore both.
  void BeginStep(const JawContacts& jaws);
  void EndStep(const JawContacts& jaws, const Eigen::Vector3d& needle_point);
  // Every full-solver substep, before the solver: releases a joint whose jaw opened or lost all
  // contact (counting the substep as bound); under kAssistedCentred, binds or makes slip a needle
  // lifted kGraspRiseM.
  void OnSolverSubstep(const JawContacts& jaws, const Eigen::Vector3d& needle_point);

  // The hold-force bound: if the grasp is bound and `load` (N, on the needle) passes
  // kGraspHoldForceN, the joint breaks. Returns true if it broke.
  bool LimitLoad(const Eigen::Vector3d& load);
  // The same bound after a solver step: the load is what the joint and the jaws' contacts
  // (`jaw_forces`, their feedback on the needle) exert on the needle, so the jaws' squeeze, which
  // the joint takes up while the jaws are simulated, cancels out.
  bool LimitSolverLoad(std::span<const dJointFeedback> jaw_forces);

 private:
  enum class Release { kReset, kOpened, kContactLost, kOverload };
  // kAssisted or kAssistedRechecked: the reference's binding.
  bool ReferenceBinding() const;
  bool Risen(const Eigen::Vector3d& needle_point) const;
  bool GripsNeedlePoint(const Eigen::Vector3d& needle_point) const;
  double DistanceToGrip(const Eigen::Vector3d& point) const;
  void Bind();
  // Removes the joint, if any, counting why in events_; the grasp is disarmed in any case.
  void ReleaseNeedle(Release why);

  // Fixed at construction.
  const GraspMode mode_;
  dWorldID const world_;
  dBodyID const needle_;
  dBodyID const wrist_;  // the jaw frame, at the hinge

  // The episode's grasp.
  dJointID joint_ = nullptr;
  dJointFeedback feedback_{};
  Eigen::Isometry3d relative_ = Eigen::Isometry3d::Identity();  // needle in wrist frame
  // The reference's activation: both jaws have touched the needle since the jaw began closing
  // (cleared when it opens or a joint is released), so a later 5 mm rise binds it.
  bool armed_ = false;
  // kAssistedCentred only: a grasp judged off the needle point. The jaw contacts are frictionless
  // until the jaws open, so the needle slides out.
  bool slipping_ = false;
  double rest_point_z_ = 0.0;
  GraspEvents events_;
};

}  // namespace needlerl::sim

#endif  // NEEDLERL_SIM_GRASP_H_
