// The daemon's HTTP server: cpp-httplib's request parsing and routing, with connections that slow
// or hostile clients cannot hold.
//
// cpp-httplib alone serves each connection on one of a fixed number of threads and bounds each
// read separately (5 s), so a client sending a header line every 2 s, or a few dozen idle sockets
// or event streams, hold every thread. GuardedServer replaces three parts of it:
//   - the connection loop (process_and_close_socket): each read waits at most until a deadline
//     for the whole request line and headers (header_timeout from the first byte waited for), then
//     for the whole body (body_timeout plus the declared length at min_body_rate), so a request is
//     either complete in time or the connection is closed; idle keep-alive connections close after
//     keep_alive_idle; a handler can ask for the connection to close after its response;
//   - the thread pool (ElasticPool): threads are started as connections arrive, up to max_threads
//     at once, and exit after a while idle. A handler that turns its response into a long-lived
//     stream (an event stream) calls BeginStream(): its thread then no longer counts toward
//     max_threads, so streams (capped by the API, see http_api.h) cannot starve requests.
//   - the socket's writes: cpp-httplib (0.11.4) sends a response's head and its body in two
//     writes and leaves Nagle's algorithm on (set_tcp_nodelay acts on the listening socket
//     only), so on a kept-alive connection the body waited for the client's delayed ACK of the
//     head, ~40 ms per request. Every accepted socket gets TCP_NODELAY, and the head is held
//     until the body's first write, so that both go out in one send (a head alone, at the end
//     of the response).
// The listening socket has SO_REUSEADDR but not the SO_REUSEPORT cpp-httplib sets, so a second
// daemon cannot bind a port that is in use.
//
// Every workaround of cpp-httplib's limits lives here and in http_route.cc (the Range field,
// its error bodies); nothing else in the daemon depends on its internals.
//
// A request's Range field reaches handlers renamed kRangeField: cpp-httplib (0.11.4) never sees
// one. Its own range handling answers a Range it cannot parse with 416 before any handler runs
// (RFC 9110 says to ignore it), sends several ranges as multipart, writes a Content-Range past
// the end ("bytes 0-99/10") and cuts error bodies; a route that serves ranges reads kRangeField
// and answers 206 or 416 itself (see http_semantics.h).
//
// Thread safety: the static controls act on the calling thread's connection and are meant for
// handlers running on this server; everything else is cpp-httplib's (configure, then listen).
#ifndef NEEDLERL_SERVER_HTTP_SERVER_H_
#define NEEDLERL_SERVER_HTTP_SERVER_H_

#include <httplib.h>

#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <map>
#include <mutex>
#include <thread>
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

// A task queue whose threads grow with demand (see the file comment).
class ElasticPool : public httplib::TaskQueue {
 public:
  ElasticPool(size_t min_threads, size_t max_threads);
  ~ElasticPool() override;
  void enqueue(std::function<void()> fn) override;
  // Runs what is queued, waits for every task to return, joins the threads.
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

  // httplib's, after widening the listen backlog (httplib's is 5: a burst of connections had
  // SYNs dropped and waited a second each for the retransmission).
  bool listen_after_bind();

 private:
  bool process_and_close_socket(socket_t sock) override;

  ConnectionOptions options_;
};

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_HTTP_SERVER_H_
