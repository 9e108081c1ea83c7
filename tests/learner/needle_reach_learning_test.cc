// Learning, not just running: the smoke preset learns NeedleReach (with the smoke preset's
// loosened success threshold) to a success rate well above an untrained agent's, in 10k steps,
// on every kernel path and in both precisions (tests/learner/learning_variant.h).
//
// Measured (NEEDLERL_TEST_SEED_SHIFT 0, 10, 20, 30; fp32 and bf16; our FMA chains and
// OpenBLAS's Haswell sgemm, and its SkylakeX sgemm for shifts 0 and 10): untrained 0.00 every
// time; success at 2.5k/5k/7.5k/10k steps 0.00-0.50 / 0.95-1.00 / 0.90-1.00 / 0.85-1.00, the
// best of the last two at least 0.95 against the 0.5 asked for. Earlier, with the learning rates
// at 0, it stayed at 0.00. 2-3.5 CPU-s.
#include <algorithm>
#include <cstdio>

#include <gtest/gtest.h>

#include "learner/config.h"
#include "learner/needle_task.h"
#include "learner/trainer.h"
#include "tests/learner/learning_variant.h"

namespace needlerl::learner {
namespace {

std::unique_ptr<GoalTask> Reach(const Config& c) {
  auto task = MakeNeedleTask({.success_threshold_m = c.success_threshold_m});
  EXPECT_TRUE(task.ok());
  return std::move(task).value();
}

using NeedleReachLearning = LearningVariant;

TEST_F(NeedleReachLearning, SmokePresetLearnsWellAboveUntrained) {
  Config c = InTestPrecision(*Preset("smoke"));
  c.total_steps = 10000;
  c.eval_every = 2500;
  Trainer trainer(Reach(c), Reach(c), c, TestSeed(1), /*channel=*/0, "smoke");
  const double untrained = trainer.Evaluate(static_cast<int>(c.eval_episodes)).success_rate;
  const TrainResult r = trainer.Run({});
  ASSERT_EQ(r.outcome, TrainOutcome::kFinished) << r.message;
  std::printf("untrained %.2f\n", untrained);
  for (const auto& [step, success] : trainer.eval_history()) {
    std::printf("step %lld success %.2f\n", static_cast<long long>(step), success);
  }
  // The best of the last two evaluations (single evaluations of 20 episodes are noisy).
  const auto& history = trainer.eval_history();
  ASSERT_GE(history.size(), 2u);
  const double late = std::max(history.back().second, history[history.size() - 2].second);
  EXPECT_GE(late, untrained + 0.5);
}

}  // namespace
}  // namespace needlerl::learner
