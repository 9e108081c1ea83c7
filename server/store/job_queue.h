// The job queue: jobs, their dependencies and state machine, leases and the fence, events,
// and the Slurm jobs that ran each attempt, in SQLite (schema/*.sql).
//
// Every write is one short BEGIN IMMEDIATE transaction. A worker claims a job atomically (one
// UPDATE ... RETURNING), renews its lease while it runs, and writes progress, checkpoints and the
// outcome fenced on (job id, lease owner, attempt): a worker whose lease was lost and whose job
// was claimed again cannot overwrite the new attempt's state. The queue is mechanism only: which
// claims an executor gets, what a study's summary says and which checkpoint a reference names
// are the service layer's (job_service.h); what a run produced is the results store's
// (result_store.h). Store (store.h) is both over one database.
//
// Thread safety: a JobQueue is thread-safe (each call takes its own pooled connection).
#ifndef NEEDLERL_SERVER_JOB_QUEUE_H_
#define NEEDLERL_SERVER_JOB_QUEUE_H_

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "base/status.h"
#include "server/store/db.h"
#include "server/store/db_pool.h"
#include "server/store/queue_metrics.h"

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
  // References to earlier entries of the same Submit call's `children`, by index: on insertion
  // the spec at each JSON pointer becomes {"job": that child's id} (an ablation's targets name
  // its own prior so, server/jobs/spec.cc).
  std::vector<std::pair<std::string, int>> sibling_refs;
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

struct EventRow {
  int64_t id = 0, job_id = 0;
  double time = 0;
  std::string level, message;
};

struct JobFilter {
  std::optional<std::string> state, kind;
  std::optional<int64_t> parent_id;
  std::optional<int64_t> after;  // page: ids below this one (the list is newest first)
  int limit = 50;
};

// One child of an ablation as its study's ETA reads it (JobQueue::Children).
struct ChildRun {
  std::string kind, state;
  int64_t steps_done = 0, steps_total = 0;  // steps_total: the larger of reported and submitted
  std::optional<double> started_at, finished_at;
};

// What an ablation's children add up to (JobQueue::Children). A finished child's steps all count as
// done (nothing of it remains to run); an unfinished one counts what it reported, out of the
// larger of its reported and its submitted total.
struct ChildrenSummary {
  int64_t total = 0, finished = 0, running = 0, failed = 0;
  int64_t started = 0;  // children that have ever been claimed
  int64_t steps_done = 0, steps_total = 0;
  std::vector<ChildRun> runs;  // every child, for the ETA (job_progress.h StudyEta)
};

// How a running job ended, for Finish().
enum class Ending { kSucceeded, kFailed, kCancelled, kRequeued };

// The error of an action on job `id`, which does not exist (not_found).
Status NoSuchJobError(int64_t id);

// Whether `claim` still holds its job (running, same owner and attempt), in the caller's
// transaction: every fenced write of the queue and the results store checks it first.
bool FenceHolds(Db& db, const Claim& claim);

// The jobs a transaction has ended so far, counted in the queue's metrics once it commits.
using Endings = std::vector<QueueMetrics::Ended>;
// Notes that job `id` has just reached its final state (its row updated), in the caller's
// transaction.
void NoteEnded(Db& db, int64_t id, Endings* endings);

class JobQueue {
 public:
  explicit JobQueue(DbPool& pool) : pool_(pool) {}

  // Called once for every job that reaches a final state (succeeded, failed, cancelled), by
  // whichever call ends it (a worker's Finish, a cancel, a dependency that failed, recovery, a
  // submission whose dependency had already failed), after that call's transaction committed.
  // Set it before the queue is used (Store logs the "job finished" line through it).
  void SetEndedListener(std::function<void(int64_t job_id)> listener) {
    on_ended_ = std::move(listener);
  }

  // Inserts `root` (and `children` with parent_id = root) in one transaction. With an
  // idempotency key already present, inserts nothing and returns that job with created = false.
  // A dependency that does not exist is an invalid_spec error (field depends_on). When the
  // jobs waiting or queued plus those added would exceed `max_pending`, inserts nothing and
  // returns a queue_full error (counted in the same transaction, so that concurrent submissions
  // cannot overshoot the cap together).
  struct Submitted {
    int64_t id;
    bool created;
  };
  Result<Submitted> Submit(const NewJob& root, const std::vector<NewJob>& children = {},
                           int64_t max_pending = INT64_MAX);

  std::optional<Job> Get(int64_t id);
  std::vector<Job> List(const JobFilter& filter);

  // Which queued jobs a claim may take: any, runs only (the kinds that run: JobKind::runs), or
  // studies only (the others, which the service layer summarises: job_service.h).
  enum class Claimable { kAny, kRuns, kStudies };
  // Claims the queued job of highest priority (then lowest id) for `owner`, or nothing.
  std::optional<Claim> ClaimNext(const std::string& owner, double lease_s,
                                 Claimable which = Claimable::kAny);
  // Extends the lease; false when the fence no longer holds (the job was lost or re-claimed).
  // `cancel_requested` is set from the row.
  bool RenewLease(const Claim& claim, double lease_s, bool* cancel_requested);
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
  // Gives up the attempt `claim` holds through no fault of the job (a Slurm preemption, time
  // limit or node failure): queued again to resume from its last checkpoint, the attempt counted
  // as interrupted, not against max_attempts. After kMaxInterruptions the job fails as
  // worker_lost. Fenced like Abandon.
  Abandoned Interrupt(const Claim& claim, const std::string& why);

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

  // A user's cancel: a queued or waiting job (and its unfinished children) is cancelled at once,
  // a running one asked to stop at its next step boundary. not_found, or conflict when the job
  // has already finished.
  Status Cancel(int64_t id);
  // A user's retry of a failed or cancelled job (and its failed or cancelled children): back to
  // the queue from its last checkpoint. not_found, or conflict for a job in another state.
  Status Retry(int64_t id);

  void AddEvent(int64_t job_id, const std::string& level, const std::string& message);
  std::vector<EventRow> Events(int64_t job_id, int64_t after_id, int limit = 500);
  // What the children of `parent_id` add up to, and each of them (job_queue_summary.cc).
  ChildrenSummary Children(int64_t parent_id);
  // The jobs this queue has ended since the process started (queue_metrics.h), for /metrics.
  const QueueMetrics& queue_metrics() const { return metrics_; }
  // Job counts per state, for /metrics.
  std::vector<std::pair<std::string, int64_t>> CountByState();

 private:
  using Conn = DbPool::Conn;
  Conn Acquire() { return pool_.Acquire(); }
  // Counts what a committed transaction ended, and calls the ended listener on each.
  void Count(const Endings& endings);

  DbPool& pool_;
  QueueMetrics metrics_;
  std::function<void(int64_t)> on_ended_;
};

// A job's Slurm runs as its result lists them (result.slurm): [{job_id, attempt, node, state,
// exit_code, elapsed_s, max_rss_bytes}], a field null while Slurm has not told it.
nlohmann::json SlurmRunsJson(const std::vector<JobQueue::SlurmRun>& runs);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_JOB_QUEUE_H_
