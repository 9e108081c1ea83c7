// Tests of the SQLite job store: migrations, transactions, the atomic claim under contention,
// leases and the completion fence, dependencies, and the user actions.
#include "server/store/store.h"
#include "tests/server/temp_dir.h"

#include <gtest/gtest.h>

#include <unistd.h>
#include <algorithm>
#include <filesystem>
#include <map>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "server/jobs/job_service.h"
#include "server/store/db.h"

namespace needlerl::server {
namespace {

namespace fs = std::filesystem;

NewJob Prior(int priority = 0) {
  NewJob job;
  job.kind = "prior";
  job.spec = {{"kind", "prior"}};
  job.priority = priority;
  return job;
}

TEST(MigrationsTest, FromEmptyAndRerun) {
  TempDir dir("store");
  const int latest = EmbeddedMigrations().back().version;
  {
    Db db(dir.File("a.db"));
    EXPECT_EQ(db.UserVersion(), 0);
    EXPECT_EQ(db.Migrate(), latest);
    Stmt tables(db,
                "SELECT count(*) FROM sqlite_master WHERE type = 'table' AND name IN "
                "('jobs', 'job_deps', 'metrics', 'checkpoints', 'events')");
    tables.Step();
    EXPECT_EQ(tables.Int(0), 5);
    EXPECT_EQ(db.Migrate(), latest);
  }
  Db again(dir.File("a.db"));
  EXPECT_EQ(again.Migrate(), latest);
  Stmt fk(again, "PRAGMA foreign_keys");
  fk.Step();
  EXPECT_EQ(fk.Int(0), 1);
  Stmt mode(again, "PRAGMA journal_mode");
  mode.Step();
  EXPECT_EQ(mode.Text(0), "wal");
}

TEST(MigrationsTest, FailingMigrationLeavesVersionUnchanged) {
  TempDir dir("store");
  Db db(dir.File("b.db"));
  std::vector<Migration> migrations = {{1, "001_ok.sql", "CREATE TABLE t (x INTEGER);"},
                                       {2, "002_bad.sql", "CREATE TABLE u (;"}};
  EXPECT_THROW(db.Migrate(migrations), DbError);
  EXPECT_EQ(db.UserVersion(), 1);
}

TEST(TransactionTest, RollsBackUnlessCommitted) {
  Db db(":memory:");
  db.Exec("CREATE TABLE t (x INTEGER)");
  {
    Transaction tx(db);
    db.Exec("INSERT INTO t VALUES (1)");
  }
  {
    Transaction tx(db);
    db.Exec("INSERT INTO t VALUES (2)");
    tx.Commit();
  }
  Stmt s(db, "SELECT group_concat(x) FROM t");
  s.Step();
  EXPECT_EQ(s.Text(0), "2");
}

TEST(StoreTest, ClaimsByPriorityThenId) {
  TempDir dir("store");
  Store store(dir.File("s.db"));
  int64_t low = store.queue().Submit(Prior(0))->id;
  int64_t high = store.queue().Submit(Prior(5))->id;
  int64_t low2 = store.queue().Submit(Prior(0))->id;
  EXPECT_EQ(store.queue().ClaimNext("w", 30)->job_id, high);
  EXPECT_EQ(store.queue().ClaimNext("w", 30)->job_id, low);
  EXPECT_EQ(store.queue().ClaimNext("w", 30)->job_id, low2);
  EXPECT_FALSE(store.queue().ClaimNext("w", 30).has_value());
}

TEST(StoreTest, EachJobClaimedOnceUnderContention) {
  TempDir dir("store");
  Store store(dir.File("s.db"));
  constexpr int kJobs = 120;
  for (int i = 0; i < kJobs; ++i) ASSERT_TRUE(store.queue().Submit(Prior(i % 3)).ok());
  std::mutex mu;
  std::map<int64_t, int> claims;
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      // Each thread has its own Store (its own connections), like separate processes would.
      Store mine(dir.File("s.db"));
      while (auto claim = mine.queue().ClaimNext("w" + std::to_string(t), 30)) {
        EXPECT_TRUE(mine.queue().Finish(*claim, Ending::kSucceeded, {{"ok", true}}));
        std::lock_guard<std::mutex> lock(mu);
        ++claims[claim->job_id];
      }
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(claims.size(), static_cast<size_t>(kJobs));
  for (auto [id, n] : claims) EXPECT_EQ(n, 1) << "job " << id;
  EXPECT_TRUE(store.queue().List({.state = "queued"}).empty());
}

TEST(StoreTest, FenceStopsStaleWorker) {
  TempDir dir("store");
  Store store(dir.File("s.db"));
  int64_t id = store.queue().Submit(Prior())->id;
  Claim a = *store.queue().ClaimNext("a", 30);
  bool cancel = true;
  EXPECT_TRUE(store.queue().RenewLease(a, 30, &cancel));
  EXPECT_FALSE(cancel);
  // The lease expires (as if worker a hung); recovery requeues; b claims the second attempt.
  EXPECT_EQ(store.queue().RecoverLeases(NowSeconds() + 60), 1);
  Claim b = *store.queue().ClaimNext("b", 30);
  EXPECT_EQ(b.job_id, id);
  EXPECT_EQ(b.attempt, 2);
  EXPECT_FALSE(store.queue().RenewLease(a, 30, nullptr));
  EXPECT_FALSE(store.results().WriteProgress(a, 10, 100, {{"x", 10, 1.0}}));
  EXPECT_FALSE(store.queue().Finish(a, Ending::kFailed, nullptr, "internal", "stale"));
  EXPECT_TRUE(store.results().WriteProgress(b, 20, 100, {{"x", 20, 2.0}}));
  EXPECT_TRUE(store.queue().Finish(b, Ending::kSucceeded, {{"peak_success", 1.0}}));
  Job job = *store.queue().Get(id);
  EXPECT_EQ(job.state, "succeeded");
  EXPECT_EQ(job.steps_done, 20);
  EXPECT_FALSE(job.error_reason.has_value());
}

TEST(StoreTest, ContendedFinishHasOneWinner) {
  TempDir dir("store");
  Store store(dir.File("s.db"));
  int64_t id = store.queue().Submit(Prior())->id;
  Claim a = *store.queue().ClaimNext("a", 30);
  store.queue().RecoverLeases(NowSeconds() + 60);
  Claim b = *store.queue().ClaimNext("b", 30);
  int wins = 0;
  std::mutex mu;
  std::vector<std::thread> threads;
  for (const Claim& c : {a, b, a, b}) {
    threads.emplace_back([&, c] {
      Store mine(dir.File("s.db"));
      bool won = mine.queue().Finish(c, Ending::kSucceeded, {{"by", c.owner}});
      std::lock_guard<std::mutex> lock(mu);
      wins += won;
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(wins, 1);
  EXPECT_EQ(store.queue().Get(id)->result["by"], "b");
}

TEST(StoreTest, OutOfAttemptsFailsAsWorkerLost) {
  TempDir dir("store");
  Store store(dir.File("s.db"));
  NewJob job = Prior();
  job.max_attempts = 2;
  int64_t id = store.queue().Submit(job)->id;
  store.queue().ClaimNext("a", 30);
  EXPECT_EQ(store.queue().RecoverLeases(0, "a"), 1);
  EXPECT_EQ(store.queue().Get(id)->state, "queued");
  store.queue().ClaimNext("a", 30);
  EXPECT_EQ(store.queue().RecoverLeases(0, "a"), 1);
  Job lost = *store.queue().Get(id);
  EXPECT_EQ(lost.state, "failed");
  EXPECT_EQ(lost.error_reason, "worker_lost");
}

TEST(StoreTest, GracefulRequeueKeepsAttempts) {
  TempDir dir("store");
  Store store(dir.File("s.db"));
  int64_t id = store.queue().Submit(Prior())->id;
  Claim a = *store.queue().ClaimNext("a", 30);
  EXPECT_TRUE(store.queue().Finish(a, Ending::kRequeued));
  Job job = *store.queue().Get(id);
  EXPECT_EQ(job.state, "queued");
  EXPECT_EQ(job.attempts, 0);
}

TEST(StoreTest, DependenciesReleaseOrCancel) {
  TempDir dir("store");
  Store store(dir.File("s.db"));
  int64_t a = store.queue().Submit(Prior())->id;
  NewJob dep = Prior();
  dep.depends_on = {a};
  int64_t b = store.queue().Submit(dep)->id;
  dep.depends_on = {b};
  int64_t c = store.queue().Submit(dep)->id;
  EXPECT_EQ(store.queue().Get(b)->state, "waiting");
  {
    NewJob bad = Prior();
    bad.depends_on = {999};
    const Result<JobQueue::Submitted> refused = store.queue().Submit(bad);
    ASSERT_FALSE(refused.ok());
    EXPECT_EQ(refused.status().code(), ErrorCode::kInvalidSpec);
    EXPECT_EQ(refused.status().field(), "depends_on");
    EXPECT_EQ(store.queue().List({}).size(), 3u);  // nothing of it was inserted
  }
  store.queue().Finish(*store.queue().ClaimNext("w", 30), Ending::kSucceeded);
  EXPECT_EQ(store.queue().Get(b)->state, "queued");
  Claim cb = *store.queue().ClaimNext("w", 30);
  EXPECT_EQ(cb.job_id, b);
  store.queue().Finish(cb, Ending::kFailed, nullptr, "diverged", "NaN in critic loss");
  Job jc = *store.queue().Get(c);
  EXPECT_EQ(jc.state, "cancelled");
  EXPECT_EQ(jc.error_reason, "dependency");
}

TEST(StoreTest, AblationWaitsForAllChildrenEvenFailed) {
  TempDir dir("store");
  Store store(dir.File("s.db"));
  NewJob root;
  root.kind = "ablation";
  root.spec = {{"kind", "ablation"}};
  NewJob prior = Prior();
  NewJob seed = Prior();
  seed.kind = "target";
  seed.sibling_deps = {0};
  int64_t id = store.queue().Submit(root, {prior, seed, seed})->id;
  Job parent = *store.queue().Get(id);
  ASSERT_EQ(parent.children.size(), 3u);
  EXPECT_EQ(parent.state, "waiting");
  EXPECT_EQ(store.queue().Get(parent.children[1])->state, "waiting");
  store.queue().Finish(*store.queue().ClaimNext("w", 30), Ending::kSucceeded);
  store.queue().Finish(*store.queue().ClaimNext("w", 30), Ending::kFailed, nullptr, "diverged",
                       "NaN");
  EXPECT_EQ(store.queue().Get(id)->state, "waiting");
  store.queue().Finish(*store.queue().ClaimNext("w", 30), Ending::kSucceeded);
  EXPECT_EQ(store.queue().Get(id)->state, "queued");
}

TEST(StoreTest, CancelRetryDelete) {
  TempDir dir("store");
  Store store(dir.File("s.db"));
  int64_t queued = store.queue().Submit(Prior())->id;
  EXPECT_TRUE(store.queue().Cancel(queued).ok());
  EXPECT_EQ(store.queue().Get(queued)->state, "cancelled");
  EXPECT_EQ(store.queue().Cancel(queued).code(), ErrorCode::kConflict);
  EXPECT_EQ(store.queue().Cancel(12345).code(), ErrorCode::kNotFound);

  int64_t running = store.queue().Submit(Prior())->id;
  Claim c = *store.queue().ClaimNext("w", 30);
  ASSERT_EQ(c.job_id, running);
  EXPECT_TRUE(store.queue().Cancel(running).ok());
  bool cancel = false;
  EXPECT_TRUE(store.queue().RenewLease(c, 30, &cancel));
  EXPECT_TRUE(cancel);
  std::vector<std::string> files;
  EXPECT_EQ(store.Delete(running, &files).code(), ErrorCode::kConflict);
  EXPECT_TRUE(store.results().AddCheckpoint(c, 10, "latest", "checkpoints/2/10.ckpt", 4, "abcd"));
  store.queue().Finish(c, Ending::kCancelled, nullptr, "cancelled", "cancelled by request");

  EXPECT_TRUE(store.queue().Retry(running).ok());
  Job retried = *store.queue().Get(running);
  EXPECT_EQ(retried.state, "queued");
  EXPECT_EQ(retried.attempts, 0);
  EXPECT_FALSE(retried.cancel_requested);
  EXPECT_EQ(store.queue().Retry(running).code(), ErrorCode::kConflict);
  EXPECT_EQ(store.results().LatestCheckpoint(running, false)->step, 10);

  EXPECT_TRUE(store.Delete(queued, &files).ok());
  EXPECT_FALSE(store.queue().Get(queued).has_value());
  EXPECT_NE(std::find(files.begin(), files.end(), "episodes/" + std::to_string(queued) + ".log"),
            files.end());
  EXPECT_TRUE(store.IntegrityOk());
}

TEST(StoreTest, BestCheckpointIsTheBestValidatedOneElseTheFinal) {
  TempDir dir("store");
  Store store(dir.File("s.db"));
  const int64_t id = store.queue().Submit(Prior())->id;
  Claim c = *store.queue().ClaimNext("w", 30);
  auto add = [&](int64_t step, const char* kind) {
    const std::string path = "checkpoints/1/" + std::to_string(step) + kind;
    ASSERT_TRUE(store.results().AddCheckpoint(c, step, kind, path, 4, "abcd"));
  };
  // Nothing validated at a checkpoint's step: the final, else the newest.
  add(10, "latest");
  add(20, "latest");
  EXPECT_EQ(BestCheckpoint(store.results(), id)->row.step, 20);
  add(30, "final");
  add(30, "latest");
  EXPECT_EQ(BestCheckpoint(store.results(), id)->row.kind, "final");
  EXPECT_EQ(BestCheckpoint(store.results(), id)->chosen_on,
            "final (no validation evaluation at a checkpoint)");
  // Test success alone chooses nothing.
  ASSERT_TRUE(store.results().WriteProgress(c, 30, 30, {{"eval/success_rate", 10, 1.0}}));
  EXPECT_EQ(BestCheckpoint(store.results(), id)->row.kind, "final");
  // Validated: the highest validation success; among equals the latest step; test success,
  // other series and steps with no checkpoint do not count.
  ASSERT_TRUE(store.results().WriteProgress(c, 30, 30,
                                            {{"val/success_rate", 10, 0.9},
                                             {"val/success_rate", 15, 1.0},
                                             {"val/success_rate", 20, 0.9},
                                             {"val/success_rate", 30, 0.3},
                                             {"eval/success_rate", 30, 1.0},
                                             {"eval/lift_rate", 30, 1.0}}));
  const CheckpointChoice best = *BestCheckpoint(store.results(), id);
  EXPECT_EQ(best.row.step, 20);
  EXPECT_EQ(best.row.kind, "latest");
  EXPECT_EQ(best.chosen_on, "validation success_rate");
  EXPECT_DOUBLE_EQ(*best.value, 0.9);
  const nlohmann::json recorded = CheckpointChoiceJson(best);
  EXPECT_EQ(recorded["checkpoint"], best.row.id);
  EXPECT_EQ(recorded["job"], id);
  EXPECT_EQ(recorded["step"], 20);
  EXPECT_FALSE(BestCheckpoint(store.results(), id + 1).has_value());
  // A checkpoint named by id is that one.
  const CheckpointChoice named =
      *ReferencedCheckpoint(store.results(), {{"checkpoint", best.row.id - 1}});
  EXPECT_EQ(named.row.step, 10);
  EXPECT_EQ(named.chosen_on, "named by id");
}

TEST(StoreTest, IdempotencyKeyReturnsSameJob) {
  TempDir dir("store");
  Store store(dir.File("s.db"));
  NewJob job = Prior();
  job.idempotency_key = "k-1";
  const JobQueue::Submitted first = *store.queue().Submit(job);
  const JobQueue::Submitted second = *store.queue().Submit(job);
  EXPECT_TRUE(first.created);
  EXPECT_FALSE(second.created);
  EXPECT_EQ(first.id, second.id);
  EXPECT_EQ(store.queue().List({}).size(), 1u);
}

TEST(StoreTest, MetricsReplaceSameStepAndScanInOrder) {
  TempDir dir("store");
  Store store(dir.File("s.db"));
  ASSERT_TRUE(store.queue().Submit(Prior()).ok());
  Claim c = *store.queue().ClaimNext("w", 30);
  store.results().WriteProgress(c, 3, 10, {{"m", 3, 0.3}, {"m", 1, 0.1}, {"n", 2, 5.0}});
  store.results().WriteProgress(c, 3, 10, {{"m", 3, 0.9}});
  std::vector<std::pair<int64_t, double>> seen;
  store.results().ScanMetrics(c.job_id, "m", 0, 100,
                              [&](int64_t s, double v) { seen.emplace_back(s, v); });
  ASSERT_EQ(seen.size(), 2u);
  EXPECT_EQ(seen[0], std::make_pair(int64_t{1}, 0.1));
  EXPECT_EQ(seen[1], std::make_pair(int64_t{3}, 0.9));
  EXPECT_EQ(store.results().MetricNames(c.job_id), (std::vector<std::string>{"m", "n"}));
  auto range = store.results().MetricRange(c.job_id, "m", 0, 100);
  EXPECT_EQ(range.count, 2);
  EXPECT_EQ(range.max_step, 3);
}

// The trainer's evaluations and checkpoints are lines of the job's log (what the dashboard's log
// shows beside the lifecycle), each once: the same points sent again add nothing.
TEST(StoreTest, EvaluationsAndCheckpointsAreLogged) {
  TempDir dir("store");
  Store store(dir.File("s.db"));
  ASSERT_TRUE(store.queue().Submit(Prior()).ok());
  Claim c = *store.queue().ClaimNext("w", 30);
  const std::vector<MetricRow> evaluation = {{"eval/success_rate", 500, 0.3},
                                             {"eval/mean_episode_length", 500, 31.5},
                                             {"train/critic_loss", 500, 0.01234},
                                             {"eval/success_rate", 250, 0.1},
                                             {"train/critic_loss", 400, 9.0}};
  ASSERT_TRUE(store.results().WriteProgress(c, 500, 1000, evaluation));
  ASSERT_TRUE(
      store.results().WriteProgress(c, 500, 1000, evaluation));  // sent again (a retried request)
  ASSERT_TRUE(store.results().WriteProgress(c, 600, 1000, {{"train/critic_loss", 600, 1.0}}));
  ASSERT_TRUE(store.results().AddCheckpoint(c, 500, "latest", "checkpoints/1/500.ckpt", 4, "abcd"));
  ASSERT_TRUE(
      store.results().WriteProgress(c, 500, 1000, {{"eval/success_rate", 500, 0.4}}));  // redone
  std::vector<std::string> lines;
  for (const EventRow& e : store.queue().Events(c.job_id, 0)) {
    if (e.message.starts_with("evaluation") || e.message.starts_with("checkpoint")) {
      lines.push_back(e.message);
    }
  }
  EXPECT_EQ(lines, (std::vector<std::string>{
                       "evaluation at step 500: success 30.0 %, episode length 31.5, "
                       "critic loss 0.01234",
                       "evaluation at step 250: success 10.0 %",
                       "checkpoint at step 500 (latest)",
                       "evaluation at step 500: success 40.0 %",
                   }));
}

}  // namespace
}  // namespace needlerl::server
