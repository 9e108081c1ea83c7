// Tests of the readiness protocol: the datagram reaches a socket named by a path or by an
// abstract name, NotifyServiceManager follows $NOTIFY_SOCKET, and failures are reported.
#include "server/common/notify.h"

#include <gtest/gtest.h>

#include <stdlib.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cstddef>
#include <cstring>
#include <filesystem>
#include <string>

namespace needlerl::server {
namespace {

// A bound AF_UNIX datagram socket, as the service manager holds one; `name` is a path or @name.
class Listener {
 public:
  explicit Listener(const std::string& name) : name_(name) {
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_un address{};
    address.sun_family = AF_UNIX;
    std::memcpy(address.sun_path, name.data(), name.size());
    if (name[0] == '@') address.sun_path[0] = '\0';
    const socklen_t length = offsetof(sockaddr_un, sun_path) + name.size();
    bound_ = fd_ >= 0 && ::bind(fd_, reinterpret_cast<sockaddr*>(&address), length) == 0;
    // A message that never comes fails the test instead of hanging it.
    timeval timeout{10, 0};
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof timeout);
  }
  ~Listener() {
    if (fd_ >= 0) ::close(fd_);
    if (name_[0] == '/') ::unlink(name_.c_str());
  }
  bool bound() const { return bound_; }
  // The next datagram, or "<none>".
  std::string Receive() {
    char buffer[512];
    const ssize_t n = ::recv(fd_, buffer, sizeof buffer, 0);
    return n < 0 ? "<none>" : std::string(buffer, n);
  }

 private:
  std::string name_;
  int fd_ = -1;
  bool bound_ = false;
};

// A socket name of this test process's own; `prefix` is "@" for the abstract namespace.
std::string UniqueName(const std::string& prefix, const std::string& tag) {
  std::string name = prefix;
  name += "needlerl-notify-" + tag + "-" + std::to_string(::getpid());
  return name;
}

TEST(NotifyTest, SendsToAPathSocket) {
  const std::string path =
      (std::filesystem::temp_directory_path() / UniqueName("", "path")).string();
  Listener listener(path);
  ASSERT_TRUE(listener.bound());
  EXPECT_EQ(NotifySocket(path, "READY=1"), "");
  EXPECT_EQ(listener.Receive(), "READY=1");
}

TEST(NotifyTest, SendsToAnAbstractSocket) {
  const std::string name = UniqueName("@", "abstract");
  Listener listener(name);
  ASSERT_TRUE(listener.bound());
  EXPECT_EQ(NotifySocket(name, "STOPPING=1"), "");
  EXPECT_EQ(listener.Receive(), "STOPPING=1");
}

TEST(NotifyTest, FollowsNotifySocketAndIsSilentWithoutIt) {
  const std::string name = UniqueName("@", "env");
  Listener listener(name);
  ASSERT_TRUE(listener.bound());
  ::setenv("NOTIFY_SOCKET", name.c_str(), 1);
  EXPECT_EQ(NotifyServiceManager("READY=1\nSTATUS=serving"), "");
  EXPECT_EQ(listener.Receive(), "READY=1\nSTATUS=serving");
  ::unsetenv("NOTIFY_SOCKET");
  EXPECT_EQ(NotifyServiceManager("READY=1"), "") << "not under a service manager: nothing to do";
}

TEST(NotifyTest, ReportsASocketNobodyListensOn) {
  const std::string name = UniqueName("@", "nobody");
  const std::string error = NotifySocket(name, "READY=1");
  EXPECT_NE(error.find(name), std::string::npos) << error;
  EXPECT_NE(error.find("sendto"), std::string::npos) << error;
  EXPECT_NE(NotifySocket("relative/path", "READY=1").find("absolute path"), std::string::npos);
}

}  // namespace
}  // namespace needlerl::server
