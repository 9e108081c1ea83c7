// A dry run's answer (server/jobs/cost_estimate.h): a submission expanded into its runs, each run's
// work priced at rates measured once per kind of trainer, and the runs scheduled on the slots.
#include "server/jobs/cost_estimate.h"

#include <gtest/gtest.h>

#include <map>

#include "server/store/job_vocab.h"
#include "server/store/store.h"
#include "tests/server/temp_dir.h"

namespace needlerl::server {
namespace {

using nlohmann::json;

// The real learner's specs with rates that depend only on the stage and variant, counting how
// often each kind of trainer is measured.
class FixedRatesRunner : public JobRunner {
 public:
  FixedRatesRunner() : learner_(MakeLearnerRunner()) {}
  Result<json> Normalize(const json& spec) const override { return learner_->Normalize(spec); }
  learner::RunResult Run(const learner::RunRequest&, const learner::RunHooks&) override {
    return {};
  }
  Result<learner::RunRates> MeasureRates(const json& spec) const override {
    ++measured_[learner::RatesKey(spec)];
    return RatesOf(spec);
  }
  static learner::RunRates RatesOf(const json& spec) {
    learner::RunRates r;
    const bool target = spec.value("stage", "") == "target";
    r.preload_step_s = target ? 4e-4 : 1e-4;
    r.train_step_s = target ? 3e-4 : 1e-4;
    r.update_s = spec["config"].value("prior_guidance", false) ? 2e-3 : 1e-3;
    r.eval_step_s = 5e-5;
    r.max_steps = target ? 100 : 50;
    return r;
  }
  mutable std::map<std::string, int> measured_;

 private:
  std::unique_ptr<JobRunner> learner_;
};

ValidatedSpec Validated(const JobRunner& runner, const json& spec) {
  SpecContext none;
  none.job_kind = [](int64_t) { return std::nullopt; };
  none.checkpoint_job_kind = [](int64_t) { return std::nullopt; };
  Result<ValidatedSpec> v = ValidateSpec(spec, runner, none);
  EXPECT_TRUE(v.ok()) << v.status().ToString();
  return *v;
}

// The expected seconds of a normalized spec at the runner's rates.
double Expected(const FixedRatesRunner& runner, const json& spec) {
  const json learning = LearningPart(spec);
  const learner::RunRates r = FixedRatesRunner::RatesOf(*runner.Normalize(learning));
  return learner::CoreSeconds(learner::WorkOf(spec, r.max_steps), r);
}

TEST(CostEstimate, AnAblationIsItsPriorThenEachVariantAndSeed) {
  FixedRatesRunner runner;
  CostEstimator estimator(runner);
  const ValidatedSpec v = Validated(runner, {{"kind", "ablation"},
                                             {"preset", "smoke"},
                                             {"prior", {{"train", json::object()}}},
                                             {"variants", {"ours", "her"}},
                                             {"seeds", {0, 1}}});
  Result<json> answer = estimator.Estimate(v, {2, "worker(s)"}, nullptr);
  ASSERT_TRUE(answer.ok()) << answer.status().ToString();
  const json& runs = (*answer)["runs"];
  ASSERT_EQ(runs.size(), 5u);
  EXPECT_EQ(runs[0]["kind"], "prior");
  int64_t env_steps = 0;
  double seconds = 0, target_seconds = 0;
  for (size_t i = 0; i < runs.size(); ++i) {
    const json& spec = v.children[i].spec;
    EXPECT_EQ(runs[i]["spec"], spec);
    EXPECT_EQ(runs[i]["env_steps"], spec["config"]["total_steps"]);
    EXPECT_NEAR(runs[i]["core_seconds"].get<double>(), Expected(runner, spec), 1e-9);
    env_steps += runs[i]["env_steps"].get<int64_t>();
    seconds += runs[i]["core_seconds"].get<double>();
    if (i > 0) {
      EXPECT_EQ(runs[i]["depends_on_runs"], json::array({0})) << i;
      target_seconds = std::max(target_seconds, runs[i]["core_seconds"].get<double>());
    }
  }
  EXPECT_EQ((*answer)["totals"]["runs"], 5);
  EXPECT_EQ((*answer)["totals"]["env_steps"], env_steps);
  EXPECT_FALSE((*answer)["stored"].get<bool>());
  const json& estimate = (*answer)["estimate"];
  EXPECT_NEAR(estimate["core_seconds"].get<double>(), seconds, 1e-9);
  EXPECT_NEAR(estimate["core_hours"].get<double>(), seconds / 3600, 1e-12);
  // The prior alone, then four targets two at a time (ours and her take turns on the slots).
  EXPECT_GT(estimate["wall_s"].get<double>(),
            runs[0]["core_seconds"].get<double>() + target_seconds);
  EXPECT_LT(estimate["wall_s"].get<double>(), seconds);
  // Measured once per kind of trainer: the prior, ours, her.
  EXPECT_EQ(runner.measured_.size(), 3u);
  for (const auto& [key, n] : runner.measured_) EXPECT_EQ(n, 1) << key;
  EXPECT_EQ(estimate["basis"].size(), 3u);
  // A second estimate measures nothing more.
  ASSERT_TRUE(estimator.Estimate(v, {1, "worker(s)"}, nullptr).ok());
  for (const auto& [key, n] : runner.measured_) EXPECT_EQ(n, 1) << key;
}

TEST(CostEstimate, FinishedRunsPriceWhatTheirStepsCostOutsideUpdates) {
  FixedRatesRunner runner;
  // Two finished runs of every target trainer: 100 s in all, 40 of them in 20000 updates, over
  // 24000 env steps. None of the prior's.
  std::map<std::string, int> looked_up;
  const RunHistory finished{2, 100.0, 40.0, 20000, 24000};
  CostEstimator estimator(runner, [&](const std::string& key) {
    ++looked_up[key];
    return json::parse(key)["stage"] == "target" ? finished : RunHistory{};
  });
  const ValidatedSpec v = Validated(runner, {{"kind", "ablation"},
                                             {"preset", "smoke"},
                                             {"prior", {{"train", json::object()}}},
                                             {"variants", {"ours", "her"}},
                                             {"seeds", {0, 1}}});
  Result<json> answer = estimator.Estimate(v, {1, "worker(s)"}, nullptr);
  ASSERT_TRUE(answer.ok()) << answer.status().ToString();
  const json& runs = (*answer)["runs"];
  ASSERT_EQ(runs.size(), 5u);
  EXPECT_EQ(runs[0]["priced_from"], "calibration");
  EXPECT_NEAR(runs[0]["core_seconds"].get<double>(), Expected(runner, v.children[0].spec), 1e-9);
  for (size_t i = 1; i < runs.size(); ++i) {
    const json& spec = v.children[i].spec;
    const learner::RunRates r = FixedRatesRunner::RatesOf(*runner.Normalize(LearningPart(spec)));
    // Outside updates: 60 wall-s for every 40 in updates, which take 20000 · update_s here.
    const double step_s = 60.0 / 40.0 * 20000 * r.update_s / 24000;
    const learner::RunWork work = learner::WorkOf(spec, r.max_steps);
    EXPECT_EQ(runs[i]["priced_from"], "finished runs") << i;
    EXPECT_NEAR(runs[i]["core_seconds"].get<double>(),
                static_cast<double>(work.updates) * r.update_s +
                    static_cast<double>(work.env_steps()) * step_s,
                1e-9)
        << i;
    EXPECT_NE(runs[i]["core_seconds"].get<double>(), Expected(runner, spec)) << i;
    EXPECT_EQ(runs[i]["rates"]["finished_runs"], 2) << i;
  }
  // Each kind of trainer's history is read once per estimate, however many runs it has.
  EXPECT_EQ(looked_up.size(), 3u);
  for (const auto& [key, n] : looked_up) EXPECT_EQ(n, 1) << key;
  EXPECT_NE((*answer)["estimate"]["basis_text"].get<std::string>().find("2 finished here: "),
            std::string::npos);
}

TEST(CostEstimate, OneJobIsOneRun) {
  FixedRatesRunner runner;
  CostEstimator estimator(runner);
  const ValidatedSpec v = Validated(runner, {{"kind", "prior"}, {"preset", "smoke"}});
  Result<json> answer = estimator.Estimate(v, {4, "worker(s)"}, nullptr);
  ASSERT_TRUE(answer.ok()) << answer.status().ToString();
  ASSERT_EQ((*answer)["runs"].size(), 1u);
  EXPECT_EQ((*answer)["spec"], v.root.spec);
  EXPECT_DOUBLE_EQ((*answer)["estimate"]["wall_s"].get<double>(),
                   (*answer)["estimate"]["core_seconds"].get<double>());
}

// A succeeded target job of `variant` whose perf/ metrics say it spent half of each of two
// windows of 1000 steps (at 100 steps/s) in updates: 10 wall-s of its `wall_s`.
int64_t FinishedTarget(Store& store, const std::string& variant, double wall_s, bool succeed) {
  NewJob job;
  job.kind = "target";
  job.spec = {{"kind", "target"},   {"stage", "target"}, {"preset", "smoke"},
              {"variant", variant}, {"seed", 0},         {"prior", {{"checkpoint", 1}}}};
  const int64_t id = store.queue().Submit(job)->id;
  const Claim claim = *store.queue().ClaimNext("w", 30);
  EXPECT_EQ(claim.job_id, id);
  std::vector<MetricRow> perf;
  for (int64_t step : {1000, 2000}) {
    perf.push_back({"perf/env_steps_per_s", step, 100.0});
    perf.push_back({"perf/update_share", step, 0.5});
  }
  EXPECT_TRUE(store.results().WriteProgress(claim, 2000, 2000, perf));
  EXPECT_TRUE(store.queue().Finish(claim, succeed ? Ending::kSucceeded : Ending::kFailed,
                                   {{"wall_s", wall_s}, {"updates", 1800}, {"steps", 2000}},
                                   succeed ? "" : "diverged", succeed ? "" : "test"));
  return id;
}

TEST(FinishedRuns, AreTheSucceededRunsOfTheSameTrainer) {
  TempDir dir("cost");
  Store store(dir.File("s.db"));
  const std::unique_ptr<JobRunner> runner = MakeLearnerRunner();
  FinishedTarget(store, "ours", 25, true);
  FinishedTarget(store, "her", 99, true);    // another trainer
  FinishedTarget(store, "ours", 99, false);  // failed: not counted
  FinishedTarget(store, "ours", 35, true);
  const json ours = *runner->Normalize(
      {{"stage", "target"}, {"preset", "smoke"}, {"variant", "ours"}, {"seed", 3}});
  const RunHistory h = FinishedRunsLike(store, *runner, learner::RatesKey(ours));
  EXPECT_EQ(h.runs, 2);
  EXPECT_DOUBLE_EQ(h.wall_s, 60);
  EXPECT_DOUBLE_EQ(h.update_wall_s, 20);
  EXPECT_EQ(h.updates, 3600);
  EXPECT_EQ(h.env_steps, 4000);
  // At most max_runs, the newest first.
  const RunHistory newest = FinishedRunsLike(store, *runner, learner::RatesKey(ours), 1);
  EXPECT_EQ(newest.runs, 1);
  EXPECT_DOUBLE_EQ(newest.wall_s, 35);
  // No prior finished: nothing.
  const json prior = *runner->Normalize({{"stage", "prior"}, {"preset", "smoke"}});
  EXPECT_EQ(FinishedRunsLike(store, *runner, learner::RatesKey(prior)).runs, 0);
}

TEST(Schedule, RunsStartWhenASlotIsFreeAndTheirDependenciesHaveEnded) {
  // 0 then {1, 2, 3} after it on two slots: 1 and 2 together, 3 after the first of them.
  EXPECT_DOUBLE_EQ(ScheduleSeconds({10, 5, 7, 4}, {{}, {0}, {0}, {0}}, 2), 10 + 9);
  // With one slot everything is in a row; with enough slots, the longest chain.
  EXPECT_DOUBLE_EQ(ScheduleSeconds({10, 5, 7, 4}, {{}, {0}, {0}, {0}}, 1), 26);
  EXPECT_DOUBLE_EQ(ScheduleSeconds({10, 5, 7, 4}, {{}, {0}, {0}, {0}}, 8), 17);
  EXPECT_DOUBLE_EQ(ScheduleSeconds({3, 3}, {{}, {}}, 2), 3);
}

}  // namespace
}  // namespace needlerl::server
