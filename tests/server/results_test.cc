// Tests of metric downsampling and the ablation report's statistics.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "server/jobs/report.h"
#include "server/store/downsample.h"

namespace needlerl::server {
namespace {

TEST(DownsamplerTest, KeepsEverythingUnderTheLimit) {
  Downsampler d(3, 10, 30, 10);
  d.Add(10, 1);
  d.Add(20, 2);
  d.Add(30, 3);
  EXPECT_FALSE(d.downsampled());
  EXPECT_EQ(d.Finish().size(), 3u);
}

TEST(DownsamplerTest, BoundsPointsAndKeepsExtremes) {
  constexpr int kCount = 100000;
  Downsampler d(kCount, 0, kCount - 1, 1000);
  for (int i = 0; i < kCount; ++i) {
    double v = std::sin(i * 0.001);
    if (i == 31337) v = 50;   // a spike
    if (i == 77777) v = -50;  // a dip
    d.Add(i, v);
  }
  auto points = d.Finish();
  EXPECT_TRUE(d.downsampled());
  EXPECT_LE(points.size(), 1000u);
  EXPECT_GE(points.size(), 900u);
  EXPECT_TRUE(std::is_sorted(points.begin(), points.end()));
  EXPECT_NE(std::find(points.begin(), points.end(), std::make_pair(int64_t{31337}, 50.0)),
            points.end());
  EXPECT_NE(std::find(points.begin(), points.end(), std::make_pair(int64_t{77777}, -50.0)),
            points.end());
}

TEST(ReportTest, MeanAndStudentTInterval) {
  MeanCi ci = MeanWithCi({1.0, 2.0, 3.0});
  EXPECT_EQ(ci.n, 3);
  EXPECT_DOUBLE_EQ(ci.mean, 2.0);
  // s = 1, t(2) = 4.302653: half-width 4.302653 / sqrt(3).
  EXPECT_NEAR(ci.high - ci.mean, 2.484138, 1e-6);
  EXPECT_NEAR(ci.mean - ci.low, 2.484138, 1e-6);
  MeanCi one = MeanWithCi({0.7});
  EXPECT_EQ(one.low, 0.7);
  EXPECT_EQ(one.high, 0.7);
  EXPECT_NEAR(StudentT975(100), 1.984, 5e-4);
}

TEST(ReportTest, IsTheLearnersStudyTableOverSucceededTargets) {
  auto run = [](int64_t id, const char* variant, int seed, const char* state,
                std::vector<double> curve) {
    Job j;
    j.id = id;
    j.kind = "target";
    j.state = state;
    j.spec = {{"variant", variant}, {"seed", seed}};
    if (std::string(state) == "succeeded") {
      nlohmann::json points = nlohmann::json::array();
      for (size_t k = 0; k < curve.size(); ++k) points.push_back({10 * (k + 1), curve[k]});
      j.result = {{"peak_success", *std::max_element(curve.begin(), curve.end())},
                  {"final_success", curve.back()},
                  {"mean_episode_length", 10},
                  {"success_curve", points},
                  {"final_lift_rate", 0.5},
                  {"peak_lift_rate", 1.0},
                  {"preload_lift_rate", 0.25}};
    }
    return j;
  };
  Job prior;
  prior.kind = "prior";
  prior.state = "succeeded";
  // Newest first, as JobQueue::List returns them.
  auto report = AblationReport({run(5, "her", 1, "running", {}), run(4, "her", 0, "failed", {}),
                                run(3, "ours", 1, "succeeded", {0.4, 1.0}),
                                run(2, "ours", 0, "succeeded", {0.8, 0.6}), prior});
  EXPECT_EQ(report["total"], 4);
  EXPECT_EQ(report["finished"], 3);
  EXPECT_FALSE(report["complete"].get<bool>());
  const nlohmann::json& ours = report["variants"]["ours"];
  EXPECT_EQ(ours["seeds"], (nlohmann::json{0, 1}));
  // Mean curve 0.6, 0.8: its peak 0.8 at step 20; the per-seed peaks 0.8 and 1.0 average 0.9.
  EXPECT_NEAR(ours["peak_of_mean_success"]["mean"].get<double>(), 0.8, 1e-12);
  EXPECT_EQ(ours["peak_of_mean_success"]["step"], 20);
  EXPECT_NEAR(ours["mean_of_seed_peak_success"]["mean"].get<double>(), 0.9, 1e-12);
  EXPECT_NEAR(ours["final_lift_rate"]["mean"].get<double>(), 0.5, 1e-12);
  EXPECT_NEAR(ours["preload_lift_rate"]["mean"].get<double>(), 0.25, 1e-12);
  EXPECT_EQ(report["variants"]["her"]["succeeded"], 0);
  EXPECT_EQ(report["variants"]["her"]["peak_of_mean_success"]["n"], 0);
}

}  // namespace
}  // namespace needlerl::server
