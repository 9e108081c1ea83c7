// Small helpers shared by the route files of the public API and the worker protocol: JSON
// responses, entity tags, path ids, the job a path names, query integers.
// Internal to server/; include only from .cc files that already use httplib.
#ifndef NEEDLERL_SERVER_HTTP_UTIL_H_
#define NEEDLERL_SERVER_HTTP_UTIL_H_

#include <httplib.h>

#include <cstdint>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "server/common/json_text.h"
#include "server/common/timestamp.h"
#include "server/http/http_error.h"
#include "server/http/http_semantics.h"
#include "server/store/job_vocab.h"
#include "server/store/store.h"

namespace needlerl::server {

inline void SendJson(httplib::Response& res, int status, const nlohmann::json& body) {
  res.status = status;
  res.set_content(SafeDump(body), "application/json");
}

// Sets `etag` on the response; when the request's If-None-Match names it, also makes the
// response a 304 without a body and returns true (the caller then adds nothing more).
inline bool NotModified(const httplib::Request& req, httplib::Response& res,
                        const std::string& etag) {
  res.set_header("ETag", etag);
  if (!req.has_header("If-None-Match") || !NoneMatch(req.get_header_value("If-None-Match"), etag))
    return false;
  res.status = 304;
  return true;
}

// What an unfinished job waits for while the data directory cannot take writes (nothing can
// progress: claims, progress, checkpoints are all writes): {"code", "message", "since"}, null
// when the store takes writes or the job (in `state`) has finished.
inline nlohmann::json WaitingForStorage(Store& store, const std::string& state) {
  if (job_state::IsFinal(state)) return nullptr;
  const std::optional<StorageHealth::Degraded> degraded = store.health().degraded();
  if (!degraded) return nullptr;
  return {{"code", degraded->fault.code_name()},
          {"message", degraded->fault.message()},
          {"since", Rfc3339(degraded->since)}};
}

// The first capture of the route's pattern as an id.
inline int64_t PathId(const httplib::Request& req) {
  try {
    return std::stoll(req.matches[1].str());
  } catch (const std::exception&) {
    throw ApiError(ErrorCode::kNotFound, "no such id: " + BriefText(req.matches[1].str()));
  }
}

// The answer to a path naming job `id`, which does not exist: 404.
inline ApiError NoSuchJob(int64_t id) { return ApiError(NoSuchJobError(id)); }

// The job the route's first capture names; 404 when there is none.
inline Job MustGetJob(Store& store, const httplib::Request& req) {
  const int64_t id = PathId(req);
  std::optional<Job> job = store.queue().Get(id);
  if (!job) throw NoSuchJob(id);
  return *job;
}

// A query parameter that must be an integer in [lo, hi] when present.
inline std::optional<int64_t> QueryInt(const httplib::Request& req, const std::string& key,
                                       int64_t lo, int64_t hi) {
  if (!req.has_param(key.c_str())) return std::nullopt;
  std::string text = req.get_param_value(key.c_str());
  size_t used = 0;
  int64_t value = 0;
  try {
    value = std::stoll(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (text.empty() || used != text.size() || value < lo || value > hi) {
    throw ApiError(ErrorCode::kInvalidParameter,
                   key + ": must be an integer in [" + std::to_string(lo) + ", " +
                       std::to_string(hi) + "], got \"" + BriefText(text) + "\"",
                   key);
  }
  return value;
}

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_HTTP_UTIL_H_
