// The results store: what runs produce — progress and metric series (with the pre-aggregated
// blocks a downsampled query reads), checkpoints (their rows; the files live under the data
// directory, data_paths.h) and recorded episodes — in the same SQLite database as the job queue
// (job_queue.h). A running attempt's writes are fenced on its claim like the queue's. Which
// checkpoint is "best", and which a reference names, is the service layer's (job_service.h).
//
// Thread safety: a ResultStore is thread-safe (each call takes its own pooled connection).
#ifndef NEEDLERL_SERVER_RESULT_STORE_H_
#define NEEDLERL_SERVER_RESULT_STORE_H_

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "server/store/db.h"
#include "server/store/db_pool.h"
#include "server/store/job_queue.h"

namespace needlerl::server {

struct CheckpointRow {
  int64_t id = 0, job_id = 0, step = 0, bytes = 0;
  std::string kind, path, sha256;
  double created_at = 0;
};
// "checkpoint 8 (job 1, step 160026, latest)", for events and errors.
std::string CheckpointLabel(const CheckpointRow& row);
// {id, job_id, step, kind, bytes, sha256}: a checkpoint as the API and the worker protocol
// show it.
nlohmann::json CheckpointRowJson(const CheckpointRow& row);

struct MetricRow {
  std::string name;
  int64_t step = 0;
  double value = 0;
};

// The log line of the evaluation at `step`, from what `metrics` (a batch the trainer sent) has at
// that step: "evaluation at step 5000: success 30.0 %, episode length 31.5, return -20.1, critic
// loss 0.0123" (rates in per cent; the metrics the batch lacks are left out).
std::string EvaluationLine(const std::vector<MetricRow>& metrics, int64_t step);

class ResultStore {
 public:
  explicit ResultStore(DbPool& pool) : pool_(pool) {}

  // Records progress and a batch of metric points (replacing points at the same step); each new
  // evaluation among them is a line of the job's log (EvaluationLine).
  bool WriteProgress(const Claim& claim, int64_t steps_done, int64_t steps_total,
                     const std::vector<MetricRow>& metrics);
  // Records a checkpoint whose file is already durable at `path` (relative to the data dir), and a
  // line of the job's log: "checkpoint at step 5000 (latest)".
  bool AddCheckpoint(const Claim& claim, int64_t step, const std::string& kind,
                     const std::string& path, int64_t bytes, const std::string& sha256);
  bool AddRecording(const Claim& claim, const std::string& data);

  // A job's checkpoints with id > after_id in id order, at most `limit` (-1: all).
  std::vector<CheckpointRow> Checkpoints(int64_t job_id, int64_t after_id = 0, int limit = -1);
  std::optional<CheckpointRow> GetCheckpoint(int64_t checkpoint_id);
  // The newest checkpoint of a job, preferring "final" when `final_first`.
  std::optional<CheckpointRow> LatestCheckpoint(int64_t job_id, bool final_first);
  // The checkpoint taken where the job's series `metric` was highest (the latest among equals),
  // with that value; nothing when no point of the series falls on a checkpoint's step.
  std::optional<std::pair<CheckpointRow, double>> CheckpointAtPeak(int64_t job_id,
                                                                   const std::string& metric);
  // Deletes the periodic ("latest") checkpoints of a job beyond its newest `keep`, except
  // `spare` and any a job's spec names; returns their files (relative to the data directory)
  // for the caller to remove.
  std::vector<std::string> PruneCheckpoints(int64_t job_id, size_t keep, int64_t spare);

  std::vector<std::string> MetricNames(int64_t job_id);
  // Points of one series with from <= step <= to, in step order.
  void ScanMetrics(int64_t job_id, const std::string& name, int64_t from, int64_t to,
                   const std::function<void(int64_t step, double value)>& visit);
  // Count (capped at count_limit) and step range of one series in [from, to].
  struct SeriesRange {
    int64_t count = 0, min_step = 0, max_step = 0;
  };
  SeriesRange MetricRange(int64_t job_id, const std::string& name, int64_t from, int64_t to,
                          int64_t count_limit = INT64_MAX);
  // The series in [from, to] as a Downsampler(count, min_step, max_step, max_points) fed by
  // ScanMetrics returns it (downsample.h), read from the pre-aggregated metric blocks (schema/
  // 003_metric_blocks.sql): a few rows per bucket instead of every point.
  struct Downsampled {
    std::vector<std::pair<int64_t, double>> points;
    bool downsampled = false;
  };
  Downsampled DownsampledSeries(int64_t job_id, const std::string& name, int64_t from, int64_t to,
                                int max_points);
  std::vector<MetricRow> MetricsAfter(int64_t job_id, int64_t after_step, int limit);
  // A job's recorded episodes with id > after_id in id order, at most `limit` (-1: all).
  struct RecordingRow {
    int64_t id = 0;
    std::string data;  // the sim's recording JSON
  };
  std::vector<RecordingRow> Recordings(int64_t job_id, int64_t after_id = 0, int limit = -1);

 private:
  using Conn = DbPool::Conn;
  Conn Acquire() { return pool_.Acquire(); }
  // Recomputes the metric blocks holding `rows` (just written) from the level below, in the
  // caller's transaction.
  static void UpdateMetricBlocks(Db& db, int64_t job_id, const std::vector<MetricRow>& rows);

  DbPool& pool_;
};

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_RESULT_STORE_H_
