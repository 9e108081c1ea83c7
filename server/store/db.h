// A thin RAII layer over SQLite: a connection, prepared statements, transactions, and the schema
// migrations from schema/ (embedded at build time).
//
// Thread safety: a Db is used by one thread at a time (one connection per thread, as SQLite
// wants); several Db objects may open the same file concurrently (WAL mode, busy_timeout).
// Errors are thrown as DbError carrying SQLite's message and the statement at fault.
#ifndef NEEDLERL_SERVER_DB_H_
#define NEEDLERL_SERVER_DB_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "base/status.h"

struct sqlite3;
struct sqlite3_stmt;

namespace needlerl::server {

class DbError : public std::runtime_error {
 public:
  // `sqlite_code`: SQLite's (extended) result code of the failure, 0 when none applies.
  explicit DbError(const std::string& message, int sqlite_code = 0);
  // The storage fault this failure is (storage_full: SQLITE_FULL; storage_unwritable:
  // SQLITE_READONLY, SQLITE_IOERR, SQLITE_CANTOPEN), or OK when it is another failure.
  const Status& storage_fault() const { return storage_fault_; }

 private:
  Status storage_fault_;
};

// The database was migrated by a newer needlerl than this one: its schema is at a version this
// binary has no migration for. Opening it would let old code write rows the new schema forbids.
class SchemaTooNewError : public DbError {
 public:
  using DbError::DbError;
};

// One numbered migration: schema/NNN_name.sql. One whose SQL has the line
// "-- needlerl: rebuilds tables" rebuilds a table the way SQLite documents for schema changes
// ALTER TABLE cannot make (lang_altertable.html, "Making Other Kinds Of Table Schema Changes"):
// its SQL creates the new table, copies the rows, drops the old, renames the new and recreates
// its indexes and triggers; Migrate turns foreign keys off around its transaction (so dropping
// the old table cascades to no child row), runs PRAGMA foreign_key_check before committing (any
// row it reports fails the migration, which rolls back) and turns them on again after.
struct Migration {
  int version;
  std::string name;
  std::string sql;
};

// The migrations compiled into this binary, in version order.
const std::vector<Migration>& EmbeddedMigrations();

struct SqliteCloser {
  void operator()(sqlite3* db) const;
};
struct StmtFinalizer {
  void operator()(sqlite3_stmt* stmt) const;
};

class Db;

// A prepared statement with 1-based positional binds. Step() returns true while rows come.
class Stmt {
 public:
  Stmt(Db& db, std::string_view sql);

  Stmt& Bind(int index, int64_t value);
  Stmt& Bind(int index, int value) { return Bind(index, static_cast<int64_t>(value)); }
  Stmt& Bind(int index, double value);
  Stmt& Bind(int index, std::string_view value);
  Stmt& Bind(int index, const char* value) { return Bind(index, std::string_view(value)); }
  Stmt& Bind(int index, const std::string& value) { return Bind(index, std::string_view(value)); }
  Stmt& BindNull(int index);
  template <typename T>
  Stmt& Bind(int index, const std::optional<T>& value) {
    return value ? Bind(index, *value) : BindNull(index);
  }

  // Advances to the next row; false when done. Throws DbError on failure.
  bool Step();
  // Runs the statement to completion (for statements without rows).
  void Run();
  // Resets for another execution with new binds.
  void Reset();

  bool IsNull(int column) const;
  int64_t Int(int column) const;
  double Real(int column) const;
  std::string Text(int column) const;
  std::optional<int64_t> OptInt(int column) const;
  std::optional<double> OptReal(int column) const;
  std::optional<std::string> OptText(int column) const;

 private:
  Db* db_;
  std::string sql_;
  std::unique_ptr<sqlite3_stmt, StmtFinalizer> stmt_;
};

// How a connection opens its file: read-write (creating it), or read-only (an existing WAL
// database another process may be writing; nothing is written, not even the journal mode).
enum class OpenMode { kReadWrite, kReadOnly };

// Told of every storage fault a connection meets (DbError::storage_fault), before it is thrown.
using FaultSink = std::function<void(const Status& fault)>;

// A connection with WAL, foreign keys and a busy timeout set.
class Db {
 public:
  // Opens (creating if absent) the database at `path`; ":memory:" works for tests.
  explicit Db(const std::string& path, int busy_timeout_ms = 10000,
              OpenMode mode = OpenMode::kReadWrite);

  // Applies every migration newer than PRAGMA user_version, each in its own transaction.
  // Returns the resulting version. Re-running is a no-op.
  //
  // Before the first migration of a file database already at a version above 0, the whole
  // database is copied (the SQLite online backup API) to `<file>.v<old version>.<UTC time>.bak`
  // beside it; an existing file is never overwritten, and backups are never deleted. Throws
  // SchemaTooNewError, naming the newest backup made before an upgrade, when the database is at
  // a version newer than the last of `migrations`.
  int Migrate(const std::vector<Migration>& migrations = EmbeddedMigrations());
  int UserVersion();

  // Copies the whole database to a new file at `path` (the online backup API: consistent even
  // while other connections write). Writes `path`.tmp and renames it, so `path` either is a
  // complete copy or does not exist. Throws DbError if `path` exists or the copy fails.
  void BackupTo(const std::string& path);
  // The file of the main database; empty for ":memory:".
  std::string Path() const;

  void Exec(std::string_view sql);
  int64_t LastInsertId() const;
  int Changes() const;
  sqlite3* handle() const { return db_.get(); }
  [[noreturn]] void Fail(std::string_view what) const;
  // Where this connection reports storage faults (none by default).
  void set_fault_sink(FaultSink sink) { sink_ = std::move(sink); }
  // Whether this connection has met a storage fault (it may have fallen back to read-only: a
  // pool opens a new one instead).
  bool faulted() const { return faulted_; }

 private:
  // Throws the DbError of `message` with the connection's last result code, after telling the
  // sink when it is a storage fault.
  [[noreturn]] void Throw(const std::string& message) const;

  std::unique_ptr<sqlite3, SqliteCloser> db_;
  FaultSink sink_;
  mutable bool faulted_ = false;
};

// BEGIN IMMEDIATE on construction; rolls back in the destructor unless Commit() was called.
class Transaction {
 public:
  explicit Transaction(Db& db);
  ~Transaction();
  Transaction(const Transaction&) = delete;
  Transaction& operator=(const Transaction&) = delete;
  void Commit();

 private:
  Db& db_;
  bool done_ = false;
};

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_DB_H_
