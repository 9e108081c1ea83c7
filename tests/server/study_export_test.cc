// The study artifact: `needlerl report` renders well-formed SVG (balanced XML, one line per
// variant, one band per variant with >= 2 seeds, bands clipped to the plot) and a table with the
// right numbers beside the paper's, from a fixture study directory; `needlerl export-study` reads
// a store filled with fake finished jobs, read-only while a writer holds it open, into a study
// directory that round-trips into the report.
#include "server/study/study_export.h"
#include "server/jobs/job_service.h"

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "learner/needle_task.h"
#include "server/common/files.h"
#include "server/jobs/report.h"
#include "server/store/db.h"
#include "tests/server/temp_dir.h"

namespace needlerl::server {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// A fresh directory, removed with everything in it at the end of the test.
std::string Read(const fs::path& path) { return ReadWholeFile(path).value_or(""); }

// Whether `svg` is balanced XML: every element closed in order, nothing after the root.
bool BalancedXml(const std::string& svg, std::string* why) {
  std::vector<std::string> open;
  size_t roots = 0;
  for (size_t i = svg.find('<'); i != std::string::npos; i = svg.find('<', i + 1)) {
    const size_t end = svg.find('>', i);
    if (end == std::string::npos) return *why = "unterminated tag", false;
    const std::string tag = svg.substr(i + 1, end - i - 1);
    if (tag.empty() || tag[0] == '?' || tag[0] == '!') continue;
    const std::string name =
        tag.substr(tag[0] == '/', tag.find_first_of(" /\n", 1) - (tag[0] == '/'));
    if (tag[0] == '/') {
      if (open.empty() || open.back() != name)
        return *why = "</" + name + "> closes nothing", false;
      open.pop_back();
    } else if (tag.back() != '/') {
      if (open.empty()) ++roots;
      open.push_back(name);
    }
  }
  if (!open.empty()) return *why = "<" + open.back() + "> is never closed", false;
  if (roots != 1) return *why = std::to_string(roots) + " root elements", false;
  return true;
}

int Count(const std::string& text, const std::string& what) {
  int n = 0;
  for (size_t i = text.find(what); i != std::string::npos; i = text.find(what, i + 1)) ++n;
  return n;
}

// A run of the fixture: success and episode length at steps 10k, 20k, 30k.
struct FakeRun {
  std::string variant;
  int seed;
  std::vector<double> success;
  double length;
};

json ResultOf(const FakeRun& r) {
  json curve = json::array();
  double peak = 0;
  for (size_t k = 0; k < r.success.size(); ++k) {
    curve.push_back({10000 * (k + 1), r.success[k]});
    peak = std::max(peak, r.success[k]);
  }
  return {{"peak_success", peak},
          {"final_success", r.success.back()},
          {"mean_episode_length", r.length},
          {"success_curve", curve},
          {"final_lift_rate", 0.5},
          {"final_hold_rate", 0.4},
          {"final_slip_rate", 0.1},
          {"preload_lift_rate", 0.25}};
}

std::string CurveCsv(const FakeRun& r) {
  std::string csv =
      "step,success_rate,mean_episode_length,mean_return,lift_rate,"
      "val_success_rate,wall_s\n";
  for (size_t k = 0; k < r.success.size(); ++k) {
    csv += std::to_string(10000 * (k + 1)) + "," + std::to_string(r.success[k]) + "," +
           std::to_string(r.length) + ",-40,0.5,,12\n";
  }
  return csv;
}

// ours: mean curve 0.3, 0.8, 0.7667 (peak 0.8 at 20k over {0.9, 0.8, 0.7}); her: two seeds at
// 0; her_demo: one seed; preload_only: two seeds, one failed run.
const std::vector<FakeRun> kFixture = {{"ours", 0, {0.2, 0.9, 0.8}, 40},
                                       {"ours", 1, {0.4, 0.8, 0.9}, 50},
                                       {"ours", 2, {0.3, 0.7, 0.6}, 60},
                                       {"her", 0, {0, 0, 0}, 100},
                                       {"her", 1, {0, 0, 0}, 100},
                                       {"her_demo", 0, {0.5, 1.0, 1.0}, 20},
                                       {"preload_only", 0, {0.4, 0.1, 0}, 90},
                                       {"preload_only", 1, {0.6, 0.2, 0}, 95}};

// Writes the fixture study into `study` and renders its report into study/figures.
void RenderFixtureStudy(const fs::path& study) {
  fs::create_directories(study / "curves");
  json runs = json::array();
  for (const FakeRun& r : kFixture) {
    const std::string file = "curves/" + r.variant + "_seed" + std::to_string(r.seed) + ".csv";
    ASSERT_TRUE(WriteFileAtomic(study / file, CurveCsv(r)).ok());
    runs.push_back({{"variant", r.variant},
                    {"seed", r.seed},
                    {"state", "succeeded"},
                    {"curve_file", file},
                    {"result", ResultOf(r)}});
  }
  runs.push_back(
      {{"variant", "preload_only"}, {"seed", 2}, {"state", "failed"}, {"result", nullptr}});
  // The targets' task, as the ablation's spec gives it: the report measures its test episodes.
  const json config = {
      {"eval_episodes", 20}, {"grasp", "friction"}, {"success_threshold_m", 0.005}};
  const json report = {
      {"ablation", {{"job", 7}, {"name", "fixture"}, {"spec", {{"config", config}}}}},
      {"prior", {{"job", 1}}},
      {"runs", runs}};
  ASSERT_TRUE(WriteFileAtomic(study / "report.json", report.dump()).ok());
  ASSERT_TRUE(WriteFileAtomic(study / "prior.csv",
                              "step,success_rate,val_success_rate,mean_episode_length\n"
                              "10000,0.5,0.4,20\n20000,1,0.9,8\n")
                  .ok());
  const Status error = RenderStudyReport(study, study / "figures");
  ASSERT_TRUE(error.ok()) << error.message();
}

TEST(StudyReport, FiguresAreWellFormed) {
  const TempDir temp("fixture");
  ASSERT_NO_FATAL_FAILURE(RenderFixtureStudy(temp.path()));
  const fs::path out = temp.path() / "figures";
  // Lines, and bands only where two or more seeds give an interval.
  struct Expected {
    const char* file;
    int series, bands;
  };
  for (const Expected& e :
       {Expected{"fig4a_success.svg", 3, 2}, Expected{"fig4b_episode_length.svg", 3, 2},
        Expected{"fig4c_ablation.svg", 3, 3}, Expected{"fig4d_prior.svg", 2, 0}}) {
    const std::string svg = Read(out / e.file);
    std::string why;
    EXPECT_TRUE(BalancedXml(svg, &why)) << e.file << ": " << why;
    EXPECT_EQ(Count(svg, "<path class=\"series\""), e.series) << e.file;
    EXPECT_EQ(Count(svg, "<polygon class=\"band\""), e.bands) << e.file;
    EXPECT_EQ(Count(svg, "<g class=\"legend\">"), 1) << e.file;
    EXPECT_NE(svg.find("environment steps"), std::string::npos) << e.file;
    // Every band point lies inside the plot area (y from 40 to 345 px): ours' interval, above
    // 1 at 20k, is clipped.
    const std::regex point(R"((\d+\.\d),(-?\d+\.\d))");
    for (std::sregex_iterator it(svg.begin(), svg.end(), point), end; it != end; ++it) {
      const double y = std::stod((*it)[2]);
      EXPECT_GE(y, 40.0) << e.file;
      EXPECT_LE(y, 345.0) << e.file;
    }
  }
  EXPECT_NE(Read(out / "fig4a_success.svg").find("data-series=\"ours (3 seeds)\""),
            std::string::npos);
}

TEST(StudyReport, TheTableHasTheNumbers) {
  const TempDir temp("fixture");
  ASSERT_NO_FATAL_FAILURE(RenderFixtureStudy(temp.path()));
  const fs::path out = temp.path() / "figures";

  // ours at 20k: {0.9, 0.8, 0.7}, s = 0.1, half-width 4.302653 · 0.1 / √3 = 0.248414; final
  // {0.8, 0.9, 0.6}: 0.766667 ± 0.379460; seed peaks {0.9, 0.9, 0.7}: 0.833333 ± 0.286844;
  // length {40, 50, 60}: 50 ± 24.841, over the kinematic minimum of the spec's 20 test episodes.
  const learner::TestEpisodeReference test =
      learner::MeasureTestEpisodes(
          {.pick_and_place = true, .success_threshold_m = 0.005, .grasp = "friction"}, 20)
          .value();
  const double minimum = test.kinematic_minimum_steps;
  char ratio[64];
  std::snprintf(ratio, sizeof ratio, "%.2f [%.2f, %.2f]", 50 / minimum, (50 - 24.841) / minimum,
                (50 + 24.841) / minimum);
  const std::string table = Read(out / "table.md");
  EXPECT_NE(table.find("| ours | 91.1 % | 80.0 % [55.2 %, 100.0 %] | 20000 | 76.7 % [38.7 %, "
                       "100.0 %] | 83.3 % [54.6 %, 100.0 %] | 50.0 [25.2, 74.8] | " +
                       std::string(ratio) +
                       " | 20000 | 50.0 % [50.0 %, 50.0 %] | 40.0 % [40.0 %, 40.0 %] | 10.0 % "
                       "[10.0 %, 10.0 %] | 25.0 % [25.0 %, 25.0 %] | 3 of 3 (0, 1, 2) |"),
            std::string::npos)
      << table;
  char minimum_text[32];
  std::snprintf(minimum_text, sizeof minimum_text, "kinematic minimum %.2f steps", minimum);
  EXPECT_NE(table.find("The 20 test episodes"), std::string::npos) << table;
  EXPECT_NE(table.find(minimum_text), std::string::npos) << table;
  EXPECT_GT(minimum, 6);  // a reach of 4 cm down alone takes 4
  EXPECT_NE(table.find("| her | 0.0 % | 0.0 % [0.0 %, 0.0 %] | 10000 |"), std::string::npos)
      << table;
  EXPECT_NE(table.find("| her_bc | 0.0 % | not run |"), std::string::npos) << table;
  // One seed has no interval (a [x, x] would read as certainty).
  EXPECT_NE(table.find("| her_demo | 87.4 % | 100.0 % (1 seed) | 20000 |"), std::string::npos)
      << table;
  EXPECT_NE(table.find("| preload_only | 42.0 % (then falls) | 50.0 %"), std::string::npos)
      << table;
  EXPECT_NE(table.find("2 of 3 (0, 1) |"), std::string::npos) << table;
  EXPECT_EQ(Count(table, "\n| "), 9);  // the header, the rule and the seven paper variants
}

TEST(StudyReport, ABrokenStudyDirectoryIsAnErrorNamingTheFile) {
  const TempDir temp("broken");
  const fs::path& study = temp.path();
  Status error = RenderStudyReport(study, study / "out");
  ASSERT_FALSE(error.ok());
  EXPECT_NE(error.message().find("report.json"), std::string::npos) << error.message();
  ASSERT_TRUE(WriteFileAtomic(study / "report.json",
                              R"({"runs": [{"variant": "ours", "seed": 0, "state": "succeeded",
                                "curve_file": "curves/missing.csv", "result": {}}]})")
                  .ok());
  error = RenderStudyReport(study, study / "out");
  ASSERT_FALSE(error.ok());
  EXPECT_NE(error.message().find("curves/missing.csv"), std::string::npos) << error.message();
}

// Fills `store` with a finished ablation: a prior whose test success peaks at step 200 and whose
// validation success peaks at step 100, then the fixture's ours and her runs on it. Returns the
// ablation's id.
int64_t FinishedAblation(Store& store) {
  NewJob root{.kind = "ablation", .name = "exported", .spec = {{"kind", "ablation"}}};
  std::vector<NewJob> children = {{.kind = "prior", .spec = {{"kind", "prior"}}}};
  for (const FakeRun& r : kFixture) {
    if (r.variant != "ours" && r.variant != "her") continue;
    children.push_back({.kind = "target",
                        .spec = {{"kind", "target"}, {"variant", r.variant}, {"seed", r.seed}},
                        .sibling_deps = {0},
                        .sibling_refs = {{"/prior", 0}}});
  }
  const int64_t id = store.queue().Submit(root, children)->id;
  // The prior: checkpoints at 100 and 200; validation prefers 100, test 200.
  Claim prior = *store.queue().ClaimNext("w", 60);
  EXPECT_TRUE(store.results().WriteProgress(prior, 200, 200,
                                            {{"eval/success_rate", 100, 0.5},
                                             {"val/success_rate", 100, 0.9},
                                             {"eval/success_rate", 200, 1.0},
                                             {"val/success_rate", 200, 0.6}}));
  EXPECT_TRUE(store.results().AddCheckpoint(prior, 100, "latest", "c/100", 1, "x"));
  EXPECT_TRUE(store.results().AddCheckpoint(prior, 200, "final", "c/200", 1, "x"));
  EXPECT_TRUE(store.queue().Finish(prior, Ending::kSucceeded, {{"peak_success", 1.0}}));
  // The targets, as the worker records them (prior_checkpoint: the validation choice).
  const json choice = CheckpointChoiceJson(*BestCheckpoint(store.results(), prior.job_id));
  for (const FakeRun& r : kFixture) {
    if (r.variant != "ours" && r.variant != "her") continue;
    Claim c = *store.queue().ClaimNext("w", 60);
    std::vector<MetricRow> metrics;
    for (size_t k = 0; k < r.success.size(); ++k) {
      const int64_t step = 10000 * static_cast<int64_t>(k + 1);
      metrics.push_back({"eval/success_rate", step, r.success[k]});
      metrics.push_back({"eval/mean_episode_length", step, r.length});
      metrics.push_back({"val/success_rate", step, r.success[k] / 2});
    }
    EXPECT_TRUE(store.results().WriteProgress(c, 30000, 30000, metrics));
    json result = ResultOf(r);
    result["prior_checkpoint"] = choice;
    EXPECT_TRUE(store.queue().Finish(c, Ending::kSucceeded, result));
  }
  return id;
}

TEST(ExportStudy, AStoreRoundTripsIntoTheReport) {
  const TempDir temp("store");
  const fs::path& dir = temp.path();
  Store daemon((dir / "needlerl.db").string());  // a writer keeps the store open throughout
  const int64_t id = FinishedAblation(daemon);
  Store reader((dir / "needlerl.db").string(), OpenMode::kReadOnly);
  EXPECT_THROW(reader.queue().AddEvent(id, "info", "read-only"), DbError);

  const fs::path study = dir / "study";
  const Status error = ExportStudy(reader, id, study);
  ASSERT_TRUE(error.ok()) << error.message();
  const json report = json::parse(Read(study / "report.json"));
  EXPECT_EQ(report["ablation"]["job"], id);
  EXPECT_EQ(report["ablation"]["name"], "exported");
  JobFilter filter;
  filter.parent_id = id;
  EXPECT_EQ(report["report"], AblationReport(daemon.queue().List(filter)));
  ASSERT_EQ(report["runs"].size(), 5u);
  for (const json& run : report["runs"]) {
    EXPECT_EQ(run["state"], "succeeded");
    EXPECT_EQ(run["prior_checkpoint"]["step"], 100);
    EXPECT_EQ(run["prior_checkpoint"]["chosen_on"], "validation success_rate");
  }
  EXPECT_EQ(report["runs"][0]["variant"], "ours");
  EXPECT_EQ(report["runs"][0]["curve_file"], "curves/ours_seed0.csv");
  EXPECT_EQ(Read(study / "curves/ours_seed1.csv"),
            "step,success_rate,mean_episode_length,mean_return,lift_rate,hold_rate,slip_rate,"
            "val_success_rate,wall_s\n"
            "10000,0.4,50,,,,,0.2,\n20000,0.8,50,,,,,0.4,\n30000,0.9,50,,,,,0.45,\n");
  EXPECT_EQ(Read(study / "prior.csv"),
            "step,success_rate,val_success_rate,mean_episode_length\n100,0.5,0.9,\n200,1,0.6,\n");

  // The exported directory renders: ours' row as in the fixture, the prior's choice below.
  const fs::path figures = dir / "figures";
  const Status rendered = RenderStudyReport(study, figures);
  ASSERT_TRUE(rendered.ok()) << rendered.message();
  const std::string table = Read(figures / "table.md");
  EXPECT_NE(table.find("| ours | 91.1 % | 80.0 % [55.2 %, 100.0 %] | 20000 |"), std::string::npos)
      << table;
  EXPECT_NE(table.find("step 100), chosen on validation success_rate 0.9"), std::string::npos)
      << table;
  EXPECT_EQ(Count(Read(figures / "fig4d_prior.svg"), "<path class=\"series\""), 2);

  // Errors name the job.
  EXPECT_NE(ExportStudy(reader, id + 100, study).message().find("does not exist"),
            std::string::npos);
  EXPECT_NE(ExportStudy(reader, id + 1, study).message().find("not an ablation"),
            std::string::npos);
}

}  // namespace
}  // namespace needlerl::server
