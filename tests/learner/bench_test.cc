// The learner benchmark times the training loop's own update path: Trainer::TrainUpdates and
// the PerfCounters behind perf/updates_per_s.
#include "learner/bench.h"

#include <variant>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "learner/config.h"
#include "learner/job.h"
#include "learner/kernels.h"
#include "learner/trainer.h"

namespace needlerl::learner {
namespace {

std::unique_ptr<Trainer> SmallTrainer() {
  const nlohmann::json request = {
      {"stage", "prior"},
      {"preset", "smoke"},
      {"seed", 3},
      {"config",
       {{"total_steps", 1200}, {"preload_steps", 600}, {"eval_every", 300}, {"eval_episodes", 2}}}};
  auto spec = NormalizeSpec(request);
  EXPECT_TRUE(spec.ok());
  auto made = MakeTrainer(spec.value());
  EXPECT_TRUE(made.ok());
  return std::move(made).value();
}

TEST(LearnerBench, TimesTheUpdatesTheTrainingLoopRunsAndCounts) {
  auto trainer = SmallTrainer();
  std::vector<Metric> perf;
  TrainerHooks hooks;
  hooks.on_metrics = [&](const std::vector<Metric>& m) {
    for (const Metric& x : m) {
      if (x.name == "perf/updates_per_s") perf.push_back(x);
    }
  };
  ASSERT_EQ(trainer->Run(hooks).outcome, TrainOutcome::kFinished);
  // Every update of the run went through TrainUpdates' timed path, and the run reported it.
  EXPECT_GT(trainer->agent().updates(), 0);
  EXPECT_EQ(trainer->perf().updates, trainer->agent().updates());
  ASSERT_FALSE(perf.empty());
  for (const Metric& m : perf) EXPECT_GT(m.value, 0);

  // The benchmark's timing is those counters' difference over its own TrainUpdates calls.
  const PerfCounters before = trainer->perf();
  const int64_t agent_before = trainer->agent().updates();
  const UpdateTiming t = TimeUpdates(*trainer, 0.0);
  const PerfCounters& after = trainer->perf();
  EXPECT_EQ(t.updates + 4, after.updates - before.updates);  // + the 4-update warm-up
  EXPECT_EQ(after.updates - before.updates, trainer->agent().updates() - agent_before);
  EXPECT_GT(t.busy_s, t.sample_s);
  EXPECT_GT(t.sample_s, 0);
  EXPECT_DOUBLE_EQ(t.updates_per_s(), t.updates / t.busy_s);
}

// Every case the benchmark runs is a valid spec of the fast preset at its batch and precision.
TEST(LearnerBench, ItsTrainerSpecsAreValid) {
  for (const char* precision : {"bf16", "fp32"}) {
    for (int batch : {256, 2048}) {
      auto spec = NormalizeSpec(BenchTrainerSpec(batch, precision));
      ASSERT_TRUE(spec.ok()) << spec.status().ToString();
      const nlohmann::json& config = (*spec)["config"];
      EXPECT_EQ(config["batch_size"], batch);
      EXPECT_EQ(config["precision"], precision);
      EXPECT_EQ(config["hidden_units"], 256);
      EXPECT_EQ(config["hidden_layers"], 3);
    }
  }
}

// The loop case is a fast-preset training run at the default batch and precision (those of the
// case it is compared with), with training steps after its preload.
TEST(LearnerBench, ItsLoopIsAFastRunAtTheDefaultBatchAndPrecision) {
  auto spec = NormalizeSpec(BenchLoopSpec());
  ASSERT_TRUE(spec.ok()) << spec.status().ToString();
  const nlohmann::json& config = (*spec)["config"];
  const Config defaults;
  EXPECT_EQ(config["batch_size"], defaults.batch_size);
  // "auto" is normalised to this CPU's native precision, the one the case runs in.
  EXPECT_EQ(defaults.precision, "auto");
  EXPECT_EQ(config["precision"], kernels::PrecisionName(kernels::NativePrecision()));
  EXPECT_EQ(config["hidden_units"], 256);
  EXPECT_GT(config["total_steps"].get<int64_t>(), config["preload_steps"].get<int64_t>());
  EXPECT_EQ(config["preload_steps"],
            NormalizeSpec(BenchTrainerSpec(256, "bf16")).value()["config"]["preload_steps"]);
}

}  // namespace
}  // namespace needlerl::learner
