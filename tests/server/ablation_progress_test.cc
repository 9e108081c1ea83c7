// An ablation's state and progress as the server computes them over its children (issue 20):
// the fraction over every child's total from submission never goes back, the study reads
// "running" while its children run, counts k/N finished and failed, and reaches 1.
#include <gtest/gtest.h>

#include <chrono>
#include <string>
#include <thread>
#include <vector>

#include "server/jobs/job_progress.h"
#include "tests/server/server_fixture.h"

namespace needlerl::server {
namespace {

using nlohmann::json;

class AblationProgressTest : public ServerFixture {
 protected:
  // A study of a 20-step prior and 2 variants × 2 seeds of 20-step targets: 100 steps in all.
  int64_t SubmitStudy() {
    return Submit({{"kind", "ablation"},
                   {"name", "study"},
                   {"variants", {"ours", "her"}},
                   {"seeds", 2},
                   {"prior", {{"train", {{"config", {{"steps", 20}}}}}}},
                   {"config", {{"steps", 20}}}});
  }
  // The study as the list shows it.
  json Listed(int64_t id) {
    const json list = Get("/api/v1/jobs?kind=ablation");
    for (const json& job : list["jobs"]) {
      if (job["id"] == id) return job;
    }
    ADD_FAILURE() << "job " << id << " is not listed: " << list.dump();
    return json();
  }
};

TEST_F(AblationProgressTest, CountsEveryChildFromSubmission) {
  runner_.HoldAt(0);  // every run waits before its first step
  const int64_t id = SubmitStudy();
  json job = Get("/api/v1/jobs/" + std::to_string(id));
  EXPECT_EQ(job["progress"]["steps_total"], 100) << job.dump();
  EXPECT_EQ(job["progress"]["steps_done"], 0);
  EXPECT_DOUBLE_EQ(job["progress"]["fraction"].get<double>(), 0.0);
  EXPECT_EQ(job["progress"]["children"]["total"], 5);
  EXPECT_EQ(Listed(id)["progress"]["steps_total"], 100);
}

TEST_F(AblationProgressTest, RunsWhileAChildRunsAndNeverGoesBack) {
  runner_.FailSeed(1);  // both seed-1 targets fail
  runner_.HoldAt(10);   // every run waits at step 10 until released
  const int64_t id = SubmitStudy();
  // The prior holds at step 10: the study runs, 10 of 100 steps done, while the store still has
  // it waiting for its children.
  json job = WaitFor(id, [](const json& j) { return j["progress"]["steps_done"] == 10; });
  EXPECT_EQ(job["state"], "running");
  EXPECT_EQ(store_->queue().Get(id)->state, "waiting");
  EXPECT_DOUBLE_EQ(job["progress"]["fraction"].get<double>(), 0.1);
  EXPECT_TRUE(job["progress"]["eta_s"].is_number()) << job.dump();
  EXPECT_EQ(job["progress"]["children"],
            json({{"total", 5}, {"finished", 0}, {"running", 1}, {"failed", 0}}));
  const json listed = Listed(id);  // the list shows the same, not 0 %
  EXPECT_EQ(listed["state"], "running");
  EXPECT_EQ(listed["progress"]["steps_done"], 10);
  EXPECT_EQ(listed["progress"]["children"], job["progress"]["children"]);
  runner_.Release();

  // From here to the end: the fraction never decreases, and the study runs while any child does.
  std::vector<double> fractions;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (job["state"] != "succeeded" && std::chrono::steady_clock::now() < deadline) {
    job = Get("/api/v1/jobs/" + std::to_string(id));
    fractions.push_back(job["progress"]["fraction"].get<double>());
    if (job["progress"]["children"]["running"] > 0) {
      EXPECT_EQ(job["state"], "running") << job.dump();
    }
  }
  ASSERT_EQ(job["state"], "succeeded") << job.dump();
  for (size_t i = 1; i < fractions.size(); ++i) {
    EXPECT_GE(fractions[i], fractions[i - 1]) << "poll " << i;
  }
  EXPECT_DOUBLE_EQ(job["progress"]["fraction"].get<double>(), 1.0);
  EXPECT_EQ(job["progress"]["steps_done"], 100);
  EXPECT_EQ(job["progress"]["children"],
            json({{"total", 5}, {"finished", 5}, {"running", 0}, {"failed", 2}}));
  EXPECT_EQ(Listed(id)["progress"], job["progress"]);
}

// The computed view without a server: state, fraction and ETA from a summary.
TEST(JobViewTest, StudyStateAndEtaFromItsChildren) {
  Job study;
  study.kind = "ablation";
  study.state = "waiting";
  ChildrenSummary c;
  c.total = 4;
  c.steps_total = 400;
  c.runs.assign(4, ChildRun{"target", "queued", 0, 100, {}, {}});
  JobView view = ViewJob(study, &c, 1000);
  EXPECT_EQ(view.state, "waiting");  // nothing started
  EXPECT_DOUBLE_EQ(view.progress["fraction"].get<double>(), 0.0);
  EXPECT_TRUE(view.progress["eta_s"].is_null());
  // Two running for 10 s at 50 steps each (0.2 s a step); two queued: 300 steps to go at 0.2 s
  // on two slots.
  c.started = c.running = 2;
  c.steps_done = 100;
  for (int i = 0; i < 2; ++i) c.runs[i] = ChildRun{"target", "running", 50, 100, 990.0, {}};
  view = ViewJob(study, &c, 1000);
  EXPECT_EQ(view.state, "running");
  EXPECT_DOUBLE_EQ(view.progress["fraction"].get<double>(), 0.25);
  EXPECT_DOUBLE_EQ(view.progress["eta_s"].get<double>(), 30.0);
  // Between children (one finished, the next not yet claimed) the study still runs.
  c.running = 0;
  c.finished = 1;
  c.runs = {ChildRun{"target", "succeeded", 100, 100, 900.0, 950.0},
            ChildRun{"target", "queued", 0, 100, {}, {}}};
  view = ViewJob(study, &c, 1000);
  EXPECT_EQ(view.state, "running");
  EXPECT_DOUBLE_EQ(view.progress["eta_s"].get<double>(), 50.0);  // 100 steps at 0.5 s
  // A job that is not a study keeps its own progress.
  Job prior;
  prior.kind = "prior";
  prior.state = "running";
  prior.steps_done = 50;
  prior.steps_total = 200;
  prior.started_at = 900;
  view = ViewJob(prior, nullptr, 1000);
  EXPECT_DOUBLE_EQ(view.progress["eta_s"].get<double>(), 300.0);  // 100 s for a quarter
  EXPECT_FALSE(view.progress.contains("children"));
}

// Issue 31: the ETA the issue saw collapse from 57 min to 1 min when the prior finished (the
// targets' first steps, their preload, run fast) and then grow every poll. Measured on the
// study's finished targets it holds still; a kind with no measure borrows the others'.
TEST(JobViewTest, StudyEtaIsMeasuredOnTheRunsStillToGo) {
  const std::vector<ChildRun> prior_running = {
      {"prior", "running", 500, 1000, 0.0, {}},  // 0.1 s a step
      {"target", "waiting", 0, 2000, {}, {}},
      {"target", "waiting", 0, 2000, {}, {}}};
  // 500 prior steps and 4000 target steps (no target measured yet: the prior's rate).
  EXPECT_DOUBLE_EQ(*StudyEta(prior_running, 50.0), 450.0);
  // The targets just started: 1000 preload steps in 10 s; one target has finished at 0.5 s a
  // step over its whole run, which rules: (1000 + 1000) steps to go at 0.5 s on 2 slots.
  std::vector<ChildRun> runs = {{"prior", "succeeded", 1000, 1000, 0.0, 100.0},
                                {"target", "succeeded", 2000, 2000, 100.0, 1100.0},
                                {"target", "running", 1000, 2000, 1090.0, {}},
                                {"target", "running", 1000, 2000, 1090.0, {}}};
  EXPECT_DOUBLE_EQ(*StudyEta(runs, 1100.0), 500.0);
  // Ten seconds later, with nothing reported meanwhile, the estimate is the same.
  EXPECT_DOUBLE_EQ(*StudyEta(runs, 1110.0), 500.0);
  // No measure at all: no estimate.
  EXPECT_FALSE(StudyEta({{"target", "queued", 0, 100, {}, {}}}, 10.0).has_value());
  EXPECT_DOUBLE_EQ(RoundEta(4321), 4300);
  EXPECT_DOUBLE_EQ(RoundEta(47.4), 47);
}

// Issue 31: GET /jobs/{id}/curves answers every run of a study with its series in one request.
TEST_F(AblationProgressTest, AStudysCurvesComeInOneAnswer) {
  const int64_t id = SubmitStudy();
  WaitFor(id, [](const json& j) { return j["state"] == "succeeded"; });
  const json curves = Get("/api/v1/jobs/" + std::to_string(id) + "/curves?names=eval/success_rate");
  EXPECT_EQ(curves["job_id"], id);
  ASSERT_EQ(curves["runs"].size(), 4u) << curves.dump();  // the targets, not the prior
  for (const json& run : curves["runs"]) {
    EXPECT_EQ(run["state"], "succeeded");
    EXPECT_TRUE(run["variant"] == "ours" || run["variant"] == "her") << run.dump();
    ASSERT_TRUE(run["series"].contains("eval/success_rate")) << run.dump();
    EXPECT_EQ(run["series"].size(), 1u);
    const json metrics =
        Get("/api/v1/jobs/" + run["id"].dump() + "/metrics?names=eval/success_rate");
    EXPECT_EQ(run["series"]["eval/success_rate"], metrics["series"]["eval/success_rate"]);
  }
  EXPECT_FALSE(curves["names"].empty());
  int status = 0;
  const json refused = Get("/api/v1/jobs/" + std::to_string(id + 1) + "/curves", &status);
  EXPECT_EQ(status, 409) << refused.dump();  // the study's prior: not an ablation
}

}  // namespace
}  // namespace needlerl::server
