// The job queue's state transitions: finishing, recovery, cancel and retry (job_queue.h).
#include <string>
#include <vector>

#include "server/common/data_paths.h"
#include "server/store/job_queue.h"
#include "server/store/job_vocab.h"

namespace needlerl::server {

namespace {

std::string StateOf(Db& db, int64_t id) {
  Stmt s(db, "SELECT state FROM jobs WHERE id = ?");
  return s.Bind(1, id).Step() ? s.Text(0) : std::string();
}

// Counts dependencies of `id` not yet in an acceptable state: for an ablation waiting on its own
// children any finished state will do (the report covers the failures); otherwise only success.
int64_t UnmetDeps(Db& db, int64_t id) {
  Stmt s(db,
         "SELECT count(*) FROM job_deps d JOIN jobs o ON o.id = d.depends_on "
         "JOIN jobs me ON me.id = d.job_id WHERE d.job_id = ?1 AND CASE "
         "WHEN me.kind IN (SELECT value FROM json_each(?2)) AND o.parent_id = me.id "
         "THEN o.state NOT IN ('succeeded', 'failed', 'cancelled') "
         "ELSE o.state != 'succeeded' END");
  static const std::string studies = JobKindsJson([](const JobKind& k) { return !k.runs(); });
  s.Bind(1, id).Bind(2, studies).Step();
  return s.Int(0);
}

// After `id` finished: queue dependents whose dependencies are now met; cancel those that can
// never run because `id` did not succeed (and, in turn, their dependents), noting them in
// `endings`.
void OnFinished(Db& db, int64_t id, bool succeeded, double now, Endings* endings) {
  Stmt s(db,
         "SELECT j.id, j.kind, coalesce(f.parent_id, 0) FROM job_deps d "
         "JOIN jobs j ON j.id = d.job_id JOIN jobs f ON f.id = d.depends_on "
         "WHERE d.depends_on = ? AND j.state = 'waiting'");
  s.Bind(1, id);
  struct Dependent {
    int64_t id;
    bool is_my_ablation;
  };
  std::vector<Dependent> dependents;
  while (s.Step()) dependents.push_back({s.Int(0), IsStudyKind(s.Text(1)) && s.Int(2) == s.Int(0)});
  for (const Dependent& d : dependents) {
    if (succeeded || d.is_my_ablation) {
      if (UnmetDeps(db, d.id) > 0) continue;
      Stmt q(db, "UPDATE jobs SET state = 'queued', updated_at = ? WHERE id = ?");
      q.Bind(1, now).Bind(2, d.id).Run();
      InsertEvent(db, d.id, "info", "dependencies met; queued");
    } else {
      Stmt c(db,
             "UPDATE jobs SET state = 'cancelled', error_reason = 'dependency', error_message = ?,"
             " finished_at = ?, updated_at = ? WHERE id = ?");
      std::string why = "dependency job " + std::to_string(id) + " did not succeed";
      c.Bind(1, why).Bind(2, now).Bind(3, now).Bind(4, d.id).Run();
      InsertEvent(db, d.id, "warn", why);
      NoteEnded(db, d.id, endings);
      OnFinished(db, d.id, false, now, endings);
    }
  }
}

}  // namespace

bool JobQueue::Finish(const Claim& c, Ending ending, const nlohmann::json& result,
                      const std::string& reason, const std::string& message) {
  Conn db = Acquire();
  Transaction tx(*db);
  if (!FenceHolds(*db, c)) return false;
  double now = NowSeconds();
  if (ending == Ending::kRequeued) {
    // A graceful stop does not use up an attempt.
    Stmt s(*db,
           "UPDATE jobs SET state = 'queued', attempts = max(attempts - 1, 0), lease_owner = NULL,"
           " lease_expires = NULL, updated_at = ? WHERE id = ?");
    s.Bind(1, now).Bind(2, c.job_id).Run();
    InsertEvent(*db, c.job_id, "info",
                (message.empty() ? "stopped by shutdown" : message) + std::string("; requeued"));
    tx.Commit();
    return true;
  }
  const std::string_view state = ending == Ending::kSucceeded   ? job_state::kSucceeded
                                 : ending == Ending::kCancelled ? job_state::kCancelled
                                                                : job_state::kFailed;
  Stmt s(*db,
         "UPDATE jobs SET state = ?, result = ?, error_reason = ?, error_message = ?, "
         "lease_owner = NULL, lease_expires = NULL, finished_at = ?, updated_at = ? WHERE id = ?");
  s.Bind(1, state);
  if (result.is_null()) {
    s.BindNull(2);
  } else {
    s.Bind(2, result.dump());
  }
  if (reason.empty()) {
    s.BindNull(3).BindNull(4);
  } else {
    s.Bind(3, reason).Bind(4, message);
  }
  s.Bind(5, now).Bind(6, now).Bind(7, c.job_id).Run();
  InsertEvent(*db, c.job_id, ending == Ending::kFailed ? "error" : "info",
              std::string(state) + (message.empty() ? "" : ": " + message));
  Endings endings;
  NoteEnded(*db, c.job_id, &endings);
  OnFinished(*db, c.job_id, ending == Ending::kSucceeded, now, &endings);
  tx.Commit();
  Count(endings);
  return true;
}

int JobQueue::RecoverLeases(double now, const std::string& owner_prefix) {
  Conn db = Acquire();
  Transaction tx(*db);
  Stmt s(*db,
         "SELECT id, attempts - interrupted >= max_attempts FROM jobs WHERE state = 'running' AND "
         "(lease_expires < ?1 OR (?2 != '' AND substr(lease_owner, 1, length(?2)) = ?2))");
  s.Bind(1, now).Bind(2, owner_prefix);
  std::vector<std::pair<int64_t, bool>> lost;
  while (s.Step()) lost.emplace_back(s.Int(0), s.Int(1) != 0);
  Endings endings;
  for (auto [id, exhausted] : lost) {
    if (exhausted) {
      Stmt f(*db,
             "UPDATE jobs SET state = 'failed', error_reason = 'worker_lost', error_message = "
             "'the worker running it was lost on its last allowed attempt (max_attempts)', "
             "lease_owner = NULL, lease_expires = NULL, finished_at = ?1, updated_at = ?1 "
             "WHERE id = ?2");
      f.Bind(1, now).Bind(2, id).Run();
      InsertEvent(*db, id, "error", "worker lost; out of attempts");
      NoteEnded(*db, id, &endings);
      OnFinished(*db, id, false, now, &endings);
    } else {
      Stmt q(*db,
             "UPDATE jobs SET state = 'queued', lease_owner = NULL, lease_expires = NULL, "
             "updated_at = ? WHERE id = ?");
      q.Bind(1, now).Bind(2, id).Run();
      InsertEvent(*db, id, "warn", "worker lost; requeued to resume from its last checkpoint");
    }
  }
  tx.Commit();
  Count(endings);
  return static_cast<int>(lost.size());
}

int JobQueue::RecoverAfterRestart(const std::string& owner_prefix) {
  Conn db = Acquire();
  Transaction tx(*db);
  const double now = NowSeconds();
  Stmt s(*db,
         "UPDATE jobs SET state = 'queued', interrupted = interrupted + 1, lease_owner = NULL, "
         "lease_expires = NULL, updated_at = ?1 WHERE state = 'running' AND "
         "substr(lease_owner, 1, length(?2)) = ?2 RETURNING id, interrupted");
  s.Bind(1, now).Bind(2, owner_prefix);
  std::vector<std::pair<int64_t, int64_t>> requeued;
  while (s.Step()) requeued.emplace_back(s.Int(0), s.Int(1));
  Endings endings;
  for (auto [id, interrupted] : requeued) {
    if (interrupted < kMaxInterruptions) {
      InsertEvent(*db, id, "warn",
                  "the daemon stopped without checkpointing it (restart " +
                      std::to_string(interrupted) +
                      "); requeued to resume from its last checkpoint, the attempt not counted");
      continue;
    }
    const std::string why = "interrupted by " + std::to_string(interrupted) +
                            " daemon restarts (a job may do so at most " +
                            std::to_string(kMaxInterruptions - 1) + " times)";
    Stmt f(*db,
           "UPDATE jobs SET state = 'failed', error_reason = 'worker_lost', error_message = ?1, "
           "finished_at = ?2, updated_at = ?2 WHERE id = ?3");
    f.Bind(1, why).Bind(2, now).Bind(3, id).Run();
    InsertEvent(*db, id, "error", why);
    NoteEnded(*db, id, &endings);
    OnFinished(*db, id, false, now, &endings);
  }
  // Waiting jobs whose dependencies all ended (before they were settled at submission).
  Stmt settled(*db,
               "SELECT DISTINCT o.id, o.state = 'succeeded' FROM job_deps d JOIN jobs j ON "
               "j.id = d.job_id JOIN jobs o ON o.id = d.depends_on WHERE j.state = 'waiting' AND "
               "o.state IN ('succeeded', 'failed', 'cancelled') ORDER BY o.id");
  std::vector<std::pair<int64_t, bool>> finished;
  while (settled.Step()) finished.emplace_back(settled.Int(0), settled.Int(1) != 0);
  for (auto [id, succeeded] : finished) OnFinished(*db, id, succeeded, now, &endings);
  tx.Commit();
  Count(endings);
  return static_cast<int>(requeued.size());
}

JobQueue::Abandoned JobQueue::Abandon(const Claim& c, const std::string& why) {
  Conn db = Acquire();
  Transaction tx(*db);
  if (!FenceHolds(*db, c)) return Abandoned::kFenceLost;
  double now = NowSeconds();
  Stmt s(*db, "SELECT attempts - interrupted >= max_attempts FROM jobs WHERE id = ?");
  s.Bind(1, c.job_id).Step();
  const bool exhausted = s.Int(0) != 0;
  Endings endings;
  if (exhausted) {
    Stmt f(*db,
           "UPDATE jobs SET state = 'failed', error_reason = 'worker_lost', error_message = ?1, "
           "lease_owner = NULL, lease_expires = NULL, finished_at = ?2, updated_at = ?2 "
           "WHERE id = ?3");
    f.Bind(1, why + " on its last allowed attempt (max_attempts)").Bind(2, now).Bind(3, c.job_id);
    f.Run();
    InsertEvent(*db, c.job_id, "error", "worker lost (" + why + "); out of attempts");
    NoteEnded(*db, c.job_id, &endings);
    OnFinished(*db, c.job_id, false, now, &endings);
  } else {
    Stmt q(*db,
           "UPDATE jobs SET state = 'queued', lease_owner = NULL, lease_expires = NULL, "
           "updated_at = ? WHERE id = ?");
    q.Bind(1, now).Bind(2, c.job_id).Run();
    InsertEvent(*db, c.job_id, "warn",
                "worker lost (" + why + "); requeued to resume from its last checkpoint");
  }
  tx.Commit();
  Count(endings);
  return exhausted ? Abandoned::kFailed : Abandoned::kRequeued;
}

JobQueue::Abandoned JobQueue::Interrupt(const Claim& c, const std::string& why) {
  Conn db = Acquire();
  Transaction tx(*db);
  if (!FenceHolds(*db, c)) return Abandoned::kFenceLost;
  const double now = NowSeconds();
  Stmt s(*db,
         "UPDATE jobs SET state = 'queued', interrupted = interrupted + 1, lease_owner = NULL, "
         "lease_expires = NULL, updated_at = ?1 WHERE id = ?2 RETURNING interrupted");
  s.Bind(1, now).Bind(2, c.job_id).Step();
  const int64_t interrupted = s.Int(0);
  s.Reset();  // the RETURNING statement must end before the commit
  if (interrupted < kMaxInterruptions) {
    InsertEvent(*db, c.job_id, "warn",
                why + " (interruption " + std::to_string(interrupted) +
                    "); requeued to resume from its last checkpoint, the attempt not counted");
    tx.Commit();
    return Abandoned::kRequeued;
  }
  const std::string message = why + "; interrupted " + std::to_string(interrupted) +
                              " times (a job may be at most " +
                              std::to_string(kMaxInterruptions - 1) + " times)";
  Stmt f(*db,
         "UPDATE jobs SET state = 'failed', error_reason = 'worker_lost', error_message = ?1, "
         "finished_at = ?2, updated_at = ?2 WHERE id = ?3");
  f.Bind(1, message).Bind(2, now).Bind(3, c.job_id).Run();
  InsertEvent(*db, c.job_id, "error", message);
  Endings endings;
  NoteEnded(*db, c.job_id, &endings);
  OnFinished(*db, c.job_id, false, now, &endings);
  tx.Commit();
  Count(endings);
  return Abandoned::kFailed;
}

Status NoSuchJobError(int64_t id) {
  return NotFoundError("job " + std::to_string(id) + " does not exist");
}

Status JobQueue::Cancel(int64_t id) {
  Conn db = Acquire();
  Transaction tx(*db);
  std::string state = StateOf(*db, id);
  if (state.empty()) return NoSuchJobError(id);
  if (job_state::IsFinal(state)) {
    return ConflictError("job " + std::to_string(id) + " has already finished");
  }
  double now = NowSeconds();
  // Running jobs (this one or an ablation's children) stop at their next step boundary; the
  // rest are cancelled at once, children first so the parent is not released by them.
  Stmt r(*db,
         "UPDATE jobs SET cancel_requested = 1, updated_at = ?1 WHERE state = 'running' AND "
         "(id = ?2 OR parent_id = ?2)");
  r.Bind(1, now).Bind(2, id).Run();
  Stmt q(*db,
         "UPDATE jobs SET state = 'cancelled', error_reason = 'cancelled', error_message = "
         "'cancelled by request', finished_at = ?1, updated_at = ?1 WHERE state IN "
         "('waiting', 'queued') AND (parent_id = ?2 OR id = ?2) RETURNING id");
  q.Bind(1, now).Bind(2, id);
  std::vector<int64_t> done;
  while (q.Step()) done.push_back(q.Int(0));
  Endings endings;
  for (int64_t j : done) {
    InsertEvent(*db, j, "info", "cancelled by request");
    NoteEnded(*db, j, &endings);
    OnFinished(*db, j, false, now, &endings);
  }
  if (state == "running") InsertEvent(*db, id, "info", "cancel requested");
  tx.Commit();
  Count(endings);
  return Status::Ok();
}

Status JobQueue::Retry(int64_t id) {
  Conn db = Acquire();
  Transaction tx(*db);
  std::string state = StateOf(*db, id);
  if (state.empty()) return NoSuchJobError(id);
  if (state != "failed" && state != "cancelled") {
    return ConflictError("job " + std::to_string(id) +
                         " is not failed or cancelled; only those retry");
  }
  double now = NowSeconds();
  // Children first (an ablation retries its unfinished study), then the job itself; each goes
  // back to waiting or queued by its dependencies and resumes from its last checkpoint.
  Stmt sel(*db,
           "SELECT id FROM jobs WHERE (parent_id = ?1 AND state IN ('failed', 'cancelled')) "
           "OR id = ?1 ORDER BY id = ?1, id");
  sel.Bind(1, id);
  std::vector<int64_t> ids;
  while (sel.Step()) ids.push_back(sel.Int(0));
  for (int64_t j : ids) {
    Stmt u(*db,
           "UPDATE jobs SET state = 'queued', attempts = 0, cancel_requested = 0, result = NULL,"
           " error_reason = NULL, error_message = NULL, finished_at = NULL, lease_owner = NULL,"
           " lease_expires = NULL, updated_at = ? WHERE id = ?");
    u.Bind(1, now).Bind(2, j).Run();
    if (UnmetDeps(*db, j) > 0) {
      Stmt w(*db, "UPDATE jobs SET state = 'waiting' WHERE id = ?");
      w.Bind(1, j).Run();
    }
    InsertEvent(*db, j, "info", "retried");
  }
  tx.Commit();
  return Status::Ok();
}

}  // namespace needlerl::server
