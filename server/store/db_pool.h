// A pool of SQLite connections to one database file, shared by the job queue and the results
// store (store.h): each call takes its own connection, so callers on different threads never
// share a sqlite3 handle. At most kMaxConnections are open; beyond, a caller waits for one to
// come back (opening one per caller under load cost more than the wait, and left descriptors
// behind). A connection that met a storage fault (a full or read-only disk) is closed when it
// comes back, so that the next is opened afresh once the directory takes writes.
//
// Thread safety: Acquire may be called from any thread.
#ifndef NEEDLERL_SERVER_DB_POOL_H_
#define NEEDLERL_SERVER_DB_POOL_H_

#include <condition_variable>
#include <cstddef>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "server/store/db.h"

namespace needlerl::server {

class DbPool {
 public:
  // Opens (creating) the database and applies the migrations. Read-only, it opens an existing
  // database of this schema version and throws DbError otherwise; every write then fails.
  // Every connection reports its storage faults to `sink` (when set).
  DbPool(std::string path, OpenMode mode, FaultSink sink = nullptr);
  DbPool(const DbPool&) = delete;
  DbPool& operator=(const DbPool&) = delete;

  // A pooled connection, returned to the pool when it goes out of scope.
  class Conn {
   public:
    Conn(DbPool* pool, std::unique_ptr<Db> db) : pool_(pool), db_(std::move(db)) {}
    Conn(Conn&&) = default;
    ~Conn() {
      if (db_) pool_->Release(std::move(db_));
    }
    Db& operator*() { return *db_; }

   private:
    DbPool* pool_;
    std::unique_ptr<Db> db_;
  };
  // A caller holds one connection at a time (none calls another while holding its own), so
  // waiting for one cannot deadlock.
  Conn Acquire();

 private:
  void Release(std::unique_ptr<Db> db);

  static constexpr size_t kMaxConnections = 32;
  const std::string path_;
  const OpenMode mode_;
  const FaultSink sink_;
  std::mutex mu_;
  std::condition_variable returned_;
  std::vector<std::unique_ptr<Db>> idle_;  // GUARDED_BY(mu_)
  size_t open_ = 0;                        // GUARDED_BY(mu_): idle or in use
};

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_DB_POOL_H_
