// The HTTP side of /metrics: responses and a duration histogram per route template, method and
// the status actually sent (labels route, method, code), and the event streams opened.
//
// A request is recorded once, after its response has been written (httplib's logger): Begin()
// when its head has been parsed (pre-routing), NoteRoute() when a route's handler runs,
// NoteStream() when the response becomes a long-lived stream, then Record(). The three notes act
// on the calling thread's request (httplib serves a request, its handler and its response on one
// thread). A stream is counted in needlerl_http_streams_total when it opens and by its status
// when it ends, but not in the histogram (its duration is the client's choice). A request no
// route served (refused before routing, a path or method without a route) is labelled
// route="(unrouted)"; a head httplib could not parse is counted in responses but has no duration.
//
// The hot path is a few relaxed atomic increments; no lock. A series (route, method, code) is
// allocated by the first response it counts and lives as long as this object.
//
// Thread safety: every member may be called from any thread at once. A scrape (Write) reads
// each counter once, so it may see a request's bucket and not yet its sum; _count is the sum of
// the buckets, so it always equals the +Inf bucket.
#ifndef NEEDLERL_SERVER_REQUEST_METRICS_H_
#define NEEDLERL_SERVER_REQUEST_METRICS_H_

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

namespace needlerl::server {

class RequestMetrics {
 public:
  // One route of the router, in its order: its template ("/api/v1/jobs/{id}") and method.
  // An empty template marks a route that only refuses (it counts as unrouted).
  struct RouteLabel {
    std::string route;
    std::string method;
  };
  // The upper bounds of the duration buckets, in seconds (then +Inf).
  static constexpr std::array<const char*, 13> kBucketLabels = {
      "0.001", "0.0025", "0.005", "0.01", "0.025", "0.05", "0.1",
      "0.25",  "0.5",    "1",     "2.5",  "5",     "10"};

  explicit RequestMetrics(std::vector<RouteLabel> routes);
  ~RequestMetrics();
  RequestMetrics(const RequestMetrics&) = delete;
  RequestMetrics& operator=(const RequestMetrics&) = delete;

  // For the request on the calling thread (see the file comment).
  static void Begin();
  static void NoteRoute(size_t route_index);
  // Counts a stream at once (opened), and leaves it out of the histogram when it ends.
  void NoteStream();
  // Adds to the bytes the calling thread's stream has written (for the access line).
  static void NoteStreamBytes(size_t bytes);
  // The calling thread's request as noted so far, for the access line (read before Record).
  struct Noted {
    std::optional<size_t> route;    // the route that served it, if one did
    std::optional<double> seconds;  // since Begin(); nothing for a head never parsed
    bool stream = false;
    uint64_t stream_bytes = 0;
  };
  static Noted Current();
  // Records the calling thread's request, answered `status` to `method`, and forgets it. A
  // status outside 100-599 (none was sent) is not counted.
  void Record(const std::string& method, int status);

  // The exposition of needlerl_http_request_duration_seconds, needlerl_http_responses_total
  // and needlerl_http_streams_total, with HELP and TYPE lines.
  void Write(std::ostream& out) const;

 private:
  static constexpr size_t kBuckets = kBucketLabels.size() + 1;  // the last is +Inf
  static constexpr int kFirstCode = 100, kCodes = 500;          // statuses 100-599
  // One (route, method, code): its responses, and the durations of those that were not streams.
  struct Series {
    std::atomic<uint64_t> responses{0};
    std::array<std::atomic<uint64_t>, kBuckets> buckets{};  // not cumulative
    std::atomic<uint64_t> sum_ns{0};
  };
  // Slots: per route its own method and HEAD (a GET route serves HEAD), then one unrouted slot
  // per method of kUnroutedMethods; each has a series per code.
  size_t Slot(const std::string& method) const;
  std::string SlotLabels(size_t slot) const;
  // The series of (slot, status), made on first use.
  Series& At(size_t slot, int status);
  void WriteDurations(std::ostream& out) const;

  std::vector<RouteLabel> routes_;
  size_t slots_;
  std::unique_ptr<std::atomic<Series*>[]> series_;  // slots_ × kCodes, null until used
  std::atomic<uint64_t> streams_{0};
};

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_REQUEST_METRICS_H_
