// Learning, not just running: the smoke preset learns NeedleReach (with the smoke preset's
// loosened success threshold) to a success rate well above an untrained agent's, in 10k steps,
// on every kernel path and in both precisions (tests/learner/learning_variant.h).
//
// Measured (seeds 1-4, bf16 and fp32, OpenBLAS's Haswell and Cooperlake kernels): untrained
// 0.00 every time; success at 2.5k/5k/7.5k/10k steps 0.00-0.70 / 0.85-1.00 / 0.95-1.00 /
// 0.95-1.00, so the best of the last two is at least 0.95 against the 0.5 asked for; with the
// learning rates at 0 it stays 0.00. 3-4 CPU-s (the smoke preset's own 30k steps took 12).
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
