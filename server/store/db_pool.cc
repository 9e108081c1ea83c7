// The connection pool (db_pool.h).
#include "server/store/db_pool.h"

#include <string>

namespace needlerl::server {

DbPool::DbPool(std::string path, OpenMode mode, FaultSink sink)
    : path_(std::move(path)), mode_(mode), sink_(std::move(sink)) {
  auto db = std::make_unique<Db>(path_, 10000, mode_);
  db->set_fault_sink(sink_);
  if (mode_ == OpenMode::kReadWrite) {
    db->Migrate();
  } else if (const int version = db->UserVersion();
             version != EmbeddedMigrations().back().version) {
    throw DbError("sqlite: '" + path_ + "' has schema version " + std::to_string(version) +
                  ", this needlerl reads version " +
                  std::to_string(EmbeddedMigrations().back().version));
  }
  open_ = 1;
  Release(std::move(db));
}

DbPool::Conn DbPool::Acquire() {
  std::unique_lock<std::mutex> lock(mu_);
  returned_.wait(lock, [&] { return !idle_.empty() || open_ < kMaxConnections; });
  if (!idle_.empty()) {
    auto db = std::move(idle_.back());
    idle_.pop_back();
    return Conn(this, std::move(db));
  }
  ++open_;
  lock.unlock();
  try {
    auto db = std::make_unique<Db>(path_, 10000, mode_);
    db->set_fault_sink(sink_);
    return Conn(this, std::move(db));
  } catch (const DbError& e) {
    std::lock_guard<std::mutex> relock(mu_);
    --open_;
    returned_.notify_one();
    // A connection that cannot be opened (a read-only or vanished directory) is a fault too.
    if (sink_ && !e.storage_fault().ok()) sink_(e.storage_fault());
    throw;
  } catch (...) {
    std::lock_guard<std::mutex> relock(mu_);
    --open_;
    returned_.notify_one();
    throw;
  }
}

void DbPool::Release(std::unique_ptr<Db> db) {
  // A connection that met a storage fault is closed, not kept: opened while the directory was
  // read-only, SQLite made it a read-only connection for good.
  if (db->faulted()) db.reset();
  std::lock_guard<std::mutex> lock(mu_);
  if (db) {
    idle_.push_back(std::move(db));
  } else {
    --open_;
  }
  returned_.notify_one();
}

}  // namespace needlerl::server
