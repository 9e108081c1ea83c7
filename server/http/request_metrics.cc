#include "server/http/request_metrics.h"

#include <chrono>
#include <cstdio>
#include <memory>
#include <optional>
#include <utility>

namespace needlerl::server {

namespace {

using Clock = std::chrono::steady_clock;

// The bounds of RequestMetrics::kBucketLabels, as numbers.
constexpr std::array<double, RequestMetrics::kBucketLabels.size()> kBounds = {
    0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10};

// The methods an unrouted request is labelled with; any other is "other".
constexpr std::array<const char*, 8> kUnroutedMethods = {"GET",   "HEAD",   "POST",    "PUT",
                                                         "PATCH", "DELETE", "OPTIONS", "other"};

// The request the calling thread serves.
struct ThreadRequest {
  std::optional<Clock::time_point> begun;
  std::optional<size_t> route;
  bool stream = false;
  uint64_t stream_bytes = 0;
};
thread_local ThreadRequest tls_request;

}  // namespace

RequestMetrics::RequestMetrics(std::vector<RouteLabel> routes)
    : routes_(std::move(routes)),
      slots_(routes_.size() * 2 + kUnroutedMethods.size()),
      series_(new std::atomic<Series*>[slots_ * kCodes]) {
  for (size_t i = 0; i < slots_ * kCodes; ++i) series_[i].store(nullptr, std::memory_order_relaxed);
}

RequestMetrics::~RequestMetrics() {
  for (size_t i = 0; i < slots_ * kCodes; ++i) delete series_[i].load(std::memory_order_acquire);
}

RequestMetrics::Series& RequestMetrics::At(size_t slot, int status) {
  std::atomic<Series*>& cell = series_[slot * kCodes + static_cast<size_t>(status - kFirstCode)];
  Series* series = cell.load(std::memory_order_acquire);
  if (series) return *series;
  auto made = std::make_unique<Series>();
  // Another thread may have made it first: then its series is the one.
  if (cell.compare_exchange_strong(series, made.get(), std::memory_order_acq_rel)) {
    return *made.release();
  }
  return *series;
}

void RequestMetrics::Begin() { tls_request = {Clock::now(), std::nullopt, false, 0}; }

void RequestMetrics::NoteRoute(size_t route_index) { tls_request.route = route_index; }

void RequestMetrics::NoteStream() {
  tls_request.stream = true;
  streams_.fetch_add(1, std::memory_order_relaxed);
}

void RequestMetrics::NoteStreamBytes(size_t bytes) { tls_request.stream_bytes += bytes; }

RequestMetrics::Noted RequestMetrics::Current() {
  Noted noted{tls_request.route, std::nullopt, tls_request.stream, tls_request.stream_bytes};
  if (tls_request.begun) {
    noted.seconds = std::chrono::duration<double>(Clock::now() - *tls_request.begun).count();
  }
  return noted;
}

size_t RequestMetrics::Slot(const std::string& method) const {
  const std::optional<size_t> route = tls_request.route;
  if (route && *route < routes_.size() && !routes_[*route].route.empty()) {
    return *route * 2 + (method == "HEAD" && routes_[*route].method != "HEAD" ? 1 : 0);
  }
  size_t m = 0;
  while (m + 1 < kUnroutedMethods.size() && method != kUnroutedMethods[m]) ++m;
  return routes_.size() * 2 + m;
}

void RequestMetrics::Record(const std::string& method, int status) {
  if (status < kFirstCode || status >= kFirstCode + kCodes) {
    tls_request = {};
    return;
  }
  Series& series = At(Slot(method), status);
  series.responses.fetch_add(1, std::memory_order_relaxed);
  if (tls_request.begun && !tls_request.stream) {
    // A head httplib could not parse never began: it has a status but no duration.
    const double seconds = std::chrono::duration<double>(Clock::now() - *tls_request.begun).count();
    size_t bucket = 0;
    while (bucket < kBounds.size() && seconds > kBounds[bucket]) ++bucket;
    series.buckets[bucket].fetch_add(1, std::memory_order_relaxed);
    series.sum_ns.fetch_add(static_cast<uint64_t>(seconds * 1e9), std::memory_order_relaxed);
  }
  tls_request = {};
}

std::string RequestMetrics::SlotLabels(size_t slot) const {
  if (slot < routes_.size() * 2) {
    const RouteLabel& r = routes_[slot / 2];
    return "route=\"" + r.route + "\",method=\"" + (slot % 2 ? "HEAD" : r.method) + "\"";
  }
  return std::string("route=\"(unrouted)\",method=\"") +
         kUnroutedMethods[slot - routes_.size() * 2] + "\"";
}

void RequestMetrics::WriteDurations(std::ostream& out) const {
  out << "# HELP needlerl_http_request_duration_seconds Time from a request's parsed head to its "
         "written response, by route template, method and status (event streams excluded).\n"
      << "# TYPE needlerl_http_request_duration_seconds histogram\n";
  for (size_t slot = 0; slot < slots_; ++slot) {
    for (int code = 0; code < kCodes; ++code) {
      const Series* h = series_[slot * kCodes + code].load(std::memory_order_acquire);
      if (!h) continue;
      std::array<uint64_t, kBuckets> counts;
      uint64_t total = 0;
      for (size_t b = 0; b < kBuckets; ++b) {
        counts[b] = h->buckets[b].load(std::memory_order_relaxed);
        total += counts[b];
      }
      if (total == 0) continue;  // streams only, or heads never parsed
      const std::string labels =
          SlotLabels(slot) + ",code=\"" + std::to_string(kFirstCode + code) + "\"";
      uint64_t cumulative = 0;
      for (size_t b = 0; b < kBuckets; ++b) {
        cumulative += counts[b];
        out << "needlerl_http_request_duration_seconds_bucket{" << labels << ",le=\""
            << (b < kBucketLabels.size() ? kBucketLabels[b] : "+Inf") << "\"} " << cumulative
            << "\n";
      }
      char sum[32];
      std::snprintf(sum, sizeof sum, "%.6f", h->sum_ns.load(std::memory_order_relaxed) * 1e-9);
      out << "needlerl_http_request_duration_seconds_sum{" << labels << "} " << sum << "\n"
          << "needlerl_http_request_duration_seconds_count{" << labels << "} " << total << "\n";
    }
  }
}

void RequestMetrics::Write(std::ostream& out) const {
  WriteDurations(out);
  out << "# HELP needlerl_http_responses_total HTTP responses since start, by route template, "
         "method and the status sent (event streams included).\n"
      << "# TYPE needlerl_http_responses_total counter\n";
  for (size_t slot = 0; slot < slots_; ++slot) {
    for (int code = 0; code < kCodes; ++code) {
      const Series* h = series_[slot * kCodes + code].load(std::memory_order_acquire);
      if (!h) continue;
      out << "needlerl_http_responses_total{" << SlotLabels(slot) << ",code=\"" << kFirstCode + code
          << "\"} " << h->responses.load(std::memory_order_relaxed) << "\n";
    }
  }
  out << "# HELP needlerl_http_streams_total Event streams opened since start.\n"
      << "# TYPE needlerl_http_streams_total counter\n"
      << "needlerl_http_streams_total " << streams_.load(std::memory_order_relaxed) << "\n";
}

}  // namespace needlerl::server
