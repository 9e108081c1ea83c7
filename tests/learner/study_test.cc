// The study runner and its statistics: the CI against a hand-computed example, the summary of
// hand-made results, and a small real study (two variants × two seeds on two threads, which gives
// the same runs as one thread).
#include "learner/study.h"

#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

#include "tests/learner/job_fixture.h"

namespace needlerl::learner {
namespace {

TEST(Stats, StudentTQuantilesAreExact) {
  // Two-sided 95 % values as tables print them (three decimals), then more digits.
  EXPECT_NEAR(StudentT975(1), 12.706, 5e-4);
  EXPECT_NEAR(StudentT975(4), 2.776, 5e-4);
  EXPECT_NEAR(StudentT975(30), 2.042, 5e-4);
  EXPECT_NEAR(StudentT975(31), 2.040, 5e-4);
  EXPECT_NEAR(StudentT975(100), 1.984, 5e-4);
  EXPECT_NEAR(StudentT975(1), 12.7062047362, 1e-8);  // tan(0.475 π)
  EXPECT_NEAR(StudentT975(100), 1.9839715185, 1e-8);
  EXPECT_NEAR(StudentTQuantile(0.995, 2), 9.9248432009, 1e-8);
  EXPECT_NEAR(StudentTQuantile(0.05, 7), -1.8945786051, 1e-8);
  EXPECT_EQ(StudentTQuantile(0.5, 3), 0.0);
  EXPECT_TRUE(std::isnan(StudentT975(0)));
  EXPECT_TRUE(std::isnan(StudentTQuantile(1.0, 3)));
}

TEST(Stats, MeanWithCiMatchesAHandComputedExample) {
  // {0.2, 0.4, 0.9}: mean 0.5; s² = (0.09 + 0.01 + 0.16) / 2 = 0.13, s = 0.360555;
  // t_{0.975, 2} = 4.302653; half-width 4.302653 · 0.360555 / √3 = 0.895669.
  const MeanCi ci = MeanWithCi({0.2, 0.4, 0.9});
  EXPECT_EQ(ci.n, 3);
  EXPECT_DOUBLE_EQ(ci.mean, 0.5);
  EXPECT_NEAR(ci.low, 0.5 - 0.895669, 1e-6);
  EXPECT_NEAR(ci.high, 0.5 + 0.895669, 1e-6);
  // One value: no spread; none: all zero.
  const MeanCi one = MeanWithCi({0.7});
  EXPECT_EQ(one.low, 0.7);
  EXPECT_EQ(one.high, 0.7);
  EXPECT_EQ(MeanWithCi({}).n, 0);
}

// A run with this success curve (its peak and final value as the trainer's Summary has them).
StudyRun MadeRun(const std::string& variant, uint64_t seed, const Curve& curve, double length,
                 bool ok = true) {
  StudyRun run{.variant = variant, .seed = seed};
  run.result.outcome = ok ? RunOutcome::kSucceeded : RunOutcome::kFailed;
  double peak = 0;
  nlohmann::json points = nlohmann::json::array();
  for (const auto& [step, success] : curve) {
    peak = std::max(peak, success);
    points.push_back({step, success});
  }
  run.result.result = {{"peak_success", peak},          {"final_success", curve.back().second},
                       {"mean_episode_length", length}, {"success_curve", points},
                       {"final_lift_rate", 0.5},        {"peak_lift_rate", 0.75},
                       {"preload_lift_rate", 0.1},      {"final_hold_rate", 0.4},
                       {"final_slip_rate", 0.2}};
  return run;
}

TEST(Study, MeanCurveAlignsSeedsByEvaluation) {
  const auto mean = MeanCurve({{{10, 0.2}, {20, 0.9}, {30, 0.6}}, {{12, 0.6}, {22, 0.6}}});
  ASSERT_EQ(mean.size(), 2u);  // as long as the shortest seed
  EXPECT_EQ(mean[0].step, 11);
  EXPECT_DOUBLE_EQ(mean[0].value.mean, 0.4);
  EXPECT_EQ(mean[1].value.n, 2);
  EXPECT_TRUE(MeanCurve({}).empty());
}

TEST(Study, SummaryIsPerVariantOverSucceededRuns) {
  // ours: mean curve 0.4, 0.75, 0.8 at steps 11, 21, 31; per-seed peaks 0.9 and 1.0.
  const auto summary =
      SummarizeStudy({MadeRun("ours", 0, {{10, 0.2}, {20, 0.9}, {30, 0.6}}, 50),
                      MadeRun("her", 0, {{10, 0}, {20, 0}, {30, 0}}, 100),
                      MadeRun("ours", 1, {{12, 0.6}, {22, 0.6}, {32, 1.0}}, 30),
                      MadeRun("ours", 2, {{10, 1.0}, {20, 1.0}, {30, 1.0}}, 10, /*ok=*/false)});
  ASSERT_EQ(summary.size(), 2u);
  EXPECT_EQ(summary[0].first, "ours");  // order of first appearance
  const VariantSummary& ours = summary[0].second;
  EXPECT_EQ(ours.runs, 3);
  EXPECT_EQ(ours.succeeded, 2);
  EXPECT_EQ(ours.seeds, (std::vector<uint64_t>{0, 1}));
  // The peak of the mean curve, not the mean of the peaks; its CI over {0.6, 1.0}:
  // s = 0.282843, t_{0.975, 1} = 12.706205, half-width 12.706205 · 0.282843 / √2 = 2.541241.
  EXPECT_DOUBLE_EQ(ours.peak_of_mean_success.mean, 0.8);
  EXPECT_EQ(ours.peak_step, 31);
  EXPECT_NEAR(ours.peak_of_mean_success.high, 0.8 + 2.541241, 1e-6);
  EXPECT_DOUBLE_EQ(ours.mean_of_seed_peak_success.mean, 0.95);
  EXPECT_EQ(ours.steps_to_90pct_of_peak, 21);  // 0.75 >= 0.9 · 0.8
  EXPECT_DOUBLE_EQ(ours.final_success.mean, 0.8);
  EXPECT_DOUBLE_EQ(ours.mean_episode_length.mean, 40);
  EXPECT_DOUBLE_EQ(ours.peak_lift_rate.mean, 0.75);
  EXPECT_DOUBLE_EQ(ours.final_hold_rate.mean, 0.4);
  EXPECT_DOUBLE_EQ(ours.final_slip_rate.mean, 0.2);
  EXPECT_EQ(ours.final_slip_rate.n, 2);
  const VariantSummary& her = summary[1].second;
  EXPECT_DOUBLE_EQ(her.peak_of_mean_success.mean, 0.0);
  EXPECT_EQ(her.steps_to_90pct_of_peak, -1);

  const nlohmann::json table = StudyTable(summary);
  const nlohmann::json& row = table["variants"]["ours"];
  EXPECT_EQ(row["n_seeds"], 2);
  EXPECT_EQ(row["peak_of_mean_success"]["step"], 31);
  // Issue 31: the table cuts a rate's interval to [0, 1] (0.8 ± 2.54 would be [-174 %, 334 %]);
  // a length's is left as it is.
  EXPECT_EQ(row["peak_of_mean_success"]["ci95"], nlohmann::json::array({0.0, 1.0}));
  for (const char* rate : {"final_success", "mean_of_seed_peak_success", "peak_lift_rate"}) {
    EXPECT_GE(row[rate]["ci95"][0].get<double>(), 0.0) << rate;
    EXPECT_LE(row[rate]["ci95"][1].get<double>(), 1.0) << rate;
  }
  EXPECT_LT(row["mean_episode_length"]["ci95"][0].get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(row["mean_of_seed_peak_success"]["mean"].get<double>(), 0.95);
  EXPECT_EQ(row["steps_to_90pct_of_peak"], 21);
  EXPECT_TRUE(table["variants"]["her"]["steps_to_90pct_of_peak"].is_null());
  EXPECT_TRUE(table["definitions"].contains("peak_of_mean_success"));
  EXPECT_DOUBLE_EQ(row["final_hold_rate"]["mean"].get<double>(), 0.4);
  EXPECT_DOUBLE_EQ(row["final_slip_rate"]["mean"].get<double>(), 0.2);
  EXPECT_TRUE(table["definitions"].contains("final_slip_rate"));
}

// A tiny study's options: 2 variants × 2 seeds over a tiny prior, two runs at a time.
StudyOptions TinyStudy() {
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
  EXPECT_EQ(p.outcome, RunOutcome::kSucceeded) << p.error.ToString();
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
  return options;
}

TEST(Study, RunsVariantsTimesSeedsOverOnePrior) {
  StudyOptions options = TinyStudy();
  ASSERT_FALSE(options.prior_checkpoint.empty());
  int reported = 0;
  options.on_run = [&](const StudyRun&) { ++reported; };
  auto two = RunStudy(options);
  ASSERT_TRUE(two.ok()) << two.status().message();
  const StudyResult& r = *two;
  EXPECT_EQ(reported, 4);
  ASSERT_EQ(r.runs.size(), 4u);
  EXPECT_EQ(r.runs[1].variant, "ours");
  EXPECT_EQ(r.runs[1].seed, 4u);
  ASSERT_EQ(r.summary.size(), 2u);
  for (const StudyRun& run : r.runs) {
    ASSERT_EQ(run.result.outcome, RunOutcome::kSucceeded) << run.result.error.ToString();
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
  ASSERT_TRUE(one.ok());
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(one->runs[i].result.result["success_curve"],
              r.runs[i].result.result["success_curve"]);
    EXPECT_EQ(one->runs[i].result.result["updates"], r.runs[i].result.result["updates"]);
  }

  // Bad runs are refused before any starts.
  options.variants = {"ours", "best"};
  auto bad = RunStudy(options);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("best/seed3: variant"), std::string::npos)
      << bad.status().message();
}

}  // namespace
}  // namespace needlerl::learner
