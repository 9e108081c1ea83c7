#include "server/store/queue_metrics.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace needlerl::server {

namespace {

template <size_t N>
std::optional<size_t> IndexIn(const std::array<std::string_view, N>& table, std::string_view name) {
  for (size_t i = 0; i < N; ++i) {
    if (table[i] == name) return i;
  }
  return std::nullopt;
}

}  // namespace

void QueueMetrics::Add(const Ended& job) {
  const std::optional<size_t> kind = IndexIn(kJobKindNames, job.kind);
  const std::optional<size_t> state = IndexIn(job_state::kFinal, job.state);
  if (!kind || !state) return;
  finished_[*kind * kFinal + *state].fetch_add(1, std::memory_order_relaxed);
  if (!job.seconds) return;
  const double seconds = std::max(0.0, *job.seconds);
  size_t b = 0;
  while (b < kBounds.size() && seconds > kBounds[b]) ++b;
  buckets_[*kind][b].fetch_add(1, std::memory_order_relaxed);
  sum_ms_[*kind].fetch_add(static_cast<uint64_t>(std::llround(seconds * 1000)),
                           std::memory_order_relaxed);
}

void QueueMetrics::Write(std::ostream& out) const {
  out << "# HELP needlerl_jobs_finished_total Jobs that reached a final state since start, by "
         "kind and state.\n"
      << "# TYPE needlerl_jobs_finished_total counter\n";
  for (size_t k = 0; k < kKinds; ++k) {
    for (size_t s = 0; s < kFinal; ++s) {
      out << "needlerl_jobs_finished_total{kind=\"" << kJobKindNames[k] << "\",state=\""
          << job_state::kFinal[s] << "\"} "
          << finished_[k * kFinal + s].load(std::memory_order_relaxed) << "\n";
    }
  }
  out << "# HELP needlerl_job_duration_seconds Wall time (first start to end) of the jobs that "
         "ran and reached a final state since start, by kind.\n"
      << "# TYPE needlerl_job_duration_seconds histogram\n";
  for (size_t k = 0; k < kKinds; ++k) {
    const std::string labels = "kind=\"" + std::string(kJobKindNames[k]) + "\"";
    uint64_t cumulative = 0;
    for (size_t b = 0; b <= kBounds.size(); ++b) {
      cumulative += buckets_[k][b].load(std::memory_order_relaxed);
      char le[32];
      if (b < kBounds.size()) {
        std::snprintf(le, sizeof le, "%g", kBounds[b]);
      } else {
        std::snprintf(le, sizeof le, "+Inf");
      }
      out << "needlerl_job_duration_seconds_bucket{" << labels << ",le=\"" << le << "\"} "
          << cumulative << "\n";
    }
    char sum[32];
    std::snprintf(sum, sizeof sum, "%.3f", sum_ms_[k].load(std::memory_order_relaxed) * 1e-3);
    out << "needlerl_job_duration_seconds_sum{" << labels << "} " << sum << "\n"
        << "needlerl_job_duration_seconds_count{" << labels << "} " << cumulative << "\n";
  }
}

}  // namespace needlerl::server
