// The results store's metric series: names, scans, ranges, the pre-aggregated blocks that keep
// a downsampled query of a long series fast, and that query (result_store.h,
// schema/003_metric_blocks.sql).
#include <map>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "server/store/downsample.h"
#include "server/store/result_store.h"

namespace needlerl::server {

namespace {

// A block of level k covers 16^k steps; level 0 is the points themselves.
constexpr int kBlockBits = 4;
constexpr int64_t kFanOut = int64_t{1} << kBlockBits;
constexpr int kTopLevel = 6;

// Reads the extremes of one series over a range of one level, with prepared statements reused
// across calls (a downsampled query makes thousands of them).
class LevelReader {
 public:
  LevelReader(Db& db, int64_t job_id, const std::string& name)
      : job_id_(job_id),
        name_(name),
        points_(db,
                "SELECT step, value FROM metrics WHERE job_id = ? AND name = ? AND "
                "step BETWEEN ? AND ?"),
        blocks_(db,
                "SELECT min_step, min_value, max_step, max_value FROM metric_blocks WHERE "
                "job_id = ? AND name = ? AND level = ? AND block BETWEEN ? AND ?") {}

  // The extremes of the points in the level's units [lo, hi] (steps at level 0, else blocks).
  Extremes Read(int level, int64_t lo, int64_t hi) {
    Extremes e;
    if (level == 0) {
      points_.Reset();
      points_.Bind(1, job_id_).Bind(2, name_).Bind(3, lo).Bind(4, hi);
      while (points_.Step()) e.Merge(points_.Int(0), points_.Real(1));
      return e;
    }
    blocks_.Reset();
    blocks_.Bind(1, job_id_).Bind(2, name_).Bind(3, level).Bind(4, lo).Bind(5, hi);
    while (blocks_.Step()) {
      e.Merge({false, blocks_.Int(0), blocks_.Int(2), blocks_.Real(1), blocks_.Real(3)});
    }
    return e;
  }

  // The extremes over [lo, hi] in units of `level`: the whole blocks of the level above from
  // that level (recursively), the ragged ends from this one. At most 2 * (kFanOut - 1) rows
  // per level.
  Extremes Cover(int level, int64_t lo, int64_t hi) {
    const int64_t up_lo = (lo + kFanOut - 1) >> kBlockBits;  // first whole block above
    const int64_t up_hi = ((hi + 1) >> kBlockBits) - 1;      // last whole block above
    if (level == kTopLevel || up_lo > up_hi) return Read(level, lo, hi);
    Extremes e;
    if (lo < up_lo * kFanOut) e.Merge(Read(level, lo, up_lo * kFanOut - 1));
    e.Merge(Cover(level + 1, up_lo, up_hi));
    if ((up_hi + 1) * kFanOut <= hi) e.Merge(Read(level, (up_hi + 1) * kFanOut, hi));
    return e;
  }

 private:
  int64_t job_id_;
  const std::string& name_;
  Stmt points_, blocks_;
};

}  // namespace

void ResultStore::UpdateMetricBlocks(Db& db, int64_t job_id, const std::vector<MetricRow>& rows) {
  // The blocks of level 1 holding the rows, then their parents, level by level: each one
  // recomputed whole from its children, so a point replaced by a higher or lower value is right.
  std::map<std::string, std::set<int64_t>> touched;  // name -> blocks of the current level
  for (const MetricRow& row : rows) touched[row.name].insert(row.step >> kBlockBits);
  Stmt write(db,
             "INSERT OR REPLACE INTO metric_blocks (job_id, name, level, block, min_step, "
             "min_value, max_step, max_value) VALUES (?, ?, ?, ?, ?, ?, ?, ?)");
  for (auto& [name, blocks] : touched) {
    LevelReader reader(db, job_id, name);
    for (int level = 1; level <= kTopLevel; ++level) {
      std::set<int64_t> parents;
      for (int64_t block : blocks) {
        Extremes e = reader.Read(level - 1, block * kFanOut, block * kFanOut + kFanOut - 1);
        if (e.empty) continue;
        write.Reset();
        write.Bind(1, job_id).Bind(2, name).Bind(3, level).Bind(4, block).Bind(5, e.min_step);
        write.Bind(6, e.min_value).Bind(7, e.max_step).Bind(8, e.max_value).Run();
        parents.insert(block >> kBlockBits);
      }
      blocks = std::move(parents);
    }
  }
}

ResultStore::Downsampled ResultStore::DownsampledSeries(int64_t job_id, const std::string& name,
                                                        int64_t from, int64_t to, int max_points) {
  const SeriesRange range = MetricRange(job_id, name, from, to, max_points + 1);
  Downsampler sampler(range.count, range.min_step, range.max_step, max_points);
  Downsampled out;
  if (!sampler.downsampled()) {
    ScanMetrics(job_id, name, from, to, [&](int64_t s, double v) { sampler.Add(s, v); });
    out.points = sampler.Finish();
    return out;
  }
  // Each bucket's extremes from the blocks it covers (the series lies in [min_step, max_step]).
  out.downsampled = true;
  const std::vector<int64_t> starts = sampler.BucketStarts();
  Conn db = Acquire();
  LevelReader reader(*db, job_id, name);
  for (size_t i = 0; i < starts.size(); ++i) {
    const int64_t last = i + 1 < starts.size() ? starts[i + 1] - 1 : range.max_step;
    AppendExtremes(reader.Cover(0, starts[i], last), &out.points);
  }
  return out;
}

std::vector<std::string> ResultStore::MetricNames(int64_t job_id) {
  Conn db = Acquire();
  Stmt s(*db, "SELECT DISTINCT name FROM metrics WHERE job_id = ? ORDER BY name");
  s.Bind(1, job_id);
  std::vector<std::string> out;
  while (s.Step()) out.push_back(s.Text(0));
  return out;
}

void ResultStore::ScanMetrics(int64_t job_id, const std::string& name, int64_t from, int64_t to,
                              const std::function<void(int64_t, double)>& visit) {
  Conn db = Acquire();
  Stmt s(*db,
         "SELECT step, value FROM metrics WHERE job_id = ? AND name = ? AND step BETWEEN ? AND ? "
         "ORDER BY step");
  s.Bind(1, job_id).Bind(2, name).Bind(3, from).Bind(4, to);
  while (s.Step()) visit(s.Int(0), s.Real(1));
}

ResultStore::SeriesRange ResultStore::MetricRange(int64_t job_id, const std::string& name,
                                                  int64_t from, int64_t to, int64_t count_limit) {
  Conn db = Acquire();
  // min and max come from the index; the count stops at `count_limit` rows instead of scanning.
  Stmt s(*db,
         "SELECT (SELECT count(*) FROM (SELECT 1 FROM metrics WHERE job_id = ?1 AND name = ?2 AND "
         "step BETWEEN ?3 AND ?4 LIMIT ?5)), "
         "coalesce((SELECT min(step) FROM metrics WHERE job_id = ?1 AND name = ?2 AND "
         "step BETWEEN ?3 AND ?4), 0), "
         "coalesce((SELECT max(step) FROM metrics WHERE job_id = ?1 AND name = ?2 AND "
         "step BETWEEN ?3 AND ?4), 0)");
  s.Bind(1, job_id).Bind(2, name).Bind(3, from).Bind(4, to).Bind(5, count_limit).Step();
  return {s.Int(0), s.Int(1), s.Int(2)};
}

std::vector<MetricRow> ResultStore::MetricsAfter(int64_t job_id, int64_t after_step, int limit) {
  Conn db = Acquire();
  Stmt s(*db,
         "SELECT name, step, value FROM metrics WHERE job_id = ? AND step > ? ORDER BY step, name "
         "LIMIT ?");
  s.Bind(1, job_id).Bind(2, after_step).Bind(3, limit);
  std::vector<MetricRow> out;
  while (s.Step()) out.push_back({s.Text(0), s.Int(1), s.Real(2)});
  return out;
}

}  // namespace needlerl::server
