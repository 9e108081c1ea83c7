// Tests of metric downsampling and the ablation report's statistics.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "server/downsample.h"
#include "server/report.h"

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
  // s = 1, t(2) = 4.303: half-width 4.303 / sqrt(3).
  EXPECT_NEAR(ci.high - ci.mean, 4.303 / std::sqrt(3.0), 1e-9);
  EXPECT_NEAR(ci.mean - ci.low, 4.303 / std::sqrt(3.0), 1e-9);
  MeanCi one = MeanWithCi({0.7});
  EXPECT_EQ(one.low, 0.7);
  EXPECT_EQ(one.high, 0.7);
  EXPECT_NEAR(StudentT975(100), 1.96, 1e-9);
}

TEST(ReportTest, GroupsSucceededRunsByVariant) {
  auto run = [](const char* variant, int seed, const char* state, double peak) {
    Job j;
    j.kind = "target";
    j.state = state;
    j.spec = {{"variant", variant}, {"seed", seed}};
    if (std::string(state) == "succeeded") {
      j.result = {{"peak_success", peak}, {"final_success", peak}, {"mean_episode_length", 10}};
    }
    return j;
  };
  Job prior;
  prior.kind = "prior";
  prior.state = "succeeded";
  auto report =
      AblationReport({prior, run("ours", 0, "succeeded", 0.8), run("ours", 1, "succeeded", 1.0),
                      run("her", 0, "failed", 0), run("her", 1, "running", 0)});
  EXPECT_EQ(report["total"], 4);
  EXPECT_EQ(report["finished"], 3);
  EXPECT_FALSE(report["complete"].get<bool>());
  EXPECT_NEAR(report["variants"]["ours"]["peak_success"]["mean"].get<double>(), 0.9, 1e-12);
  EXPECT_EQ(report["variants"]["her"]["succeeded"], 0);
  EXPECT_EQ(report["variants"]["her"]["peak_success"]["n"], 0);
}

}  // namespace
}  // namespace needlerl::server
