// The world's shortcuts (world_fast.cc) against the full solver on the same episodes: the
// scripted planner's, and the planner's shaken once the needle is up (Gaussian noise on the
// motion commands), which tests a held grasp. Outcome: success, steps, and the lift, hold and
// slip of the learner's evaluation (needle point 1 cm above its rest; see learner/stage2.h).
//
// The solver is itself chaotic where a friction lift is marginal: a 1e-6 change of the commands
// flips a few of 100 friction episodes (9 when measured). So friction mode's free-motion
// shortcut, which moves the jaws by their velocity law instead of solving for them (a difference
// of rounding), is held to agreement on most episodes, not all; assisted_rechecked takes no
// shortcut and is checked bit for bit.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "sim/env.h"
#include "sim/rng.h"
#include "tests/sim/lift.h"

namespace needlerl::sim {
namespace {

// Agreeing episodes' needle points stay this close to the solver's at every step: a needle bound
// to the jaw frame, and one held by friction, which has play in the grip (the friction solver
// against itself with 1e-6 added to the commands: 3.7e-4 m).
constexpr double kBoundToleranceM = 1e-4;
constexpr double kFrictionToleranceM = 1e-3;

struct Outcome {
  bool success = false, lifted = false, held = false, slipped = false;
  int steps = 0;
  GraspEvents events;
  std::vector<Observation> observations;  // after the reset and each step

  bool SameAs(const Outcome& o) const {
    return success == o.success && lifted == o.lifted && held == o.held && slipped == o.slipped &&
           steps == o.steps;
  }
};

// One planner episode; `shake` is the noise's σ (in action units) on a[0..3] at every step with
// the needle point 5 mm above its rest; `perturb` is added to every unsaturated command.
Outcome RunEpisode(GraspMode mode, uint64_t seed, bool shortcuts, double shake = 0.0,
                   double perturb = 0.0) {
  TaskConfig config = DefaultTaskConfig(TaskKind::kNeedlePickAndPlace);
  config.grasp = mode;
  Env env(config);
  env.SetShortcutsForTesting(shortcuts);
  Planner planner(config);
  Rng rng(seed + 77);
  Observation o = env.Reset(seed);
  planner.Reset();
  const double rest_z = o.obs[9];
  Outcome out;
  out.observations.push_back(o);
  for (int t = 0; t < config.max_steps; ++t) {
    Action a = planner.Act(o);
    for (int i = 0; i < 4; ++i) {
      if (o.obs[9] - rest_z > 0.005) a[i] += shake * rng.Normal();
      if (std::abs(a[i]) < 0.49) a[i] += perturb;
    }
    const StepResult r = env.Step(a);
    EXPECT_TRUE(r.status.ok()) << r.status.ToString();
    o = r.observation;
    out.observations.push_back(o);
    ++out.steps;
    const bool up = o.obs[9] - rest_z >= kLiftM;
    out.slipped = out.slipped || (out.lifted && !up);
    out.lifted = out.lifted || up;
    out.held = up;
    out.success = r.success;
    if (r.terminated || r.truncated) break;
  }
  out.events = env.grasp_events();
  return out;
}

// The largest distance between two episodes' needle points at the same step.
double MaxPointDistance(const Outcome& a, const Outcome& b) {
  double d = 0.0;
  const size_t n = std::min(a.observations.size(), b.observations.size());
  for (size_t t = 0; t < n; ++t) {
    for (int i = 7; i < 10; ++i) {
      d = std::max(d, std::abs(a.observations[t].obs[i] - b.observations[t].obs[i]));
    }
  }
  return d;
}

TEST(Shortcuts, AssistedRecheckedIsTheFullSolverBitForBit) {
  // Shaken holds: the bound needle's jaws bounce, lose it, re-bind it; every observation of the
  // mode equals the full solver's.
  for (uint64_t seed = 0; seed < 12; ++seed) {
    SCOPED_TRACE(testing::Message() << "seed " << seed);
    const Outcome a = RunEpisode(GraspMode::kAssistedRechecked, seed, true, 0.3);
    const Outcome b = RunEpisode(GraspMode::kAssistedRechecked, seed, false, 0.3);
    ASSERT_EQ(a.observations.size(), b.observations.size());
    for (size_t t = 0; t < a.observations.size(); ++t) {
      ASSERT_EQ(a.observations[t].obs, b.observations[t].obs) << "step " << t;
    }
  }
}

struct Agreement {
  int same = 0, episodes = 0;
  int lifted[2] = {0, 0}, held[2] = {0, 0}, slipped[2] = {0, 0}, success[2] = {0, 0};
  double worst_m = 0.0;  // over the episodes with the same outcome
};

Agreement Compare(GraspMode mode, int episodes, double shortcut_perturb) {
  Agreement g;
  for (int seed = 0; seed < episodes; ++seed) {
    const Outcome fast = shortcut_perturb == 0.0
                             ? RunEpisode(mode, seed, true)
                             : RunEpisode(mode, seed, false, 0.0, shortcut_perturb);
    const Outcome full = RunEpisode(mode, seed, false);
    ++g.episodes;
    int k = 0;
    for (const Outcome* o : {&fast, &full}) {
      g.lifted[k] += o->lifted;
      g.held[k] += o->held;
      g.slipped[k] += o->slipped;
      g.success[k] += o->success;
      ++k;
    }
    if (!fast.SameAs(full)) continue;
    ++g.same;
    g.worst_m = std::max(g.worst_m, MaxPointDistance(fast, full));
  }
  return g;
}

TEST(Shortcuts, AgreeWithTheFullSolverOnPlannerEpisodes) {
  constexpr int kEpisodes = 50;
  for (GraspMode mode : {GraspMode::kAssisted, GraspMode::kAssistedCentred, GraspMode::kFriction}) {
    const std::string name(GraspModeName(mode));
    SCOPED_TRACE(name);
    const Agreement g = Compare(mode, kEpisodes, 0.0);
    std::printf(
        "%-17s same outcome %d of %d, worst needle point %.2e m; success %d/%d, lift %d/%d, "
        "held %d/%d, slip %d/%d (shortcuts/solver)\n",
        name.c_str(), g.same, g.episodes, g.worst_m, g.success[0], g.success[1], g.lifted[0],
        g.lifted[1], g.held[0], g.held[1], g.slipped[0], g.slipped[1]);
    RecordProperty(name + "_same_outcome_of_50", g.same);
    EXPECT_LE(g.worst_m, mode == GraspMode::kFriction ? kFrictionToleranceM : kBoundToleranceM);
    // The rates agree within two episodes of 50.
    EXPECT_LE(std::abs(g.success[0] - g.success[1]), 2);
    EXPECT_LE(std::abs(g.lifted[0] - g.lifted[1]), 2);
    EXPECT_LE(std::abs(g.held[0] - g.held[1]), 2);
    EXPECT_LE(std::abs(g.slipped[0] - g.slipped[1]), 2);
    if (mode == GraspMode::kFriction) {
      EXPECT_GE(g.same, kEpisodes * 9 / 10);
    } else {
      EXPECT_EQ(g.same, kEpisodes);  // a bound needle carried gently: nothing to amplify
    }
  }
}

TEST(Shortcuts, TheFrictionSolverFlipsAsManyEpisodesOnItsOwn) {
  // Context for the friction tolerance above: the solver against itself with 1e-6 added to the
  // commands (2e-8 m of tip motion a step) disagrees about as often as the shortcut does.
  const Agreement g = Compare(GraspMode::kFriction, 50, 1e-6);
  std::printf(
      "friction, solver vs solver + 1e-6: same outcome %d of %d, worst needle point %.2e m\n",
      g.same, g.episodes, g.worst_m);
  RecordProperty("friction_perturbed_same_outcome_of_50", g.same);
  EXPECT_LT(g.same, g.episodes);  // chaotic: some episode flips
}

TEST(Shortcuts, OnlyTheRecheckedGraspLosesAShakenNeedleByContact) {
  // Shaken hard, the bound needle's jaws bounce off it. assisted's shortcuts pose the jaws of a
  // bound needle and keep their last contacts, so it is never released by contact (only by the
  // hold bound); under the full solver (assisted_rechecked) it is, as in the reference.
  constexpr int kEpisodes = 40;
  constexpr double kShake = 0.5;
  GraspEvents assisted, rechecked;
  int one_jaw_episodes = 0;
  for (uint64_t seed = 0; seed < kEpisodes; ++seed) {
    const GraspEvents a = RunEpisode(GraspMode::kAssisted, seed, true, kShake).events;
    const GraspEvents r = RunEpisode(GraspMode::kAssistedRechecked, seed, true, kShake).events;
    assisted.released_contact_lost += a.released_contact_lost;
    assisted.released_overload += a.released_overload;
    rechecked.released_contact_lost += r.released_contact_lost;
    rechecked.released_overload += r.released_overload;
    rechecked.bound_substeps += r.bound_substeps;
    rechecked.one_jaw_substeps += r.one_jaw_substeps;
    one_jaw_episodes += r.one_jaw_substeps > 0;
  }
  std::printf(
      "shaken, of %d: assisted released %d by contact, %d by overload; rechecked %d by "
      "contact, %d by overload; one jaw alone in %lld of %lld bound substeps (%d "
      "episodes)\n",
      kEpisodes, assisted.released_contact_lost, assisted.released_overload,
      rechecked.released_contact_lost, rechecked.released_overload,
      static_cast<long long>(rechecked.one_jaw_substeps),
      static_cast<long long>(rechecked.bound_substeps), one_jaw_episodes);
  RecordProperty("rechecked_contact_releases", rechecked.released_contact_lost);
  RecordProperty("rechecked_one_jaw_episodes", one_jaw_episodes);
  EXPECT_EQ(assisted.released_contact_lost, 0);
  EXPECT_GT(rechecked.released_contact_lost, 0);
  EXPECT_GT(assisted.released_overload + rechecked.released_overload, 0);
}

TEST(ShakenHold, FrictionLosesTheNeedleWhereABoundOneHoldsIt) {
  // The planner's commands shaken once the needle is up (sigma 0.2 of the 0.5 bound): a needle
  // held by friction alone is shaken out of the grip in most episodes, a bound one (assisted,
  // and assisted_rechecked, whose jaws are simulated and may lose it) in few.
  constexpr int kEpisodes = 50;
  constexpr double kShake = 0.2;
  int held[3] = {0, 0, 0}, slipped[3] = {0, 0, 0};
  const GraspMode modes[3] = {GraspMode::kAssisted, GraspMode::kAssistedRechecked,
                              GraspMode::kFriction};
  for (int m = 0; m < 3; ++m) {
    for (uint64_t seed = 0; seed < kEpisodes; ++seed) {
      const Outcome o = RunEpisode(modes[m], seed, true, kShake);
      held[m] += o.held;
      slipped[m] += o.slipped;
    }
    std::printf("shaken (sigma %.1f), %-18s held to the end %d of %d, slipped %d\n", kShake,
                std::string(GraspModeName(modes[m])).c_str(), held[m], kEpisodes, slipped[m]);
  }
  EXPECT_GE(held[0], kEpisodes * 9 / 10);
  EXPECT_GE(held[1], kEpisodes * 9 / 10);
  EXPECT_LE(held[2], kEpisodes * 6 / 10);
  EXPECT_GE(slipped[2], kEpisodes / 2);
}

}  // namespace
}  // namespace needlerl::sim
