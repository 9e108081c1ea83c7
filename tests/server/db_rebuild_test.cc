// Tests of the migrations that rebuild a table (schema/005 rebuilds jobs without its kind CHECK):
// an old database keeps every row of jobs and of every table that references it, its foreign
// keys are enforced after, a rebuild that would leave a dangling reference fails and rolls back,
// and a process killed in the middle of one leaves the old database as it was.
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <csignal>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "server/store/db.h"
#include "tests/server/temp_dir.h"

namespace needlerl::server {
// Named apart: the unity build puts db_test.cc, with helpers of the same names, beside it.
namespace db_rebuild_test {

constexpr int kRebuild = 5;  // schema/005_jobs_kind_in_code.sql

std::vector<Migration> FirstMigrations(int n) {
  const auto& all = EmbeddedMigrations();
  return {all.begin(), all.begin() + n};
}

std::vector<std::string> Column(Db& db, const std::string& sql) {
  std::vector<std::string> out;
  Stmt s(db, sql);
  while (s.Step()) out.push_back(s.Text(0));
  return out;
}

// The tables of the database, each with its rows (every column quoted), sorted: what must survive.
std::vector<std::pair<std::string, std::vector<std::string>>> Dump(Db& db) {
  std::vector<std::pair<std::string, std::vector<std::string>>> out;
  for (const std::string& table :
       Column(db,
              "SELECT name FROM sqlite_master WHERE type = 'table' AND name NOT LIKE 'sqlite_%' "
              "ORDER BY name")) {
    std::string row;
    for (const std::string& c : Column(db, "SELECT name FROM pragma_table_info('" + table + "')")) {
      row += (row.empty() ? "" : " || ',' || ") + ("quote(" + c + ")");
    }
    std::vector<std::string> rows = Column(db, "SELECT " + row + " FROM " + table);
    std::sort(rows.begin(), rows.end());
    out.emplace_back(table, std::move(rows));
  }
  return out;
}

// Each table column that references jobs(id), as "table.column".
std::vector<std::pair<std::string, std::string>> JobReferences(Db& db) {
  std::vector<std::pair<std::string, std::string>> out;
  Stmt s(db,
         "SELECT m.name, f.\"from\" FROM sqlite_master m, pragma_foreign_key_list(m.name) f "
         "WHERE m.type = 'table' AND f.\"table\" = 'jobs' ORDER BY 1, 2");
  while (s.Step()) out.emplace_back(s.Text(0), s.Text(1));
  return out;
}

int64_t Int(Db& db, const std::string& sql) {
  Stmt s(db, sql);
  s.Step();
  return s.Int(0);
}

// A database as needlerl left it at schema 4: jobs of every kind and, for job 1, a row in every
// table that references jobs (the test fails when a table is added without one here).
void MakeOldDatabase(const std::string& path) {
  Db db(path);
  ASSERT_EQ(db.Migrate(FirstMigrations(kRebuild - 1)), kRebuild - 1);
  db.Exec(R"sql(
    INSERT INTO jobs (id, kind, name, spec, state, parent_id, idempotency_key, attempts, result,
                      created_at, updated_at, interrupted) VALUES
      (1, 'prior', 'p', '{"a":1}', 'succeeded', NULL, 'key-1', 1, '{"r":2}', 1.5, 2.5, 1),
      (2, 'target', 't', '{}', 'running', NULL, NULL, 0, NULL, 3, 3, 0),
      (3, 'eval', 'e', '{}', 'queued', 1, NULL, 0, NULL, 4, 4, 0),
      (4, 'ablation', 'a', '{}', 'waiting', NULL, 'key-4', 0, NULL, 5, 5, 0);
    INSERT INTO job_deps VALUES (2, 1), (1, 4);
    INSERT INTO metrics VALUES (1, 'loss', 0, 0.5), (1, 'loss', 16, 0.25), (2, 'loss', 0, 1);
    INSERT INTO metric_blocks VALUES (1, 'loss', 1, 0, 0, 0.5, 0, 0.5);
    INSERT INTO checkpoints (job_id, step, kind, path, bytes, sha256, created_at) VALUES
      (1, 100, 'final', 'ckpt/1/final.bin', 42, 'ab', 6);
    INSERT INTO events (job_id, time, level, message) VALUES (1, 7, 'info', 'started'),
      (2, 8, 'warn', 'slow');
    INSERT INTO recordings (job_id, data) VALUES (1, '{"frames":[]}');
    INSERT INTO slurm_runs (job_id, slurm_id, attempt, state, updated_at) VALUES
      (1, '1234_5', 1, 'COMPLETED', 9);
  )sql");
  for (const auto& [table, column] : JobReferences(db)) {
    EXPECT_GT(Int(db, "SELECT count(*) FROM " + table + " WHERE " + column + " = 1"), 0)
        << table << "." << column << " references jobs: give job 1 a row in it";
  }
}

std::string JobsSql(Db& db) {
  return Column(db, "SELECT sql FROM sqlite_master WHERE name = 'jobs'").at(0);
}

TEST(DbRebuildTest, OldDatabaseKeepsEveryRowAndItsForeignKeys) {
  TempDir dir("db_rebuild");
  const std::string path = dir.File("needlerl.db");
  MakeOldDatabase(path);
  if (HasFatalFailure()) return;
  Db db(path);
  const auto before = Dump(db);
  const auto references = JobReferences(db);
  ASSERT_NE(JobsSql(db).find("CHECK (kind IN"), std::string::npos);

  EXPECT_EQ(db.Migrate(), EmbeddedMigrations().back().version);
  EXPECT_EQ(JobsSql(db).find("CHECK (kind IN"), std::string::npos);
  EXPECT_EQ(Dump(db), before) << "every row of every table is kept";
  EXPECT_EQ(JobReferences(db), references) << "the child tables still reference jobs";
  EXPECT_EQ(Int(db, "PRAGMA foreign_keys"), 1);
  EXPECT_TRUE(Column(db, "PRAGMA foreign_key_check").empty());
  EXPECT_EQ(Int(db,
                "SELECT count(*) FROM sqlite_master WHERE type = 'index' AND name IN "
                "('jobs_claim', 'jobs_parent')"),
            2);

  // The backup made before migrating is the old database, CHECK and rows.
  std::vector<std::string> backups;
  for (const auto& entry : std::filesystem::directory_iterator(dir.path())) {
    if (entry.path().extension() == ".bak") backups.push_back(entry.path().string());
  }
  ASSERT_EQ(backups.size(), 1u);
  Db backup(backups[0], 1000, OpenMode::kReadOnly);
  EXPECT_EQ(backup.UserVersion(), kRebuild - 1);
  EXPECT_EQ(Dump(backup), before);

  // Foreign keys are enforced on the new table: no dangling child, deletes cascade.
  EXPECT_THROW(db.Exec("INSERT INTO events (job_id, time, level, message) VALUES (99, 1, 'info', "
                       "'orphan')"),
               DbError);
  EXPECT_THROW(db.Exec("UPDATE jobs SET parent_id = 99 WHERE id = 2"), DbError);
  db.Exec("DELETE FROM jobs WHERE id = 1");
  for (const auto& [table, column] : references) {
    EXPECT_EQ(Int(db, "SELECT count(*) FROM " + table + " WHERE " + column + " = 1"), 0) << table;
  }
  EXPECT_EQ(Int(db, "SELECT count(*) FROM jobs WHERE id = 3"), 0) << "job 1's child job";
  EXPECT_EQ(Int(db, "SELECT count(*) FROM events WHERE job_id = 2"), 1);
}

// A rebuild whose copy loses a parent row fails on foreign_key_check and changes nothing.
TEST(DbRebuildTest, RebuildLeavingADanglingReferenceRollsBack) {
  TempDir dir("db_rebuild");
  const std::string path = dir.File("needlerl.db");
  MakeOldDatabase(path);
  if (HasFatalFailure()) return;
  Db db(path);
  const auto before = Dump(db);
  std::vector<Migration> migrations = FirstMigrations(kRebuild);
  std::string& sql = migrations.back().sql;
  const size_t copy = sql.find("FROM jobs;");
  ASSERT_NE(copy, std::string::npos);
  sql.replace(copy, 10, "FROM jobs WHERE id <> 4;");

  try {
    db.Migrate(migrations);
    ADD_FAILURE() << "a rebuild leaving job_deps pointing at no job committed";
  } catch (const DbError& e) {
    EXPECT_NE(std::string(e.what()).find("foreign_key_check: job_deps"), std::string::npos)
        << e.what();
  }
  EXPECT_EQ(db.UserVersion(), kRebuild - 1);
  EXPECT_NE(JobsSql(db).find("CHECK (kind IN"), std::string::npos);
  EXPECT_EQ(Dump(db), before);
  EXPECT_EQ(Int(db, "PRAGMA foreign_keys"), 1) << "foreign keys are back on after a failure";
  EXPECT_EQ(db.Migrate(), EmbeddedMigrations().back().version) << "the real one still applies";
  EXPECT_EQ(Dump(db), before);
}

// The process killed (SIGKILL) after the old jobs table was dropped and the new one renamed, before
// the commit: the database opens at the old version with every row, and migrates on the next start.
TEST(DbRebuildTest, ProcessKilledMidRebuildLeavesTheOldDatabase) {
  TempDir dir("db_rebuild");
  const std::string path = dir.File("needlerl.db");
  MakeOldDatabase(path);
  if (HasFatalFailure()) return;
  std::vector<std::pair<std::string, std::vector<std::string>>> before;
  {
    Db db(path);
    before = Dump(db);
  }
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    Db db(path);
    sqlite3_create_function(
        db.handle(), "kill_me", 0, SQLITE_UTF8, nullptr,
        [](sqlite3_context*, int, sqlite3_value**) { std::raise(SIGKILL); }, nullptr, nullptr);
    std::vector<Migration> migrations = FirstMigrations(kRebuild);
    migrations.back().sql += "\nSELECT kill_me();\n";
    db.Migrate(migrations);
    ::_exit(0);  // not reached
  }
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) << "status " << status;

  Db db(path);
  EXPECT_EQ(db.UserVersion(), kRebuild - 1);
  EXPECT_EQ(Column(db, "PRAGMA integrity_check"), std::vector<std::string>{"ok"});
  EXPECT_NE(JobsSql(db).find("CHECK (kind IN"), std::string::npos);
  EXPECT_EQ(Int(db, "SELECT count(*) FROM sqlite_master WHERE name = 'new_jobs'"), 0);
  EXPECT_EQ(Dump(db), before);
  EXPECT_EQ(db.Migrate(), EmbeddedMigrations().back().version);
  EXPECT_EQ(Dump(db), before);
}

}  // namespace db_rebuild_test
}  // namespace needlerl::server
