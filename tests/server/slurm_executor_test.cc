// The Slurm executor's reconciliation against a fake Slurm (fake_slurm.h).
#include "server/exec/slurm_executor.h"

#include <signal.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tests/server/fake_slurm.h"

namespace needlerl::server {
namespace {

using nlohmann::json;

TEST(SlurmTag, RoundTripsThroughNameAndComment) {
  SlurmTag tag{"d0a1", 42, 3};
  EXPECT_EQ(SlurmJobName(tag), "needlerl-d0a1-j42-a3");
  for (const std::string& text : {SlurmJobName(tag), SlurmComment(tag)}) {
    auto parsed = ParseSlurmTag(text);
    ASSERT_TRUE(parsed) << text;
    EXPECT_EQ(parsed->daemon_id, "d0a1");
    EXPECT_EQ(parsed->job_id, 42);
    EXPECT_EQ(parsed->attempt, 3);
  }
  for (const char* junk : {"", "myjob", "needlerl-", "needlerl-d0a1-j-a1", "needlerl-d0a1-j4-ax",
                           "needlerl daemon=d0a1 job=4", "needlerl daemon=D! job=4 attempt=1",
                           "needlerl-d0a1-j0-a1"}) {
    EXPECT_FALSE(ParseSlurmTag(junk)) << junk;
  }
}

TEST(SlurmTag, SqueueLinesKeepTheCommentWhole) {
  auto jobs = ParseSqueue("7|n|RUNNING|a|b\n\ngarbage\n8|m|PENDING|\n");
  ASSERT_EQ(jobs.size(), 2u);
  EXPECT_EQ(jobs[0].slurm_id, "7");
  EXPECT_EQ(jobs[0].comment, "a|b");
  EXPECT_EQ(jobs[1].state, "PENDING");
  EXPECT_TRUE(SlurmStateAlive("RUNNING"));
  EXPECT_FALSE(SlurmStateAlive("COMPLETED"));
  EXPECT_FALSE(SlurmStateAlive("FAILED"));
}

TEST_F(SlurmExecutorTest, SubmitsARunnableJobTaggedWithDaemonJobAndAttempt) {
  int64_t id = SubmitPrior();
  ASSERT_TRUE(executor_->ReconcileOnce());
  ASSERT_EQ(slurm_.submissions.size(), 1u);
  const auto& s = slurm_.submissions[0];
  EXPECT_EQ(s.name, "needlerl-d0a1-j" + std::to_string(id) + "-a1");
  EXPECT_EQ(s.comment, "needlerl daemon=d0a1 job=" + std::to_string(id) + " attempt=1");
  EXPECT_EQ(FakeSlurm::Flag(s.argv, "--cpus-per-task="), "2");
  EXPECT_EQ(FakeSlurm::Flag(s.argv, "--partition="), "gpu");
  EXPECT_NE(s.script.find("'/opt/needlerl/bin/needlerl' work --server 'http://head:8080' --job " +
                          std::to_string(id) + " --attempt 1 --token-file '/etc/needlerl/token'"),
            std::string::npos)
      << s.script;
  EXPECT_NE(s.script.find("#SBATCH --output=" + (dir_ / "slurm").string()), std::string::npos);
  Job job = Get(id);
  EXPECT_EQ(job.state, "running");
  EXPECT_EQ(job.lease_owner.value_or(""), "slurm:d0a1");
  EXPECT_TRUE(HasEvent(id, "submitted to Slurm as job 100"));
  // The next pass finds it pending: nothing new is submitted and its lease is renewed.
  double lease = *job.lease_expires;
  ASSERT_TRUE(executor_->ReconcileOnce());
  EXPECT_EQ(slurm_.submissions.size(), 1u);
  EXPECT_GE(*Get(id).lease_expires, lease);
  EXPECT_EQ(Get(id).state, "running");
  EXPECT_EQ(executor_->busy(), 1);
}

TEST_F(SlurmExecutorTest, AVanishedJobIsRequeuedAndResubmittedAsTheNextAttempt) {
  int64_t id = SubmitPrior();
  executor_->ReconcileOnce();
  slurm_.SetState("100", "RUNNING");
  slurm_.Vanish("100");
  ASSERT_TRUE(executor_->ReconcileOnce());
  EXPECT_TRUE(HasEvent(id, "its Slurm job vanished from squeue"));
  // The same pass resubmits it.
  ASSERT_EQ(slurm_.submissions.size(), 2u);
  EXPECT_EQ(slurm_.submissions[1].name, "needlerl-d0a1-j" + std::to_string(id) + "-a2");
  EXPECT_EQ(Get(id).attempts, 2);
  EXPECT_EQ(Get(id).state, "running");
}

TEST_F(SlurmExecutorTest, AJobThatEndedWithoutReportingIsRequeued) {
  int64_t id = SubmitPrior();
  executor_->ReconcileOnce();
  slurm_.SetState("100", "FAILED");
  executor_->ReconcileOnce();
  EXPECT_TRUE(HasEvent(id, "Slurm job 100 ended FAILED without reporting"));
  EXPECT_EQ(slurm_.submissions.size(), 2u);
}

TEST_F(SlurmExecutorTest, MatchesByTagNotBySlurmId) {
  int64_t id = SubmitPrior();
  executor_->ReconcileOnce();
  // The controller restarted and gave id 100 to someone else's job: ours is gone.
  slurm_.jobs["100"] = {"100", "someone-else", "RUNNING", "their comment"};
  executor_->ReconcileOnce();
  EXPECT_TRUE(HasEvent(id, "vanished"));
  EXPECT_EQ(Get(id).attempts, 2);
  // Another daemon's job with our job id's tag is not ours either.
  slurm_.jobs["101"].comment = "needlerl daemon=other job=" + std::to_string(id) + " attempt=2";
  slurm_.jobs["101"].name = "x";
  executor_->ReconcileOnce();
  EXPECT_EQ(Get(id).attempts, 3);
  EXPECT_TRUE(slurm_.cancelled.empty()) << "scancelled a job that is not ours";
}

TEST_F(SlurmExecutorTest, AttemptsAreBoundedThenTheJobFailsAsWorkerLost) {
  int64_t id = SubmitPrior(2);
  executor_->ReconcileOnce();
  slurm_.Vanish("100");
  executor_->ReconcileOnce();  // attempt 2 submitted as 101
  slurm_.Vanish("101");
  executor_->ReconcileOnce();
  Job job = Get(id);
  EXPECT_EQ(job.state, "failed");
  EXPECT_EQ(job.error_reason.value_or(""), "worker_lost");
  EXPECT_NE(job.error_message.value_or("").find("vanished"), std::string::npos);
  EXPECT_EQ(slurm_.submissions.size(), 2u);
}

TEST_F(SlurmExecutorTest, CancellingARunningJobScancelsItsSlurmJob) {
  int64_t id = SubmitPrior();
  executor_->ReconcileOnce();
  slurm_.SetState("100", "RUNNING");
  ASSERT_TRUE(store_->queue().Cancel(id).ok());
  executor_->ReconcileOnce();
  ASSERT_EQ(slurm_.cancelled.size(), 1u);
  EXPECT_EQ(slurm_.cancelled[0], "100");
  EXPECT_EQ(Get(id).state, "cancelled");
  EXPECT_EQ(slurm_.submissions.size(), 1u);
}

TEST_F(SlurmExecutorTest, AStaleAttemptStillInSlurmIsScancelledAfterItsGrace) {
  int64_t id = SubmitPrior();
  executor_->ReconcileOnce();
  slurm_.SetState("100", "RUNNING");
  // The daemon gave up on attempt 1 (its lease ran out) while Slurm still runs it: it is given
  // 30 s to end by itself (a step that has just reported is exiting).
  Claim claim{id, "slurm:d0a1", 1, "prior", {}};
  ASSERT_EQ(store_->queue().Abandon(claim, "test"), JobQueue::Abandoned::kRequeued);
  executor_->ReconcileOnce();
  EXPECT_TRUE(slurm_.cancelled.empty());
  EXPECT_EQ(slurm_.submissions.size(), 2u);
  // With no grace, the next pass scancels it.
  SlurmOptions o;
  o.daemon_id = "d0a1";
  o.sbatch = "fake-sbatch";
  o.squeue = "fake-squeue";
  o.scancel = "fake-scancel";
  o.data_dir = dir_;
  o.stale_grace = std::chrono::milliseconds(0);
  SlurmExecutor impatient(*store_, o,
                          [this](const std::vector<std::string>& argv, const std::string& input) {
                            return slurm_(argv, input);
                          });
  impatient.ReconcileOnce();
  EXPECT_EQ(slurm_.cancelled, std::vector<std::string>{"100"});
}

TEST_F(SlurmExecutorTest, ARunningStepThatStopsRenewingItsLeaseIsScancelledAndRequeued) {
  int64_t id = SubmitPrior();
  executor_->ReconcileOnce();
  slurm_.SetState("100", "RUNNING");
  Claim claim{id, "slurm:d0a1", 1, "prior", {}};
  ASSERT_TRUE(store_->queue().RenewLease(claim, -1, nullptr));  // expired a second ago
  executor_->ReconcileOnce();
  EXPECT_EQ(slurm_.cancelled, std::vector<std::string>{"100"});
  EXPECT_TRUE(HasEvent(id, "stopped renewing its lease"));
  EXPECT_EQ(Get(id).attempts, 2);
}

TEST_F(SlurmExecutorTest, SbatchFailuresUseUpAttemptsAndNameTheError) {
  slurm_.fail_sbatch = true;
  int64_t id = SubmitPrior(2);
  executor_->ReconcileOnce();
  EXPECT_EQ(Get(id).state, "queued");
  EXPECT_TRUE(HasEvent(id, "sbatch failed (exit 1): sbatch: error: Batch job submission failed"));
  // Submissions pause after a failure (5 s here): the next pass leaves the job queued.
  executor_->ReconcileOnce();
  EXPECT_EQ(Get(id).state, "queued");
  EXPECT_EQ(Get(id).attempts, 1);
  EXPECT_EQ(slurm_.calls.size(), 3u);  // squeue, sbatch, squeue
}

TEST_F(SlurmExecutorTest, SbatchFailuresAreBoundedByTheJobsAttempts) {
  SlurmOptions o;
  o.daemon_id = "d0a1";
  o.sbatch = "fake-sbatch";
  o.squeue = "fake-squeue";
  o.scancel = "fake-scancel";
  o.data_dir = dir_;
  o.sbatch_backoff = std::chrono::milliseconds(0);
  SlurmExecutor executor(*store_, o,
                         [this](const std::vector<std::string>& argv, const std::string& input) {
                           return slurm_(argv, input);
                         });
  slurm_.fail_sbatch = true;
  int64_t id = SubmitPrior(2);
  executor.ReconcileOnce();
  executor.ReconcileOnce();
  EXPECT_EQ(Get(id).state, "failed");
  EXPECT_EQ(Get(id).error_reason.value_or(""), "worker_lost");
  EXPECT_NE(Get(id).error_message.value_or("").find("sbatch failed"), std::string::npos);
}

TEST_F(SlurmExecutorTest, NothingIsReconciledWhileSqueueFails) {
  int64_t id = SubmitPrior();
  executor_->ReconcileOnce();
  slurm_.fail_squeue = true;
  slurm_.Vanish("100");
  EXPECT_FALSE(executor_->ReconcileOnce());
  EXPECT_EQ(Get(id).attempts, 1);
  EXPECT_EQ(Get(id).state, "running");
}

TEST_F(SlurmExecutorTest, AnAblationIsSummarisedInTheDaemonOnceItsRunsEnd) {
  NewJob root;
  root.kind = "ablation";
  root.name = "study";
  root.spec = {{"kind", "ablation"}};
  NewJob child;
  child.kind = "target";
  child.name = "c";
  child.spec = {{"kind", "target"}, {"stage", "target"}, {"variant", "ours"}, {"seed", 0}};
  int64_t study = store_->queue().Submit(root, {child})->id;
  executor_->ReconcileOnce();
  ASSERT_EQ(slurm_.submissions.size(), 1u);  // the child only
  int64_t child_id = Get(study).children.at(0);
  Claim claim{child_id, "slurm:d0a1", 1, "target", {}};
  ASSERT_TRUE(store_->queue().Finish(claim, Ending::kSucceeded,
                                     json{{"peak_success", 0.5}, {"final_success", 0.4}}));
  slurm_.SetState("100", "COMPLETED");
  executor_->ReconcileOnce();
  EXPECT_EQ(slurm_.submissions.size(), 1u);
  EXPECT_EQ(Get(study).state, "succeeded");
}

TEST_F(SlurmExecutorTest, ARestartedDaemonAdoptsItsSlurmJobsAndLeavesOthersAlone) {
  int64_t id = SubmitPrior();
  executor_->ReconcileOnce();
  slurm_.SetState("100", "RUNNING");
  // A new executor with the same daemon id (the id persists in the data directory).
  SlurmOptions o;
  o.daemon_id = "d0a1";
  o.sbatch = "fake-sbatch";
  o.squeue = "fake-squeue";
  o.scancel = "fake-scancel";
  o.data_dir = dir_;
  auto run = [this](const std::vector<std::string>& argv, const std::string& input) {
    return slurm_(argv, input);
  };
  SlurmExecutor restarted(*store_, o, run);
  ASSERT_TRUE(restarted.ReconcileOnce());
  EXPECT_EQ(Get(id).state, "running");
  EXPECT_EQ(Get(id).attempts, 1);
  EXPECT_EQ(slurm_.submissions.size(), 1u);
  EXPECT_TRUE(slurm_.cancelled.empty());
  // A daemon with another id sees nothing of its own and touches nothing.
  o.daemon_id = "ffff";
  SlurmExecutor stranger(*store_, o, run);
  ASSERT_TRUE(stranger.ReconcileOnce());
  EXPECT_EQ(Get(id).attempts, 1);
  EXPECT_TRUE(slurm_.cancelled.empty());
}

TEST_F(SlurmExecutorTest, AnAblationsRunsReadyTogetherGoInAsOneJobArray) {
  NewJob root;
  root.kind = "ablation";
  root.name = "study";
  root.spec = {{"kind", "ablation"}};
  std::vector<NewJob> children(3);
  for (int i = 0; i < 3; ++i) {
    children[i].kind = "target";
    children[i].name = "c" + std::to_string(i);
    children[i].spec = {{"kind", "target"}, {"variant", "ours"}, {"seed", i}};
  }
  int64_t study = store_->queue().Submit(root, children)->id;
  const std::vector<int64_t> ids = Get(study).children;
  ASSERT_EQ(ids.size(), 3u);
  SubmitPrior();  // a job of its own, submitted alone
  ASSERT_TRUE(executor_->ReconcileOnce());
  ASSERT_EQ(slurm_.submissions.size(), 2u);
  const FakeSlurm::Submission array = slurm_.submissions[1];  // a copy: more come
  EXPECT_EQ(FakeSlurm::Flag(array.argv, "--array="), "0-2");
  std::string list;
  for (int64_t id : ids) list += (list.empty() ? "" : ",") + std::to_string(id) + ":1";
  EXPECT_EQ(array.comment, "needlerl daemon=d0a1 array=" + list);
  // Each task runs its own job: the script picks it by $SLURM_ARRAY_TASK_ID.
  EXPECT_NE(array.script.find("--job $(set -- " + std::to_string(ids[0]) + " " +
                              std::to_string(ids[1]) + " " + std::to_string(ids[2]) +
                              "; shift \"$SLURM_ARRAY_TASK_ID\"; echo \"$1\")"),
            std::string::npos)
      << array.script;
  EXPECT_TRUE(HasEvent(ids[1], "submitted to Slurm as job 101_1 (in an array of 3"));
  EXPECT_EQ(store_->queue().SlurmRuns(ids[2]).at(0).slurm_id, "101_2");
  // The tasks are reconciled one by one, by their index in the array's tag.
  slurm_.SetState("101_0", "RUNNING");
  slurm_.Vanish("101_1");
  ASSERT_TRUE(executor_->ReconcileOnce());
  EXPECT_EQ(Get(ids[0]).attempts, 1);
  EXPECT_TRUE(HasEvent(ids[1], "vanished"));
  EXPECT_EQ(Get(ids[1]).attempts, 2);
  EXPECT_EQ(Get(ids[2]).attempts, 1);
  EXPECT_EQ(slurm_.submissions.size(), 3u);  // the lost one alone
  EXPECT_EQ(FakeSlurm::Flag(slurm_.submissions[2].argv, "--array="), "");
  EXPECT_EQ(*SlurmTagOf({"101_2", "x", "RUNNING", array.comment}), (SlurmTag{"d0a1", ids[2], 1}));
  EXPECT_FALSE(SlurmTagOf({"101_3", "x", "RUNNING", array.comment}));
  EXPECT_FALSE(SlurmTagOf({"101_[0-2]", "x", "PENDING", array.comment}));
}

TEST(RunCommand, FeedsStdinAndCapturesBothStreams) {
  CommandResult r = RunCommand({"sh", "-c", "cat; echo oops >&2; exit 3"}, "hello\n");
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_EQ(r.out, "hello\n");
  EXPECT_EQ(r.err, "oops\n");
  const CommandResult missing = RunCommand({"/nonexistent/tool"}, "");
  EXPECT_EQ(missing.exit_code, 127);
  EXPECT_NE(missing.err.find("cannot execute /nonexistent/tool"), std::string::npos) << missing.err;
}

TEST(RunCommand, TheToolStartsWithNoSignalBlockedAndSigpipeDefault) {
  // The daemon blocks signals in its threads and ignores SIGPIPE; a tool must not inherit that.
  sigset_t block, old;
  sigemptyset(&block);
  sigaddset(&block, SIGTERM);
  sigaddset(&block, SIGINT);
  ASSERT_EQ(pthread_sigmask(SIG_BLOCK, &block, &old), 0);
  const CommandResult r = RunCommand({"grep", "-E", "^Sig(Blk|Ign)", "/proc/self/status"}, "");
  pthread_sigmask(SIG_SETMASK, &old, nullptr);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  unsigned long long blocked = ~0ull, ignored = ~0ull;
  ASSERT_EQ(std::sscanf(r.out.c_str(), "SigBlk: %llx SigIgn: %llx", &blocked, &ignored), 2)
      << r.out;
  EXPECT_EQ(blocked, 0u) << r.out;
  EXPECT_EQ(ignored & (1ull << (SIGPIPE - 1)), 0u) << r.out;
}

}  // namespace
}  // namespace needlerl::server
