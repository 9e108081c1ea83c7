#include "server/http/httplib_adapter.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <utility>

namespace needlerl::server {

namespace {

using Clock = std::chrono::steady_clock;

// How long one wait sleeps before looking again whether the server is stopping.
constexpr auto kStopCheck = std::chrono::milliseconds(250);
// A response's head and a body chunk up to this size in all go out in one send.
constexpr size_t kCoalesceBytes = 64 * 1024;

// What the connection loop and the handlers running on its thread share.
struct ConnectionState {
  std::optional<Clock::time_point> deadline;  // for reads; none while a handler streams
  bool close_after = false;
  bool drain = false;  // the last request's body was not read
};

thread_local ConnectionState* tls_connection = nullptr;
// The pool and task the current thread runs, set by ElasticPool around each task.
struct TaskContext {
  ElasticPool* pool;
  bool detached;
};
thread_local TaskContext* tls_task = nullptr;

// Waits until `fd` has `events` (POLLIN or POLLOUT), the deadline passes or `stopping` says so.
// Returns the revents, 0 on timeout.
short WaitFd(int fd, short events, Clock::time_point deadline,
             const std::function<bool()>& stopping) {
  for (;;) {
    auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
    if (left.count() <= 0 || (stopping && stopping())) return 0;
    pollfd p{fd, events, 0};
    int n = ::poll(&p, 1,
                   static_cast<int>(std::min(left, std::chrono::milliseconds(kStopCheck)).count()));
    if (n > 0) return p.revents;
    if (n < 0 && errno != EINTR) return POLLERR;
  }
}

void Address(const sockaddr_storage& addr, std::string& ip, int& port) {
  char text[INET6_ADDRSTRLEN] = {};
  if (addr.ss_family == AF_INET) {
    const auto* a = reinterpret_cast<const sockaddr_in*>(&addr);
    ::inet_ntop(AF_INET, &a->sin_addr, text, sizeof text);
    port = ntohs(a->sin_port);
  } else if (addr.ss_family == AF_INET6) {
    const auto* a = reinterpret_cast<const sockaddr_in6*>(&addr);
    ::inet_ntop(AF_INET6, &a->sin6_addr, text, sizeof text);
    port = ntohs(a->sin6_port);
  }
  ip = text;
}

// Passes a request head on with its Range field renamed kRangeField (see httplib_adapter.h): a line
// that starts "Range:" (in any case; httplib takes nothing else for that field) is held until
// its sixth byte shows whether it is one. The blank line ends the head; what follows (the body)
// is not looked at until the next Begin.
class RangeRenamer {
 public:
  void Begin() {
    in_head_ = true;
    passing_ = false;
    held_.clear();
    line_bytes_ = 0;
  }
  bool in_head() const { return in_head_; }
  // Appends what byte `c` of the head becomes to `out` (nothing while it is held).
  void Feed(char c, std::string& out) {
    static constexpr std::string_view kName = "range:";
    if (c == '\n') {
      if (line_bytes_ == 0 || (line_bytes_ == 1 && last_ == '\r')) in_head_ = false;
      out += held_;
      out += c;
      held_.clear();
      line_bytes_ = 0;
      passing_ = false;
      return;
    }
    ++line_bytes_;
    last_ = c;
    if (passing_) {
      out += c;
      return;
    }
    held_ += c;
    const bool may_be = std::tolower(static_cast<unsigned char>(c)) == kName[held_.size() - 1];
    if (may_be && held_.size() < kName.size()) return;
    if (may_be) {
      out += kRangeField;
      out += ':';
    } else {
      out += held_;
    }
    held_.clear();
    passing_ = true;
  }

 private:
  bool in_head_ = false;
  bool passing_ = false;  // the rest of this line passes as it is
  std::string held_;      // the start of this line, while it may still be "Range:"
  size_t line_bytes_ = 0;
  char last_ = 0;
};

// A connection's socket as cpp-httplib's Stream, reads bounded by the connection's deadline.
class DeadlineStream : public httplib::Stream {
 public:
  DeadlineStream(int fd, const ConnectionOptions& options, ConnectionState& state,
                 std::function<bool()> stopping)
      : fd_(fd), options_(options), state_(state), stopping_(std::move(stopping)) {}

  // Before each request: its head goes through the RangeRenamer, and its response's head is held
  // (see write).
  void BeginRequest() {
    renamer_.Begin();
    hold_head_ = true;
  }

  bool is_readable() const override {
    if (!renamed_.empty() || begin_ < end_) return true;
    return (WaitFd(fd_, POLLIN, ReadDeadline(), stopping_) & (POLLIN | POLLHUP)) != 0;
  }
  // Also false when the client has gone (hung up or half-closed), as cpp-httplib's own check.
  bool is_writable() const override {
    short revents = WaitFd(fd_, POLLOUT | POLLRDHUP, Clock::now() + options_.write_timeout, {});
    return (revents & POLLOUT) && !(revents & (POLLERR | POLLHUP | POLLRDHUP));
  }
  ssize_t read(char* ptr, size_t size) override {
    // The head byte by byte through the renamer; after it, the socket's bytes as they came.
    while (renamed_.empty() && renamer_.in_head()) {
      char c;
      ssize_t n = ReadRaw(&c, 1);
      if (n <= 0) return n;
      renamer_.Feed(c, renamed_);
    }
    if (renamed_.empty()) return ReadRaw(ptr, size);
    size_t n = std::min(size, renamed_.size());
    std::memcpy(ptr, renamed_.data(), n);
    renamed_.erase(0, n);
    return static_cast<ssize_t>(n);
  }
  // cpp-httplib writes a response's head and its body in two calls: the head is held and goes
  // out in one send with the start of the body (or alone, at Flush). An interim answer (100
  // Continue) is not held: the client waits for it.
  ssize_t write(const char* ptr, size_t size) override {
    if (hold_head_) {
      hold_head_ = false;
      if (std::string_view(ptr, std::min<size_t>(size, 10)) != "HTTP/1.1 1") {
        held_.assign(ptr, size);
        return static_cast<ssize_t>(size);
      }
    }
    if (!held_.empty()) {
      if (held_.size() + size <= kCoalesceBytes) {
        held_.append(ptr, size);
        return Flush() ? static_cast<ssize_t>(size) : -1;
      }
      if (!Flush()) return -1;
    }
    return SendSome(ptr, size);
  }
  // Sends what is held; false when the client cannot take it.
  bool Flush() {
    size_t sent = 0;
    while (sent < held_.size()) {
      ssize_t n = SendSome(held_.data() + sent, held_.size() - sent);
      if (n < 0) return false;
      sent += static_cast<size_t>(n);
    }
    held_.clear();
    return true;
  }
  void get_remote_ip_and_port(std::string& ip, int& port) const override {
    sockaddr_storage addr{};
    socklen_t len = sizeof addr;
    if (::getpeername(fd_, reinterpret_cast<sockaddr*>(&addr), &len) == 0) Address(addr, ip, port);
  }
  void get_local_ip_and_port(std::string& ip, int& port) const override {
    sockaddr_storage addr{};
    socklen_t len = sizeof addr;
    if (::getsockname(fd_, reinterpret_cast<sockaddr*>(&addr), &len) == 0) Address(addr, ip, port);
  }
  socket_t socket() const override { return fd_; }

 private:
  ssize_t ReadRaw(char* ptr, size_t size) {
    if (begin_ == end_) {
      if (!is_readable()) return -1;
      ssize_t n = ::recv(fd_, buffer_, sizeof buffer_, 0);
      if (n <= 0) return n;
      begin_ = 0;
      end_ = static_cast<size_t>(n);
    }
    size_t n = std::min(size, end_ - begin_);
    std::memcpy(ptr, buffer_ + begin_, n);
    begin_ += n;
    return static_cast<ssize_t>(n);
  }

  ssize_t SendSome(const char* ptr, size_t size) {
    short revents = WaitFd(fd_, POLLOUT, Clock::now() + options_.write_timeout, {});
    if (!(revents & POLLOUT) || (revents & (POLLERR | POLLHUP))) return -1;
    ssize_t n = ::send(fd_, ptr, size, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) return 0;
    return n;
  }

  // A streaming handler reads nothing; a generous bound all the same.
  Clock::time_point ReadDeadline() const {
    return state_.deadline.value_or(Clock::now() + std::chrono::minutes(1));
  }

  int fd_;
  const ConnectionOptions& options_;
  ConnectionState& state_;
  std::function<bool()> stopping_;
  char buffer_[4096];
  size_t begin_ = 0, end_ = 0;
  RangeRenamer renamer_;
  std::string renamed_;     // head bytes out of the renamer, not yet read
  bool hold_head_ = false;  // the next write is a response's head
  std::string held_;        // a response's head (and the start of its body), not yet sent
};

// The time a request's body may take: body_timeout plus its declared length at min_body_rate.
Clock::duration BodyBudget(const httplib::Request& req, const ConnectionOptions& options) {
  const std::string length = req.get_header_value("Content-Length");
  uint64_t bytes = 0;
  if (!length.empty() && length.size() <= 18 &&
      length.find_first_not_of("0123456789") == std::string::npos) {
    bytes = std::stoull(length);
  }
  return options.body_timeout +
         std::chrono::seconds(bytes / std::max<size_t>(1, options.min_body_rate));
}

}  // namespace

ElasticPool::ElasticPool(size_t min_threads, size_t max_threads)
    : min_threads_(min_threads), max_threads_(std::max<size_t>(1, max_threads)) {}

ElasticPool::~ElasticPool() { shutdown(); }

void ElasticPool::enqueue(std::function<void()> fn) {
  JoinFinished();
  std::lock_guard<std::mutex> lock(mu_);
  tasks_.push_back(std::move(fn));
  StartOrWake();
}

void ElasticPool::StartOrWake() {
  // A new thread when none is idle and the attached ones are below the cap; otherwise the task
  // waits for the next free thread.
  if (idle_ < tasks_.size() && threads_.size() - detached_ < max_threads_) {
    std::thread t([this] { Loop(); });
    threads_.emplace(t.get_id(), std::move(t));
  } else {
    work_.notify_one();
  }
}

void ElasticPool::Loop() {
  constexpr auto kIdleExit = std::chrono::seconds(30);
  std::unique_lock<std::mutex> lock(mu_);
  for (;;) {
    ++idle_;
    bool woke = work_.wait_for(lock, kIdleExit, [&] { return shutdown_ || !tasks_.empty(); });
    --idle_;
    if (tasks_.empty() && (shutdown_ || (!woke && threads_.size() > min_threads_))) break;
    if (tasks_.empty()) continue;
    std::function<void()> task = std::move(tasks_.front());
    tasks_.pop_front();
    lock.unlock();
    TaskContext context{this, false};
    tls_task = &context;
    task();
    tls_task = nullptr;
    lock.lock();
    if (context.detached) --detached_;
  }
  // This thread is done: hand its std::thread to whoever joins next.
  auto self = threads_.find(std::this_thread::get_id());
  finished_.push_back(std::move(self->second));
  threads_.erase(self);
  all_done_.notify_all();
}

void ElasticPool::JoinFinished() {
  std::vector<std::thread> done;
  {
    std::lock_guard<std::mutex> lock(mu_);
    done.swap(finished_);
  }
  for (std::thread& t : done) t.join();
}

void ElasticPool::shutdown() {
  {
    std::unique_lock<std::mutex> lock(mu_);
    shutdown_ = true;
    work_.notify_all();
    all_done_.wait(lock, [&] { return threads_.empty(); });
  }
  JoinFinished();
}

void ElasticPool::DetachCurrent() {
  if (!tls_task || tls_task->detached) return;
  ElasticPool& pool = *tls_task->pool;
  std::lock_guard<std::mutex> lock(pool.mu_);
  tls_task->detached = true;
  ++pool.detached_;
  if (!pool.tasks_.empty()) pool.StartOrWake();  // the freed capacity serves who waits
}

GuardedServer::GuardedServer(ConnectionOptions options) : options_(options) {
  ConnectionOptions pool = options_;
  new_task_queue = [pool] { return new ElasticPool(pool.min_threads, pool.max_threads); };
  set_socket_options([](socket_t sock) {
    int yes = 1;
    ::setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
  });
  set_write_timeout(
      std::chrono::duration_cast<std::chrono::seconds>(options_.write_timeout).count());
}

void GuardedServer::CloseAfterResponse(bool unread_body) {
  if (!tls_connection) return;
  tls_connection->close_after = true;
  tls_connection->drain = tls_connection->drain || unread_body;
}

void GuardedServer::BeginStream() {
  if (!tls_connection) return;
  tls_connection->close_after = true;
  tls_connection->deadline.reset();
  ElasticPool::DetachCurrent();
}

bool GuardedServer::listen_after_bind() {
  if (svr_sock_ != INVALID_SOCKET) ::listen(svr_sock_, SOMAXCONN);
  return httplib::Server::listen_after_bind();
}

bool GuardedServer::process_and_close_socket(socket_t sock) {
  // No Nagle: a response's last segment must not wait for the client's delayed ACK of the one
  // before (40 ms on Linux, on every request of a kept-alive connection).
  int yes = 1;
  ::setsockopt(sock, IPPROTO_TCP, TCP_NODELAY, &yes, sizeof yes);
  ConnectionState state;
  state.deadline = Clock::now() + options_.header_timeout;
  tls_connection = &state;
  auto stopping = [this] { return svr_sock_ == INVALID_SOCKET; };
  DeadlineStream stream(sock, options_, state, stopping);
  bool ok = true;
  for (int served = 0; served < options_.keep_alive_max; ++served) {
    if (served > 0) {
      // Between requests: wait for the next one's first byte, then give it header_timeout.
      if (!(WaitFd(sock, POLLIN, Clock::now() + options_.keep_alive_idle, stopping) & POLLIN)) {
        break;
      }
      state.deadline = Clock::now() + options_.header_timeout;
    }
    bool closed = false;
    const bool last = served + 1 == options_.keep_alive_max;
    stream.BeginRequest();
    ok = process_request(stream, last, closed, [&](httplib::Request& req) {
      state.deadline = Clock::now() + BodyBudget(req, options_);
    });
    // A response without a body (204, 304, HEAD) is its held head alone.
    if (!stream.Flush()) ok = false;
    if (!ok || closed || state.close_after || stopping()) break;
  }
  tls_connection = nullptr;
  if (state.drain) {
    // Our answer is out; what the client still sends is read and dropped until it closes.
    ::shutdown(sock, SHUT_WR);
    const auto until = Clock::now() + options_.linger_time;
    char sink[16384];
    while (WaitFd(sock, POLLIN, until, stopping) & (POLLIN | POLLHUP)) {
      if (::recv(sock, sink, sizeof sink, 0) <= 0) break;
    }
  }
  ::shutdown(sock, SHUT_RDWR);
  ::close(sock);
  return ok;
}

void SetEmptyBodyLength(const httplib::Request& req) {
  if (!req.has_header("Content-Length") && req.method != "GET" && req.method != "HEAD") {
    const_cast<httplib::Request&>(req).headers.emplace("Content-Length", "0");
  }
}

void DropParsedRanges(const httplib::Request& req) {
  const_cast<httplib::Request&>(req).ranges.clear();
}

std::string EncodeQueryParam(const std::string& text) {
  return httplib::detail::encode_query_param(text);
}

MethodDispatch::MethodDispatch(std::vector<MethodPattern> routes) : routes_(std::move(routes)) {
  for (const MethodPattern& route : routes_) patterns_.emplace_back(route.pattern);
}

std::string MethodDispatch::Allowed(const std::string& path) const {
  // Per method, the first route whose pattern matches the whole path decides.
  std::set<std::string> decided, allowed;
  for (size_t i = 0; i < routes_.size(); ++i) {
    if (decided.count(routes_[i].method) || !std::regex_match(path, patterns_[i])) continue;
    decided.insert(routes_[i].method);
    if (routes_[i].serves) allowed.insert(routes_[i].method);
  }
  std::string allow;
  for (const char* method : {"GET", "HEAD", "POST", "PUT", "PATCH", "DELETE"}) {
    if (!allowed.count(std::string(method) == "HEAD" ? "GET" : method)) continue;
    if (!allow.empty()) allow += ", ";
    allow += method;
  }
  return allow;
}

}  // namespace needlerl::server
