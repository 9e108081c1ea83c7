// The store: the job queue (job_queue.h) and the results store (result_store.h) over one SQLite
// database, through one connection pool (db_pool.h) that reports to the storage's health
// (storage_health.h). A caller that needs both (the API, the executors) holds a Store and reaches
// each through queue() and results(); what spans both (deleting a finished job with what it
// produced) is here. The policy above them (claims, study summaries, checkpoint choice) is
// job_service.h.
//
// Thread safety: a Store is thread-safe.
#ifndef NEEDLERL_SERVER_STORE_H_
#define NEEDLERL_SERVER_STORE_H_

#include <filesystem>
#include <string>
#include <vector>

#include "server/store/db_pool.h"
#include "server/store/job_queue.h"
#include "server/store/result_store.h"
#include "server/store/storage_health.h"

namespace needlerl::server {

class Store {
 public:
  // Opens (creating) the database file and applies the migrations. Read-only (OpenMode::
  // kReadOnly, e.g. `needlerl export-study` beside a running daemon), it opens an existing
  // database of this schema version and throws DbError otherwise; every write then fails.
  // Every job that reaches a final state through it is logged once ("job finished",
  // job_log.h's LogFinished).
  explicit Store(std::string path, OpenMode mode = OpenMode::kReadWrite);

  // The job queue: submissions, claims, leases, endings, events.
  JobQueue& queue() { return queue_; }
  // The results: progress, metrics, checkpoints, recordings.
  ResultStore& results() { return results_; }

  // Deletes a finished job (and its children) with their metrics, checkpoints and recordings;
  // `files` receives the paths (relative to the data directory) it owned. not_found, or conflict
  // while the job or a child has not finished or an unfinished job depends on it.
  Status Delete(int64_t id, std::vector<std::string>* files);
  // PRAGMA integrity_check == "ok".
  bool IntegrityOk();
  // Whether the data directory takes writes (storage_health.h).
  StorageHealth& health() { return health_; }

 private:
  // In this order: the pool reports to the health, and both stores share the pool.
  StorageHealth health_;  // probes the database's directory (none for ":memory:")
  DbPool pool_;
  JobQueue queue_;
  ResultStore results_;
};

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_STORE_H_
