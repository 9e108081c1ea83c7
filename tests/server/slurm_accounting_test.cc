// How the Slurm executor reads a Slurm job's end (sacct, else scontrol) and what it does with
// it: requeue without an attempt, fail as out_of_memory, or use an attempt (fake_slurm.h).
#include "server/exec/slurm_accounting.h"

#include <fstream>

#include <gtest/gtest.h>

#include "tests/server/fake_slurm.h"

namespace needlerl::server {
namespace {

// `sacct --parsable2 --noheader -o JobID,JobName,State,ExitCode,NodeList,Elapsed,MaxRSS` as
// Slurm 22.05 prints it (written from its documented format: the test cluster has no slurmdbd):
// the allocation's line has no MaxRSS, its steps' lines do.
constexpr const char* kSacct =
    "100|needlerl-d0a1-j1-a1|OUT_OF_MEMORY|0:125|node7|00:01:02|\n"
    "100.batch|batch|OUT_OF_MEMORY|0:125|node7|00:01:02|1048576K\n"
    "100.extern|extern|COMPLETED|0:0|node7|00:01:02|1024K\n"
    "101|needlerl-d0a1-j2-a1|CANCELLED by 1000|0:0|None assigned|00:00:00|\n"
    "102|needlerl-d0a1-j3-a1|FAILED|75:0|node8|1-02:03:04|\n"
    "102.batch|batch|FAILED|75:0|node8|1-02:03:04|2.5G\n"
    "103|needlerl-d0a1-j4-a1|PREEMPTED|0:15|node8|00:10:00|\n";

// Captured from `scontrol show job -o 1` on the test cluster (slurm_cluster.sh), shortened.
constexpr const char* kScontrol =
    "JobId=1 JobName=sig.sh UserId=root(0) GroupId=root(0) MCS_label=N/A JobState=FAILED "
    "Reason=NonZeroExitCode Dependency=(null) Requeue=0 Restarts=0 BatchFlag=1 Reboot=0 "
    "ExitCode=75:0 RunTime=00:00:03 TimeLimit=00:01:00 Partition=debug NodeList=needlerlnode "
    "StdErr=/tmp/p/tl-1.out StdIn=/dev/null StdOut=/tmp/p/tl-1.out Power= \n";

// slurmstepd's lines in a step's output when jobacct_gather's OverMemoryKill kills it.
constexpr const char* kMemoryKill =
    "needlerl work: job 3 attempt 1\n"
    "slurmstepd-needlerlnode: error: StepId=2.batch exceeded memory limit (224944128 > "
    "52428800), being killed\n"
    "slurmstepd-needlerlnode: error: *** JOB 2 ON needlerlnode CANCELLED AT 2026-12-16 ***\n"
    "slurmstepd-needlerlnode: error: StepId=2.batch exceeded memory limit (230000000 > "
    "52428800), being killed\n";

TEST(SlurmAccounting, SacctGivesStatesExitCodesNodesElapsedAndThePeakOfTheSteps) {
  auto jobs = ParseSacct(kSacct);
  ASSERT_EQ(jobs.size(), 4u);
  const SlurmFinal& oom = jobs.at("100");
  EXPECT_EQ(oom.name, "needlerl-d0a1-j1-a1");
  EXPECT_EQ(oom.state, "OUT_OF_MEMORY");
  EXPECT_EQ(oom.exit_code, 0);
  EXPECT_EQ(oom.signal, 125);
  EXPECT_EQ(oom.node, "node7");
  EXPECT_EQ(oom.elapsed_s, 62.0);
  EXPECT_EQ(oom.max_rss_bytes, int64_t{1} << 30);
  EXPECT_EQ(jobs.at("101").state, "CANCELLED");
  EXPECT_EQ(jobs.at("101").node, "");
  EXPECT_FALSE(jobs.at("101").max_rss_bytes);
  EXPECT_EQ(jobs.at("102").exit_code, 75);
  EXPECT_EQ(jobs.at("102").elapsed_s, 93784.0);
  EXPECT_EQ(jobs.at("102").max_rss_bytes, int64_t{5} << 29);
  EXPECT_TRUE(ParseSacct("garbage\n\n|||\n").empty());
}

TEST(SlurmAccounting, ScontrolGivesStateExitCodeNodeRunTimeAndOutput) {
  auto job = ParseScontrolJob(kScontrol);
  ASSERT_TRUE(job);
  EXPECT_EQ(job->slurm_id, "1");
  EXPECT_EQ(job->state, "FAILED");
  EXPECT_EQ(job->exit_code, 75);
  EXPECT_EQ(job->signal, 0);
  EXPECT_EQ(job->node, "needlerlnode");
  EXPECT_EQ(job->elapsed_s, 3.0);
  EXPECT_EQ(job->stdout_path, "/tmp/p/tl-1.out");
  EXPECT_FALSE(ParseScontrolJob("slurm_load_jobs error: Invalid job id specified\n"));
}

TEST(SlurmAccounting, DurationsAndSizesInSlurmsFormats) {
  EXPECT_EQ(ParseSlurmDuration("2-00:00:01"), 172801.0);
  EXPECT_EQ(ParseSlurmDuration("01:02"), 62.0);
  EXPECT_EQ(ParseSlurmDuration("00:00:01.500"), 1.5);
  EXPECT_EQ(ParseSlurmDuration("5"), 300.0);
  EXPECT_FALSE(ParseSlurmDuration("UNLIMITED"));
  EXPECT_EQ(ParseSlurmBytes("512"), 512);
  EXPECT_EQ(ParseSlurmBytes("2M"), 2 << 20);
  EXPECT_FALSE(ParseSlurmBytes(""));
  EXPECT_FALSE(ParseSlurmBytes("12Q"));
}

TEST(SlurmAccounting, TheMemoryKillLineGivesThePeakRss) {
  EXPECT_EQ(MemoryKillRss(kMemoryKill), 230000000);
  EXPECT_FALSE(MemoryKillRss("needlerl work: job 3 attempt 1 succeeded\n"));
}

TEST(SlurmAccounting, PreemptionTimeLimitAndNodeFailureAreInterruptions) {
  for (const char* state : {"PREEMPTED", "TIMEOUT", "NODE_FAIL"})
    EXPECT_EQ(ClassifySlurmEnd({"1", "n", state}, false), SlurmEnd::kInterrupted) << state;
  SlurmFinal requeue_me{"1", "n", "FAILED", kExitInterrupted};
  EXPECT_EQ(ClassifySlurmEnd(requeue_me, false), SlurmEnd::kInterrupted);
  EXPECT_EQ(ClassifySlurmEnd({"1", "n", "OUT_OF_MEMORY"}, false), SlurmEnd::kOutOfMemory);
  EXPECT_EQ(ClassifySlurmEnd({"1", "n", "FAILED", 0, 9}, true), SlurmEnd::kOutOfMemory);
  for (const char* state : {"FAILED", "COMPLETED", "CANCELLED"})
    EXPECT_EQ(ClassifySlurmEnd({"1", "n", state, 1}, false), SlurmEnd::kLost) << state;
}

TEST_F(SlurmExecutorTest, SbatchGetsNoRequeueTheSignalLeadAndTheResourceOptions) {
  SubmitPrior();
  ASSERT_TRUE(executor_->ReconcileOnce());
  ASSERT_EQ(slurm_.submissions.size(), 1u);
  const auto& argv = slurm_.submissions[0].argv;
  EXPECT_NE(std::find(argv.begin(), argv.end(), "--no-requeue"), argv.end());
  EXPECT_EQ(FakeSlurm::Flag(argv, "--signal="), "B:USR1@90");
  EXPECT_EQ(FakeSlurm::Flag(argv, "--time="), "12:00:00");
  EXPECT_EQ(FakeSlurm::Flag(argv, "--mem="), "4G");
  EXPECT_EQ(FakeSlurm::Flag(argv, "--account="), "");
  // squeue lists the submitting user's jobs only.
  const auto& squeue = slurm_.calls.at(0);
  ASSERT_EQ(squeue.at(0), "fake-squeue");
  auto u = std::find(squeue.begin(), squeue.end(), "-u");
  ASSERT_NE(u, squeue.end());
  EXPECT_EQ(*(u + 1), "alice");
}

TEST_F(SlurmExecutorTest, AStepThatExitedRequeueMeIsResubmittedWithoutUsingAnAttempt) {
  int64_t id = SubmitPrior(1);  // a lost worker would fail it at once
  executor_->ReconcileOnce();
  slurm_.SetState("100", "FAILED");
  slurm_.sacct_out = "100|needlerl-d0a1-j" + std::to_string(id) +
                     "-a1|FAILED|75:0|node3|00:05:00|\n" +
                     "100.batch|batch|FAILED|75:0|node3|00:05:00|300M\n";
  executor_->ReconcileOnce();
  Job job = Get(id);
  EXPECT_EQ(job.state, "running");
  EXPECT_EQ(job.attempts, 2);
  EXPECT_EQ(job.interrupted, 1);
  ASSERT_EQ(slurm_.submissions.size(), 2u);
  EXPECT_TRUE(HasEvent(id, "Slurm job 100 ended FAILED (exit 75) (interruption 1)"));
  // Both Slurm jobs are the job's runs: the first with how it ended, the second pending.
  auto runs = store_->queue().SlurmRuns(id);
  ASSERT_EQ(runs.size(), 2u);
  EXPECT_EQ(runs[0].slurm_id, "100");
  EXPECT_EQ(runs[0].exit_code, 75);
  EXPECT_EQ(runs[0].node, "node3");
  EXPECT_EQ(runs[0].elapsed_s, 300.0);
  EXPECT_EQ(runs[0].max_rss_bytes, int64_t{300} << 20);
  EXPECT_EQ(runs[1].slurm_id, "101");
  EXPECT_EQ(runs[1].attempt, 2);
  EXPECT_EQ(runs[1].state, "PENDING");
}

TEST_F(SlurmExecutorTest, OutOfMemoryFailsTheJobWithItsPeakRss) {
  int64_t id = SubmitPrior();
  executor_->ReconcileOnce();
  slurm_.SetState("100", "OUT_OF_MEMORY");
  slurm_.sacct_out = "100|needlerl-d0a1-j" + std::to_string(id) +
                     "-a1|OUT_OF_MEMORY|0:125|node3|00:00:09|\n"
                     "100.batch|batch|OUT_OF_MEMORY|0:125|node3|00:00:09|5000M\n";
  executor_->ReconcileOnce();
  Job job = Get(id);
  EXPECT_EQ(job.state, "failed");
  EXPECT_EQ(job.error_reason.value_or(""), "out_of_memory");
  EXPECT_NE(job.error_message.value_or("").find("peak RSS 5000 MiB"), std::string::npos)
      << job.error_message.value_or("");
  EXPECT_NE(job.error_message.value_or("").find("--mem 4G"), std::string::npos);
  EXPECT_EQ(slurm_.submissions.size(), 1u);
}

TEST_F(SlurmExecutorTest, WithoutAccountingScontrolAndTheStepsOutputTellTheEnd) {
  slurm_.accounting = false;
  int64_t timed_out = SubmitPrior(1), killed = SubmitPrior(1);
  executor_->ReconcileOnce();
  ASSERT_EQ(slurm_.submissions.size(), 2u);
  slurm_.SetState("100", "TIMEOUT");
  slurm_.exit_codes["100"] = "0:15";
  // The second went over its memory: Slurm says FAILED, slurmstepd's line says why.
  slurm_.stdout_paths["101"] = (dir_ / "step.out").string();
  std::ofstream(slurm_.stdout_paths["101"])
      << "slurmstepd-n3: error: StepId=101.batch exceeded memory limit (99614720 > 52428800), "
         "being killed\n";
  slurm_.SetState("101", "FAILED");
  slurm_.exit_codes["101"] = "0:9";
  executor_->ReconcileOnce();
  EXPECT_EQ(Get(timed_out).state, "running");
  EXPECT_EQ(Get(timed_out).interrupted, 1);
  EXPECT_EQ(Get(killed).state, "failed");
  EXPECT_EQ(Get(killed).error_reason.value_or(""), "out_of_memory");
  auto runs = store_->queue().SlurmRuns(killed);
  ASSERT_EQ(runs.size(), 1u);
  EXPECT_EQ(runs[0].max_rss_bytes, 99614720);
  EXPECT_EQ(runs[0].node, "node3");
  // sacct was asked once, then scontrol for each ended job.
  int sacct = 0, scontrol = 0;
  for (const auto& call : slurm_.calls) {
    sacct += call[0] == "fake-sacct";
    scontrol += call[0] == "fake-scontrol";
  }
  EXPECT_EQ(sacct, 1);
  EXPECT_EQ(scontrol, 2);
}

TEST_F(SlurmExecutorTest, InterruptionsAreBoundedToo) {
  int64_t id = SubmitPrior(1);
  executor_->ReconcileOnce();
  for (int i = 0; i < JobQueue::kMaxInterruptions; ++i) {
    const std::string sid = std::to_string(100 + i);
    slurm_.SetState(sid, "PREEMPTED");
    slurm_.sacct_out = sid + "|needlerl-d0a1-j" + std::to_string(id) + "-a" +
                       std::to_string(i + 1) + "|PREEMPTED|0:15|n|00:00:01|\n";
    executor_->ReconcileOnce();
  }
  EXPECT_EQ(Get(id).state, "failed");
  EXPECT_EQ(Get(id).error_reason.value_or(""), "worker_lost");
  EXPECT_NE(Get(id).error_message.value_or("").find("interrupted 20 times"), std::string::npos);
}

}  // namespace
}  // namespace needlerl::server
