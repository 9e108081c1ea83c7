// The connection pool (db_pool.h).
#include "server/db_pool.h"

#include <string>

namespace needlerl::server {

DbPool::DbPool(std::string path, OpenMode mode) : path_(std::move(path)), mode_(mode) {
  auto db = std::make_unique<Db>(path_, 10000, mode_);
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
    return Conn(this, std::make_unique<Db>(path_, 10000, mode_));
  } catch (...) {
    std::lock_guard<std::mutex> relock(mu_);
    --open_;
    returned_.notify_one();
    throw;
  }
}

void DbPool::Release(std::unique_ptr<Db> db) {
  std::lock_guard<std::mutex> lock(mu_);
  idle_.push_back(std::move(db));
  returned_.notify_one();
}

}  // namespace needlerl::server
