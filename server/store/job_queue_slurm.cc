// The job queue's record of the Slurm jobs that ran each attempt (job_queue.h).
#include <string>
#include <vector>

#include "server/store/job_queue.h"

namespace needlerl::server {

void JobQueue::RecordSlurmRun(const SlurmRun& run) {
  Conn db = Acquire();
  Transaction tx(*db);
  Stmt s(*db,
         "INSERT INTO slurm_runs (job_id, slurm_id, attempt, state, exit_code, node, elapsed_s, "
         "max_rss_bytes, updated_at) SELECT ?1, ?2, ?3, ?4, ?5, nullif(?6, ''), ?7, ?8, ?9 "
         "WHERE EXISTS (SELECT 1 FROM jobs WHERE id = ?1) "
         "ON CONFLICT (job_id, slurm_id) DO UPDATE SET state = excluded.state, "
         "exit_code = coalesce(excluded.exit_code, exit_code), "
         "node = coalesce(excluded.node, node), "
         "elapsed_s = coalesce(excluded.elapsed_s, elapsed_s), "
         "max_rss_bytes = coalesce(excluded.max_rss_bytes, max_rss_bytes), "
         "updated_at = excluded.updated_at");
  s.Bind(1, run.job_id).Bind(2, run.slurm_id).Bind(3, run.attempt).Bind(4, run.state);
  s.Bind(5, run.exit_code).Bind(6, run.node).Bind(7, run.elapsed_s).Bind(8, run.max_rss_bytes);
  s.Bind(9, NowSeconds()).Run();
  tx.Commit();
}

std::vector<JobQueue::SlurmRun> JobQueue::SlurmRuns(int64_t job_id) {
  Conn db = Acquire();
  Stmt s(*db,
         "SELECT slurm_id, attempt, state, exit_code, coalesce(node, ''), elapsed_s, "
         "max_rss_bytes FROM slurm_runs WHERE job_id = ? ORDER BY rowid");
  s.Bind(1, job_id);
  std::vector<SlurmRun> runs;
  while (s.Step()) {
    SlurmRun r{job_id, s.Text(0), static_cast<int>(s.Int(1)), s.Text(2)};
    if (!s.IsNull(3)) r.exit_code = static_cast<int>(s.Int(3));
    r.node = s.Text(4);
    if (!s.IsNull(5)) r.elapsed_s = s.Real(5);
    if (!s.IsNull(6)) r.max_rss_bytes = s.Int(6);
    runs.push_back(std::move(r));
  }
  return runs;
}

nlohmann::json SlurmRunsJson(const std::vector<JobQueue::SlurmRun>& runs) {
  auto opt = [](const auto& v) { return v ? nlohmann::json(*v) : nlohmann::json(); };
  nlohmann::json out = nlohmann::json::array();
  for (const JobQueue::SlurmRun& r : runs) {
    out.push_back({{"job_id", r.slurm_id},
                   {"attempt", r.attempt},
                   {"node", r.node.empty() ? nlohmann::json() : nlohmann::json(r.node)},
                   {"state", r.state},
                   {"exit_code", opt(r.exit_code)},
                   {"elapsed_s", opt(r.elapsed_s)},
                   {"max_rss_bytes", opt(r.max_rss_bytes)}});
  }
  return out;
}

}  // namespace needlerl::server
