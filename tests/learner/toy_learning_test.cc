// Learning, not just running: TD3 + HER learns the toy 2-D goal-reaching task, on every kernel
// path and in both precisions (tests/learner/learning_variant.h). Measured
// (NEEDLERL_TEST_SEED_SHIFT 0, 10, 20, 30; fp32 and bf16; our FMA chains and OpenBLAS's Haswell
// sgemm, and its SkylakeX sgemm for shifts 0 and 10): untrained 0.01-0.02, success 0.99-1.00 at
// every evaluation (3k, 6k, 9k steps) against the 0.9 asked for; earlier, with the learning
// rates at 0, 0.02. 1-2 CPU-s.
#include <gtest/gtest.h>

#include "learner/toy_task.h"
#include "learner/trainer.h"
#include "tests/learner/learning_variant.h"

namespace needlerl::learner {
namespace {

Config ToyConfig() {
  Config c = InTestPrecision(*Preset("smoke"));
  c.total_steps = 9000;
  c.preload_steps = 1000;
  c.eval_every = 3000;
  c.eval_episodes = 100;
  c.checkpoint_every = 1000000;
  return c;
}

using ToyLearning = LearningVariant;

TEST_F(ToyLearning, ReachesNinetyPercentSuccess) {
  Trainer trainer(std::make_unique<PointReachTask>(), std::make_unique<PointReachTask>(),
                  ToyConfig(), TestSeed(1), /*channel=*/0, "toy");
  const double untrained = trainer.Evaluate(100).success_rate;
  std::printf("untrained success %.2f\n", untrained);
  EXPECT_LT(untrained, 0.3);
  const TrainResult result = trainer.Run({});
  ASSERT_EQ(result.outcome, TrainOutcome::kFinished) << result.message;
  for (const auto& [step, success] : trainer.eval_history()) {
    std::printf("step %lld success %.2f\n", static_cast<long long>(step), success);
  }
  EXPECT_GE(trainer.eval_history().back().second, 0.9);
}

}  // namespace
}  // namespace needlerl::learner
