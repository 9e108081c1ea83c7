// How `needlerl job` prints for a person (client/format.h): both time forms the API may use,
// durations, progress, tables, and an ablation's report as Markdown and CSV.
#include "client/format.h"

#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace needlerl::client {
namespace {

using nlohmann::json;

TEST(Time, UnixSecondsAndRfc3339NameTheSameInstant) {
  // 2026-12-20T10:00:03.25Z
  const double unix_s = 1797760803.25;
  EXPECT_DOUBLE_EQ(*TimeSeconds(json(unix_s)), unix_s);
  EXPECT_DOUBLE_EQ(*TimeSeconds(json("2026-12-20T10:00:03.25Z")), unix_s);
  EXPECT_DOUBLE_EQ(*TimeSeconds(json("2026-12-20T11:00:03.25+01:00")), unix_s);
  EXPECT_DOUBLE_EQ(*TimeSeconds(json("2026-12-20T05:30:03.25-04:30")), unix_s);
  EXPECT_DOUBLE_EQ(*TimeSeconds(json("2026-12-20 10:00:03.25z")), unix_s);
  EXPECT_EQ(FormatTime(json(unix_s)), FormatTime(json("2026-12-20T10:00:03Z")));
}

TEST(Time, NothingForNullOrMalformed) {
  EXPECT_FALSE(TimeSeconds(json()).has_value());
  EXPECT_FALSE(TimeSeconds(json("yesterday")).has_value());
  EXPECT_FALSE(TimeSeconds(json("2026-12-20")).has_value());
  EXPECT_EQ(FormatTime(json()), "-");
}

TEST(Format, DurationsAndProgress) {
  EXPECT_EQ(FormatDuration(12.34), "12.3s");
  EXPECT_EQ(FormatDuration(187), "3m 07s");
  EXPECT_EQ(FormatDuration(7500), "2h 05m");
  EXPECT_EQ(FormatDuration(-1), "-");
  EXPECT_EQ(FormatProgress({{"steps_done", 1200}, {"steps_total", 30000}}), "1200/30000 (4%)");
  EXPECT_EQ(FormatProgress({{"steps_done", 5}, {"steps_total", 10}, {"eta_s", 187.0}}),
            "5/10 (50%), eta 3m 07s");
  EXPECT_EQ(FormatProgress({{"steps_done", 0}, {"steps_total", 0}}), "-");
}

TEST(Format, TableAlignsColumnsOnTheWidestCell) {
  Table t({"ID", "STATE"});
  t.Add({"12", "succeeded"});
  t.Add({"3", "queued"});
  std::ostringstream out;
  t.Print(out);
  EXPECT_EQ(out.str(), "ID  STATE\n12  succeeded\n3   queued\n");
}

json Report() {
  return {{"job_id", 7},
          {"state", "succeeded"},
          {"finished", 2},
          {"total", 2},
          {"variants",
           {{"her",
             {{"runs", 1},
              {"succeeded", 1},
              {"peak_of_mean_success", {{"mean", 0.1}, {"ci95", {0.1, 0.1}}, {"step", 500}}},
              {"final_success", {{"mean", 0.05}, {"ci95", {0.0, 0.1}}}},
              {"mean_episode_length", {{"mean", 99.5}, {"ci95", nullptr}}}}},
            {"ours, v2",
             {{"runs", 2},
              {"succeeded", 2},
              {"peak_of_mean_success", {{"mean", 0.9}, {"ci95", {0.8, 1.0}}, {"step", 1500}}},
              {"final_success", {{"mean", 0.85}, {"ci95", {0.7, 1.0}}}},
              {"mean_episode_length", {{"mean", 20.25}, {"ci95", {18.0, 22.5}}}}}}}}};
}

TEST(Report, MarkdownHasARowPerVariantWithMeansAndIntervals) {
  const std::string md = ReportMarkdown(Report());
  EXPECT_NE(md.find("| her | 1/1 | 0.10 [0.10, 0.10] | 500 | 0.05 [0.00, 0.10] | 99.5 |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| ours, v2 | 2/2 | 0.90 [0.80, 1.00] | 1500 |"), std::string::npos) << md;
}

TEST(Report, CsvQuotesAndSplitsEachStatistic) {
  const std::string csv = ReportCsv(Report());
  std::istringstream lines(csv);
  std::string header, her, ours;
  std::getline(lines, header);
  std::getline(lines, her);
  std::getline(lines, ours);
  EXPECT_EQ(header.rfind("variant,runs,succeeded,peak_step,peak_of_mean_success_mean,", 0), 0u);
  EXPECT_EQ(her, "her,1,1,500,0.1,0.1,0.1,0.05,0.0,0.1,99.5,,");
  EXPECT_EQ(ours.rfind("\"ours, v2\",2,2,1500,0.9,0.8,1.0,", 0), 0u) << ours;
}

}  // namespace
}  // namespace needlerl::client
