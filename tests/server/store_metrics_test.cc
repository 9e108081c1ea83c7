// Tests of the store's downsampled metric query over pre-aggregated blocks: it must return what
// the Downsampler returns over every point, for any range and limit, after points are replaced,
// and for a database whose points predate the blocks (built by the migration).
#include <gtest/gtest.h>

#include <unistd.h>
#include <filesystem>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "server/store/db.h"
#include "server/store/downsample.h"
#include "server/store/store.h"

namespace needlerl::server {
namespace {

namespace fs = std::filesystem;
using Points = std::vector<std::pair<int64_t, double>>;

class TempDb {
 public:
  TempDb() : dir_(fs::temp_directory_path() / ("needlerl_smetrics_" + std::to_string(::getpid()))) {
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  ~TempDb() { fs::remove_all(dir_); }
  std::string path() const { return (dir_ / "s.db").string(); }

 private:
  fs::path dir_;
};

// What the Downsampler makes of every point of the series in [from, to].
Points Reference(Store& store, int64_t job, const std::string& name, int64_t from, int64_t to,
                 int max_points) {
  auto range = store.results().MetricRange(job, name, from, to, max_points + 1);
  Downsampler sampler(range.count, range.min_step, range.max_step, max_points);
  store.results().ScanMetrics(job, name, from, to, [&](int64_t s, double v) { sampler.Add(s, v); });
  return sampler.Finish();
}

// A series with gaps, repeated values (ties), spikes and dips: ~20000 points over 300000 steps.
std::vector<MetricRow> Series(std::mt19937_64& rng, double scale) {
  std::vector<MetricRow> rows;
  std::uniform_int_distribution<int64_t> gap(1, 29);
  std::uniform_int_distribution<int> level(-3, 3);
  for (int64_t step = 5; step < 300000; step += gap(rng)) {
    double v = scale * level(rng);
    if (step % 7919 == 0) v = 1000;
    if (step % 6007 == 0) v = -1000;
    rows.push_back({"m", step, v});
  }
  return rows;
}

void ExpectAgreement(Store& store, int64_t job) {
  const std::vector<std::pair<int64_t, int64_t>> ranges = {
      {0, INT64_MAX}, {0, 300000}, {12345, 123456}, {65536, 131071}, {299000, 299999}};
  for (auto [from, to] : ranges) {
    for (int max_points : {2, 3, 10, 999, 1000, 4096, 100000}) {
      ResultStore::Downsampled got =
          store.results().DownsampledSeries(job, "m", from, to, max_points);
      Points want = Reference(store, job, "m", from, to, max_points);
      EXPECT_EQ(got.points, want) << "[" << from << ", " << to << "] max_points " << max_points;
      EXPECT_LE(got.points.size(), static_cast<size_t>(max_points));
      EXPECT_EQ(
          got.downsampled,
          want.size() < static_cast<size_t>(
                            store.results().MetricRange(job, "m", from, to, INT64_MAX).count));
    }
  }
}

TEST(StoreMetricsTest, BlocksAgreeWithTheDownsamplerAfterReplacements) {
  TempDb db;
  Store store(db.path());
  NewJob job;
  job.kind = "prior";
  job.spec = {{"kind", "prior"}};
  ASSERT_TRUE(store.queue().Submit(job).ok());
  Claim c = *store.queue().ClaimNext("w", 30);
  std::mt19937_64 rng(7);
  std::vector<MetricRow> rows = Series(rng, 1.0);
  for (size_t i = 0; i < rows.size(); i += 777) {
    std::vector<MetricRow> batch(rows.begin() + i, rows.begin() + std::min(i + 777, rows.size()));
    ASSERT_TRUE(store.results().WriteProgress(c, 0, 1, batch));
  }
  ExpectAgreement(store, c.job_id);
  // A resumed attempt rewrites a stretch with other values (higher and lower): the blocks holding
  // it are recomputed, not merely widened.
  std::mt19937_64 again(8);
  std::vector<MetricRow> rewritten;
  for (const MetricRow& row : Series(again, 0.5)) {
    if (row.step >= 100000 && row.step < 200000) rewritten.push_back(row);
  }
  ASSERT_TRUE(store.results().WriteProgress(c, 0, 1, rewritten));
  ExpectAgreement(store, c.job_id);
}

TEST(StoreMetricsTest, MigrationBuildsBlocksForExistingPoints) {
  TempDb db;
  int64_t job_id = 0;
  {
    // A database of schema version 2 (before the blocks) with points in it.
    Db raw(db.path());
    std::vector<Migration> before;
    for (const Migration& m : EmbeddedMigrations()) {
      if (m.version <= 2) before.push_back(m);
    }
    ASSERT_EQ(raw.Migrate(before), 2);
    raw.Exec(
        "INSERT INTO jobs (kind, spec, state, created_at, updated_at) "
        "VALUES ('prior', '{}', 'succeeded', 0, 0)");
    job_id = raw.LastInsertId();
    std::mt19937_64 rng(9);
    raw.Exec("BEGIN");
    Stmt insert(raw, "INSERT INTO metrics (job_id, name, step, value) VALUES (?, ?, ?, ?)");
    for (const MetricRow& row : Series(rng, 2.0)) {
      insert.Reset();
      insert.Bind(1, job_id).Bind(2, row.name).Bind(3, row.step).Bind(4, row.value).Run();
    }
    raw.Exec("COMMIT");
  }
  Store store(db.path());
  ExpectAgreement(store, job_id);
}

}  // namespace
}  // namespace needlerl::server
