#include "server/http/http_route.h"

#include <httplib.h>

#include <algorithm>
#include <exception>
#include <optional>
#include <string>
#include <utility>

#include "server/common/json_text.h"
#include "server/common/log.h"
#include "server/http/http_error.h"
#include "server/http/http_guard.h"
#include "server/http/httplib_adapter.h"
#include "server/http/request_metrics.h"
#include "server/store/db.h"

namespace needlerl::server {

namespace {

// The pre-routing check (http_guard.h) and its answer; true when it answered the request.
bool PreRoute(const GuardOptions& guard, const httplib::Request& req, httplib::Response& res) {
  RequestMetrics::Begin();
  // Routes serve ranges themselves (httplib_adapter.h).
  DropParsedRanges(req);
  std::optional<Refusal> refusal = CheckRequest(req, guard);
  const std::string origin = req.get_header_value("Origin");
  if (!refusal && !origin.empty() && OriginListed(origin, guard)) {
    // An --allow-origin page reads the answers and may send JSON (after a preflight).
    res.set_header("Access-Control-Allow-Origin", origin);
    res.set_header("Vary", "Origin");
    // A preflight is answered here; any other OPTIONS is routed (and refused, 405).
    if (req.method == "OPTIONS" && req.has_header("Access-Control-Request-Method")) {
      res.set_header("Access-Control-Allow-Methods", "GET, POST, DELETE");
      res.set_header("Access-Control-Allow-Headers",
                     "Authorization, Content-Type, Idempotency-Key, Last-Event-ID");
      res.set_header("Access-Control-Max-Age", "600");
      res.status = 204;
      return true;
    }
  }
  if (!refusal) {
    // A POST without Content-Length (what `curl -X POST` sends) has an empty body.
    SetEmptyBodyLength(req);
    return false;
  }
  if (refusal->error.code() == ErrorCode::kUnauthorized)
    res.set_header("WWW-Authenticate", "Bearer");
  // The body was not read: the connection cannot carry another request.
  const std::string length = req.get_header_value("Content-Length");
  const bool unread =
      req.has_header("Transfer-Encoding") || length.find_first_not_of('0') != std::string::npos;
  if (refusal->close || unread) {
    res.set_header("Connection", "close");
    GuardedServer::CloseAfterResponse(unread);
  }
  SetError(res, refusal->error);
  return true;
}

// The last resort: an exception no handler caught is a 500 in the error shape, its text only in
// the daemon's log.
void LastResort(const httplib::Request& req, httplib::Response& res, std::exception_ptr error) {
  std::string what = "unknown exception";
  try {
    if (error) std::rethrow_exception(error);
  } catch (const std::exception& e) {
    what = e.what();
  } catch (...) {
  }
  log::Error(
      "internal error",
      {{"method", req.method}, {"path", BriefText(req.path)}, {"error", BriefText(what, 200)}});
  SetError(res, InternalError("internal error; the daemon's log has the details"));
}

// The one wrapper every handler runs in (see AddRoute).
void Serve(const RouteHandler& handler, size_t body_limit, const httplib::Request& req,
           httplib::Response& res) {
  try {
    if (req.body.size() > body_limit) {
      throw ApiError(ErrorCode::kBodyTooLarge,
                     "request body exceeds " + std::to_string(body_limit) + " bytes");
    }
    handler(req, res);
  } catch (const ApiError& e) {
    SetError(res, e.error());
  } catch (const DbError& e) {
    if (const Status& fault = e.storage_fault(); !fault.ok()) {
      // A full or read-only disk: the store's health has logged it; the answer says it.
      res.set_header("Retry-After", "30");
      SetError(res, Status(fault.code(), "the data directory cannot take writes (" +
                                             fault.message() + "); nothing was changed"));
      return;
    }
    log::Error("storage error", {{"method", req.method},
                                 {"path", BriefText(req.path)},
                                 {"error", BriefText(e.what(), 200)}});
    res.set_header("Retry-After", "1");
    SetError(res, Status(ErrorCode::kStorageError, "the database is busy or failing; try again"));
  } catch (const std::exception& e) {
    log::Error("internal error", {{"method", req.method},
                                  {"path", BriefText(req.path)},
                                  {"error", BriefText(e.what(), 200)}});
    SetError(res, InternalError("internal error; the daemon's log has the details"));
  } catch (...) {
    SetError(res, InternalError("internal error; the daemon's log has the details"));
  }
}

}  // namespace

void AddRoute(httplib::Server& server, const RouteInfo& route, size_t index,
              const BodyLimits& limits, RouteHandler handler) {
  const size_t limit = route.upload ? limits.upload : limits.body;
  auto serve = [handler = std::move(handler), limit, index](const httplib::Request& req,
                                                            httplib::Response& res) {
    RequestMetrics::NoteRoute(index);
    Serve(handler, limit, req, res);
  };
  const std::string method = route.method;
  if (method == "GET") server.Get(route.pattern, serve);
  if (method == "POST") server.Post(route.pattern, serve);
  if (method == "PUT") server.Put(route.pattern, serve);
  if (method == "PATCH") server.Patch(route.pattern, serve);
  if (method == "DELETE") server.Delete(route.pattern, serve);
  if (method == "OPTIONS") server.Options(route.pattern, serve);
}

std::string RouteTemplate(const RouteInfo& route) {
  if (route.kind == RouteKind::kNoRoute) return "";
  if (route.kind == RouteKind::kStatic) return "/{path}";
  std::string out = route.pattern;
  static const std::string kId = R"((\d+))";
  for (size_t at; (at = out.find(kId)) != std::string::npos;) out.replace(at, kId.size(), "{id}");
  // Any other capture (no nested groups in our patterns) is a name.
  for (size_t at; (at = out.find('(')) != std::string::npos;) {
    const size_t close = out.find(')', at);
    if (close == std::string::npos) break;
    out.replace(at, close - at + 1, "{name}");
  }
  return out;
}

void GuardServer(httplib::Server& server, const GuardOptions& guard) {
  // httplib's own limit is the larger one; CheckRequest and the wrapper hold each route to its
  // own.
  server.set_payload_max_length(std::max(guard.body_limit, guard.upload_limit));
  // Before routing (and before the body is read): Host, framing, Origin, token, Content-Type.
  server.set_pre_routing_handler([guard](const httplib::Request& req, httplib::Response& res) {
    return PreRoute(guard, req, res) ? httplib::Server::HandlerResponse::Handled
                                     : httplib::Server::HandlerResponse::Unhandled;
  });
  server.set_exception_handler(LastResort);
  // httplib calls this for every response >= 400; the errors it produces itself (a bad request
  // line, an unparsable Range) get the same body as ours.
  const size_t body_limit = guard.body_limit;
  server.set_error_handler([body_limit](const httplib::Request&, httplib::Response& res) {
    if (!res.body.empty()) return;
    const ErrorCode code = res.status == 413 ? ErrorCode::kBodyTooLarge : ErrorCode::kHttpError;
    std::string message = res.status == 413
                              ? "request body exceeds " + std::to_string(body_limit) + " bytes"
                              : "HTTP status " + std::to_string(res.status);
    SetError(res, res.status, Status(code, message));
  });
}

}  // namespace needlerl::server
