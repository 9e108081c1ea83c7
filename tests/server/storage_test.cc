// A full or read-only disk as a state (issue 32): which failures are storage faults, the health
// that a probe clears, and an attempt that waits through a full store losing nothing.
#include "server/store/storage_health.h"

#include <sqlite3.h>

#include <gtest/gtest.h>

#include <atomic>
#include <cerrno>
#include <filesystem>
#include <mutex>
#include <vector>

#include "server/common/data_paths.h"
#include "server/exec/attempt.h"
#include "server/store/db.h"
#include "tests/server/fake_runner.h"
#include "tests/server/server_fixture.h"
#include "tests/server/temp_dir.h"

namespace needlerl::server {
namespace {

using nlohmann::json;

TEST(StorageFaultTest, NoSpaceAndReadOnlyAreStorageFaultsOtherErrorsAreNot) {
  EXPECT_EQ(WriteError(ENOSPC, "w").code(), ErrorCode::kStorageFull);
  EXPECT_EQ(WriteError(EDQUOT, "w").code(), ErrorCode::kStorageFull);
  EXPECT_EQ(WriteError(EROFS, "w").code(), ErrorCode::kStorageUnwritable);
  EXPECT_EQ(WriteError(ENOENT, "w").code(), ErrorCode::kIoError);
  EXPECT_NE(WriteError(ENOSPC, "writing x").message().find("writing x: "), std::string::npos);
  EXPECT_TRUE(IsStorageFault(WriteError(EROFS, "w")));
  EXPECT_FALSE(IsStorageFault(WriteError(ENOENT, "w")));

  EXPECT_EQ(DbError("full", SQLITE_FULL).storage_fault().code(), ErrorCode::kStorageFull);
  EXPECT_EQ(DbError("ro", SQLITE_READONLY_DBMOVED).storage_fault().code(),
            ErrorCode::kStorageUnwritable);
  EXPECT_EQ(DbError("io", SQLITE_IOERR_WRITE).storage_fault().code(),
            ErrorCode::kStorageUnwritable);
  EXPECT_TRUE(DbError("busy", SQLITE_BUSY).storage_fault().ok());
  EXPECT_TRUE(DbError("no code").storage_fault().ok());
}

// A probe fails while its file's path is taken by a directory (open fails; as root, no
// permission can make it fail), and passes once the path is free again.
TEST(StorageHealthTest, AFaultHoldsUntilAProbePasses) {
  TempDir dir("storage");
  StorageHealth health(dir.path());
  EXPECT_FALSE(health.degraded());
  EXPECT_TRUE(health.Probe());
  std::filesystem::create_directory(data_paths::StorageProbe(dir.path()));
  health.Fault(Status(ErrorCode::kStorageFull, "disk full"));
  health.Fault(Status(ErrorCode::kStorageUnwritable, "a later one"));
  ASSERT_TRUE(health.degraded());
  EXPECT_EQ(health.degraded()->fault.code(), ErrorCode::kStorageFull);  // the first is kept
  int probes = 0;
  EXPECT_FALSE(health.WaitWritable([&] { return ++probes > 3; }));
  EXPECT_TRUE(health.degraded());
  std::filesystem::remove(data_paths::StorageProbe(dir.path()));
  EXPECT_TRUE(health.WaitWritable(nullptr));
  EXPECT_FALSE(health.degraded());
  EXPECT_FALSE(std::filesystem::exists(data_paths::StorageProbe(dir.path())));

  health.BeginWait(7);
  health.BeginWait(7);
  health.BeginWait(8);
  EXPECT_EQ(health.waiting(), 2u);
  health.EndWait(7);
  health.EndWait(8);
  EXPECT_EQ(health.waiting(), 1u);
  health.EndWait(7);
  EXPECT_EQ(health.waiting(), 0u);
}

// A channel whose storage is full until the run has waited three times: every report throws the
// store's "database or disk is full", every checkpoint is refused with storage_full.
class FullChannel : public AttemptChannel {
 public:
  Answer Report(const std::optional<Progress>& progress) override {
    std::lock_guard<std::mutex> lock(mu_);
    if (full_) throw DbError("sqlite: database or disk is full", SQLITE_FULL);
    if (progress) points_.insert(points_.end(), progress->metrics.begin(), progress->metrics.end());
    if (progress) done_ = progress->done;
    return {};
  }
  Status Checkpoint(int64_t step, std::string_view, const std::string&) override {
    std::lock_guard<std::mutex> lock(mu_);
    if (full_) return Status(ErrorCode::kStorageFull, "checkpoint: no space left on device");
    checkpoints_.push_back(step);
    return Status::Ok();
  }
  bool Record(const json&) override { return true; }
  std::optional<std::string> Finish(const AttemptOutcome& outcome) override {
    std::lock_guard<std::mutex> lock(mu_);
    finished_.push_back(outcome);
    return "succeeded";
  }
  bool WaitForStorage(const Status& fault, const std::function<bool()>&) override {
    std::lock_guard<std::mutex> lock(mu_);
    EXPECT_TRUE(IsStorageFault(fault));
    if (++waits_ >= 3) full_ = false;
    return true;
  }

  std::mutex mu_;
  bool full_ = true;
  int waits_ = 0;
  int64_t done_ = 0;
  std::vector<MetricRow> points_;
  std::vector<int64_t> checkpoints_;
  std::vector<AttemptOutcome> finished_;
};

TEST(StorageWaitTest, AnAttemptWaitsThroughAFullStoreAndLosesNothing) {
  TempDir dir("storage");
  FakeRunner runner;
  FullChannel channel;
  learner::RunRequest request;
  request.spec = {
      {"stage", "prior"}, {"seed", 0}, {"config", {{"steps", 120}, {"checkpoint_every", 50}}}};
  request.episode_log = dir.path() / "episodes.log";
  AttemptRunOptions options;
  options.heartbeat = std::chrono::milliseconds(1);
  const AttemptEnd end = RunAttempt(runner, request, channel, options);

  EXPECT_EQ(end.outcome.kind, AttemptOutcome::Kind::kSucceeded);
  ASSERT_EQ(end.state, "succeeded");
  EXPECT_GE(channel.waits_, 3);
  ASSERT_EQ(channel.finished_.size(), 1u);
  EXPECT_EQ(channel.checkpoints_, (std::vector<int64_t>{50, 100, 120}));
  EXPECT_EQ(channel.done_, 120);
  // Every step's two points, once each and in order, though the first reports were refused.
  ASSERT_EQ(channel.points_.size(), 240u);
  for (size_t i = 0; i < channel.points_.size(); ++i) {
    EXPECT_EQ(channel.points_[i].step, static_cast<int64_t>(i / 2 + 1)) << i;
  }
}

// The API while the store is degraded: a running job says what it waits for, /healthz is 503,
// a submission 507, /metrics degraded; all back once a probe passes.
class StorageApiTest : public ServerFixture {};

TEST_F(StorageApiTest, ADegradedStoreIsShownAndRefusesSubmissionsUntilAProbePasses) {
  runner_.HoldAt(3);
  const int64_t id = Submit({{"kind", "prior"}, {"config", {{"steps", 10}}}});
  WaitState(id, "running");
  const std::filesystem::path probe = data_paths::StorageProbe(dir_);
  std::filesystem::create_directory(probe);  // probes fail while it is there
  store_->health().Fault(Status(ErrorCode::kStorageFull, "test: no space left on device"));

  const json job = Get("/api/v1/jobs/" + std::to_string(id));
  EXPECT_EQ(job["state"], "running");
  EXPECT_EQ(job["waiting_for_storage"]["code"], "storage_full") << job.dump();
  EXPECT_EQ(job["waiting_for_storage"]["message"], "test: no space left on device");
  auto health = client_->Get("/healthz");
  ASSERT_TRUE(health);
  EXPECT_EQ(health->status, 503);
  EXPECT_EQ(json::parse(health->body)["error"]["code"], "storage_full");
  EXPECT_NE(json::parse(health->body)["error"]["message"].get<std::string>().find("store degraded"),
            std::string::npos)
      << health->body;
  int status = 0;
  const json refused = Post("/api/v1/jobs", {{"kind", "prior"}}, &status);
  EXPECT_EQ(status, 507);
  EXPECT_EQ(refused["error"]["code"], "storage_full");
  EXPECT_NE(refused["error"]["message"].get<std::string>().find("nothing was submitted"),
            std::string::npos);
  EXPECT_EQ(Get("/api/v1/jobs")["jobs"].size(), 1u);
  EXPECT_NE(client_->Get("/metrics")->body.find("\nneedlerl_store_degraded 1\n"),
            std::string::npos);

  std::filesystem::remove(probe);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (client_->Get("/healthz")->status != 200 && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_TRUE(Get("/api/v1/jobs/" + std::to_string(id))["waiting_for_storage"].is_null());
  EXPECT_NE(client_->Get("/metrics")->body.find("\nneedlerl_store_degraded 0\n"),
            std::string::npos);
  runner_.Release();
  EXPECT_EQ(WaitState(id, "succeeded")["attempts"], 1);
  Submit({{"kind", "prior"}, {"config", {{"steps", 5}}}});
}

}  // namespace
}  // namespace needlerl::server
