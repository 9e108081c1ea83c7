// The router's pieces that the public API (http_api.h) and the worker protocol (http_work.h)
// share: a route table's entries, the registration of a table on an httplib server, where every
// handler runs inside one wrapper (the route's body limit, then exceptions mapped to a status and
// the error body of http_error.h), a route's template, and the checks every request passes before
// it is routed (http_guard.h).
//
// The daemon's route table is the public API's routes, then the worker protocol's, then the
// public API's catch-alls (Api::Routes); a route's index in it labels the route's requests in
// /metrics and the access line (request_metrics.h).
//
// Thread safety: the functions are pure or act on the server being configured (before listen);
// the handlers they register run on any of the server's threads.
#ifndef NEEDLERL_SERVER_HTTP_ROUTE_H_
#define NEEDLERL_SERVER_HTTP_ROUTE_H_

#include <cstddef>
#include <functional>
#include <string>
#include <utility>
#include <vector>

namespace httplib {
class Server;
struct Request;
struct Response;
}  // namespace httplib

namespace needlerl::server {

struct GuardOptions;

// What a route is to the router's bookkeeping.
enum class RouteKind {
  kOperation,  // an operation of the OpenAPI document, labelled by its template
  kStatic,     // the dashboard's files, labelled "/{path}"
  kNoRoute,    // a catch-all that only refuses (404, or 405 with Allow); counts as unrouted
};

// A route apart from whose member serves it.
struct RouteInfo {
  const char* method;
  const char* pattern;  // httplib's regular expression over the whole path
  bool upload = false;  // the body may be up to the upload limit instead of the body limit
  RouteKind kind = RouteKind::kOperation;
};

// A route served by a member of Owner.
template <class Owner>
struct Route {
  using Handler = void (Owner::*)(const httplib::Request&, httplib::Response&);
  const char* method;
  const char* pattern;
  Handler handler;
  bool upload = false;
  RouteKind kind = RouteKind::kOperation;

  RouteInfo info() const { return {method, pattern, upload, kind}; }
};

// The bytes a request body may have: on most routes, and on upload routes.
struct BodyLimits {
  size_t body;
  size_t upload;
};

using RouteHandler = std::function<void(const httplib::Request&, httplib::Response&)>;

// Registers `handler` for `route` on `server`, as route `index` of the daemon's table. The
// handler runs inside the one wrapper: a body over the route's limit is 413; an ApiError becomes
// its status and error body (a handler checks each body field where it reads it, and throws
// ApiError naming the field); a DbError of a full or read-only disk 507 (storage_full,
// storage_unwritable), another 503, each with Retry-After; anything else (a bug) 500, its text
// only in the daemon's log.
void AddRoute(httplib::Server& server, const RouteInfo& route, size_t index,
              const BodyLimits& limits, RouteHandler handler);

// Registers `routes`, served by `owner`, as routes `index`, `index` + 1, ... of the daemon's
// table; returns the index after the last. `owner` outlives the server's use of them.
template <class Owner>
size_t AddRoutes(httplib::Server& server, Owner& owner, const std::vector<Route<Owner>>& routes,
                 size_t index, const BodyLimits& limits) {
  for (const Route<Owner>& route : routes) {
    AddRoute(
        server, route.info(), index++, limits,
        [&owner, handler = route.handler](const httplib::Request& req, httplib::Response& res) {
          (owner.*handler)(req, res);
        });
  }
  return index;
}

// A route's template for /metrics and the OpenAPI document, from its pattern:
// "/api/v1/jobs/{id}" for "/api/v1/jobs/(\d+)", "{name}" for any other capture
// ("/api/v1/schemas/{name}"), "/{path}" for the static files; empty for the catch-alls.
std::string RouteTemplate(const RouteInfo& route);

// Installs on `server` what runs around the routes: the pre-routing check of http_guard.h (and
// the CORS answers of an --allow-origin), the last-resort handler of an exception no route
// caught, and the error body of the errors httplib answers itself (a bad request line, an
// unparsable Range, a body over httplib's limit, which is the larger of the two limits).
void GuardServer(httplib::Server& server, const GuardOptions& guard);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_HTTP_ROUTE_H_
