// Tests of the queue's policy (server/jobs/job_service.h): a study is summarised by the queue once
// its runs have ended and never handed to an executor; a summary cut off by a restart is
// requeued and done by the next claim.
#include "server/jobs/job_service.h"

#include <gtest/gtest.h>

#include <string>

#include "server/store/job_log.h"
#include "tests/server/temp_dir.h"

namespace needlerl::server {
namespace {

using nlohmann::json;

// A study of `runs` targets (no prior of its own), submitted to `store`; its id.
int64_t SubmitStudy(Store& store, int runs, int priority = 0) {
  NewJob root;
  root.kind = "ablation";
  root.spec = {{"kind", "ablation"}};
  root.priority = priority;
  std::vector<NewJob> children;
  for (int seed = 0; seed < runs; ++seed) {
    NewJob run;
    run.kind = "target";
    run.spec = {{"kind", "target"}, {"variant", "ours"}, {"seed", seed}};
    run.priority = priority;
    children.push_back(run);
  }
  return store.Submit(root, children)->id;
}

json ResultWithPeak(double peak) {
  return {
      {"peak_success", peak}, {"final_success", peak}, {"mean_episode_length", 10}, {"steps", 100}};
}

TEST(JobServiceTest, AStudyIsSummarisedByTheQueueNeverClaimed) {
  TempDir dir("service");
  Store store(dir.File("s.db"));
  const int64_t study = SubmitStudy(store, 2);
  const Claim a = *ClaimRunnable(store, "w", 30);
  const Claim b = *ClaimRunnable(store, "w", 30);
  EXPECT_NE(a.kind, "ablation");
  EXPECT_NE(b.kind, "ablation");
  FinishJob(store, a, Ending::kSucceeded, ResultWithPeak(1.0));
  EXPECT_FALSE(ClaimRunnable(store, "w", 30));
  EXPECT_EQ(store.Get(study)->state, "waiting");
  FinishJob(store, b, Ending::kFailed, nullptr, "diverged", "NaN");
  // The last run ended: the next claim finds no run, and the study has its report.
  EXPECT_FALSE(ClaimRunnable(store, "w", 30));
  const Job done = *store.Get(study);
  EXPECT_EQ(done.state, "succeeded");
  EXPECT_EQ(done.result["variants"]["ours"]["succeeded"], 1);
  EXPECT_EQ(done.result["complete"], true);
}

TEST(JobServiceTest, AStudyWithNoSuccessfulRunFails) {
  TempDir dir("service");
  Store store(dir.File("s.db"));
  const int64_t study = SubmitStudy(store, 1);
  FinishJob(store, *ClaimRunnable(store, "w", 30), Ending::kFailed, nullptr, "diverged", "NaN");
  EXPECT_EQ(SummarizeReadyStudies(store), 1);
  const Job done = *store.Get(study);
  EXPECT_EQ(done.state, "failed");
  EXPECT_EQ(done.error_message, "no run of the study succeeded");
  EXPECT_TRUE(done.result.is_object());  // the report says what failed
}

TEST(JobServiceTest, AReadyStudyDoesNotHoldUpTheRunsBehindIt) {
  TempDir dir("service");
  Store store(dir.File("s.db"));
  const int64_t study = SubmitStudy(store, 1, /*priority=*/9);
  FinishJob(store, *ClaimRunnable(store, "w", 30), Ending::kSucceeded, ResultWithPeak(0.5));
  NewJob prior;
  prior.kind = "prior";
  prior.spec = {{"kind", "prior"}};
  const int64_t run = store.Submit(prior)->id;
  const std::optional<Claim> next = ClaimRunnable(store, "w", 30);
  ASSERT_TRUE(next);
  EXPECT_EQ(next->job_id, run);
  EXPECT_EQ(store.Get(study)->state, "succeeded");
}

TEST(JobServiceTest, ASummaryCutOffByARestartIsRequeuedAndDoneByTheNextClaim) {
  TempDir dir("service");
  Store store(dir.File("s.db"));
  const int64_t study = SubmitStudy(store, 1);
  FinishJob(store, *ClaimRunnable(store, "w", 30), Ending::kSucceeded, ResultWithPeak(1.0));
  // A daemon took the study and died before finishing it.
  const std::string dead = std::string(kStudyOwnerPrefix) + "1";
  ASSERT_EQ(store.ClaimNext(dead, 60, Store::Claimable::kStudies)->job_id, study);
  EXPECT_EQ(store.Get(study)->state, "running");
  EXPECT_EQ(store.RecoverAfterRestart(kStudyOwnerPrefix), 1);
  EXPECT_FALSE(ClaimRunnable(store, "w", 30));
  EXPECT_EQ(store.Get(study)->state, "succeeded");
}

// Issue 31: a checkpoint the spec named reads "named by id", not "chosen on named by id".
TEST(JobServiceTest, AChoiceReadsAsWhatChoseIt) {
  EXPECT_EQ(ChosenOnWording("named by id"), ", named by id");
  EXPECT_EQ(ChosenOnWording("validation success_rate"), ", chosen on validation success_rate");
  CheckpointChoice named{CheckpointRow{}, "named by id", {}};
  named.row.id = 8;
  const std::string label = CheckpointChoiceLabel(named);
  EXPECT_NE(label.find(", named by id"), std::string::npos) << label;
  EXPECT_EQ(label.find("chosen on"), std::string::npos) << label;
}

}  // namespace
}  // namespace needlerl::server
