// GET /metrics: the Prometheus text exposition (version 0.0.4) of the daemon (see http_api.h):
// jobs by state, job wall times by kind, the executor's workers, HTTP requests by route template
// and method (request_metrics.h), and the standard process metrics (process_metrics.h).
#include <httplib.h>

#include <array>
#include <cstdio>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "server/executor.h"
#include "server/http_api.h"
#include "server/job_vocab.h"
#include "server/process_metrics.h"

namespace needlerl::server {

namespace {

// Bounds of needlerl_job_duration_seconds, in seconds: from a smoke test to a three-day study.
constexpr std::array<double, 13> kJobBounds = {1,    10,   30,    60,    300,   600,   1800,
                                               3600, 7200, 14400, 28800, 86400, 259200};

void WriteJobsByState(Store& store, std::ostream& out) {
  std::map<std::string, int64_t> by_state;
  for (std::string_view s : job_state::kAll) by_state[std::string(s)] = 0;
  for (auto [state, n] : store.CountByState()) by_state[state] = n;
  out << "# HELP needlerl_jobs Jobs by state (as stored: an ablation waits for its children).\n"
      << "# TYPE needlerl_jobs gauge\n";
  for (auto [state, n] : by_state) out << "needlerl_jobs{state=\"" << state << "\"} " << n << "\n";
}

// A histogram of every finished job's wall time (first start to end) that the database holds.
void WriteJobDurations(Store& store, std::ostream& out) {
  struct Series {
    std::array<int64_t, kJobBounds.size() + 1> buckets{};  // not cumulative; the last is +Inf
    double sum = 0;
    int64_t count = 0;
  };
  std::map<std::string, Series> by_kind;
  for (std::string_view kind : job_kind::kAll) by_kind[std::string(kind)];
  for (const auto& [kind, seconds] : store.JobWallTimes()) {
    Series& s = by_kind[kind];
    size_t b = 0;
    while (b < kJobBounds.size() && seconds > kJobBounds[b]) ++b;
    ++s.buckets[b];
    s.sum += seconds;
    ++s.count;
  }
  out << "# HELP needlerl_job_duration_seconds Wall time of finished jobs (first start to end) "
         "by kind, over the jobs the database holds.\n"
      << "# TYPE needlerl_job_duration_seconds histogram\n";
  for (const auto& [kind, s] : by_kind) {
    const std::string labels = "kind=\"" + kind + "\"";
    int64_t cumulative = 0;
    for (size_t b = 0; b < s.buckets.size(); ++b) {
      cumulative += s.buckets[b];
      char le[32];
      if (b < kJobBounds.size()) {
        std::snprintf(le, sizeof le, "%g", kJobBounds[b]);
      } else {
        std::snprintf(le, sizeof le, "+Inf");
      }
      out << "needlerl_job_duration_seconds_bucket{" << labels << ",le=\"" << le << "\"} "
          << cumulative << "\n";
    }
    char sum[32];
    std::snprintf(sum, sizeof sum, "%.3f", s.sum);
    out << "needlerl_job_duration_seconds_sum{" << labels << "} " << sum << "\n"
        << "needlerl_job_duration_seconds_count{" << labels << "} " << s.count << "\n";
  }
}

void WriteExecutor(const Executor* executor, std::ostream& out) {
  const std::string labels =
      "{executor=\"" + (executor ? executor->name() : std::string("none")) + "\"} ";
  out << "# HELP needlerl_workers Workers that exist now: worker threads (local) or this "
         "daemon's batch jobs in Slurm, pending or running (slurm).\n"
      << "# TYPE needlerl_workers gauge\n"
      << "needlerl_workers" << labels << (executor ? executor->workers() : 0) << "\n"
      << "# HELP needlerl_workers_busy Workers running a job.\n"
      << "# TYPE needlerl_workers_busy gauge\n"
      << "needlerl_workers_busy" << labels << (executor ? executor->busy() : 0) << "\n"
      << "# HELP needlerl_executor_max_jobs Jobs the executor runs at once, at most.\n"
      << "# TYPE needlerl_executor_max_jobs gauge\n"
      << "needlerl_executor_max_jobs" << labels << (executor ? executor->size() : 0) << "\n";
}

}  // namespace

void Api::Prometheus(const httplib::Request&, httplib::Response& res) {
  std::ostringstream out;
  WriteJobsByState(store_, out);
  WriteJobDurations(store_, out);
  WriteExecutor(workers_, out);
  out << "# HELP needlerl_jobs_submitted_total Jobs submitted since start.\n"
      << "# TYPE needlerl_jobs_submitted_total counter\n"
      << "needlerl_jobs_submitted_total " << jobs_submitted_.load() << "\n";
  const bool degraded = store_.health().degraded().has_value();
  out << "# HELP needlerl_store_degraded 1 while the data directory cannot take writes (disk "
         "full or read-only): jobs wait, submissions are refused.\n"
      << "# TYPE needlerl_store_degraded gauge\n"
      << "needlerl_store_degraded " << (degraded ? 1 : 0) << "\n"
      << "# HELP needlerl_store_waiting_attempts Job attempts waiting for storage to take writes.\n"
      << "# TYPE needlerl_store_waiting_attempts gauge\n"
      << "needlerl_store_waiting_attempts " << store_.health().waiting() << "\n";
  requests_->Write(out);
  {
    std::lock_guard<std::mutex> lock(streams_mu_);
    out << "# HELP needlerl_http_streams_open Event streams open now.\n"
        << "# TYPE needlerl_http_streams_open gauge\n"
        << "needlerl_http_streams_open " << streams_open_ << "\n";
  }
  WriteProcessMetrics(out);
  out << "# HELP needlerl_build_info Build version.\n# TYPE needlerl_build_info gauge\n"
      << "needlerl_build_info{version=\"" << kServerVersion << "\"} 1\n";
  res.status = 200;
  res.set_content(out.str(), "text/plain; version=0.0.4; charset=utf-8");
}

}  // namespace needlerl::server
