// The job queue's jobs: submission, reads, the claim, the lease and the fence, events
// (job_queue.h).
#include "server/store/job_queue.h"

#include <chrono>
#include <utility>

#include "server/store/job_vocab.h"

namespace needlerl::server {

using nlohmann::json;

void InsertEvent(Db& db, int64_t job_id, const std::string& level, const std::string& message) {
  Stmt s(db, "INSERT INTO events (job_id, time, level, message) VALUES (?, ?, ?, ?)");
  s.Bind(1, job_id).Bind(2, NowSeconds()).Bind(3, level).Bind(4, message).Run();
}

double NowSeconds() {
  using std::chrono::duration;
  return duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

namespace {

constexpr const char* kJobColumns =
    "id, kind, name, spec, state, priority, parent_id, attempts, max_attempts, lease_owner, "
    "lease_expires, cancel_requested, steps_done, steps_total, result, error_reason, "
    "error_message, created_at, updated_at, started_at, finished_at, interrupted";

Job ReadJob(Stmt& s) {
  Job j;
  j.id = s.Int(0);
  j.kind = s.Text(1);
  j.name = s.Text(2);
  j.spec = json::parse(s.Text(3));
  j.state = s.Text(4);
  j.priority = static_cast<int>(s.Int(5));
  j.parent_id = s.OptInt(6);
  j.attempts = static_cast<int>(s.Int(7));
  j.max_attempts = static_cast<int>(s.Int(8));
  j.lease_owner = s.OptText(9);
  j.lease_expires = s.OptReal(10);
  j.cancel_requested = s.Int(11) != 0;
  j.steps_done = s.Int(12);
  j.steps_total = s.Int(13);
  if (auto r = s.OptText(14)) j.result = json::parse(*r);
  j.error_reason = s.OptText(15);
  j.error_message = s.OptText(16);
  j.created_at = s.Real(17);
  j.updated_at = s.Real(18);
  j.started_at = s.OptReal(19);
  j.finished_at = s.OptReal(20);
  j.interrupted = static_cast<int>(s.Int(21));
  return j;
}

std::vector<int64_t> Ids(Db& db, const char* sql, int64_t id) {
  Stmt s(db, sql);
  s.Bind(1, id);
  std::vector<int64_t> out;
  while (s.Step()) out.push_back(s.Int(0));
  return out;
}

// Every job the submission's entries name in depends_on exists (siblings are inserted by it).
Status DependenciesExist(Db& db, const NewJob& root, const std::vector<NewJob>& children) {
  std::vector<const NewJob*> entries = {&root};
  for (const NewJob& child : children) entries.push_back(&child);
  for (const NewJob* entry : entries) {
    for (int64_t dep : entry->depends_on) {
      Stmt s(db, "SELECT 1 FROM jobs WHERE id = ?");
      if (!s.Bind(1, dep).Step()) {
        return InvalidSpecError("depends_on",
                                "depends_on: job " + std::to_string(dep) + " does not exist");
      }
    }
  }
  return Status::Ok();
}

// Inserts one job; its state is waiting while any dependency has not succeeded. A job cancelled
// at once (a dependency already failed) is noted in `endings`.
int64_t InsertJob(Db& db, const NewJob& job, std::optional<int64_t> parent,
                  const std::vector<int64_t>& deps, double now, Endings* endings) {
  Stmt ins(db,
           "INSERT INTO jobs (kind, name, spec, state, priority, parent_id, idempotency_key, "
           "max_attempts, created_at, updated_at, steps_total) "
           "VALUES (?, ?, ?, 'queued', ?, ?, ?, ?, ?, ?, ?)");
  ins.Bind(1, job.kind).Bind(2, job.name).Bind(3, job.spec.dump()).Bind(4, job.priority);
  ins.Bind(5, parent).Bind(6, job.idempotency_key).Bind(7, job.max_attempts).Bind(8, now);
  ins.Bind(9, now).Bind(10, job.steps_total).Run();
  int64_t id = db.LastInsertId();
  for (int64_t dep : deps) {
    Stmt s(db, "INSERT OR IGNORE INTO job_deps (job_id, depends_on) VALUES (?, ?)");
    s.Bind(1, id).Bind(2, dep).Run();
  }
  Stmt wait(db,
            "UPDATE jobs SET state = 'waiting' WHERE id = ?1 AND EXISTS (SELECT 1 FROM job_deps d "
            "JOIN jobs o ON o.id = d.depends_on WHERE d.job_id = ?1 AND o.state != 'succeeded')");
  wait.Bind(1, id).Run();
  InsertEvent(db, id, "info", "submitted");
  // A dependency that already failed or was cancelled will never succeed: the job ends now, as it
  // would have had it been submitted before (cancelled, reason dependency).
  Stmt dead(db,
            "SELECT o.id, o.state FROM job_deps d JOIN jobs o ON o.id = d.depends_on "
            "WHERE d.job_id = ? AND o.state IN ('failed', 'cancelled') ORDER BY o.id LIMIT 1");
  if (dead.Bind(1, id).Step()) {
    std::string why = "dependency job " + std::to_string(dead.Int(0)) + " did not succeed (" +
                      dead.Text(1) + " before this job was submitted)";
    Stmt c(db,
           "UPDATE jobs SET state = 'cancelled', error_reason = 'dependency', error_message = ?, "
           "finished_at = ?, updated_at = ? WHERE id = ?");
    c.Bind(1, why).Bind(2, now).Bind(3, now).Bind(4, id).Run();
    InsertEvent(db, id, "warn", why);
    NoteEnded(db, id, endings);
  }
  return id;
}

}  // namespace

namespace {

// Whether `adding` more jobs fit under `max_pending` waiting or queued ones (queue_full if not),
// counted in the caller's transaction.
Status QueueRoom(Db& db, int64_t adding, int64_t max_pending) {
  if (max_pending == INT64_MAX) return Status::Ok();
  Stmt count(db, "SELECT count(*) FROM jobs WHERE state IN ('waiting', 'queued')");
  count.Step();
  const int64_t pending = count.Int(0);
  if (pending + adding <= max_pending) return Status::Ok();
  return Status(ErrorCode::kQueueFull, "the daemon holds " + std::to_string(pending) +
                                           " waiting or queued jobs; " + "this submission adds " +
                                           std::to_string(adding) + " and the limit is " +
                                           std::to_string(max_pending) + " (--max-queued)");
}

// The kinds a claim of `which` may take, as the JSON array ClaimNext binds.
const std::string& ClaimableKinds(JobQueue::Claimable which) {
  static const std::string any = JobKindsJson([](const JobKind&) { return true; }),
                           runs = JobKindsJson([](const JobKind&k) { return k.runs(); }),
                           studies = JobKindsJson([](const JobKind&k) { return !k.runs(); });
  switch (which) {
    case JobQueue::Claimable::kRuns:
      return runs;
    case JobQueue::Claimable::kStudies:
      return studies;
    case JobQueue::Claimable::kAny:
      break;
  }
  return any;
}

}  // namespace

Result<JobQueue::Submitted> JobQueue::Submit(const NewJob& root,
                                             const std::vector<NewJob>& children,
                                             int64_t max_pending) {
  Conn db = Acquire();
  Transaction tx(*db);
  if (root.idempotency_key) {
    Stmt s(*db, "SELECT id FROM jobs WHERE idempotency_key = ?");
    if (s.Bind(1, *root.idempotency_key).Step()) return Submitted{s.Int(0), false};
  }
  if (Status room = QueueRoom(*db, 1 + static_cast<int64_t>(children.size()), max_pending);
      !room.ok()) {
    return room;
  }
  if (Status exist = DependenciesExist(*db, root, children); !exist.ok()) return exist;
  double now = NowSeconds();
  Endings endings;
  std::vector<int64_t> child_ids;
  int64_t root_id = 0;
  if (children.empty()) {
    root_id = InsertJob(*db, root, std::nullopt, root.depends_on, now, &endings);
  } else {
    // The root (an ablation) waits for all its children; they are inserted after it so that
    // they can name it as parent, and its dependencies are added once they exist.
    NewJob bare = root;
    root_id = InsertJob(*db, bare, std::nullopt, root.depends_on, now, &endings);
    for (const NewJob& child : children) {
      std::vector<int64_t> deps = child.depends_on;
      for (int index : child.sibling_deps) deps.push_back(child_ids.at(index));
      NewJob resolved = child;
      for (const auto& [pointer, index] : child.sibling_refs) {
        resolved.spec[json::json_pointer(pointer)] = {{"job", child_ids.at(index)}};
      }
      // As a target naming {"job": id} has it: read back and posted again, the same job.
      resolved.spec["depends_on"] = deps;
      child_ids.push_back(InsertJob(*db, resolved, root_id, deps, now, &endings));
    }
    for (int64_t child : child_ids) {
      Stmt s(*db, "INSERT INTO job_deps (job_id, depends_on) VALUES (?, ?)");
      s.Bind(1, root_id).Bind(2, child).Run();
    }
    Stmt wait(*db, "UPDATE jobs SET state = 'waiting' WHERE id = ? AND state = 'queued'");
    wait.Bind(1, root_id).Run();
    // Children that ended at submission (a dependency had already failed) release nobody: when
    // none is left to run, the study is summarised at once.
    Stmt ready(*db,
               "UPDATE jobs SET state = 'queued' WHERE id = ?1 AND state = 'waiting' AND NOT "
               "EXISTS (SELECT 1 FROM job_deps d JOIN jobs o ON o.id = d.depends_on WHERE "
               "d.job_id = ?1 AND CASE WHEN o.parent_id = ?1 THEN o.state NOT IN ('succeeded', "
               "'failed', 'cancelled') ELSE o.state != 'succeeded' END)");
    ready.Bind(1, root_id).Run();
  }
  tx.Commit();
  Count(endings);
  return Submitted{root_id, true};
}

std::optional<Job> JobQueue::Get(int64_t id) {
  Conn db = Acquire();
  Stmt s(*db, std::string("SELECT ") + kJobColumns + " FROM jobs WHERE id = ?");
  if (!s.Bind(1, id).Step()) return std::nullopt;
  Job job = ReadJob(s);
  job.depends_on = Ids(*db, "SELECT depends_on FROM job_deps WHERE job_id = ? ORDER BY 1", id);
  job.children = Ids(*db, "SELECT id FROM jobs WHERE parent_id = ? ORDER BY id", id);
  return job;
}

std::vector<Job> JobQueue::List(const JobFilter& f) {
  Conn db = Acquire();
  std::string sql = std::string("SELECT ") + kJobColumns +
                    " FROM jobs WHERE (?1 IS NULL OR state = ?1) AND (?2 IS NULL OR kind = ?2)"
                    " AND (?3 IS NULL OR parent_id = ?3) AND (?4 IS NULL OR id < ?4)"
                    " ORDER BY id DESC LIMIT ?5";
  Stmt s(*db, sql);
  s.Bind(1, f.state).Bind(2, f.kind).Bind(3, f.parent_id).Bind(4, f.after).Bind(5, f.limit);
  std::vector<Job> out;
  while (s.Step()) out.push_back(ReadJob(s));
  return out;
}

std::optional<Claim> JobQueue::ClaimNext(const std::string& owner, double lease_s,
                                         Claimable which) {
  Conn db = Acquire();
  double now = NowSeconds();
  Transaction tx(*db);
  Stmt s(*db,
         "UPDATE jobs SET state = 'running', lease_owner = ?1, lease_expires = ?2, "
         "attempts = attempts + 1, started_at = coalesce(started_at, ?3), updated_at = ?3 "
         "WHERE id = (SELECT id FROM jobs WHERE state = 'queued' AND "
         "kind IN (SELECT value FROM json_each(?4)) ORDER BY priority DESC, id "
         "LIMIT 1) RETURNING id, attempts, kind, spec");
  s.Bind(1, owner).Bind(2, now + lease_s).Bind(3, now).Bind(4, ClaimableKinds(which));
  if (!s.Step()) return std::nullopt;
  Claim claim{s.Int(0), owner, static_cast<int>(s.Int(1)), s.Text(2), json::parse(s.Text(3))};
  s.Run();
  InsertEvent(*db, claim.job_id, "info",
              "attempt " + std::to_string(claim.attempt) + " started by " + owner);
  tx.Commit();
  return claim;
}

bool FenceHolds(Db& db, const Claim& c) {
  Stmt s(db,
         "SELECT 1 FROM jobs WHERE id = ? AND lease_owner = ? AND attempts = ? AND "
         "state = 'running'");
  return s.Bind(1, c.job_id).Bind(2, c.owner).Bind(3, c.attempt).Step();
}

void NoteEnded(Db& db, int64_t id, Endings* endings) {
  Stmt s(db, "SELECT kind, state, finished_at - started_at FROM jobs WHERE id = ?");
  if (!s.Bind(1, id).Step()) return;
  endings->push_back({s.Text(0), s.Text(1), s.OptReal(2), id});
}

void JobQueue::Count(const Endings& endings) {
  for (const QueueMetrics::Ended& ended : endings) {
    metrics_.Add(ended);
    if (on_ended_) on_ended_(ended.job_id);
  }
}

bool JobQueue::RenewLease(const Claim& c, double lease_s, bool* cancel_requested) {
  Conn db = Acquire();
  Transaction tx(*db);
  Stmt s(*db,
         "UPDATE jobs SET lease_expires = ? WHERE id = ? AND lease_owner = ? AND attempts = ? "
         "AND state = 'running' RETURNING cancel_requested");
  s.Bind(1, NowSeconds() + lease_s).Bind(2, c.job_id).Bind(3, c.owner).Bind(4, c.attempt);
  if (!s.Step()) return false;
  if (cancel_requested) *cancel_requested = s.Int(0) != 0;
  s.Run();
  tx.Commit();
  return true;
}

void JobQueue::AddEvent(int64_t job_id, const std::string& level, const std::string& message) {
  Conn db = Acquire();
  InsertEvent(*db, job_id, level, message);
}

std::vector<EventRow> JobQueue::Events(int64_t job_id, int64_t after_id, int limit) {
  Conn db = Acquire();
  Stmt s(*db,
         "SELECT id, time, level, message FROM events WHERE job_id = ? AND id > ? ORDER BY id "
         "LIMIT ?");
  s.Bind(1, job_id).Bind(2, after_id).Bind(3, limit);
  std::vector<EventRow> out;
  while (s.Step()) out.push_back({s.Int(0), job_id, s.Real(1), s.Text(2), s.Text(3)});
  return out;
}

std::vector<std::pair<std::string, int64_t>> JobQueue::CountByState() {
  Conn db = Acquire();
  Stmt s(*db, "SELECT state, count(*) FROM jobs GROUP BY state ORDER BY state");
  std::vector<std::pair<std::string, int64_t>> out;
  while (s.Step()) out.emplace_back(s.Text(0), s.Int(1));
  return out;
}

}  // namespace needlerl::server
