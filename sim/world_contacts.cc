// The contacts of World (world.h): the needle's pairs with the pad and the table (planes raised by
// a speculative band, world_model.h), the pad's edge box and the jaws, collided in a fixed order,
// and the few well-spread pad contacts kept of each substep's candidates.
#include <algorithm>
#include <array>
#include <cmath>

#include "sim/world.h"

namespace needlerl::sim {
namespace {

// Contacts.
constexpr int kMaxContactsPerPair = 2;
constexpr int kMaxPadContacts = 5;
constexpr double kContactSoftErp = 0.4;
constexpr double kContactSoftCfm = 1e-6;
// A candidate pad contact is kept when its predicted gap after the substep is below this.
constexpr double kSpeculativeSlackM = 2e-4;
constexpr double kJawContactSoftCfm = 1e-4;

bool AabbOverlap(dGeomID a, dGeomID b) {
  dReal aa[6], bb[6];
  dGeomGetAABB(a, aa);
  dGeomGetAABB(b, bb);
  for (int i = 0; i < 3; ++i) {
    if (aa[2 * i] > bb[2 * i + 1] || bb[2 * i] > aa[2 * i + 1]) return false;
  }
  return true;
}

bool OverPad(const dReal* point) {
  return std::abs(point[0]) <= kPadSizeX / 2 && std::abs(point[1]) <= kPadSizeY / 2;
}

// True if the geom's bounding box reaches across the pad's outline (in x or y) below the top of
// the speculative band.
bool CrossesPadOutline(dGeomID g, double band_m) {
  dReal box[6];
  dGeomGetAABB(g, box);
  if (box[4] > band_m) return false;
  const auto crosses = [](double lo, double hi, double half) {
    return (lo < half && hi > half) || (lo < -half && hi > -half);
  };
  return crosses(box[0], box[1], kPadSizeX / 2) || crosses(box[2], box[3], kPadSizeY / 2);
}

}  // namespace

int World::CollidePair(dGeomID needle_geom, dGeomID other, dContact* out) const {
  const bool plane = other == model_.pad || other == model_.table;
  const bool support = plane || other == model_.pad_edge;
  const double soft_cfm = support ? kContactSoftCfm : kJawContactSoftCfm;
  if (!plane && !AabbOverlap(needle_geom, other)) return 0;
  int n = dCollide(needle_geom, other, kMaxContactsPerPair, &out[0].geom, sizeof(dContact));
  if (plane) {
    // Each plane supports only over its own face: the pad over its footprint, the table off it.
    int kept = 0;
    for (int i = 0; i < n; ++i) {
      if (OverPad(out[i].geom.pos) == (other == model_.pad)) out[kept++].geom = out[i].geom;
    }
    n = kept;
  }
  for (int i = 0; i < n; ++i) {
    dSurfaceParameters& surface = out[i].surface;
    surface.mode = dContactApprox1 | dContactSoftERP | dContactSoftCFM;
    // The jaws' friction is the grasp's to say: none while a failed centred grasp slips.
    surface.mu = support ? kNeedleFriction : grasp_.JawFriction();
    surface.soft_erp = kContactSoftErp;
    surface.soft_cfm = soft_cfm;
    if (!plane) continue;
    // Speculative pad contact: a wire `gap` above the real top face may close the gap in this
    // substep but not pass it, so a fast fall (a pivoting needle's far side moves ~2 mm in one
    // substep) stops at the pad instead of tunnelling into it.
    dContactGeom& g = out[i].geom;
    const double gap = kSpeculativeM - g.depth;
    g.depth = std::max(0.0, -gap);
    if (gap > 0.0) {
      surface.mode |= dContactMotionN;
      surface.motionN = -gap / kSubstepS;
    }
  }
  return n;
}

dJointID World::AddContact(dContact& c) {
  dJointID j = dJointCreateContact(model_.world.get(), model_.contacts.get(), &c);
  dJointAttach(j, dGeomGetBody(c.geom.g1), dGeomGetBody(c.geom.g2));
  ++state_.contact_count;
  return j;
}

void World::AddPadContacts() {
  // Keep a few well-spread support points among the candidates that will touch the pad during
  // this substep (predicted gap, from the gap and the point's vertical speed, at most zero):
  // first the one that would sink deepest, then repeatedly the one farthest from those kept.
  // Fewer rows keep the LCP small; the support polygon stays wide.
  const Eigen::Vector3d v = Vec(dBodyGetLinearVel(model_.needle));
  const Eigen::Vector3d w = Vec(dBodyGetAngularVel(model_.needle));
  const Eigen::Vector3d com = Vec(dBodyGetPosition(model_.needle));
  std::array<double, kPadBufferSize> predicted{};
  std::array<bool, kPadBufferSize> kept{};
  int best = -1;
  for (int i = 0; i < pad_count_; ++i) {
    const dContact& c = pad_buffer_[i];
    const double gap =
        (c.surface.mode & dContactMotionN) ? -c.surface.motionN * kSubstepS : -c.geom.depth;
    const Eigen::Vector3d p = Vec(c.geom.pos);
    predicted[i] = gap + (v + w.cross(p - com)).z() * kSubstepS;
    if (best < 0 || predicted[i] < predicted[best]) best = i;
  }
  if (best >= 0 && predicted[best] > kSpeculativeSlackM) return;  // nothing reaches the pad
  for (int n = 0; n < kMaxPadContacts && best >= 0; ++n) {
    kept[best] = true;
    AddContact(pad_buffer_[best]);
    best = -1;
    double best_d = 0.0;
    for (int i = 0; i < pad_count_; ++i) {
      if (kept[i] || predicted[i] > kSpeculativeSlackM) continue;
      double d = INFINITY;
      for (int k = 0; k < pad_count_; ++k) {
        if (!kept[k]) continue;
        const Eigen::Vector3d a = Vec(pad_buffer_[i].geom.pos), b = Vec(pad_buffer_[k].geom.pos);
        d = std::min(d, (a - b).squaredNorm());
      }
      if (d > best_d + 1e-14) {
        best_d = d;
        best = i;
      }
    }
  }
}

void World::Collide(bool with_jaws) {
  // Pairs are tested in a fixed order (not ODE's space order, which changes as geoms move), so
  // that the contact list, and with it the whole step, is reproducible.
  dJointGroupEmpty(model_.contacts.get());
  state_.contact_count = 0;
  std::array<dContact, kMaxContactsPerPair> found;
  if (with_jaws) state_.touching = {false, false};
  jaw_feedback_count_ = 0;
  for (int i = 0; with_jaws && i < 2; ++i) {
    for (dGeomID g : model_.needle_geoms) {
      const int n = CollidePair(g, model_.jaw_geom[i], found.data());
      // The needle is each contact's first body, so its feedback f1 is the jaw's force on it.
      for (int k = 0; k < n; ++k) {
        dJointSetFeedback(AddContact(found[k]), &jaw_feedback_[jaw_feedback_count_++]);
      }
      state_.touching[i] = state_.touching[i] || n > 0;
    }
  }
  if (state_.touching[0] || state_.touching[1]) {
    dBodyEnable(model_.needle);
    state_.still_substeps = 0;
  }
  // A sleeping needle untouched by the jaws stays where it is; its pad contacts would do nothing.
  if (!needle_awake()) return;
  pad_count_ = 0;
  for (dGeomID support : {model_.pad, model_.table}) {
    for (dGeomID g : model_.needle_geoms) {
      pad_count_ += CollidePair(g, support, &pad_buffer_[pad_count_]);
    }
  }
  for (dGeomID g : model_.needle_geoms) {
    if (CrossesPadOutline(g, kSpeculativeM)) {
      pad_count_ += CollidePair(g, model_.pad_edge, &pad_buffer_[pad_count_]);
    }
  }
  AddPadContacts();
}

}  // namespace needlerl::sim
