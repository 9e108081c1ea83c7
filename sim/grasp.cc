// The grasp of the needle (grasp.h; sim.md, "Grasping"): the mode names, the reference's binding
// judged once per env step as SurRoL's PsmEnv does, the centred one judged every substep, the
// release, and the hold-force bound.
#include "sim/grasp.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "sim/kinematics.h"
#include "sim/world_model.h"

namespace needlerl::sim {
namespace {

// The centred assisted grasp (kAssistedCentred) binds only when the needle point is inside the
// grip: within this distance of the jaws' centre line (half the jaw width plus the wire radius),
// so a grasp away from the needle point must hold by friction alone ...
constexpr double kGraspPointReachM = kJawWidth / 2 + kWireRadius;
// ... and only with the jaws closing across the wire: its tangent at the needle point within this
// angle of the jaw hinge axis (the jaws' faces square to the wire).
constexpr double kGraspAxisToleranceRad = 15.0 * kDeg;

}  // namespace

std::span<const std::string_view> GraspModeNames() {
  // In GraspMode's order.
  static constexpr std::string_view kNames[] = {"assisted", "friction", "assisted_centred",
                                                "assisted_rechecked"};
  return kNames;
}

std::string_view GraspModeName(GraspMode mode) { return GraspModeNames()[static_cast<int>(mode)]; }

Result<GraspMode> ParseGraspMode(std::string_view name) {
  const std::span<const std::string_view> names = GraspModeNames();
  std::string expected;
  for (size_t i = 0; i < names.size(); ++i) {
    if (name == names[i]) return static_cast<GraspMode>(i);
    expected += (i == 0 ? "\"" : ", \"") + std::string(names[i]) + "\"";
  }
  return Status(ErrorCode::kInvalidArgument,
                "must be one of " + expected + ", got \"" + std::string(name) + "\"", "grasp");
}

Grasp::Grasp(GraspMode mode, dWorldID world, dBodyID needle, dBodyID wrist)
    : mode_(mode), world_(world), needle_(needle), wrist_(wrist) {}

double Grasp::JawFriction() const { return slipping_ ? 0.0 : kNeedleFriction; }

void Grasp::Reset() {
  ReleaseNeedle(Release::kReset);
  slipping_ = false;
  events_ = {};
}

void Grasp::OnJawsOpened() { slipping_ = armed_ = false; }

bool Grasp::ReferenceBinding() const {
  return mode_ == GraspMode::kAssisted || mode_ == GraspMode::kAssistedRechecked;
}

bool Grasp::Risen(const Eigen::Vector3d& needle_point) const {
  return needle_point.z() - rest_point_z_ >= kGraspRiseM;
}

double Grasp::DistanceToGrip(const Eigen::Vector3d& p) const {
  // The grip's centre line runs from the hinge to the jaw tip along the tool axis.
  const Eigen::Vector3d hinge = Vec(dBodyGetPosition(wrist_));
  const Eigen::Vector3d axis = FromOde(dBodyGetRotation(wrist_)).col(2);
  const double s = std::clamp((p - hinge).dot(axis), 0.0, kJawLength);
  return (p - (hinge + s * axis)).norm();
}

bool Grasp::GripsNeedlePoint(const Eigen::Vector3d& needle_point) const {
  // The needle point lies between the jaws, and the wire runs along the hinge axis there.
  const Eigen::Vector3d tangent = FromOde(dBodyGetRotation(needle_)).col(0);
  const Eigen::Vector3d hinge_axis = FromOde(dBodyGetRotation(wrist_)).col(0);
  return DistanceToGrip(needle_point) <= kGraspPointReachM &&
         std::abs(tangent.dot(hinge_axis)) >= std::cos(kGraspAxisToleranceRad);
}

void Grasp::BeginStep(const JawContacts& jaws) {
  // SurRoL's PsmEnv._activate, called as a closing jaw command is set: the grasp is activated
  // when both jaws touch the needle, and stays so until the jaw opens or the joint is released.
  if (ReferenceBinding() && jaws.closing && jaws.touching[0] && jaws.touching[1]) armed_ = true;
}

void Grasp::EndStep(const JawContacts& jaws, const Eigen::Vector3d& needle_point) {
  // SurRoL's PsmEnv._step_callback, after the step's simulation: an activated grasp binds once
  // the friction lift has raised the needle point kGraspRiseM, at the current relative pose,
  // wherever the jaws hold it; a bound needle that no jaw touches any more is released. (The
  // reference binds without looking at the contacts, and would drop such a joint at its next
  // check; here a jaw must touch the needle for it to bind.) Under kAssisted the contacts of a
  // bound needle are those of the last full-solver substep; under kAssistedRechecked, of this one.
  if (!ReferenceBinding()) return;
  const bool touching = jaws.touching[0] || jaws.touching[1];
  if (joint_ != nullptr) {
    if (!touching) ReleaseNeedle(Release::kContactLost);
    return;
  }
  if (armed_ && jaws.closing && touching && Risen(needle_point)) Bind();
}

void Grasp::OnSolverSubstep(const JawContacts& jaws, const Eigen::Vector3d& needle_point) {
  // A joint is released when the jaw opens or neither jaw touches the needle any more (SurRoL's
  // PsmEnv._step_callback keeps it while any contact remains on either jaw link).
  const bool touching = jaws.touching[0] || jaws.touching[1];
  if (joint_ != nullptr) {
    ++events_.bound_substeps;
    if (jaws.touching[0] != jaws.touching[1]) ++events_.one_jaw_substeps;
    if (!jaws.closing) {
      ReleaseNeedle(Release::kOpened);
    } else if (!touching) {
      ReleaseNeedle(Release::kContactLost);
    }
    return;
  }
  // kAssistedCentred: once the friction lift has raised the needle point, the grasp is judged.
  // Closed on the needle point across the wire, with both jaws on it, it is bound; elsewhere it
  // slips.
  if (mode_ != GraspMode::kAssistedCentred || !jaws.closing || slipping_ || !touching) return;
  if (!Risen(needle_point)) return;
  if (!GripsNeedlePoint(needle_point)) {
    slipping_ = true;
    return;
  }
  if (jaws.touching[0] && jaws.touching[1]) Bind();
}

bool Grasp::LimitLoad(const Eigen::Vector3d& load) {
  if (joint_ == nullptr || !(load.norm() > kGraspHoldForceN)) return false;
  ReleaseNeedle(Release::kOverload);
  return true;
}

bool Grasp::LimitSolverLoad(std::span<const dJointFeedback> jaw_forces) {
  if (joint_ == nullptr) return false;
  Eigen::Vector3d hold = Vec(feedback_.f1);
  for (const dJointFeedback& f : jaw_forces) hold += Vec(f.f1);
  return LimitLoad(hold);
}

void Grasp::Bind() {
  // A fixed joint at the needle's current pose relative to the jaw frame (the wrist).
  joint_ = dJointCreateFixed(world_, nullptr);
  dJointAttach(joint_, needle_, wrist_);
  dJointSetFixed(joint_);
  dJointSetFeedback(joint_, &feedback_);
  relative_ = BodyPose(wrist_).inverse() * BodyPose(needle_);
  ++events_.binds;
}

void Grasp::ReleaseNeedle(Release why) {
  // As the reference's release: the activation ends with the joint.
  armed_ = false;
  if (joint_ == nullptr) return;
  dJointDestroy(joint_);
  joint_ = nullptr;
  if (why == Release::kOpened) ++events_.released_opened;
  if (why == Release::kContactLost) ++events_.released_contact_lost;
  if (why == Release::kOverload) ++events_.released_overload;
}

}  // namespace needlerl::sim
