#include "server/db.h"

#include <sqlite3.h>

#include <string>

namespace needlerl::server {

void SqliteCloser::operator()(sqlite3* db) const { sqlite3_close_v2(db); }
void StmtFinalizer::operator()(sqlite3_stmt* stmt) const { sqlite3_finalize(stmt); }

Db::Db(const std::string& path, int busy_timeout_ms, OpenMode mode) {
  sqlite3* raw = nullptr;
  const bool read_only = mode == OpenMode::kReadOnly;
  const int flags =
      (read_only ? SQLITE_OPEN_READONLY : SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE) |
      SQLITE_OPEN_NOMUTEX;
  int rc = sqlite3_open_v2(path.c_str(), &raw, flags, nullptr);
  db_.reset(raw);
  if (rc != SQLITE_OK) {
    throw DbError("sqlite: cannot open '" + path +
                  "': " + (raw ? sqlite3_errmsg(raw) : sqlite3_errstr(rc)));
  }
  sqlite3_busy_timeout(raw, busy_timeout_ms);
  // WAL lets readers proceed while one writer commits; NORMAL sync is durable at checkpoints
  // and safe against application crashes (kill -9), which is what recovery relies on.
  if (path != ":memory:" && !read_only) Exec("PRAGMA journal_mode=WAL");
  Exec("PRAGMA synchronous=NORMAL");
  Exec("PRAGMA foreign_keys=ON");
}

void Db::Fail(std::string_view what) const {
  throw DbError("sqlite: " + std::string(what) + ": " + sqlite3_errmsg(db_.get()));
}

void Db::Exec(std::string_view sql) {
  std::string text(sql);
  char* err = nullptr;
  if (sqlite3_exec(db_.get(), text.c_str(), nullptr, nullptr, &err) != SQLITE_OK) {
    std::string message = err ? err : "unknown error";
    sqlite3_free(err);
    throw DbError("sqlite: " + message + " (in: " + text.substr(0, 80) + ")");
  }
}

int64_t Db::LastInsertId() const { return sqlite3_last_insert_rowid(db_.get()); }
int Db::Changes() const { return sqlite3_changes(db_.get()); }

int Db::UserVersion() {
  Stmt stmt(*this, "PRAGMA user_version");
  stmt.Step();
  return static_cast<int>(stmt.Int(0));
}

int Db::Migrate(const std::vector<Migration>& migrations) {
  for (const Migration& m : migrations) {
    // Each migration and its version bump commit together, so a crash leaves either both or
    // neither; re-checking the version inside the transaction makes concurrent starts safe.
    Transaction tx(*this);
    if (UserVersion() >= m.version) continue;
    try {
      Exec(m.sql);
    } catch (const DbError& e) {
      throw DbError("migration " + m.name + " failed: " + e.what());
    }
    Exec("PRAGMA user_version=" + std::to_string(m.version));
    tx.Commit();
  }
  return UserVersion();
}

Stmt::Stmt(Db& db, std::string_view sql) : db_(&db), sql_(sql) {
  sqlite3_stmt* raw = nullptr;
  if (sqlite3_prepare_v2(db.handle(), sql_.data(), static_cast<int>(sql_.size()), &raw, nullptr) !=
      SQLITE_OK) {
    db.Fail("prepare '" + sql_.substr(0, 80) + "'");
  }
  stmt_.reset(raw);
}

Stmt& Stmt::Bind(int index, int64_t value) {
  if (sqlite3_bind_int64(stmt_.get(), index, value) != SQLITE_OK) db_->Fail("bind");
  return *this;
}
Stmt& Stmt::Bind(int index, double value) {
  if (sqlite3_bind_double(stmt_.get(), index, value) != SQLITE_OK) db_->Fail("bind");
  return *this;
}
Stmt& Stmt::Bind(int index, std::string_view value) {
  if (sqlite3_bind_text(stmt_.get(), index, value.data(), static_cast<int>(value.size()),
                        SQLITE_TRANSIENT) != SQLITE_OK) {
    db_->Fail("bind");
  }
  return *this;
}
Stmt& Stmt::BindNull(int index) {
  if (sqlite3_bind_null(stmt_.get(), index) != SQLITE_OK) db_->Fail("bind");
  return *this;
}

bool Stmt::Step() {
  int rc = sqlite3_step(stmt_.get());
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  db_->Fail("step '" + sql_.substr(0, 80) + "'");
}

void Stmt::Run() {
  while (Step()) {
  }
}

void Stmt::Reset() {
  sqlite3_reset(stmt_.get());
  sqlite3_clear_bindings(stmt_.get());
}

bool Stmt::IsNull(int column) const {
  return sqlite3_column_type(stmt_.get(), column) == SQLITE_NULL;
}
int64_t Stmt::Int(int column) const { return sqlite3_column_int64(stmt_.get(), column); }
double Stmt::Real(int column) const { return sqlite3_column_double(stmt_.get(), column); }
std::string Stmt::Text(int column) const {
  const unsigned char* text = sqlite3_column_text(stmt_.get(), column);
  int bytes = sqlite3_column_bytes(stmt_.get(), column);
  return text ? std::string(reinterpret_cast<const char*>(text), bytes) : std::string();
}
std::optional<int64_t> Stmt::OptInt(int column) const {
  if (IsNull(column)) return std::nullopt;
  return Int(column);
}
std::optional<double> Stmt::OptReal(int column) const {
  if (IsNull(column)) return std::nullopt;
  return Real(column);
}
std::optional<std::string> Stmt::OptText(int column) const {
  if (IsNull(column)) return std::nullopt;
  return Text(column);
}

Transaction::Transaction(Db& db) : db_(db) { db_.Exec("BEGIN IMMEDIATE"); }

Transaction::~Transaction() {
  if (done_) return;
  try {
    db_.Exec("ROLLBACK");
  } catch (const DbError&) {
    // A failed statement may already have rolled the transaction back; nothing more to undo.
  }
}

void Transaction::Commit() {
  db_.Exec("COMMIT");
  done_ = true;
}

}  // namespace needlerl::server
