// What the job queue has done since this process started, for /metrics: the jobs it ended, by
// kind and final state, and the wall times (first start to end) of those that ran. Counted in
// the process as each transition commits (job_queue.h), never read back from rows, so deleting
// a job or restarting the daemon never lowers a count: a restart starts every series at 0, which
// Prometheus reads as a counter reset.
//
// Thread safety: every member may be called from any thread at once (relaxed atomics; a scrape
// may see a job's bucket before its sum).
#ifndef NEEDLERL_SERVER_QUEUE_METRICS_H_
#define NEEDLERL_SERVER_QUEUE_METRICS_H_

#include <array>
#include <atomic>
#include <cstdint>
#include <optional>
#include <ostream>
#include <string>

#include "server/store/job_vocab.h"

namespace needlerl::server {

class QueueMetrics {
 public:
  // The bounds of needlerl_job_duration_seconds, in seconds (then +Inf): from a smoke test to a
  // three-day study.
  static constexpr std::array<double, 13> kBounds = {1,    10,   30,    60,    300,   600,   1800,
                                                     3600, 7200, 14400, 28800, 86400, 259200};

  // One job that reached a final state: its kind, that state, and its wall time when it ran.
  struct Ended {
    std::string kind, state;
    std::optional<double> seconds;
    int64_t job_id = 0;
  };
  // Counts `job`; a kind or state outside job_vocab.h's tables is not counted.
  void Add(const Ended& job);

  // The exposition of needlerl_jobs_finished_total and needlerl_job_duration_seconds, with HELP
  // and TYPE lines; every kind (and state) has its series from the start, at 0.
  void Write(std::ostream& out) const;

 private:
  static constexpr size_t kKinds = kJobKindNames.size(), kFinal = job_state::kFinal.size();
  std::array<std::atomic<uint64_t>, kKinds * kFinal> finished_{};
  // Per kind its buckets (not cumulative; the last is +Inf), then the sum in milliseconds.
  std::array<std::array<std::atomic<uint64_t>, kBounds.size() + 1>, kKinds> buckets_{};
  std::array<std::atomic<uint64_t>, kKinds> sum_ms_{};
};

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_QUEUE_METRICS_H_
