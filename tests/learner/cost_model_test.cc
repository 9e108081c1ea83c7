// What a run will cost (learner/cost_model.h): the work a spec asks for, counted exactly, and
// this CPU's rates measured on a short calibration of its trainer.
#include "learner/cost_model.h"

#include <gtest/gtest.h>

#include "learner/job.h"
#include "learner/trainer.h"

namespace needlerl::learner {
namespace {

using nlohmann::json;

json Normalized(const json& spec) {
  Result<json> out = NormalizeSpec(spec);
  EXPECT_TRUE(out.ok()) << out.status().ToString();
  return out.ok() ? *out : json();
}

TEST(CostModel, WorkCountsStepsUpdatesAndEveryEvaluation) {
  const json spec = Normalized({{"stage", "prior"},
                                {"preset", "smoke"},
                                {"config",
                                 {{"total_steps", 3010},
                                  {"preload_steps", 500},
                                  {"updates_per_step", 0.5},
                                  {"eval_every", 1000},
                                  {"eval_episodes", 4},
                                  {"val_episodes", 2}}}});
  const RunWork w = WorkOf(spec, 50);
  EXPECT_EQ(w.env_steps(), 3010);
  EXPECT_EQ(w.preload_steps, 500);
  EXPECT_EQ(w.updates, 1255);   // (3010 − 500) · 0.5
  EXPECT_EQ(w.evaluations, 4);  // at 1000, 2000 and 3000, then at the end (3010)
  EXPECT_EQ(w.eval_steps, 4 * 6 * 50);
  const RunWork eval = EvalWork(100, 50);
  EXPECT_EQ(eval.env_steps(), 0);
  EXPECT_EQ(eval.eval_steps, 5000);
}

TEST(CostModel, SecondsAreTheWorkAtTheRates) {
  RunWork w;
  w.preload_steps = 100;
  w.train_steps = 1000;
  w.updates = 500;
  w.eval_steps = 200;
  RunRates r;
  r.preload_step_s = 1e-3;
  r.train_step_s = 2e-3;
  r.update_s = 1e-2;
  r.eval_step_s = 5e-4;
  EXPECT_DOUBLE_EQ(CoreSeconds(w, r), 0.1 + 2.0 + 5.0 + 0.1);
}

TEST(CostModel, KeysSeparateWhatChangesTheRatesAndNothingElse) {
  const json a = Normalized({{"stage", "prior"}, {"preset", "smoke"}, {"seed", 1}});
  const json longer = Normalized(
      {{"stage", "prior"}, {"preset", "smoke"}, {"seed", 2}, {"config", {{"total_steps", 90000}}}});
  const json bigger_batch =
      Normalized({{"stage", "prior"}, {"preset", "smoke"}, {"config", {{"batch_size", 512}}}});
  const json ours = Normalized({{"stage", "target"}, {"preset", "smoke"}, {"variant", "ours"}});
  const json her = Normalized({{"stage", "target"}, {"preset", "smoke"}, {"variant", "her"}});
  EXPECT_EQ(RatesKey(a), RatesKey(longer));
  EXPECT_NE(RatesKey(a), RatesKey(bigger_batch));
  EXPECT_NE(RatesKey(ours), RatesKey(her));
  EXPECT_NE(RatesKey(a), RatesKey(her));
}

TEST(CostModel, MeasuresPositiveRatesForBothStages) {
  for (const json& spec : {Normalized({{"stage", "prior"}, {"preset", "smoke"}}),
                           Normalized({{"stage", "target"}, {"preset", "smoke"}})}) {
    Result<RunRates> rates = MeasureRunRates(spec, 0.1);
    ASSERT_TRUE(rates.ok()) << rates.status().ToString();
    EXPECT_GT(rates->preload_step_s, 0) << spec.dump();
    EXPECT_GT(rates->train_step_s, 0) << spec.dump();
    EXPECT_GT(rates->update_s, 0) << spec.dump();
    EXPECT_GT(rates->eval_step_s, 0) << spec.dump();
    EXPECT_EQ(rates->max_steps, spec["stage"] == "prior" ? 50 : 100) << spec.dump();
  }
}

// A run counts its steps exactly: the last episode is cut at total_steps (3010 is not a multiple
// of NeedleReach's 50-step episodes).
TEST(Trainer, RunsExactlyTotalSteps) {
  const json spec = Normalized({{"stage", "prior"},
                                {"preset", "smoke"},
                                {"config",
                                 {{"total_steps", 1010},
                                  {"preload_steps", 1010},
                                  {"eval_every", 1010},
                                  {"eval_episodes", 1},
                                  {"val_episodes", 0}}}});
  Result<std::unique_ptr<Trainer>> trainer = MakeTrainer(spec);
  ASSERT_TRUE(trainer.ok()) << trainer.status().ToString();
  int64_t last_done = 0, last_total = 0;
  TrainerHooks hooks;
  hooks.on_progress = [&](int64_t done, int64_t total) {
    EXPECT_LE(done, total);
    last_done = done;
    last_total = total;
  };
  (*trainer)->Run(hooks);
  EXPECT_EQ((*trainer)->env_steps(), 1010);
  EXPECT_EQ(last_done, 1010);
  EXPECT_EQ(last_total, 1010);
}

}  // namespace
}  // namespace needlerl::learner
