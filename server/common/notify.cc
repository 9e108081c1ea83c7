#include "server/common/notify.h"

#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstddef>
#include <cstdlib>
#include <cstring>

namespace needlerl::server {

std::string NotifyServiceManager(std::string_view state) {
  const char* socket = std::getenv("NOTIFY_SOCKET");
  if (!socket || !*socket) return "";
  return NotifySocket(socket, state);
}

std::string NotifySocket(const std::string& socket, std::string_view state) {
  const std::string subject = "notify socket '" + socket + "'";
  sockaddr_un address{};
  address.sun_family = AF_UNIX;
  // A path is NUL-terminated within sun_path; an abstract name is its bytes after a NUL, and the
  // address length, not a terminator, says where it ends.
  if (socket.size() < 2 || socket.size() >= sizeof address.sun_path ||
      (socket[0] != '/' && socket[0] != '@')) {
    return subject + ": must be an absolute path or @name shorter than " +
           std::to_string(sizeof address.sun_path) + " bytes";
  }
  std::memcpy(address.sun_path, socket.data(), socket.size());
  socklen_t length = offsetof(sockaddr_un, sun_path) + socket.size();
  if (socket[0] == '@') {
    address.sun_path[0] = '\0';
  } else {
    length += 1;
  }

  const int fd = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return subject + ": socket: " + std::strerror(errno);
  const ssize_t sent = ::sendto(fd, state.data(), state.size(), MSG_NOSIGNAL,
                                reinterpret_cast<const sockaddr*>(&address), length);
  const int send_errno = errno;
  ::close(fd);
  if (sent < 0) return subject + ": sendto: " + std::strerror(send_errno);
  if (static_cast<size_t>(sent) != state.size()) return subject + ": short datagram";
  return "";
}

}  // namespace needlerl::server
