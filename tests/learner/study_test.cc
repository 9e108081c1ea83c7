// The study runner and its statistics: the CI against a hand-computed example, the summary of
// hand-made results, and a small real study (two variants × two seeds on two threads, which gives
// the same runs as one thread).
#include "learner/study.h"

#include <cmath>

#include <gtest/gtest.h>

#include "tests/learner/job_fixture.h"

namespace needlerl::learner {
namespace {

TEST(Stats, MeanWithCiMatchesAHandComputedExample) {
  // {0.2, 0.4, 0.9}: mean 0.5; s² = (0.09 + 0.01 + 0.16) / 2 = 0.13, s = 0.360555;
  // t_{0.975, 2} = 4.303; half-width 4.303 · 0.360555 / √3 = 0.895741.
  const MeanCi ci = MeanWithCi({0.2, 0.4, 0.9});
  EXPECT_EQ(ci.n, 3);
  EXPECT_DOUBLE_EQ(ci.mean, 0.5);
  EXPECT_NEAR(ci.low, -0.395741, 1e-6);
  EXPECT_NEAR(ci.high, 1.395741, 1e-6);
  // One value: no spread; none: all zero.
  const MeanCi one = MeanWithCi({0.7});
  EXPECT_EQ(one.low, 0.7);
  EXPECT_EQ(one.high, 0.7);
  EXPECT_EQ(MeanWithCi({}).n, 0);
  EXPECT_DOUBLE_EQ(StudentT975(1), 12.706);
  EXPECT_DOUBLE_EQ(StudentT975(4), 2.776);
  EXPECT_DOUBLE_EQ(StudentT975(1000), 1.960);
  EXPECT_TRUE(std::isnan(StudentT975(0)));
}

StudyRun MadeRun(const std::string& variant, double peak, double final_success, double length,
                 bool ok = true) {
  StudyRun run{.variant = variant};
  run.result.outcome = ok ? RunOutcome::kSucceeded : RunOutcome::kFailed;
  run.result.result = {
      {"peak_success", peak}, {"final_success", final_success}, {"mean_episode_length", length}};
  return run;
}

TEST(Study, SummaryIsPerVariantOverSucceededRuns) {
  const auto summary = SummarizeStudy({MadeRun("ours", 0.2, 0.1, 50), MadeRun("her", 0.0, 0.0, 100),
                                       MadeRun("ours", 0.4, 0.3, 40), MadeRun("ours", 0.9, 0.8, 30),
                                       MadeRun("ours", 1.0, 1.0, 10, /*ok=*/false)});
  ASSERT_EQ(summary.size(), 2u);
  EXPECT_EQ(summary[0].first, "ours");  // order of first appearance
  const VariantSummary& ours = summary[0].second;
  EXPECT_EQ(ours.runs, 4);
  EXPECT_EQ(ours.succeeded, 3);
  EXPECT_DOUBLE_EQ(ours.peak_success.mean, 0.5);
  EXPECT_NEAR(ours.peak_success.high, 1.395741, 1e-6);
  EXPECT_DOUBLE_EQ(ours.mean_episode_length.mean, 40);
  EXPECT_DOUBLE_EQ(summary[1].second.final_success.mean, 0.0);
  const nlohmann::json table = StudyTable(summary);
  EXPECT_EQ(table["variants"]["ours"]["peak_success"]["n"], 3);
  EXPECT_NEAR(table["variants"]["ours"]["peak_success"]["ci95"][0].get<double>(), -0.395741, 1e-6);
}

TEST(Study, RunsVariantsTimesSeedsOverOnePrior) {
  Collected prior;
  const RunResult p = RunJob({.spec = {{"stage", "prior"},
                                       {"preset", "smoke"},
                                       {"config",
                                        {{"total_steps", 400},
                                         {"preload_steps", 200},
                                         {"hidden_units", 16},
                                         {"max_steps", 20},
                                         {"eval_every", 400},
                                         {"eval_episodes", 2}}}},
                              .episode_log = TempLog("study_prior")},
                             prior.Hooks());
  ASSERT_EQ(p.outcome, RunOutcome::kSucceeded) << p.error_message;
  StudyOptions options{.prior_checkpoint = prior.last_checkpoint,
                       .variants = {"ours", "her_bc"},
                       .seeds = {3, 4},
                       .preset = "smoke",
                       .config = {{"total_steps", 600},
                                  {"preload_steps", 200},
                                  {"max_steps", 20},
                                  {"hidden_units", 16},
                                  {"batch_size", 32},
                                  {"eval_every", 300},
                                  {"eval_episodes", 3}},
                       .threads = 2,
                       .work_dir = TempLog("study_dir")};
  int reported = 0;
  options.on_run = [&](const StudyRun&) { ++reported; };
  auto two = RunStudy(options);
  ASSERT_TRUE(std::holds_alternative<StudyResult>(two)) << std::get<std::string>(two);
  const StudyResult& r = std::get<StudyResult>(two);
  EXPECT_EQ(reported, 4);
  ASSERT_EQ(r.runs.size(), 4u);
  EXPECT_EQ(r.runs[1].variant, "ours");
  EXPECT_EQ(r.runs[1].seed, 4u);
  ASSERT_EQ(r.summary.size(), 2u);
  for (const StudyRun& run : r.runs) {
    ASSERT_EQ(run.result.outcome, RunOutcome::kSucceeded) << run.result.error_message;
  }
  EXPECT_EQ(r.summary[1].second.succeeded, 2);
  EXPECT_EQ(r.summary[1].second.mean_episode_length.mean,
            (r.runs[2].result.result["mean_episode_length"].get<double>() +
             r.runs[3].result.result["mean_episode_length"].get<double>()) /
                2);

  // One thread runs the same runs (each run is deterministic, whatever ran beside it).
  options.threads = 1;
  options.on_run = nullptr;
  auto one = RunStudy(options);
  ASSERT_TRUE(std::holds_alternative<StudyResult>(one));
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(std::get<StudyResult>(one).runs[i].result.result["success_curve"],
              r.runs[i].result.result["success_curve"]);
    EXPECT_EQ(std::get<StudyResult>(one).runs[i].result.result["updates"],
              r.runs[i].result.result["updates"]);
  }

  // Bad runs are refused before any starts.
  options.variants = {"ours", "best"};
  auto bad = RunStudy(options);
  ASSERT_TRUE(std::holds_alternative<std::string>(bad));
  EXPECT_NE(std::get<std::string>(bad).find("best/seed3: variant"), std::string::npos)
      << std::get<std::string>(bad);
}

}  // namespace
}  // namespace needlerl::learner
