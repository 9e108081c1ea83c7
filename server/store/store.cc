// What spans the job queue and the results store (store.h).
#include "server/store/store.h"

#include <filesystem>
#include <string>
#include <vector>

#include "server/common/data_paths.h"
#include "server/store/job_log.h"

namespace needlerl::server {

namespace {

// The directory the health probes: the database's, or none for an in-memory one.
std::filesystem::path HealthDir(const std::string& path) {
  return path == ":memory:" ? std::filesystem::path()
                            : std::filesystem::absolute(path).parent_path();
}

}  // namespace

Store::Store(std::string path, OpenMode mode)
    : health_(HealthDir(path)),
      pool_(std::move(path), mode, [this](const Status& fault) { health_.Fault(fault); }),
      queue_(pool_),
      results_(pool_) {
  queue_.SetEndedListener([this](int64_t job_id) { LogFinished(*this, job_id); });
}

Status Store::Delete(int64_t id, std::vector<std::string>* files) {
  DbPool::Conn db = pool_.Acquire();
  Transaction tx(*db);
  Stmt exists(*db, "SELECT 1 FROM jobs WHERE id = ?");
  if (!exists.Bind(1, id).Step()) return NoSuchJobError(id);
  // Refuse while the job or a child runs, or while an unfinished job outside this tree still
  // depends on it (a queued target needs its prior's checkpoint).
  Stmt busy(*db,
            "SELECT count(*) FROM jobs WHERE (id = ?1 OR parent_id = ?1) AND state NOT IN "
            "('succeeded', 'failed', 'cancelled')");
  busy.Bind(1, id).Step();
  Stmt needed(*db,
              "SELECT count(*) FROM job_deps d JOIN jobs j ON j.id = d.job_id WHERE "
              "d.depends_on IN (SELECT id FROM jobs WHERE id = ?1 OR parent_id = ?1) AND "
              "j.id != ?1 AND coalesce(j.parent_id, 0) != ?1 AND j.state NOT IN "
              "('succeeded', 'failed', 'cancelled')");
  needed.Bind(1, id).Step();
  if (busy.Int(0) > 0 || needed.Int(0) > 0) {
    return ConflictError("job " + std::to_string(id) +
                         " (or a child) has not finished, or an unfinished job depends on it");
  }
  Stmt paths(*db,
             "SELECT path FROM checkpoints WHERE job_id IN (SELECT id FROM jobs WHERE id = ?1 "
             "OR parent_id = ?1)");
  paths.Bind(1, id);
  while (paths.Step()) files->push_back(paths.Text(0));
  Stmt tree(*db, "SELECT id FROM jobs WHERE id = ?1 OR parent_id = ?1");
  tree.Bind(1, id);
  while (tree.Step()) files->push_back(data_paths::EpisodeLogFile(tree.Int(0)));
  Stmt del(*db, "DELETE FROM jobs WHERE id = ?");
  del.Bind(1, id).Run();
  tx.Commit();
  return Status::Ok();
}

bool Store::IntegrityOk() {
  DbPool::Conn db = pool_.Acquire();
  Stmt s(*db, "PRAGMA integrity_check");
  return s.Step() && s.Text(0) == "ok";
}

}  // namespace needlerl::server
