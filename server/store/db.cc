#include "server/store/db.h"

#include <sqlite3.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <string>

namespace needlerl::server {

namespace fs = std::filesystem;

namespace {

// "20250102T030405Z": when a backup was made, in an order names sort by.
std::string UtcStamp() {
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  ::gmtime_r(&now, &utc);
  char text[32];
  std::strftime(text, sizeof text, "%Y%m%dT%H%M%SZ", &utc);
  return text;
}

// A name for a new backup of `db_path` at schema `version` that no file has yet.
std::string FreeBackupName(const std::string& db_path, int version) {
  const std::string stem = db_path + ".v" + std::to_string(version) + "." + UtcStamp();
  std::string name = stem + ".bak";
  for (int n = 2; fs::exists(name); ++n) name = stem + "-" + std::to_string(n) + ".bak";
  return name;
}

// The newest backup Migrate made of `db_path` at a schema version up to `max_version` (the
// highest version, then the latest time); empty if there is none.
std::string NewestUsableBackup(const std::string& db_path, int max_version) {
  const fs::path db(db_path);
  const std::string prefix = db.filename().string() + ".v";
  std::string best;
  int best_version = -1;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(db.parent_path(), ec)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind(prefix, 0) != 0 || !name.ends_with(".bak")) continue;
    const int version = std::atoi(name.c_str() + prefix.size());
    if (version < 1 || version > max_version) continue;
    if (version > best_version || (version == best_version && name > best)) {
      best = name;
      best_version = version;
    }
  }
  return best.empty() ? "" : (db.parent_path() / best).string();
}

std::string TooNewMessage(const std::string& db_path, int version, int known) {
  const std::string name = fs::path(db_path).filename().string();
  const std::string backup = NewestUsableBackup(db_path, known);
  std::string restore = backup.empty() ? "a backup of it taken before it was upgraded"
                                       : "the backup " + backup + " made before the upgrade";
  return name + " is at schema version " + std::to_string(version) +
         ", this needlerl knows up to " + std::to_string(known) +
         ": use a newer needlerl, or restore " + restore + " (stop the daemon, copy it over " +
         db_path + " and delete " + name + "-wal and " + name +
         "-shm; what was recorded since is lost)";
}

// A migration that rebuilds a table says so on a line of its own (see Migration).
constexpr std::string_view kRebuildsTables = "\n-- needlerl: rebuilds tables\n";

// Turns a connection's foreign keys off for a table rebuild and back on when it goes, whatever
// happened between (SQLite ignores the pragma inside a transaction, so this wraps one).
class ForeignKeysOff {
 public:
  ForeignKeysOff(Db& db, bool active) : db_(active ? &db : nullptr) {
    if (!db_) return;
    db_->Exec("PRAGMA foreign_keys=OFF");
    // Still on means a transaction is open: dropping a parent table would then cascade.
    Stmt on(*db_, "PRAGMA foreign_keys");
    if (on.Step() && on.Int(0) != 0) {
      throw DbError(
          "sqlite: cannot turn foreign keys off for a table rebuild inside a transaction");
    }
  }
  ~ForeignKeysOff() {
    if (db_) sqlite3_exec(db_->handle(), "PRAGMA foreign_keys=ON", nullptr, nullptr, nullptr);
  }
  ForeignKeysOff(const ForeignKeysOff&) = delete;
  ForeignKeysOff& operator=(const ForeignKeysOff&) = delete;

 private:
  Db* db_;
};

// Throws naming the first row whose foreign key points at no row of its parent table.
void CheckForeignKeys(Db& db) {
  Stmt check(db, "PRAGMA foreign_key_check");
  if (!check.Step()) return;
  throw DbError("sqlite: foreign_key_check: " + check.Text(0) + " row " + check.Text(1) +
                " references a row " + check.Text(2) + " lacks");
}

// Runs `m` and its version bump in one transaction, unless the database is past it already.
void Apply(Db& db, const Migration& m) {
  const bool rebuild = ("\n" + m.sql).find(kRebuildsTables) != std::string::npos;
  const ForeignKeysOff keys_off(db, rebuild);  // destroyed after `tx` ends
  // Each migration and its version bump commit together, so a crash leaves either both or
  // neither; re-checking the version inside the transaction makes concurrent starts safe.
  Transaction tx(db);
  if (db.UserVersion() >= m.version) return;
  try {
    db.Exec(m.sql);
    if (rebuild) CheckForeignKeys(db);
  } catch (const DbError& e) {
    throw DbError("migration " + m.name + " failed: " + e.what());
  }
  db.Exec("PRAGMA user_version=" + std::to_string(m.version));
  tx.Commit();
}

}  // namespace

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
    throw DbError(
        "sqlite: cannot open '" + path + "': " + (raw ? sqlite3_errmsg(raw) : sqlite3_errstr(rc)),
        rc);
  }
  sqlite3_busy_timeout(raw, busy_timeout_ms);
  // WAL lets readers proceed while one writer commits; NORMAL sync is durable at checkpoints
  // and safe against application crashes (kill -9), which is what recovery relies on.
  if (path != ":memory:" && !read_only) Exec("PRAGMA journal_mode=WAL");
  Exec("PRAGMA synchronous=NORMAL");
  Exec("PRAGMA foreign_keys=ON");
}

DbError::DbError(const std::string& message, int sqlite_code) : std::runtime_error(message) {
  switch (sqlite_code & 0xff) {
    case SQLITE_FULL:
      storage_fault_ = Status(ErrorCode::kStorageFull, message);
      break;
    case SQLITE_READONLY:
    case SQLITE_IOERR:
    case SQLITE_CANTOPEN:
      storage_fault_ = Status(ErrorCode::kStorageUnwritable, message);
      break;
    default:
      break;
  }
}

void Db::Throw(const std::string& message) const {
  DbError error(message, sqlite3_extended_errcode(db_.get()));
  if (!error.storage_fault().ok()) {
    faulted_ = true;
    if (sink_) sink_(error.storage_fault());
  }
  throw error;
}

void Db::Fail(std::string_view what) const {
  Throw("sqlite: " + std::string(what) + ": " + sqlite3_errmsg(db_.get()));
}

void Db::Exec(std::string_view sql) {
  std::string text(sql);
  char* err = nullptr;
  if (sqlite3_exec(db_.get(), text.c_str(), nullptr, nullptr, &err) != SQLITE_OK) {
    std::string message = err ? err : "unknown error";
    sqlite3_free(err);
    Throw("sqlite: " + message + " (in: " + text.substr(0, 80) + ")");
  }
}

int64_t Db::LastInsertId() const { return sqlite3_last_insert_rowid(db_.get()); }
int Db::Changes() const { return sqlite3_changes(db_.get()); }

int Db::UserVersion() {
  Stmt stmt(*this, "PRAGMA user_version");
  stmt.Step();
  return static_cast<int>(stmt.Int(0));
}

std::string Db::Path() const {
  const char* file = sqlite3_db_filename(db_.get(), "main");
  return file ? file : "";
}

void Db::BackupTo(const std::string& path) {
  if (fs::exists(path)) throw DbError("sqlite: backup '" + path + "' already exists");
  // A name of this process's own, linked to `path` only once complete: a crash leaves no
  // partial backup under the final name, and link() never replaces a file that appeared since.
  const std::string tmp = path + "." + std::to_string(::getpid()) + ".tmp";
  std::error_code ec;
  fs::remove(tmp, ec);
  auto fail = [&](const std::string& why) {
    fs::remove(tmp, ec);
    throw DbError("sqlite: cannot back up " + Path() + " to '" + path + "': " + why);
  };
  {
    sqlite3* raw = nullptr;
    const int rc =
        sqlite3_open_v2(tmp.c_str(), &raw, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, nullptr);
    std::unique_ptr<sqlite3, SqliteCloser> dest(raw);
    if (rc != SQLITE_OK) fail(raw ? sqlite3_errmsg(raw) : sqlite3_errstr(rc));
    sqlite3_backup* backup = sqlite3_backup_init(dest.get(), "main", db_.get(), "main");
    if (!backup) fail(sqlite3_errmsg(dest.get()));
    // All pages in one step; a writer holding a lock makes it retry (up to about 10 s).
    int step = sqlite3_backup_step(backup, -1);
    for (int tries = 0; (step == SQLITE_BUSY || step == SQLITE_LOCKED) && tries < 200; ++tries) {
      sqlite3_sleep(50);
      step = sqlite3_backup_step(backup, -1);
    }
    const int finish = sqlite3_backup_finish(backup);
    if (step != SQLITE_DONE) fail(sqlite3_errstr(step));
    if (finish != SQLITE_OK) fail(sqlite3_errmsg(dest.get()));
    // The copy keeps the source's WAL flag; a rollback journal makes it one self-contained file.
    if (sqlite3_exec(dest.get(), "PRAGMA journal_mode=DELETE", nullptr, nullptr, nullptr) !=
        SQLITE_OK) {
      fail(sqlite3_errmsg(dest.get()));
    }
  }
  if (::link(tmp.c_str(), path.c_str()) != 0) fail(std::strerror(errno));
  fs::remove(tmp, ec);
}

int Db::Migrate(const std::vector<Migration>& migrations) {
  const int known = migrations.empty() ? 0 : migrations.back().version;
  const int current = UserVersion();
  if (current > known) throw SchemaTooNewError(TooNewMessage(Path(), current, known));
  // The database as it was, before the first migration changes it (a new one has nothing).
  if (current > 0 && current < known && !Path().empty()) {
    BackupTo(FreeBackupName(Path(), current));
  }
  for (const Migration& m : migrations) Apply(*this, m);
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
