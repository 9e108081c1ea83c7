// GET /metrics: the Prometheus text exposition (version 0.0.4) of the daemon (see http_api.h):
// jobs by state (a gauge read from the database), jobs ended and their wall times by kind (counted
// in the process: queue_metrics.h), the executor's workers, HTTP requests by route template,
// method and status (request_metrics.h), and the standard process metrics (process_metrics.h).
#include <httplib.h>

#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "server/api/http_api.h"
#include "server/api/process_metrics.h"
#include "server/exec/executor.h"
#include "server/store/job_vocab.h"

namespace needlerl::server {

namespace {

void WriteJobsByState(Store& store, std::ostream& out) {
  std::map<std::string, int64_t> by_state;
  for (std::string_view s : job_state::kAll) by_state[std::string(s)] = 0;
  for (auto [state, n] : store.queue().CountByState()) by_state[state] = n;
  out << "# HELP needlerl_jobs Jobs by state (as stored: an ablation waits for its children).\n"
      << "# TYPE needlerl_jobs gauge\n";
  for (auto [state, n] : by_state) out << "needlerl_jobs{state=\"" << state << "\"} " << n << "\n";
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
  store_.queue().queue_metrics().Write(out);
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
