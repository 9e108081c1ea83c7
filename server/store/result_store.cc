// The results store's progress, checkpoints and recordings (result_store.h); its metric series
// are result_store_metrics.cc.
#include "server/store/result_store.h"

#include <cstdio>
#include <string_view>
#include <utility>

#include "learner/metric_names.h"
#include "server/store/job_vocab.h"

namespace needlerl::server {

using nlohmann::json;

std::string EvaluationLine(const std::vector<MetricRow>& metrics, int64_t step) {
  namespace metric = learner::metric;
  // What the trainer reports of an evaluation, in this order; rates in per cent.
  static constexpr std::pair<const char*, const char*> kShown[] = {
      {metric::kEvalSuccessRate, "success"},   {metric::kEvalLiftRate, "lift"},
      {metric::kValSuccessRate, "validation"}, {metric::kEvalEpisodeLength, "episode length"},
      {metric::kEvalReturn, "return"},         {metric::kCriticLoss, "critic loss"},
      {metric::kActorLoss, "actor loss"},      {metric::kEpsilon, "epsilon"},
  };
  std::string line = "evaluation at step " + std::to_string(step) + ":";
  const char* separator = " ";
  for (const auto& [name, label] : kShown) {
    for (const MetricRow& row : metrics) {
      if (row.step != step || row.name != name) continue;
      char value[32];
      if (std::string_view(name).ends_with("_rate")) {
        std::snprintf(value, sizeof value, "%.1f %%", 100 * row.value);
      } else {
        std::snprintf(value, sizeof value, "%.4g", row.value);
      }
      line += separator + std::string(label) + " " + value;
      separator = ", ";
      break;
    }
  }
  return line;
}

namespace {

// A log line for each evaluation among `metrics` (EvaluationLine), except one whose success
// rate is stored already: the same points sent again (a resumed attempt redoing a step as it
// was, a worker's retried request) say nothing new.
void LogEvaluations(Db& db, int64_t job_id, const std::vector<MetricRow>& metrics) {
  Stmt stored(db, "SELECT value FROM metrics WHERE job_id = ? AND name = ? AND step = ?");
  for (const MetricRow& row : metrics) {
    if (row.name != learner::metric::kEvalSuccessRate) continue;
    stored.Reset();
    stored.Bind(1, job_id).Bind(2, row.name).Bind(3, row.step);
    if (stored.Step() && stored.Real(0) == row.value) continue;
    InsertEvent(db, job_id, "info", EvaluationLine(metrics, row.step));
  }
}

}  // namespace

bool ResultStore::WriteProgress(const Claim& c, int64_t steps_done, int64_t steps_total,
                                const std::vector<MetricRow>& metrics) {
  Conn db = Acquire();
  Transaction tx(*db);
  if (!FenceHolds(*db, c)) return false;
  Stmt p(*db, "UPDATE jobs SET steps_done = ?, steps_total = ?, updated_at = ? WHERE id = ?");
  p.Bind(1, steps_done).Bind(2, steps_total).Bind(3, NowSeconds()).Bind(4, c.job_id).Run();
  LogEvaluations(*db, c.job_id, metrics);
  Stmt m(*db, "INSERT OR REPLACE INTO metrics (job_id, name, step, value) VALUES (?, ?, ?, ?)");
  for (const MetricRow& row : metrics) {
    m.Reset();
    m.Bind(1, c.job_id).Bind(2, row.name).Bind(3, row.step).Bind(4, row.value).Run();
  }
  UpdateMetricBlocks(*db, c.job_id, metrics);
  tx.Commit();
  return true;
}

bool ResultStore::AddCheckpoint(const Claim& c, int64_t step, const std::string& kind,
                                const std::string& path, int64_t bytes, const std::string& sha256) {
  Conn db = Acquire();
  Transaction tx(*db);
  if (!FenceHolds(*db, c)) return false;
  Stmt s(*db,
         "INSERT INTO checkpoints (job_id, step, kind, path, bytes, sha256, created_at) "
         "VALUES (?, ?, ?, ?, ?, ?, ?)");
  s.Bind(1, c.job_id).Bind(2, step).Bind(3, kind).Bind(4, path).Bind(5, bytes).Bind(6, sha256);
  s.Bind(7, NowSeconds()).Run();
  InsertEvent(*db, c.job_id, "info",
              "checkpoint at step " + std::to_string(step) + " (" + kind + ")");
  tx.Commit();
  return true;
}

bool ResultStore::AddRecording(const Claim& c, const std::string& data) {
  Conn db = Acquire();
  Transaction tx(*db);
  if (!FenceHolds(*db, c)) return false;
  Stmt s(*db, "INSERT INTO recordings (job_id, data) VALUES (?, ?)");
  s.Bind(1, c.job_id).Bind(2, data).Run();
  tx.Commit();
  return true;
}

namespace {

constexpr const char* kCheckpointColumns =
    "SELECT id, job_id, step, bytes, kind, path, sha256, created_at FROM checkpoints ";

CheckpointRow ReadCheckpoint(Stmt& s) {
  return {s.Int(0), s.Int(1), s.Int(2), s.Int(3), s.Text(4), s.Text(5), s.Text(6), s.Real(7)};
}

}  // namespace

std::vector<CheckpointRow> ResultStore::Checkpoints(int64_t job_id, int64_t after_id, int limit) {
  Conn db = Acquire();
  Stmt s(*db, std::string(kCheckpointColumns) + "WHERE job_id = ? AND id > ? ORDER BY id LIMIT ?");
  s.Bind(1, job_id).Bind(2, after_id).Bind(3, limit);
  std::vector<CheckpointRow> out;
  while (s.Step()) out.push_back(ReadCheckpoint(s));
  return out;
}

std::optional<CheckpointRow> ResultStore::GetCheckpoint(int64_t checkpoint_id) {
  Conn db = Acquire();
  Stmt s(*db, std::string(kCheckpointColumns) + "WHERE id = ?");
  if (!s.Bind(1, checkpoint_id).Step()) return std::nullopt;
  return ReadCheckpoint(s);
}

std::optional<CheckpointRow> ResultStore::LatestCheckpoint(int64_t job_id, bool final_first) {
  Conn db = Acquire();
  Stmt s(*db, std::string(kCheckpointColumns) +
                  "WHERE job_id = ? ORDER BY CASE WHEN ? AND kind = 'final' THEN 0 ELSE 1 END, "
                  "id DESC LIMIT 1");
  if (!s.Bind(1, job_id).Bind(2, final_first ? 1 : 0).Step()) return std::nullopt;
  return ReadCheckpoint(s);
}

std::optional<std::pair<CheckpointRow, double>> ResultStore::CheckpointAtPeak(
    int64_t job_id, const std::string& metric) {
  Conn db = Acquire();
  Stmt s(*db,
         "SELECT c.id, c.job_id, c.step, c.bytes, c.kind, c.path, c.sha256, c.created_at, "
         "m.value FROM checkpoints c JOIN metrics m ON m.job_id = c.job_id AND "
         "m.name = ? AND m.step = c.step "
         "WHERE c.job_id = ? ORDER BY m.value DESC, c.step DESC, c.id DESC LIMIT 1");
  if (!s.Bind(1, metric).Bind(2, job_id).Step()) return std::nullopt;
  return std::make_pair(ReadCheckpoint(s), s.Real(8));
}

std::vector<std::string> ResultStore::PruneCheckpoints(int64_t job_id, size_t keep, int64_t spare) {
  Conn db = Acquire();
  Transaction tx(*db);
  Stmt s(
      *db,
      "DELETE FROM checkpoints WHERE job_id = ?1 AND kind = 'latest' AND id != ?3 AND id NOT IN "
      "(SELECT id FROM checkpoints WHERE job_id = ?1 AND kind = 'latest' ORDER BY id DESC "
      "LIMIT ?2) AND id NOT IN (SELECT coalesce(json_extract(spec, '$.checkpoint'), 0) FROM jobs "
      "WHERE kind IN (SELECT value FROM json_each(?4)) UNION SELECT "
      "coalesce(json_extract(spec, '$.prior.checkpoint'), 0) FROM jobs WHERE kind IN (SELECT "
      "value FROM json_each(?5))) RETURNING path");
  // The checkpoints jobs name as their inputs (KindInputs) are kept.
  static const std::string by_checkpoint = JobKindsJson(
                               [](const JobKind&k) { return k.inputs == KindInputs::kCheckpoint; }),
                           by_prior = JobKindsJson(
                               [](const JobKind&k) { return k.inputs == KindInputs::kPrior; });
  s.Bind(1, job_id).Bind(2, static_cast<int64_t>(keep)).Bind(3, spare).Bind(4, by_checkpoint);
  s.Bind(5, by_prior);
  std::vector<std::string> paths;
  while (s.Step()) paths.push_back(s.Text(0));
  tx.Commit();
  return paths;
}

std::vector<ResultStore::RecordingRow> ResultStore::Recordings(int64_t job_id, int64_t after_id,
                                                               int limit) {
  Conn db = Acquire();
  Stmt s(*db, "SELECT id, data FROM recordings WHERE job_id = ? AND id > ? ORDER BY id LIMIT ?");
  s.Bind(1, job_id).Bind(2, after_id).Bind(3, limit);
  std::vector<RecordingRow> out;
  while (s.Step()) out.push_back({s.Int(0), s.Text(1)});
  return out;
}

json CheckpointRowJson(const CheckpointRow& row) {
  return {{"id", row.id},     {"job_id", row.job_id}, {"step", row.step},
          {"kind", row.kind}, {"bytes", row.bytes},   {"sha256", row.sha256}};
}

std::string CheckpointLabel(const CheckpointRow& row) {
  return "checkpoint " + std::to_string(row.id) + " (job " + std::to_string(row.job_id) +
         ", step " + std::to_string(row.step) + ", " + row.kind + ")";
}

}  // namespace needlerl::server
