// The assisted grasp of World (sim.md, "Grasping"): the joint that binds the needle to the jaw
// frame, under the reference's rule (GraspRule::kReference and kRechecked, judged once per env step
// as SurRoL's PsmEnv does) or the centred one (GraspRule::kCentred, judged every substep), and its
// release.
// The hold-force bound is applied where the joint's load is known: StepSolver (world.cc) and
// CarrySubstep (world_fast.cc).
#include <algorithm>
#include <cmath>

#include "sim/kinematics.h"
#include "sim/world.h"

namespace needlerl::sim {
namespace {

// The centred assisted grasp (GraspRule::kCentred) binds only when the needle point is inside
// the grip: within this distance of the jaws' centre line (half the jaw width plus the wire
// radius), so a grasp away from the needle point must hold by friction alone ...
constexpr double kGraspPointReachM = kJawWidth / 2 + kWireRadius;
// ... and only with the jaws closing across the wire: its tangent at the needle point within this
// angle of the jaw hinge axis (the jaws' faces square to the wire).
constexpr double kGraspAxisToleranceRad = 15.0 * kDeg;

}  // namespace

double World::DistanceToGrip(const Eigen::Vector3d& p) const {
  // The grip's centre line runs from the hinge to the jaw tip along the tool axis.
  const Eigen::Vector3d hinge = Vec(dBodyGetPosition(wrist_));
  const Eigen::Vector3d axis = FromOde(dBodyGetRotation(wrist_)).col(2);
  const double s = std::clamp((p - hinge).dot(axis), 0.0, kJawLength);
  return (p - (hinge + s * axis)).norm();
}

bool World::GripsNeedlePoint() const {
  // The needle point lies between the jaws, and the wire runs along the hinge axis there.
  const Eigen::Vector3d tangent = FromOde(dBodyGetRotation(needle_)).col(0);
  const Eigen::Vector3d hinge_axis = FromOde(dBodyGetRotation(wrist_)).col(0);
  return DistanceToGrip(NeedlePoint()) <= kGraspPointReachM &&
         std::abs(tangent.dot(hinge_axis)) >= std::cos(kGraspAxisToleranceRad);
}

bool World::ReferenceBinding(GraspRule rule) {
  return rule == GraspRule::kReference || rule == GraspRule::kRechecked;
}

bool World::NeedleRisen() const { return NeedlePoint().z() - rest_point_z_ >= kGraspRiseM; }

void World::BeginGraspStep(GraspRule rule) {
  // SurRoL's PsmEnv._activate, called as a closing jaw command is set: the grasp is activated
  // when both jaws touch the needle, and stays so until the jaw opens or the joint is released.
  if (ReferenceBinding(rule) && jaw_closing_ && touching_[0] && touching_[1]) {
    grasp_armed_ = true;
  }
}

void World::EndGraspStep(GraspRule rule) {
  // SurRoL's PsmEnv._step_callback, after the step's simulation: an activated grasp binds once
  // the friction lift has raised the needle point kGraspRiseM, at the current relative pose,
  // wherever the jaws hold it; a bound needle that no jaw touches any more is released. (The
  // reference binds without looking at the contacts, and would drop such a joint at its next
  // check; here a jaw must touch the needle for it to bind.) Under kReference the contacts of a
  // bound needle are those of the last full-solver substep; under kRechecked, of this one.
  if (!ReferenceBinding(rule)) return;
  const bool touching = touching_[0] || touching_[1];
  if (grasp_joint_ != nullptr) {
    if (!touching) ReleaseNeedle(Release::kContactLost);
    return;
  }
  if (grasp_armed_ && jaw_closing_ && touching && NeedleRisen()) BindNeedle();
}

void World::UpdateGraspJoint(GraspRule rule) {
  // Every substep with the full solver: a joint is released when the jaw opens or neither jaw
  // touches the needle any more (SurRoL's PsmEnv._step_callback keeps it while any contact
  // remains on either jaw link).
  const bool touching = touching_[0] || touching_[1];
  if (grasp_joint_ != nullptr) {
    ++grasp_events_.bound_substeps;
    if (touching_[0] != touching_[1]) ++grasp_events_.one_jaw_substeps;
    if (!jaw_closing_) {
      ReleaseNeedle(Release::kOpened);
    } else if (!touching) {
      ReleaseNeedle(Release::kContactLost);
    }
    return;
  }
  // kCentred: once the friction lift has raised the needle point, the grasp is judged. Closed
  // on the needle point across the wire, with both jaws on it, it is bound; elsewhere it slips.
  if (rule != GraspRule::kCentred || !jaw_closing_ || grasp_slipping_ || !touching) return;
  if (!NeedleRisen()) return;
  if (!GripsNeedlePoint()) {
    grasp_slipping_ = true;
    return;
  }
  if (touching_[0] && touching_[1]) BindNeedle();
}

void World::BindNeedle() {
  // A fixed joint at the needle's current pose relative to the jaw frame (the wrist).
  grasp_joint_ = dJointCreateFixed(world_.get(), nullptr);
  dJointAttach(grasp_joint_, needle_, wrist_);
  dJointSetFixed(grasp_joint_);
  dJointSetFeedback(grasp_joint_, &grasp_feedback_);
  grasp_relative_ = BodyPose(wrist_).inverse() * BodyPose(needle_);
  ++grasp_events_.binds;
}

void World::ReleaseNeedle(Release why) {
  // As the reference's release: the activation ends with the joint.
  grasp_armed_ = false;
  if (grasp_joint_ == nullptr) return;
  dJointDestroy(grasp_joint_);
  grasp_joint_ = nullptr;
  if (why == Release::kOpened) ++grasp_events_.released_opened;
  if (why == Release::kContactLost) ++grasp_events_.released_contact_lost;
  if (why == Release::kOverload) ++grasp_events_.released_overload;
}

}  // namespace needlerl::sim
