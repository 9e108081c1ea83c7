// The seed protocol: training, validation and test episodes come from three disjoint ranges, every
// evaluation records test metrics (eval/*) and validation success (val/success_rate), and the
// periodic evaluation's episodes are exactly the first eval_episodes test and val_episodes
// validation seeds.
#include "learner/seeds.h"

#include <map>
#include <memory>
#include <set>
#include <vector>

#include <gtest/gtest.h>

#include "learner/toy_task.h"
#include "learner/trainer.h"

namespace needlerl::learner {
namespace {

// PointReach2D that notes the seed of every episode it starts.
class SeedNotingTask : public PointReachTask {
 public:
  explicit SeedNotingTask(std::vector<uint64_t>* seeds) : seeds_(seeds) {}
  TaskObservation Reset(uint64_t seed) override {
    seeds_->push_back(seed);
    return PointReachTask::Reset(seed);
  }

 private:
  std::vector<uint64_t>* seeds_;
};

TEST(Seeds, RangesAreDisjointByTheirTopBits) {
  EXPECT_EQ(RangeOfSeed(TrainingSeed(0x5eed000000000001ULL)), SeedRange::kTraining);
  EXPECT_EQ(RangeOfSeed(TrainingSeed(0xa11d000000000001ULL)), SeedRange::kTraining);
  EXPECT_EQ(RangeOfSeed(EvaluationSeed(SeedRange::kTest, 12345)), SeedRange::kTest);
  EXPECT_EQ(RangeOfSeed(EvaluationSeed(SeedRange::kValidation, 12345)), SeedRange::kValidation);
  EXPECT_EQ(EvaluationSeed(SeedRange::kTest, 7), 0x5eed000000000007ULL);
  EXPECT_NE(EvaluationSeed(SeedRange::kTest, 7), EvaluationSeed(SeedRange::kValidation, 7));
}

TEST(Seeds, TrainingValidationAndTestEpisodesUseTheirOwnRanges) {
  std::vector<uint64_t> train_seeds, eval_seeds;
  Config c = *Preset("smoke");
  c.total_steps = 600;
  c.preload_steps = 200;
  c.hidden_units = 16;
  c.batch_size = 16;
  c.eval_every = 300;
  c.eval_episodes = 3;
  c.val_episodes = 2;
  c.checkpoint_every = 1000000;
  Trainer trainer(std::make_unique<SeedNotingTask>(&train_seeds),
                  std::make_unique<SeedNotingTask>(&eval_seeds), c, /*seed=*/5, /*channel=*/0,
                  "seeds");
  std::map<std::string, std::vector<int64_t>> steps_of;
  TrainerHooks hooks;
  hooks.on_metrics = [&](const std::vector<Metric>& metrics) {
    for (const Metric& m : metrics) steps_of[m.name].push_back(m.step);
  };
  ASSERT_EQ(trainer.Run(hooks).outcome, TrainOutcome::kFinished);

  ASSERT_FALSE(train_seeds.empty());
  for (uint64_t seed : train_seeds) EXPECT_EQ(RangeOfSeed(seed), SeedRange::kTraining) << seed;
  // Each evaluation: the first 3 test seeds, then the first 2 validation seeds.
  const std::vector<uint64_t> one = {
      EvaluationSeed(SeedRange::kTest, 0), EvaluationSeed(SeedRange::kTest, 1),
      EvaluationSeed(SeedRange::kTest, 2), EvaluationSeed(SeedRange::kValidation, 0),
      EvaluationSeed(SeedRange::kValidation, 1)};
  const size_t evaluations = trainer.eval_history().size();
  ASSERT_GE(evaluations, 2u);
  ASSERT_EQ(eval_seeds.size(), evaluations * one.size());
  for (size_t i = 0; i < eval_seeds.size(); ++i) EXPECT_EQ(eval_seeds[i], one[i % one.size()]);
  // Validation success beside every test evaluation, at the same steps.
  EXPECT_EQ(steps_of["val/success_rate"], steps_of["eval/success_rate"]);
  EXPECT_EQ(steps_of["val/success_rate"].size(), evaluations);

  // val_episodes = 0: no validation episodes and no val/ metric.
  eval_seeds.clear();
  steps_of.clear();
  c.val_episodes = 0;
  Trainer plain(std::make_unique<SeedNotingTask>(&train_seeds),
                std::make_unique<SeedNotingTask>(&eval_seeds), c, 5, 0, "seeds");
  ASSERT_EQ(plain.Run(hooks).outcome, TrainOutcome::kFinished);
  for (uint64_t seed : eval_seeds) EXPECT_EQ(RangeOfSeed(seed), SeedRange::kTest);
  EXPECT_EQ(steps_of.count("val/success_rate"), 0u);
}

}  // namespace
}  // namespace needlerl::learner
