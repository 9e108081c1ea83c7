// The standard Prometheus process metrics, read from /proc/self (Linux).
//
// Thread safety: ReadProcessStats and WriteProcessMetrics may be called from any thread.
#ifndef NEEDLERL_SERVER_PROCESS_METRICS_H_
#define NEEDLERL_SERVER_PROCESS_METRICS_H_

#include <cstdint>
#include <optional>
#include <ostream>

namespace needlerl::server {

struct ProcessStats {
  double cpu_seconds = 0;          // user + system time of every thread
  double start_time_s = 0;         // Unix time the process started
  int64_t resident_bytes = 0;      // resident set size
  int64_t virtual_bytes = 0;       // virtual memory size
  int64_t open_fds = 0;            // entries of /proc/self/fd
  std::optional<int64_t> max_fds;  // the soft RLIMIT_NOFILE; nothing when unlimited
};

// This process's stats; nothing when /proc/self/stat cannot be read or parsed.
std::optional<ProcessStats> ReadProcessStats();

// process_cpu_seconds_total, process_start_time_seconds, process_resident_memory_bytes,
// process_virtual_memory_bytes, process_open_fds and process_max_fds, with HELP and TYPE lines
// (nothing when the stats cannot be read).
void WriteProcessMetrics(std::ostream& out);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_PROCESS_METRICS_H_
