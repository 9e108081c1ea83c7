// Learning, not just running: TD3 + HER learns the toy 2-D goal-reaching task.
#include <gtest/gtest.h>

#include "learner/toy_task.h"
#include "learner/trainer.h"

namespace needlerl::learner {
namespace {

Config ToyConfig() {
  Config c = *Preset("smoke");
  c.total_steps = 9000;
  c.preload_steps = 1000;
  c.eval_every = 3000;
  c.eval_episodes = 100;
  c.checkpoint_every = 1000000;
  return c;
}

TEST(ToyLearning, ReachesNinetyPercentSuccess) {
  Trainer trainer(std::make_unique<PointReachTask>(), std::make_unique<PointReachTask>(),
                  ToyConfig(), /*seed=*/1, /*channel=*/0, "toy");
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
