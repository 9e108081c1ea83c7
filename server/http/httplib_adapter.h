// The adapter to cpp-httplib (Debian's 0.11.4): every use of the library's internals, and every
// workaround of what it lacks, is in this file pair, so that an upgrade of cpp-httplib is a
// change here (and its tests) alone. Elsewhere the daemon uses only httplib's public API
// (Request, Response, Server's handlers and options, Client in tests).
//
// What cpp-httplib lacks, each with what replaces it here and the tests that pin the behaviour:
//   - Deadlines per connection. httplib bounds each read alone (5 s), so a client sending a
//     header line every 2 s, or a few dozen idle sockets, hold its threads. The override of
//     process_and_close_socket (GuardedServer) reads through DeadlineStream: the request line
//     and headers within header_timeout of their first byte, the body within body_timeout plus
//     its declared length at min_body_rate, idle keep-alive connections closed after
//     keep_alive_idle, and a refused request whose body was not read answered, then drained for
//     up to linger_time; keep_alive_max requests on one connection (httplib's default is 5).
//     Pinned by HardeningTest.D3SlowHeadersAreCutOff, HardeningTest.D8BadFramingIsAnsweredAtOnce
//     and ConnectionTest.AKeptAliveConnectionIsReusedAndHasNagleOff (9 requests on one
//     connection); the idle bound by no test, since httplib's own 5 s would pass it too and only
//     a clock tells them apart.
//   - Threads that grow with demand and streams that do not count. httplib's TaskQueue is a
//     fixed pool; ElasticPool (its new_task_queue) starts threads as connections arrive, up to
//     max_threads, and a handler that turns its response into a long-lived stream calls
//     BeginStream(), after which its thread no longer counts. Pinned by
//     StreamCapTest.D3HealthStaysFastWithThousandStreamsAndIdleSockets.
//   - One send per response. httplib writes a response's head and body in two writes and leaves
//     Nagle's algorithm on (set_tcp_nodelay acts on the listening socket only), so on a
//     kept-alive connection each body waited ~40 ms for the client's delayed ACK of the head.
//     Every accepted socket gets TCP_NODELAY and DeadlineStream holds the head until the body's
//     first write. Pinned by ConnectionTest.AKeptAliveConnectionIsReusedAndHasNagleOff and
//     ConnectionTest.KeptAliveRequestsAreNotSlowerThanFreshOnes.
//   - A port of our own. httplib sets SO_REUSEPORT, so a second daemon could bind a port in
//     use; GuardedServer's socket options set SO_REUSEADDR alone. Pinned by
//     HardeningTest.D9APortInUseCannotBeBoundAgain.
//   - A listen backlog. httplib's is 5 (a burst of connections had SYNs dropped and waited a
//     second each); listen_after_bind widens it to SOMAXCONN. No test pins it: a dropped SYN
//     shows only as time.
//   - Ranges as RFC 9110 has them. httplib answers a Range it cannot parse with 416 before any
//     handler runs (the RFC says to ignore it), sends several ranges as multipart, writes a
//     Content-Range past the end ("bytes 0-99/10") and cuts error bodies. DeadlineStream renames
//     the field to kRangeField in the request's head, so httplib never sees one, and a route that
//     serves ranges reads kRangeField and answers 206 or 416 itself (http_semantics.h); on
//     another server DropParsedRanges forgets what httplib parsed
//     (PlainServerRangeTest.AnErrorBodyIsNotCutToTheRange). Pinned by
//     HttpSemanticsTest.ACheckpointRangeIs206WithExactlyThoseBytes,
//     HttpSemanticsTest.AnUnsatisfiableRangeIs416WithTheSize and
//     HttpSemanticsTest.SeveralOrMalformedRangesAreIgnored.
//   - A mutable request before routing. The pre-routing handler gets a const Request that
//     httplib owns and reads the body by afterwards; SetEmptyBodyLength gives a POST without
//     Content-Length (what `curl -X POST` sends) an empty body instead of a stall waiting for
//     one. Pinned by HardeningTest.D8BadFramingIsAnsweredAtOnce.
//   - Which methods a path has. httplib dispatches per method to the first route whose pattern
//     matches, and cannot say which methods would match a path; MethodDispatch answers that the
//     same way, for a 405's Allow. Pinned by
//     HttpSemanticsTest.AWrongMethodOnAKnownPathIs405WithAllow.
//   - Percent-encoding. httplib encodes a query parameter only in an internal
//     (detail::encode_query_param); EncodeQueryParam is the one call of it, for the next page's
//     Link (http_pages.cc). Pinned by PaginationTest.JobsPagesNewestFirstKeepTheFilters (the
//     filters ride along; no value there needs escaping).
//
// Thread safety: the static controls act on the calling thread's connection and are meant for
// handlers running on this server; MethodDispatch is immutable after construction; everything
// else is cpp-httplib's (configure, then listen).
#ifndef NEEDLERL_SERVER_HTTP_HTTPLIB_ADAPTER_H_
#define NEEDLERL_SERVER_HTTP_HTTPLIB_ADAPTER_H_

#include <httplib.h>

#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <map>
#include <mutex>
#include <regex>
#include <string>
#include <thread>
#include <utility>
#include <vector>

namespace needlerl::server {

// The name under which a GuardedServer hands a request's Range field to handlers.
inline constexpr const char* kRangeField = "X-Needlerl-Range";

struct ConnectionOptions {
  std::chrono::milliseconds header_timeout{10000};  // request line and headers, in total
  std::chrono::milliseconds body_timeout{30000};    // a body, in total, plus its length at...
  size_t min_body_rate = 1 << 20;                   // ...this many bytes per second
  std::chrono::milliseconds keep_alive_idle{5000};  // between requests on one connection
  std::chrono::milliseconds write_timeout{10000};   // one write to a client that does not read
  int keep_alive_max = 1000;                        // requests on one connection
  std::chrono::milliseconds linger_time{2000};      // see CloseAfterResponse
  size_t min_threads = 4;                           // threads kept when idle
  size_t max_threads = 1024;                        // connections served at once (not streams)
};

// A task queue whose threads grow with demand: httplib's TaskQueue has a fixed number of threads
// (see the file comment).
class ElasticPool : public httplib::TaskQueue {
 public:
  ElasticPool(size_t min_threads, size_t max_threads);
  ~ElasticPool() override;
  // Override: a new thread when none is idle and fewer than max_threads count.
  void enqueue(std::function<void()> fn) override;
  // Override: runs what is queued, waits for every task to return, joins the threads.
  void shutdown() override;
  // From a task of some ElasticPool: its thread stops counting toward max_threads until the task
  // returns. No effect elsewhere.
  static void DetachCurrent();

 private:
  void Loop();
  void StartOrWake();   // REQUIRES(mu_)
  void JoinFinished();  // REQUIRES(mu_) not held

  const size_t min_threads_, max_threads_;
  std::mutex mu_;
  std::condition_variable work_, all_done_;
  std::deque<std::function<void()>> tasks_;         // GUARDED_BY(mu_)
  std::map<std::thread::id, std::thread> threads_;  // GUARDED_BY(mu_)
  std::vector<std::thread> finished_;               // GUARDED_BY(mu_): exited, to join
  size_t idle_ = 0, detached_ = 0;                  // GUARDED_BY(mu_)
  bool shutdown_ = false;                           // GUARDED_BY(mu_)
};

// httplib's Server with the connection loop, thread pool, socket options and backlog replaced
// (see the file comment).
class GuardedServer : public httplib::Server {
 public:
  explicit GuardedServer(ConnectionOptions options = {});

  // For a handler (or pre-routing handler) on this server's thread: the connection closes after
  // the current response. With `unread_body`, the request's body was not read: the close then
  // lingers (drains what the client still sends for up to linger_time) so that the client, still
  // writing, is not reset before it reads the answer.
  static void CloseAfterResponse(bool unread_body = false);
  // For a handler whose response is a long-lived stream: its thread leaves the pool's count (see
  // ElasticPool::DetachCurrent) and the connection closes when the stream ends.
  static void BeginStream();

  // httplib's, after widening the listen backlog: httplib listens with a backlog of 5, and a
  // burst of connections had SYNs dropped and waited a second each for the retransmission.
  bool listen_after_bind();

 private:
  // Override: httplib bounds each read alone and has no deadline for a request, no idle bound
  // between kept-alive requests and no drain of an unread body; this loop has all three, sets
  // TCP_NODELAY and sends a response's head with its body (DeadlineStream).
  bool process_and_close_socket(socket_t sock) override;

  ConnectionOptions options_;
};

// For the pre-routing handler, which httplib hands a const Request it owns: a request without
// Content-Length whose method may have a body (a POST from `curl -X POST`) gets
// "Content-Length: 0", so that httplib reads an empty body instead of waiting for one.
void SetEmptyBodyLength(const httplib::Request& req);
// For the pre-routing handler: forgets the ranges httplib parsed from a Range field, so that none
// cuts an error body (a GuardedServer renames Range first, so httplib parses none there).
void DropParsedRanges(const httplib::Request& req);

// `text` percent-encoded as a query parameter's key or value, as httplib's client encodes one.
std::string EncodeQueryParam(const std::string& text);

// One route as MethodDispatch sees it: its method, its pattern (httplib's regular expression over
// the whole path) and whether it serves the path (a catch-all that only refuses does not).
struct MethodPattern {
  std::string method;
  std::string pattern;
  bool serves = true;
};

// Which methods a path has, as httplib would dispatch the routes registered in this order: for
// each method the first route whose pattern matches the whole path decides, and HEAD is served by
// the GET route. httplib has no way to ask this; a 405 needs it for its Allow field.
class MethodDispatch {
 public:
  explicit MethodDispatch(std::vector<MethodPattern> routes);
  // The methods whose deciding route serves `path`, as an Allow value ("GET, HEAD, POST"); empty
  // when there is none.
  std::string Allowed(const std::string& path) const;

 private:
  std::vector<MethodPattern> routes_;
  std::vector<std::regex> patterns_;  // routes_[i].pattern, compiled
};

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_HTTP_HTTPLIB_ADAPTER_H_
