// Tests of the database's upgrade safety: a database newer than the binary's migrations is
// refused with a message naming both versions and the backup to restore, and an older one is
// copied (SQLite online backup) before it is migrated.
#include "server/store/db.h"

#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

#include "server/store/store.h"
#include "tests/server/temp_dir.h"

namespace needlerl::server {
namespace {

namespace fs = std::filesystem;

// The names of the files in `dir` ending in `suffix`.
std::vector<std::string> FilesEndingIn(const TempDir& dir, const std::string& suffix) {
  std::vector<std::string> out;
  for (const auto& entry : fs::directory_iterator(dir.path())) {
    const std::string name = entry.path().filename().string();
    if (name.ends_with(suffix)) out.push_back(name);
  }
  return out;
}

// The first `n` embedded migrations: the schema an older needlerl left.
std::vector<Migration> FirstMigrations(int n) {
  const auto& all = EmbeddedMigrations();
  return {all.begin(), all.begin() + n};
}

int64_t Count(Db& db, const std::string& table) {
  Stmt s(db, "SELECT count(*) FROM " + table);
  s.Step();
  return s.Int(0);
}

TEST(DbUpgradeTest, OlderDatabaseIsBackedUpThenMigrated) {
  ASSERT_GE(EmbeddedMigrations().size(), 3u);
  TempDir dir("db");
  const std::string path = dir.File("needlerl.db");
  {
    Db old(path);
    EXPECT_EQ(old.Migrate(FirstMigrations(2)), 2);
    old.Exec(
        "INSERT INTO jobs (kind, name, spec, state, created_at, updated_at) VALUES "
        "('prior', 'a', '{}', 'queued', 1, 1), ('prior', 'b', '{}', 'succeeded', 2, 2)");
  }
  EXPECT_TRUE(FilesEndingIn(dir, ".bak").empty()) << "a new database has nothing to back up";

  Store store(path);  // migrates to the newest version
  const std::vector<std::string> backups = FilesEndingIn(dir, ".bak");
  ASSERT_EQ(backups.size(), 1u);
  EXPECT_EQ(backups[0].rfind("needlerl.db.v2.", 0), 0u) << backups[0];
  EXPECT_TRUE(FilesEndingIn(dir, ".tmp").empty());

  Db backup(dir.File(backups[0]), 1000, OpenMode::kReadOnly);
  EXPECT_EQ(backup.UserVersion(), 2);
  EXPECT_EQ(Count(backup, "jobs"), 2);
  Stmt mode(backup, "PRAGMA journal_mode");
  mode.Step();
  EXPECT_EQ(mode.Text(0), "delete") << "the backup is one self-contained file";

  Db now(path);
  EXPECT_EQ(now.UserVersion(), EmbeddedMigrations().back().version);
  EXPECT_EQ(Count(now, "jobs"), 2);
}

TEST(DbUpgradeTest, UpToDateDatabaseIsNotBackedUp) {
  TempDir dir("db");
  { Store first(dir.File("needlerl.db")); }
  { Store second(dir.File("needlerl.db")); }
  EXPECT_TRUE(FilesEndingIn(dir, ".bak").empty());
}

TEST(DbUpgradeTest, SecondUpgradeKeepsTheFirstBackup) {
  ASSERT_GE(EmbeddedMigrations().size(), 3u);
  TempDir dir("db");
  const std::string path = dir.File("needlerl.db");
  Db db(path);
  db.Migrate(FirstMigrations(1));
  db.Migrate(FirstMigrations(2));
  db.Migrate(FirstMigrations(3));
  std::vector<std::string> backups = FilesEndingIn(dir, ".bak");
  std::sort(backups.begin(), backups.end());
  ASSERT_EQ(backups.size(), 2u);
  EXPECT_EQ(backups[0].rfind("needlerl.db.v1.", 0), 0u) << backups[0];
  EXPECT_EQ(backups[1].rfind("needlerl.db.v2.", 0), 0u) << backups[1];
}

TEST(DbUpgradeTest, BackupNeverReplacesAFile) {
  TempDir dir("db");
  Db db(dir.File("needlerl.db"));
  db.Migrate();
  db.BackupTo(dir.File("copy.bak"));
  EXPECT_THROW(db.BackupTo(dir.File("copy.bak")), DbError);
  Db copy(dir.File("copy.bak"), 1000, OpenMode::kReadOnly);
  EXPECT_EQ(copy.UserVersion(), EmbeddedMigrations().back().version);
}

TEST(DbUpgradeTest, NewerDatabaseIsRefusedNamingVersionsAndBackup) {
  TempDir dir("db");
  const std::string path = dir.File("needlerl.db");
  const int known = EmbeddedMigrations().back().version;
  {
    Db older(path);
    older.Migrate(FirstMigrations(known - 1));
    older.Migrate();  // the upgrade that backs up v(known-1)
    older.Exec("PRAGMA user_version=" + std::to_string(known + 1));  // a newer needlerl's
  }
  const std::string backup = dir.File(FilesEndingIn(dir, ".bak").at(0));
  try {
    Store store(path);
    FAIL() << "a database at version " << known + 1 << " was opened";
  } catch (const SchemaTooNewError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("needlerl.db is at schema version " + std::to_string(known + 1) +
                           ", this needlerl knows up to " + std::to_string(known)),
              std::string::npos)
        << message;
    EXPECT_NE(message.find("use a newer needlerl"), std::string::npos) << message;
    EXPECT_NE(message.find(backup), std::string::npos) << message;
  }
  Db after(path);
  EXPECT_EQ(after.UserVersion(), known + 1) << "the refused database is left as it was";
}

TEST(DbUpgradeTest, NewerDatabaseWithoutBackupIsRefusedToo) {
  TempDir dir("db");
  const std::string path = dir.File("needlerl.db");
  {
    Db db(path);
    db.Exec("PRAGMA user_version=999");
  }
  Db db(path);
  EXPECT_THROW(db.Migrate(), SchemaTooNewError);
}

}  // namespace
}  // namespace needlerl::server
