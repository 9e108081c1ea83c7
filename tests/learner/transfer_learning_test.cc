// Learning, stage 2, each test within about a CPU-minute.
//
// 1. At a small budget (20k steps, a 40k-step prior), with each of two seeds against `her`:
//    - ours' training episodes (the prior's preload and its own exploration) lift the needle in
//      a clearly larger share: measured 8.5 % / 13 % of 200 episodes (17.5 % / 15 % on avx2)
//      against her's 0.5 % / 0 % (reference grasp, bf16 products; 46 s of CPU for the prior and
//      all four runs);
//    - its deterministic policy brings the tip closer to the needle point with each seed
//      (closest approach per episode, mean over 20 episodes): measured 0.056 / 0.051 m against
//      0.068 / 0.070 m on the avx512 path, 0.044 / 0.026 m on avx2. How much closer is the
//      draw's, not the learner's: a prior whose last episode ends at its total_steps instead of
//      running past it (issue 28) moved ours' pair from 0.007 / 0.057 m to the one above, and
//      the kernel path moves it as much (0.023 / 0.069 m on avx2 before), so no margin on
//      the mean is asserted (a 3/4 one failed 1 of these 4 draws).
//    The prior reaches to NeedleReach's own 0.8 mm, not the smoke preset's loosened 5 mm.
//
// 2. The stage-2 learner itself learns pick-and-place when its buffer holds grasps. `her_demo`
//    (planner preload) on the smoke preset lifts and places the needle in most evaluation
//    episodes after 60k steps, where `her` with the same seed and budget never lifts it.
//    Measured: her_demo peak success 1.0, lift 1.0; her 0 and 0.
//
// Not a test: ours' deterministic policy lifting the needle in evaluation episodes needs far
// more than a CPU-minute at smoke size (300k steps, its ε decaying below ~0.2 first; at 100k
// steps with ε over 60k it never did under the reference grasp: eval lift 0 at every
// evaluation while its exploring episodes lifted in up to 12 %). That comparison is the study
// learner/studies/smoke_lift_study.json (`needlerl run learner/studies/smoke_lift_study.json
// --out DIR`), and the fast study is learner/studies/fast_study.json.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>

#include "learner/config.h"
#include "learner/needle_task.h"
#include "learner/prior.h"
#include "learner/trainer.h"
#include "tests/learner/job_fixture.h"

namespace needlerl::learner {
namespace {

std::unique_ptr<GoalTask> PickAndPlace(const Config& c) {
  return MakeNeedleTask({.pick_and_place = true,
                         .success_threshold_m = c.success_threshold_m,
                         .max_steps = static_cast<int>(c.max_steps)})
      .value();
}

// Mean over held-out episodes of the closest the tip comes to the needle point, metres.
double MeanClosestApproachM(Trainer& trainer, const Config& c, int episodes) {
  auto task = PickAndPlace(c);
  const TaskSpec& spec = task->spec();
  double sum = 0;
  std::array<float, kMaxActionDim> a{};
  for (int i = 0; i < episodes; ++i) {
    TaskObservation o = task->Reset(0xabc000 + i);
    double closest = 1e9;
    for (int t = 0; t < spec.max_steps; ++t) {
      const std::span<const float> obs = std::span<const float>(o.obs).first(spec.obs_dim);
      trainer.agent().Act(obs, std::span<const float>(o.desired[1]).first(3), a);
      const TaskStep step = task->Step(std::span<const float>(a).first(spec.action_dim));
      o = step.observation;
      double d2 = 0;
      for (int k = 0; k < 3; ++k) {
        const double d = o.obs[spec.achieved_offset[0] + k] - o.obs[spec.achieved_offset[1] + k];
        d2 += d * d;
      }
      closest = std::min(closest, std::sqrt(d2));
      if (step.error || step.terminated || step.truncated) break;
    }
    sum += closest;
  }
  return sum / episodes;
}

TEST(TransferLearning, OursLiftsInMoreTrainingEpisodesAndReachesCloserThanHer) {
  // The prior: smoke-sized NeedleReach, to NeedleReach's own success threshold.
  Collected prior;
  const RunResult p = RunJob({.spec = {{"stage", "prior"},
                                       {"preset", "smoke"},
                                       {"seed", 1},
                                       {"config",
                                        {{"total_steps", 40000},
                                         {"preload_steps", 1000},
                                         {"success_threshold_m", 0.0008}}}},
                              .episode_log = TempLog("transfer_prior")},
                             prior.Hooks());
  ASSERT_EQ(p.outcome, RunOutcome::kSucceeded) << p.error_message;
  std::printf("prior success %.2f\n", p.result["final_success"].get<double>());

  // Each variant with the same two seeds.
  const char* const variants[] = {"ours", "her"};
  std::array<std::array<double, 2>, 2> closest{}, lifted{};
  for (int v = 0; v < 2; ++v) {
    for (int k = 0; k < 2; ++k) {
      const uint64_t seed = 2 + k;
      Config c = *Preset("smoke", "target");
      ApplyVariant(variants[v], c);
      c.total_steps = 20000;
      c.preload_steps = 5000;
      c.eval_every = 20000;
      Trainer trainer(PickAndPlace(c), PickAndPlace(c), c, seed, /*channel=*/1, variants[v]);
      auto loaded = LoadPrior(prior.last_checkpoint);
      ASSERT_TRUE(loaded.ok());
      trainer.SetPrior(std::move(loaded->agent));
      int episodes = 0, lifts = 0;
      const TaskSpec spec = PickAndPlace(c)->spec();
      TrainerHooks hooks;
      hooks.on_episode = [&](const Episode& e) {
        ++episodes;
        lifts += Trainer::NeedleLifted(spec, e);
      };
      const TrainResult r = trainer.Run(hooks);
      ASSERT_EQ(r.outcome, TrainOutcome::kFinished) << r.message;
      ASSERT_GT(episodes, 0);
      lifted[v][k] = static_cast<double>(lifts) / episodes;
      closest[v][k] = MeanClosestApproachM(trainer, c, 20);
      const nlohmann::json summary = trainer.Summary();
      std::printf(
          "%s seed %d: training episodes lifted %.3f (%d of %d; preload %.2f), closest approach "
          "%.4f m, eval lift rate %.2f\n",
          variants[v], static_cast<int>(seed), lifted[v][k], lifts, episodes,
          summary["preload_lift_rate"].get<double>(), closest[v][k],
          summary["final_lift_rate"].get<double>());
    }
  }
  for (int k = 0; k < 2; ++k) {
    EXPECT_GE(lifted[0][k], 0.04) << "seed " << 2 + k;
    EXPECT_GE(lifted[0][k], 3 * lifted[1][k] + 0.03) << "seed " << 2 + k;
    EXPECT_LT(closest[0][k], closest[1][k]) << "seed " << 2 + k;
  }
}

TEST(TransferLearning, PlannerDemosTeachPickAndPlaceWhereHerAloneNeverLifts) {
  nlohmann::json summary[2];
  const char* const variants[] = {"her_demo", "her"};
  for (int v = 0; v < 2; ++v) {
    Config c = *Preset("smoke", "target");
    ApplyVariant(variants[v], c);
    c.total_steps = 60000;
    c.preload_steps = 10000;
    c.eval_every = 10000;
    Trainer trainer(PickAndPlace(c), PickAndPlace(c), c, /*seed=*/2, /*channel=*/1, variants[v]);
    const TrainResult r = trainer.Run({});
    ASSERT_EQ(r.outcome, TrainOutcome::kFinished) << r.message;
    summary[v] = trainer.Summary();
    std::printf("%s: peak success %.2f, peak eval lift rate %.2f, preload lift rate %.2f\n",
                variants[v], summary[v]["peak_success"].get<double>(),
                summary[v]["peak_lift_rate"].get<double>(),
                summary[v]["preload_lift_rate"].get<double>());
  }
  EXPECT_GE(summary[0]["peak_success"].get<double>(), 0.5);
  EXPECT_GE(summary[0]["peak_lift_rate"].get<double>(), 0.5);
  EXPECT_GE(summary[0]["peak_lift_rate"].get<double>(),
            summary[1]["peak_lift_rate"].get<double>() + 0.4);
}

}  // namespace
}  // namespace needlerl::learner
