// Learning, stage 2, each test within half a CPU-minute, on every kernel path and in both
// precisions (tests/learner/learning_variant.h). Each path's rounding makes a different run of
// the same seed, so each statistic below was measured over several seeds (NEEDLERL_TEST_SEED_SHIFT
// 0, 10, 20, 30) on our FMA chains (the default, avx512 and avx2 paths) and OpenBLAS's sgemm at
// its Haswell core (generic), in fp32 and bf16, and against controls that cannot learn; a test
// asks for what every run showed with room to spare, not for one run's numbers.
//
// 1. The prior's guidance teaches the stage-2 agent to grasp: a smoke-sized prior (20k steps of
//    NeedleReach to its own 0.8 mm) guides `ours` for 20k steps (the first 5k the prior's
//    preload), with seeds 2 and 3; the agent's own episodes after the preload (150 per seed:
//    its actor, with the exploration noise) lift the needle in at least kMinLifts of the 300.
//    Measured, lifting episodes over both seeds: our chains 24-64 (bf16 50, 34, 24, 35; fp32
//    24, 48, 36, 64 over the four shifts), generic 32-44 (shifts 0 and 10); per seed 9-39.
//    Earlier, on OpenBLAS's Haswell and Cooperlake cores for every product, 13-58 over 18
//    priors. Without learning there are almost none: `her` 1 and 2, `preload_only` (ours
//    without the guidance: the prior's preload only) 0 and 2, ours with learning rates 0: 0
//    (bf16, shifts 0 and 10). kMinLifts = 8 sits between. 20-30 CPU-s (the prior a third).
//    What an earlier version asked for did not hold across paths: the deterministic policy's
//    closest approach to the needle point after 20k steps is bimodal (ours 0.001-0.074 m, her
//    0.010-0.072 m over the same runs), and the lifted share of all training episodes counts
//    the prior's preload, which lifts without any learning (preload_only: 2-8 % of all
//    episodes, of its own 0-2 %).
//
// 2. The stage-2 learner itself learns pick-and-place when its buffer holds grasps: `her_demo`
//    (planner preload) on the smoke preset, seed 2, reaches 0.5 eval success and 0.5 eval lift
//    rate, where `her` with the same seed and as many steps never lifts the needle in an
//    evaluation. The test stops her_demo at that first evaluation (every 5k steps, at most 60k)
//    and runs her as far. Measured: her_demo first there at 20k-45k steps (our chains, shifts
//    0, 10, 20 in both precisions; generic, shift 0 in both), with eval lift rates 0.55-1.00
//    then; her's eval lift rate 0.00 at every evaluation of every run; earlier, her_demo with
//    learning rates 0 never succeeded. 6-21 CPU-s.
//
// Not a test: ours' deterministic policy lifting the needle in evaluation episodes needs far
// more than a CPU-minute at smoke size (300k steps, its ε decaying below ~0.2 first; at 100k
// steps with ε over 60k it never did under the reference grasp: eval lift 0 at every
// evaluation while its exploring episodes lifted in up to 12 %). That comparison is the study
// learner/studies/smoke_lift_study.json (`needlerl run learner/studies/smoke_lift_study.json
// --out DIR`), and the fast study is learner/studies/fast_study.json.
#include <algorithm>
#include <cstdio>
#include <functional>
#include <vector>

#include <gtest/gtest.h>

#include "learner/config.h"
#include "learner/metric_names.h"
#include "learner/needle_task.h"
#include "learner/prior.h"
#include "learner/trainer.h"
#include "tests/learner/job_fixture.h"
#include "tests/learner/learning_variant.h"

namespace needlerl::learner {
namespace {

// NeedlePickAndPlace under the `assisted` grasp: the one the ranges in the header comment were
// measured under (the default is `assisted_rechecked` since; learner/studies/README.md).
std::unique_ptr<GoalTask> PickAndPlace(const Config& c) {
  return MakeNeedleTask({.pick_and_place = true,
                         .success_threshold_m = c.success_threshold_m,
                         .max_steps = static_cast<int>(c.max_steps),
                         .grasp = "assisted"})
      .value();
}

// The fewest lifting episodes of the agent's own, over both seeds, that show it learned to grasp
// (test 1 in the header comment).
constexpr int kMinLifts = 8;

using TransferLearning = LearningVariant;

TEST_F(TransferLearning, PriorGuidanceTeachesTheAgentToLiftInItsOwnEpisodes) {
  // The prior: smoke-sized NeedleReach, to NeedleReach's own success threshold.
  Collected prior;
  const RunResult p = RunJob(
      {.spec = {{"stage", "prior"},
                {"preset", "smoke"},
                {"seed", TestSeed(1)},
                {"config", InTestPrecision(nlohmann::json{{"total_steps", 20000},
                                                          {"preload_steps", 1000},
                                                          {"success_threshold_m", 0.0008}})}},
       .episode_log = TempLog("transfer_prior")},
      prior.Hooks());
  ASSERT_EQ(p.outcome, RunOutcome::kSucceeded) << p.error_message;
  std::printf("prior success %.2f\n", p.result["final_success"].get<double>());

  int total_lifts = 0;
  for (const uint64_t seed : {2, 3}) {
    Config c = InTestPrecision(*Preset("smoke", "target"));
    ApplyVariant("ours", c);
    c.total_steps = 20000;
    c.preload_steps = 5000;
    c.eval_every = 20000;
    Trainer trainer(PickAndPlace(c), PickAndPlace(c), c, TestSeed(seed), /*channel=*/1, "ours");
    auto loaded = LoadPrior(prior.last_checkpoint);
    ASSERT_TRUE(loaded.ok());
    trainer.SetPrior(std::move(loaded->agent));
    // The agent's own episodes: those begun after the preload.
    int episodes = 0, lifts = 0;
    const TaskSpec spec = PickAndPlace(c)->spec();
    TrainerHooks hooks;
    hooks.on_episode = [&](const Episode& e) {
      if (trainer.env_steps() - e.length < c.preload_steps) return;
      ++episodes;
      lifts += Trainer::NeedleLifted(spec, e);
    };
    const TrainResult r = trainer.Run(hooks);
    ASSERT_EQ(r.outcome, TrainOutcome::kFinished) << r.message;
    ASSERT_GT(episodes, 100);
    const nlohmann::json summary = trainer.Summary();
    std::printf(
        "ours seed %d: the agent's own episodes lifted %d of %d (the prior's preload %.2f)\n",
        static_cast<int>(TestSeed(seed)), lifts, episodes,
        summary["preload_lift_rate"].get<double>());
    total_lifts += lifts;
  }
  EXPECT_GE(total_lifts, kMinLifts) << "lifting episodes of the agent's own, over both seeds";
}

// A smoke-preset stage-2 trainer of `variant`, evaluating every 5000 steps, that stops at the
// first evaluation where `done(success, lift)` holds or after `max_steps`. Returns the steps it
// ran and the peak eval success and lift rate.
struct PlannerRun {
  int64_t steps = 0;
  double peak_success = 0, peak_lift = 0;
};
PlannerRun RunUntil(const char* variant, int64_t max_steps,
                    const std::function<bool(double, double)>& done) {
  Config c = InTestPrecision(*Preset("smoke", "target"));
  ApplyVariant(variant, c);
  c.total_steps = max_steps;
  c.preload_steps = 10000;
  c.eval_every = 5000;
  Trainer trainer(PickAndPlace(c), PickAndPlace(c), c, TestSeed(2), /*channel=*/1, variant);
  PlannerRun run;
  double success = -1, lift = -1;
  bool reached = false;
  TrainerHooks hooks;
  hooks.on_metrics = [&](const std::vector<Metric>& metrics) {
    for (const Metric& m : metrics) {
      if (m.name == metric::kEvalSuccessRate) success = m.value;
      if (m.name == metric::kEvalLiftRate) lift = m.value;
    }
    if (success < 0 || lift < 0) return;
    std::printf("%s step %lld: eval success %.2f, lift %.2f\n", variant,
                static_cast<long long>(trainer.env_steps()), success, lift);
    run.peak_success = std::max(run.peak_success, success);
    run.peak_lift = std::max(run.peak_lift, lift);
    reached = reached || done(success, lift);
    success = lift = -1;
  };
  hooks.should_stop = [&] { return reached; };
  const TrainResult r = trainer.Run(hooks);
  EXPECT_NE(r.outcome, TrainOutcome::kDiverged) << r.message;
  run.steps = trainer.env_steps();
  return run;
}

TEST_F(TransferLearning, PlannerDemosTeachPickAndPlaceWhereHerAloneNeverLifts) {
  const PlannerRun demo = RunUntil(
      "her_demo", 60000, [](double success, double lift) { return success >= 0.5 && lift >= 0.5; });
  const PlannerRun her = RunUntil("her", demo.steps, [](double, double) { return false; });
  std::printf(
      "her_demo: %lld steps, peak success %.2f, lift %.2f; her: %lld steps, peak success "
      "%.2f, lift %.2f\n",
      static_cast<long long>(demo.steps), demo.peak_success, demo.peak_lift,
      static_cast<long long>(her.steps), her.peak_success, her.peak_lift);
  EXPECT_GE(demo.peak_success, 0.5);
  EXPECT_GE(demo.peak_lift, 0.5);
  EXPECT_GE(demo.peak_lift, her.peak_lift + 0.4);
}

}  // namespace
}  // namespace needlerl::learner
