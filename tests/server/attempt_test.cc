// Tests of one job attempt's parts (server/exec/attempt.h) on a real store: the inputs it resolves,
// the store as its channel (checkpoints, a lost claim, the three ways a stopped run ends), and
// the outcome as the worker protocol carries it.
#include "server/exec/attempt.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "server/common/data_paths.h"
#include "server/common/files.h"
#include "server/store/job_log.h"
#include "tests/server/temp_dir.h"

namespace needlerl::server {
namespace {

using nlohmann::json;

NewJob JobOfKind(const std::string& kind, json spec = json::object()) {
  NewJob job;
  job.kind = kind;
  job.spec = std::move(spec);
  job.spec["kind"] = kind;
  return job;
}

StoreChannel::Options Options(const TempDir& dir, StoreChannel::OnStop on_stop) {
  return {dir.path(), 30, 5, on_stop};
}

const AttemptOutcome kStopped{AttemptOutcome::Kind::kStopped, nullptr, "", ""};

TEST(StoreChannelTest, ACheckpointIsWrittenWhereDataPathsSaysBeforeItsRow) {
  TempDir dir("attempt");
  Store store(dir.File("s.db"));
  ASSERT_TRUE(store.Submit(JobOfKind("prior")).ok());
  const Claim c = *store.ClaimNext("w", 30);
  StoreChannel channel(store, c, Options(dir, StoreChannel::OnStop::kRequeue));
  ASSERT_TRUE(channel.Checkpoint(50, "latest", "weights").ok());
  const CheckpointRow row = *store.LatestCheckpoint(c.job_id, false);
  EXPECT_EQ(row.path, data_paths::CheckpointFile(c.job_id, 1, 50, "latest"));
  EXPECT_EQ(ReadCheckpointFile(dir.path(), row).value(), "weights");
  // A file that no longer matches its row is refused, naming it.
  std::ofstream(dir.path() / row.path) << "tampered";
  const Result<std::string> tampered = ReadCheckpointFile(dir.path(), row);
  ASSERT_FALSE(tampered.ok());
  EXPECT_EQ(tampered.status().code(), ErrorCode::kCheckpointCorrupt);
  EXPECT_NE(tampered.status().message().find("sha256"), std::string::npos)
      << tampered.status().message();
}

TEST(StoreChannelTest, AHeartbeatRenewsTheLeaseAndLeavesTheSubmittedTotal) {
  TempDir dir("attempt");
  Store store(dir.File("s.db"));
  NewJob prior = JobOfKind("prior");
  prior.steps_total = 500;  // known from the spec at submission
  ASSERT_TRUE(store.Submit(prior).ok());
  const Claim c = *store.ClaimNext("w", 1);
  const double leased_until = *store.Get(c.job_id)->lease_expires;
  StoreChannel channel(store, c, Options(dir, StoreChannel::OnStop::kRequeue));
  EXPECT_TRUE(channel.Report(std::nullopt).held);
  EXPECT_EQ(store.Get(c.job_id)->steps_total, 500);
  EXPECT_GT(*store.Get(c.job_id)->lease_expires, leased_until);  // a 30 s lease now, not 1 s
  EXPECT_TRUE(channel.Report(AttemptChannel::Progress{20, 500, {{"train/q", 20, 0.5}}}).held);
  EXPECT_EQ(store.Get(c.job_id)->steps_done, 20);
  EXPECT_EQ(store.MetricNames(c.job_id), std::vector<std::string>{"train/q"});
}

TEST(StoreChannelTest, ALostClaimRecordsNothingAndLeavesNoFile) {
  TempDir dir("attempt");
  Store store(dir.File("s.db"));
  ASSERT_TRUE(store.Submit(JobOfKind("prior")).ok());
  const Claim c = *store.ClaimNext("w", 30);
  ASSERT_EQ(store.RecoverLeases(NowSeconds() + 1000), 1);  // the lease ran out; requeued
  StoreChannel channel(store, c, Options(dir, StoreChannel::OnStop::kRequeue));
  EXPECT_FALSE(
      channel.Report(AttemptChannel::Progress{10, 100, {{"eval/success_rate", 10, 1.0}}}).held);
  EXPECT_FALSE(channel.Report(std::nullopt).held);
  EXPECT_EQ(channel.Checkpoint(10, "latest", "weights").code(), ErrorCode::kLeaseLost);
  EXPECT_FALSE(std::filesystem::exists(
      dir.path() / data_paths::CheckpointFile(c.job_id, c.attempt, 10, "latest")));
  EXPECT_FALSE(channel.Finish({AttemptOutcome::Kind::kSucceeded, json::object(), "", ""}));
  EXPECT_EQ(store.Get(c.job_id)->state, "queued");
  EXPECT_TRUE(store.MetricNames(c.job_id).empty());
}

TEST(StoreChannelTest, AStoppedRunIsRequeuedInterruptedOrCancelled) {
  TempDir dir("attempt");
  Store store(dir.File("s.db"));
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(store.Submit(JobOfKind("prior")).ok());
  const Claim shutdown = *store.ClaimNext("w", 30);
  const Claim signalled = *store.ClaimNext("w", 30);
  const Claim cancelled = *store.ClaimNext("w", 30);
  ASSERT_EQ(store.Cancel(cancelled.job_id), ActionResult::kDone);

  EXPECT_EQ(
      StoreChannel(store, shutdown, Options(dir, StoreChannel::OnStop::kRequeue)).Finish(kStopped),
      "queued");
  EXPECT_EQ(store.Get(shutdown.job_id)->attempts, 0);  // given back
  EXPECT_EQ(StoreChannel(store, signalled, Options(dir, StoreChannel::OnStop::kInterrupt))
                .Finish(kStopped),
            "queued");
  EXPECT_EQ(store.Get(signalled.job_id)->interrupted, 1);
  EXPECT_EQ(StoreChannel(store, cancelled, Options(dir, StoreChannel::OnStop::kInterrupt))
                .Finish(kStopped),
            "cancelled");
}

TEST(StoreChannelTest, AFailureKeepsItsReasonOnlyWhenItIsAKnownOne) {
  TempDir dir("attempt");
  Store store(dir.File("s.db"));
  ASSERT_TRUE(store.Submit(JobOfKind("prior")).ok());
  ASSERT_TRUE(store.Submit(JobOfKind("prior")).ok());
  const Claim a = *store.ClaimNext("w", 30);
  const Claim b = *store.ClaimNext("w", 30);
  learner::RunResult diverged{learner::RunOutcome::kFailed, nullptr, "diverged", "NaN at 40"};
  learner::RunResult odd{learner::RunOutcome::kFailed, nullptr, "gremlins", "?"};
  StoreChannel(store, a, Options(dir, StoreChannel::OnStop::kRequeue)).Finish(OutcomeOf(diverged));
  StoreChannel(store, b, Options(dir, StoreChannel::OnStop::kRequeue)).Finish(OutcomeOf(odd));
  EXPECT_EQ(store.Get(a.job_id)->error_reason, "diverged");
  EXPECT_EQ(store.Get(a.job_id)->error_message, "NaN at 40");
  EXPECT_EQ(store.Get(b.job_id)->error_reason, "internal");
}

TEST(ResolveInputsTest, ATargetGetsItsPriorsCheckpointAndAMissingOneIsAFault) {
  TempDir dir("attempt");
  Store store(dir.File("s.db"));
  const int64_t prior = store.Submit(JobOfKind("prior"))->id;
  const Claim p = *store.ClaimNext("w", 30);
  ASSERT_TRUE(StoreChannel(store, p, Options(dir, StoreChannel::OnStop::kRequeue))
                  .Checkpoint(100, "final", "prior weights")
                  .ok());
  FinishJob(store, p, Ending::kSucceeded, json::object());
  ASSERT_TRUE(
      store.Submit(JobOfKind("target", {{"prior", {{"job", prior}}}, {"config", {{"steps", 7}}}}))
          .ok());
  ASSERT_TRUE(store.Submit(JobOfKind("target", {{"prior", {{"job", prior + 100}}}})).ok());
  const Claim t = *store.ClaimNext("w", 30);
  const Result<AttemptInputs> inputs = ResolveInputs(store, t);
  ASSERT_TRUE(inputs.ok()) << inputs.status().ToString();
  const AttemptInputs& in = *inputs;
  ASSERT_TRUE(in.prior);
  EXPECT_EQ(in.prior->job_id, prior);
  EXPECT_FALSE(in.resume);
  EXPECT_EQ(in.spec["config"]["steps"], 7);
  EXPECT_FALSE(in.spec.contains("prior"));  // the learning part only
  // The worker protocol carries them whole.
  const AttemptInputs back = InputsFromJson(InputsJson(in));
  EXPECT_EQ(back.prior->sha256, in.prior->sha256);
  EXPECT_EQ(back.prior->id, in.prior->id);
  EXPECT_EQ(back.spec, in.spec);

  const Claim orphan = *store.ClaimNext("w", 30);
  const Result<AttemptInputs> missing = ResolveInputs(store, orphan);
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code_name(), "io_error");
  EXPECT_NE(missing.status().message().find("has no checkpoint"), std::string::npos);
}

TEST(AttemptOutcomeTest, TheWorkerProtocolCarriesAnOutcomeWhole) {
  const AttemptOutcome failed{AttemptOutcome::Kind::kFailed, {{"steps", 3}}, "io_error", "disk"};
  const std::optional<AttemptOutcome> back = OutcomeFromJson(OutcomeJson(failed));
  ASSERT_TRUE(back);
  EXPECT_EQ(back->kind, AttemptOutcome::Kind::kFailed);
  EXPECT_EQ(back->result, failed.result);
  EXPECT_EQ(back->reason, "io_error");
  EXPECT_EQ(back->message, "disk");
  EXPECT_EQ(OutcomeFromJson(OutcomeJson(kStopped))->kind, AttemptOutcome::Kind::kStopped);
  EXPECT_FALSE(OutcomeFromJson({{"outcome", "exploded"}}));
  EXPECT_EQ(OutcomeFromJson({{"outcome", "failed"}, {"reason", "gremlins"}})->reason, "internal");
}

}  // namespace
}  // namespace needlerl::server
