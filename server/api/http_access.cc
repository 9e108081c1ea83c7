// The access line of each request (http_api.h, Api::LogAccess).
#include <httplib.h>

#include <cmath>
#include <string>

#include "server/api/http_api.h"
#include "server/common/json_text.h"
#include "server/common/log.h"

namespace needlerl::server {

namespace {

// Routes asked often and by machines (health checks, Prometheus scrapes, a batch step's
// heartbeats): their lines go at debug, so that info shows what people and jobs did.
bool Routine(const std::string& route) {
  return route == "/healthz" || route == "/metrics" || route == "/api/v1/work/{id}/progress";
}

// The bytes of the body sent: a plain body, a sized content provider's length, or what a
// stream wrote. A HEAD response carries none.
uint64_t BodyBytes(const httplib::Request& req, const httplib::Response& res,
                   const RequestMetrics::Noted& noted) {
  if (req.method == "HEAD") return 0;
  if (noted.stream) return noted.stream_bytes;
  return res.content_length_ > 0 ? res.content_length_ : res.body.size();
}

}  // namespace

void Api::LogAccess(const httplib::Request& req, const httplib::Response& res) const {
  const RequestMetrics::Noted noted = RequestMetrics::Current();
  std::string route;
  if (noted.route && *noted.route < route_templates_.size()) route = route_templates_[*noted.route];
  log::Level level = Routine(route) ? log::Level::kDebug : log::Level::kInfo;
  if (res.status >= 500) level = log::Level::kWarn;
  if (!log::Enabled(level)) return;
  log::Fields ms;
  if (noted.seconds) ms = std::round(*noted.seconds * 1e4) / 10;  // to 0.1 ms
  log::Write(level, noted.stream ? "stream ended" : "request",
             {{"method", req.method},
              {"route", route.empty() ? "(unrouted)" : route},
              {"path", BriefText(req.path, 200)},
              {"status", res.status},
              {"bytes", BodyBytes(req, res, noted)},
              {"ms", ms},
              {"client", ClientAddress(req)}});
}

}  // namespace needlerl::server
