// The grasp modes of NeedlePickAndPlace by the names specs use (sim.md, "Grasping"), and what a
// grasp did in an episode. The same names are used inside: World's grasp (sim/grasp.h) keeps the
// mode it was made with and follows its rule; nothing maps it to another vocabulary.
//
// Thread safety: values, constant tables and pure functions.
#ifndef NEEDLERL_SIM_GRASP_MODE_H_
#define NEEDLERL_SIM_GRASP_MODE_H_

#include <cstdint>
#include <span>
#include <string_view>

#include "base/status.h"

namespace needlerl::sim {

// kAssisted: the reference's assisted grasp: both jaws touched while closing, then a 5 mm
// friction lift binds the needle at its current relative pose, wherever the jaws hold it.
// kFriction: contacts only, never a joint.
// kAssistedCentred: an assisted grasp that binds only jaws closed on the needle point square to
// the wire (within 1.6 mm and 15 deg) and makes any other lift slip, kept for comparison.
// kAssistedRechecked: the reference's binding with every substep under the full solver (no
// shortcut), so a bound needle's jaws are simulated and their contacts re-collided, and it is
// released as soon as no jaw touches it (kAssisted poses the jaws of a bound needle and never
// recomputes their contacts, so it never loses one by contact). About half as fast.
enum class GraspMode { kAssisted, kFriction, kAssistedCentred, kAssistedRechecked };

// "assisted", "friction", "assisted_centred", "assisted_rechecked", in GraspMode's order.
std::span<const std::string_view> GraspModeNames();
// The name of `mode`.
std::string_view GraspModeName(GraspMode mode);
// The mode named `name`, or an invalid_argument error (field "grasp") that lists the names.
Result<GraspMode> ParseGraspMode(std::string_view name);

// What the assisted grasp's joint did in an episode (all zero in friction mode). Releases by
// cause: the jaw opened, no jaw touched the needle any more, or the grasp's load passed the
// 2 N hold bound. bound_substeps counts the substeps the full solver ran with the needle bound
// (a shortcut's are not counted), one_jaw_substeps those of them in which exactly one jaw
// touched it.
struct GraspEvents {
  int binds = 0;
  int released_opened = 0;
  int released_contact_lost = 0;
  int released_overload = 0;
  int64_t bound_substeps = 0;
  int64_t one_jaw_substeps = 0;
};

}  // namespace needlerl::sim

#endif  // NEEDLERL_SIM_GRASP_MODE_H_
