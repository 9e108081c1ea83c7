// The checks every request passes before it is routed, against hostile clients and hostile web
// pages (cross-site request forgery, DNS rebinding):
//   - Host must name this daemon: an IP literal (a name an attacker's DNS could rebind is never
//     one), localhost (or *.localhost), the machine's name when listening beyond loopback, or a
//     --server-name; otherwise 421 misdirected_request.
//   - A state-changing request (not GET, HEAD or OPTIONS) whose Origin is not this daemon's own
//     (the Host it was sent to) nor an --allow-origin is refused with 403 forbidden_origin.
//   - A body on a JSON route must be Content-Type application/json (415 otherwise): a page can
//     send text/plain or a form across origins without a preflight, never application/json.
//   - The body's framing is checked before any of it is read: Transfer-Encoding is refused (411),
//     a Content-Length that is not a number (400) or above the route's limit (413) is answered at
//     once and the connection closed; a POST without Content-Length has an empty body.
//   - With a token configured, every /api request carries it (401).
//
// Thread safety: CheckRequest is a pure function of its arguments.
#ifndef NEEDLERL_SERVER_HTTP_GUARD_H_
#define NEEDLERL_SERVER_HTTP_GUARD_H_

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "base/status.h"

namespace httplib {
struct Request;
}  // namespace httplib

namespace needlerl::server {

struct GuardOptions {
  std::string token;                         // empty: no authentication
  std::vector<std::string> server_names;     // Host names accepted besides IPs and localhost
  std::vector<std::string> allowed_origins;  // "scheme://host[:port]" or "*"
  size_t body_limit = 1 << 20;
  size_t upload_limit = size_t{1} << 28;  // the batch step's binary uploads (see IsUploadRoute)
};

// A refusal: the error of the answer (its HTTP status is its code's, http_error.h); `close`
// ends the connection (its body was not read).
struct Refusal {
  Status error;
  bool close = false;
};

std::optional<Refusal> CheckRequest(const httplib::Request& req, const GuardOptions& options);

// Whether `origin` is one of options.allowed_origins (for the CORS answers those origins get).
bool OriginListed(const std::string& origin, const GuardOptions& options);

// The routes whose body may be up to upload_limit bytes of any type (checkpoints, episode logs
// and recordings of a batch step).
bool IsUploadRoute(const std::string& method, const std::string& path);

// The host part of a Host header or an origin's authority, lower-cased, without port or brackets.
std::string HostName(const std::string& authority);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_HTTP_GUARD_H_
