// Raw HTTP over a loopback socket, for tests that send what no well-behaved client would
// (garbage framing, slow headers, held connections) and time the answer.
#ifndef NEEDLERL_TESTS_SERVER_RAW_HTTP_H_
#define NEEDLERL_TESTS_SERVER_RAW_HTTP_H_

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <string>

namespace needlerl::server {

// A connected socket to 127.0.0.1:port (-1 on failure); the caller closes it.
inline int RawConnect(int port) {
  int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (fd >= 0 && ::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

inline bool RawSend(int fd, const std::string& bytes) {
  size_t sent = 0;
  while (sent < bytes.size()) {
    ssize_t n = ::send(fd, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
    if (n <= 0) return false;
    sent += static_cast<size_t>(n);
  }
  return true;
}

struct RawResponse {
  int status = -1;   // -1: no status line before the timeout or the close
  std::string head;  // status line and headers
  std::string body;  // up to Content-Length (a streamed body: what came with the head)
  double seconds = 0;
  bool closed = false;  // the server closed the connection
};

// Reads one response from `fd`, waiting at most `timeout` in all; without `body` (the answer to
// a HEAD), only the status line and headers.
inline RawResponse RawRead(int fd, std::chrono::milliseconds timeout, bool body = true) {
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now(), deadline = start + timeout;
  RawResponse out;
  std::string data;
  size_t want = std::string::npos;
  for (;;) {
    size_t end = data.find("\r\n\r\n");
    if (end != std::string::npos && out.head.empty()) {
      out.head = data.substr(0, end);
      if (out.head.rfind("HTTP/1.", 0) == 0 && out.head.size() > 12) {
        out.status = std::stoi(out.head.substr(9, 3));
      }
      size_t cl = out.head.find("Content-Length: ");
      want = cl == std::string::npos ? 0 : end + 4 + std::stoul(out.head.substr(cl + 16));
      if (out.head.find("Transfer-Encoding: chunked") != std::string::npos || !body) want = 0;
    }
    if (!out.head.empty() && (want == 0 || data.size() >= want)) break;
    auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
    pollfd p{fd, POLLIN, 0};
    if (left.count() <= 0 || ::poll(&p, 1, static_cast<int>(left.count())) <= 0) break;
    char buffer[16384];
    ssize_t n = ::recv(fd, buffer, sizeof buffer, 0);
    if (n <= 0) {
      out.closed = true;
      break;
    }
    data.append(buffer, static_cast<size_t>(n));
  }
  if (!out.head.empty()) {
    size_t start_body = out.head.size() + 4;
    out.body = data.substr(
        start_body, want == 0 || want == std::string::npos ? std::string::npos : want - start_body);
  }
  out.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return out;
}

// One request on a fresh connection.
inline RawResponse RawExchange(int port, const std::string& request,
                               std::chrono::milliseconds timeout = std::chrono::seconds(10)) {
  int fd = RawConnect(port);
  if (fd < 0) return {};
  RawSend(fd, request);
  RawResponse out = RawRead(fd, timeout, request.rfind("HEAD ", 0) != 0);
  ::close(fd);
  return out;
}

}  // namespace needlerl::server

#endif  // NEEDLERL_TESTS_SERVER_RAW_HTTP_H_
