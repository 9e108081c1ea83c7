// The service manager's readiness protocol (sd_notify(3)), spoken directly: one datagram of
// "KEY=value" lines to the AF_UNIX socket named by $NOTIFY_SOCKET. systemd sets that variable for
// a Type=notify unit and takes "READY=1" as the moment the service is up; no libsystemd needed.
//
// Thread safety: both functions may be called from any thread.
#ifndef NEEDLERL_SERVER_NOTIFY_H_
#define NEEDLERL_SERVER_NOTIFY_H_

#include <string>
#include <string_view>

namespace needlerl::server {

// Sends `state` (e.g. "READY=1") to the socket $NOTIFY_SOCKET names. Returns "" when sent, or
// when the variable is unset or empty (not started by a service manager); else what failed.
std::string NotifyServiceManager(std::string_view state);

// Sends `state` as one datagram to the AF_UNIX socket `socket`: a file system path, or, with a
// leading '@', a name in the abstract namespace (the '@' stands for the leading NUL byte).
// Returns "" when sent, else what failed, naming the socket.
std::string NotifySocket(const std::string& socket, std::string_view state);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_NOTIFY_H_
