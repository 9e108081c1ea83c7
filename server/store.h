// The job store: jobs, dependencies, metrics, checkpoints, events and recorded episodes in SQLite.
//
// Every write is one short BEGIN IMMEDIATE transaction. A worker claims a job atomically (one
// UPDATE ... RETURNING), renews its lease while it runs, and writes progress, checkpoints and the
// outcome fenced on (job id, lease owner, attempt): a worker whose lease was lost and whose job
// was claimed again cannot overwrite the new attempt's state.
//
// Thread safety: a Store is thread-safe. It keeps a pool of connections and hands each call its
// own, so callers on different threads never share a sqlite3 handle.
#ifndef NEEDLERL_SERVER_STORE_H_
#define NEEDLERL_SERVER_STORE_H_

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "server/db.h"

namespace needlerl::server {

// Seconds since the Unix epoch, as stored in the database.
double NowSeconds();
// Appends a line to a job's event log, inside the caller's transaction if it has one.
void InsertEvent(Db& db, int64_t job_id, const std::string& level, const std::string& message);

// A job to insert. depends_on names existing jobs; sibling_deps names earlier entries of the same
// Submit call's `children` by index (an ablation's seeds depend on its own prior).
struct NewJob {
  std::string kind;
  std::string name;
  nlohmann::json spec;  // normalized
  int priority = 0;
  int max_attempts = 3;
  std::vector<int64_t> depends_on;
  std::vector<int> sibling_deps;
  // With a value, spec["prior"] becomes {"job": id of that earlier child} on insertion.
  std::optional<int> prior_sibling;
  std::optional<std::string> idempotency_key;
  // The steps the job will run, known from its spec (0: unknown until it reports progress), so
  // that a study's progress counts the work of children that have not started.
  int64_t steps_total = 0;
};

struct Job {
  int64_t id = 0;
  std::string kind, name, state;
  nlohmann::json spec;
  int priority = 0;
  std::optional<int64_t> parent_id;
  int attempts = 0, max_attempts = 0;
  // Attempts ended through no fault of the job (a daemon restart, a Slurm preemption, time limit
  // or node failure); not counted against max_attempts.
  int interrupted = 0;
  std::optional<std::string> lease_owner;
  std::optional<double> lease_expires;
  bool cancel_requested = false;
  int64_t steps_done = 0, steps_total = 0;
  nlohmann::json result;  // null until succeeded
  std::optional<std::string> error_reason, error_message;
  double created_at = 0, updated_at = 0;
  std::optional<double> started_at, finished_at;
  std::vector<int64_t> depends_on, children;
};

// What a worker holds while it runs a job; the fence for every write it makes.
struct Claim {
  int64_t job_id = 0;
  std::string owner;
  int attempt = 0;
  std::string kind;
  nlohmann::json spec;
};

struct CheckpointRow {
  int64_t id = 0, job_id = 0, step = 0, bytes = 0;
  std::string kind, path, sha256;
  double created_at = 0;
};
// "checkpoint 8 (job 1, step 160026, latest)", for events and errors.
std::string CheckpointLabel(const CheckpointRow& row);

// Which checkpoint a reference chose, and on what (learner/seeds.h: only validation episodes may
// choose anything).
struct CheckpointChoice {
  CheckpointRow row;
  // "validation success_rate" (the best val/success_rate at a checkpoint's step), "named by id"
  // ({"checkpoint": id}), or "final (no validation evaluation at a checkpoint)".
  std::string chosen_on;
  std::optional<double> value;  // val/success_rate at row.step, when chosen on it
};
// {"checkpoint", "job", "step", "kind", "chosen_on", "value" (or null)}, as a target's result
// records its prior.
nlohmann::json CheckpointChoiceJson(const CheckpointChoice& choice);
// CheckpointLabel plus what chose it: "checkpoint 8 (...), chosen on validation success_rate 0.96".
std::string CheckpointChoiceLabel(const CheckpointChoice& choice);

struct EventRow {
  int64_t id = 0, job_id = 0;
  double time = 0;
  std::string level, message;
};

struct MetricRow {
  std::string name;
  int64_t step = 0;
  double value = 0;
};

struct JobFilter {
  std::optional<std::string> state, kind;
  std::optional<int64_t> parent_id;
  std::optional<int64_t> after;  // page: ids below this one (the list is newest first)
  int limit = 50;
};

// What an ablation's children add up to (Store::Children). A finished child's steps all count as
// done (nothing of it remains to run); an unfinished one counts what it reported, out of the
// larger of its reported and its submitted total.
struct ChildrenSummary {
  int64_t total = 0, finished = 0, running = 0, failed = 0;
  int64_t started = 0;  // children that have ever been claimed
  int64_t steps_done = 0, steps_total = 0;
  // The running children's rates added up (steps_done / seconds since each started): the
  // study's present throughput, for an ETA.
  double steps_per_s = 0;
};

// How a running job ended, for Finish().
enum class Ending { kSucceeded, kFailed, kCancelled, kRequeued };

// Outcome of a user action on a job (cancel, retry, delete).
enum class ActionResult { kDone, kNotFound, kConflict };

class Store {
 public:
  // Opens (creating) the database file and applies the migrations. Read-only (OpenMode::
  // kReadOnly, e.g. `needlerl export-study` beside a running daemon), it opens an existing
  // database of this schema version and throws DbError otherwise; every write then fails.
  explicit Store(std::string path, OpenMode mode = OpenMode::kReadWrite);

  // Inserts `root` (and `children` with parent_id = root) in one transaction. With an
  // idempotency key already present, inserts nothing and returns that job with created = false.
  // Throws std::invalid_argument naming the field when a dependency does not exist.
  struct Submitted {
    int64_t id;
    bool created;
  };
  Submitted Submit(const NewJob& root, const std::vector<NewJob>& children = {});

  std::optional<Job> Get(int64_t id);
  std::vector<Job> List(const JobFilter& filter);

  // Which queued jobs a claim may take: any, runs only (every kind but ablation), or studies
  // only (ablations, which the queue summarises: job_service.h).
  enum class Claimable { kAny, kRuns, kStudies };
  // Claims the queued job of highest priority (then lowest id) for `owner`, or nothing.
  std::optional<Claim> ClaimNext(const std::string& owner, double lease_s,
                                 Claimable which = Claimable::kAny);
  // Extends the lease; false when the fence no longer holds (the job was lost or re-claimed).
  // `cancel_requested` is set from the row.
  bool RenewLease(const Claim& claim, double lease_s, bool* cancel_requested);
  // Records progress and a batch of metric points (replacing points at the same step).
  bool WriteProgress(const Claim& claim, int64_t steps_done, int64_t steps_total,
                     const std::vector<MetricRow>& metrics);
  // Records a checkpoint whose file is already durable at `path` (relative to the data dir).
  bool AddCheckpoint(const Claim& claim, int64_t step, const std::string& kind,
                     const std::string& path, int64_t bytes, const std::string& sha256);
  bool AddRecording(const Claim& claim, const std::string& data);
  // Ends the attempt. Success releases waiting dependents; failure or cancellation cancels them.
  // kRequeued gives the attempt back (not counted); `message` then says why (default: a
  // shutdown).
  bool Finish(const Claim& claim, Ending ending, const nlohmann::json& result = nullptr,
              const std::string& reason = "", const std::string& message = "");

  // Gives up the attempt `claim` holds because its worker was lost (a batch job that vanished or
  // failed without reporting, a failed submission): the job is queued again to resume from its
  // last checkpoint, or fails as worker_lost once out of attempts. `why` goes to its events (and
  // error message). Fenced: nothing happens when the claim no longer holds.
  enum class Abandoned { kRequeued, kFailed, kFenceLost };
  Abandoned Abandon(const Claim& claim, const std::string& why);

  // Requeues running jobs whose lease expired before `now`, or (with owner_prefix) whose owner
  // starts with it; jobs out of attempts fail as worker_lost. Returns how many were touched.
  int RecoverLeases(double now, const std::string& owner_prefix = "");
  // At a daemon's start: requeues the running jobs of `owner_prefix` (its predecessor died). Their
  // attempt is counted as interrupted, not against max_attempts; after kMaxInterruptions such
  // restarts a job fails as worker_lost. Then settles waiting jobs whose dependencies have all
  // finished (a database from before dependencies were settled at submission). Returns how many
  // running jobs were requeued or failed.
  static constexpr int kMaxInterruptions = 20;
  int RecoverAfterRestart(const std::string& owner_prefix);
  // Deletes the periodic ("latest") checkpoints of a job beyond its newest `keep`, except the
  // best one (BestCheckpoint) and any a job's spec names; returns their files (relative to the
  // data directory) for the caller to remove.
  std::vector<std::string> PruneCheckpoints(int64_t job_id, size_t keep);

  // Gives up the attempt `claim` holds through no fault of the job (a Slurm preemption, time
  // limit or node failure): queued again to resume from its last checkpoint, the attempt counted
  // as interrupted, not against max_attempts. After kMaxInterruptions the job fails as
  // worker_lost. Fenced like Abandon.
  Abandoned Interrupt(const Claim& claim, const std::string& why);

  // One Slurm job that ran (or runs) an attempt of a job (schema/004_slurm_runs.sql).
  struct SlurmRun {
    int64_t job_id = 0;
    std::string slurm_id;
    int attempt = 0;
    std::string state;
    std::optional<int> exit_code;
    std::string node;
    std::optional<double> elapsed_s;
    std::optional<int64_t> max_rss_bytes;
  };
  // Inserts or updates the row of (job_id, slurm_id); fields without a value keep the stored
  // one. Nothing happens when the job is gone.
  void RecordSlurmRun(const SlurmRun& run);
  // A job's Slurm jobs in the order they were first recorded.
  std::vector<SlurmRun> SlurmRuns(int64_t job_id);

  ActionResult Cancel(int64_t id);
  ActionResult Retry(int64_t id);
  // Deletes a finished job (and its children); `files` receives the paths it owned.
  ActionResult Delete(int64_t id, std::vector<std::string>* files);

  void AddEvent(int64_t job_id, const std::string& level, const std::string& message);
  std::vector<EventRow> Events(int64_t job_id, int64_t after_id, int limit = 500);
  // A job's checkpoints with id > after_id in id order, at most `limit` (-1: all).
  std::vector<CheckpointRow> Checkpoints(int64_t job_id, int64_t after_id = 0, int limit = -1);
  std::optional<CheckpointRow> GetCheckpoint(int64_t checkpoint_id);
  // The newest checkpoint of a job, preferring "final" when `final_first`.
  std::optional<CheckpointRow> LatestCheckpoint(int64_t job_id, bool final_first);
  // The checkpoint a {"job": id} prior reference names: the one taken where the job's
  // val/success_rate (validation episodes, never the test ones) was highest (the latest among
  // equals), else LatestCheckpoint(id, true). A run's last checkpoint is not always its best (a
  // fast prior evaluated 1.0 at 160k steps and 0.32 at its final 200k).
  std::optional<CheckpointChoice> BestCheckpoint(int64_t job_id);
  // The checkpoint a spec reference names: {"job": id} its BestCheckpoint, {"checkpoint": id}
  // that one; nothing when the reference names neither or the checkpoint is missing.
  std::optional<CheckpointChoice> ReferencedCheckpoint(const nlohmann::json& ref);
  std::vector<std::string> MetricNames(int64_t job_id);
  // Points of one series with from <= step <= to, in step order.
  void ScanMetrics(int64_t job_id, const std::string& name, int64_t from, int64_t to,
                   const std::function<void(int64_t step, double value)>& visit);
  // Count (capped at count_limit) and step range of one series in [from, to].
  struct SeriesRange {
    int64_t count = 0, min_step = 0, max_step = 0;
  };
  SeriesRange MetricRange(int64_t job_id, const std::string& name, int64_t from, int64_t to,
                          int64_t count_limit = INT64_MAX);
  // The series in [from, to] as a Downsampler(count, min_step, max_step, max_points) fed by
  // ScanMetrics returns it (downsample.h), read from the pre-aggregated metric blocks (schema/
  // 003_metric_blocks.sql): a few rows per bucket instead of every point.
  struct Downsampled {
    std::vector<std::pair<int64_t, double>> points;
    bool downsampled = false;
  };
  Downsampled DownsampledSeries(int64_t job_id, const std::string& name, int64_t from, int64_t to,
                                int max_points);
  std::vector<MetricRow> MetricsAfter(int64_t job_id, int64_t after_step, int limit);
  // A job's recorded episodes with id > after_id in id order, at most `limit` (-1: all).
  struct RecordingRow {
    int64_t id = 0;
    std::string data;  // the sim's recording JSON
  };
  std::vector<RecordingRow> Recordings(int64_t job_id, int64_t after_id = 0, int limit = -1);
  // What the children of `parent_id` add up to at time `now` (store_summary.cc).
  ChildrenSummary Children(int64_t parent_id, double now);
  // Every finished job that ran, as (kind, finished_at - started_at in seconds), for /metrics.
  std::vector<std::pair<std::string, double>> JobWallTimes();
  // Job counts per state, for /metrics.
  std::vector<std::pair<std::string, int64_t>> CountByState();
  // PRAGMA integrity_check == "ok".
  bool IntegrityOk();

 private:
  // A pooled connection, returned to the pool when it goes out of scope.
  class Conn {
   public:
    Conn(Store* store, std::unique_ptr<Db> db) : store_(store), db_(std::move(db)) {}
    Conn(Conn&&) = default;
    ~Conn() {
      if (db_) store_->Release(std::move(db_));
    }
    Db& operator*() { return *db_; }

   private:
    Store* store_;
    std::unique_ptr<Db> db_;
  };
  Conn Acquire();
  void Release(std::unique_ptr<Db> db);
  bool FenceHolds(Db& db, const Claim& claim);
  // Recomputes the metric blocks holding `rows` (just written) from the level below, in the
  // caller's transaction.
  static void UpdateMetricBlocks(Db& db, int64_t job_id, const std::vector<MetricRow>& rows);
  void ReleaseDependents(Db& db, int64_t job_id, double now);
  void CancelDependents(Db& db, int64_t job_id, double now);

  // Connections open at once; a Store method holds one at a time (none calls another while
  // holding its own), so waiting for one cannot deadlock.
  static constexpr size_t kMaxConnections = 32;
  std::string path_;
  OpenMode mode_;
  std::mutex mu_;
  std::condition_variable returned_;
  std::vector<std::unique_ptr<Db>> idle_;  // GUARDED_BY(mu_)
  size_t open_ = 0;                        // GUARDED_BY(mu_): idle or in use
};

// A job's Slurm runs as its result lists them (result.slurm): [{job_id, attempt, node, state,
// exit_code, elapsed_s, max_rss_bytes}], a field null while Slurm has not told it.
nlohmann::json SlurmRunsJson(const std::vector<Store::SlurmRun>& runs);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_STORE_H_
