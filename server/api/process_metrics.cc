#include "server/api/process_metrics.h"

#include <sys/resource.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace needlerl::server {

namespace {

// The system's boot time (Unix seconds), the btime line of /proc/stat.
std::optional<double> BootTime() {
  std::ifstream in("/proc/stat");
  std::string key;
  double value = 0;
  while (in >> key) {
    if (key == "btime" && in >> value) return value;
    in.ignore(1 << 20, '\n');
  }
  return std::nullopt;
}

}  // namespace

std::optional<ProcessStats> ReadProcessStats() {
  // /proc/self/stat: "pid (comm) state ..." where comm may hold spaces and parentheses, so the
  // fields are counted from the last ')': state is field 3, utime 14, stime 15, starttime 22.
  std::ifstream stat_file("/proc/self/stat");
  std::string stat((std::istreambuf_iterator<char>(stat_file)), std::istreambuf_iterator<char>());
  const size_t close = stat.rfind(')');
  const std::optional<double> boot = BootTime();
  if (close == std::string::npos || !boot) return std::nullopt;
  std::istringstream fields(stat.substr(close + 1));
  std::string field;
  double utime = 0, stime = 0, starttime = 0;
  for (int n = 3; n <= 22 && fields >> field; ++n) {
    if (n == 14) utime = std::stod(field);
    if (n == 15) stime = std::stod(field);
    if (n == 22) starttime = std::stod(field);
  }
  if (!fields) return std::nullopt;
  const double ticks = static_cast<double>(::sysconf(_SC_CLK_TCK));
  const int64_t page = ::sysconf(_SC_PAGESIZE);
  ProcessStats out;
  out.cpu_seconds = (utime + stime) / ticks;
  out.start_time_s = *boot + starttime / ticks;
  // /proc/self/statm: size and resident, in pages.
  int64_t size_pages = 0, resident_pages = 0;
  std::ifstream("/proc/self/statm") >> size_pages >> resident_pages;
  out.virtual_bytes = size_pages * page;
  out.resident_bytes = resident_pages * page;
  std::error_code ec;
  for (auto it = std::filesystem::directory_iterator("/proc/self/fd", ec);
       !ec && it != std::filesystem::directory_iterator(); it.increment(ec)) {
    ++out.open_fds;
  }
  if (out.open_fds > 0) --out.open_fds;  // the iterator's own descriptor
  rlimit limit{};
  if (::getrlimit(RLIMIT_NOFILE, &limit) == 0 && limit.rlim_cur != RLIM_INFINITY) {
    out.max_fds = static_cast<int64_t>(limit.rlim_cur);
  }
  return out;
}

void WriteProcessMetrics(std::ostream& out) {
  const std::optional<ProcessStats> s = ReadProcessStats();
  if (!s) return;
  char cpu[32], start[32];
  std::snprintf(cpu, sizeof cpu, "%.2f", s->cpu_seconds);
  std::snprintf(start, sizeof start, "%.2f", s->start_time_s);
  out << "# HELP process_cpu_seconds_total Total user and system CPU time spent in seconds.\n"
      << "# TYPE process_cpu_seconds_total counter\nprocess_cpu_seconds_total " << cpu << "\n"
      << "# HELP process_start_time_seconds Start time of the process since unix epoch in "
         "seconds.\n"
      << "# TYPE process_start_time_seconds gauge\nprocess_start_time_seconds " << start << "\n"
      << "# HELP process_resident_memory_bytes Resident memory size in bytes.\n"
      << "# TYPE process_resident_memory_bytes gauge\nprocess_resident_memory_bytes "
      << s->resident_bytes << "\n"
      << "# HELP process_virtual_memory_bytes Virtual memory size in bytes.\n"
      << "# TYPE process_virtual_memory_bytes gauge\nprocess_virtual_memory_bytes "
      << s->virtual_bytes << "\n"
      << "# HELP process_open_fds Number of open file descriptors.\n"
      << "# TYPE process_open_fds gauge\nprocess_open_fds " << s->open_fds << "\n";
  if (s->max_fds) {
    out << "# HELP process_max_fds Maximum number of open file descriptors.\n"
        << "# TYPE process_max_fds gauge\nprocess_max_fds " << *s->max_fds << "\n";
  }
}

}  // namespace needlerl::server
