#include "server/api/http_pages.h"

#include <string>

#include "server/api/http_util.h"
#include "server/http/http_error.h"
#include "server/http/http_semantics.h"
#include "server/http/httplib_adapter.h"

namespace needlerl::server {

PageRequest ReadPage(const httplib::Request& req, int default_limit, int max_limit) {
  PageRequest page;
  page.limit = static_cast<int>(QueryInt(req, "limit", 1, max_limit).value_or(default_limit));
  if (!req.has_param("cursor")) return page;
  const std::string text = req.get_param_value("cursor");
  // "c" and a positive decimal id, nothing else.
  bool ok = text.size() > 1 && text.size() <= 20 && text[0] == 'c' && text[1] != '0';
  for (size_t i = 1; ok && i < text.size(); ++i) ok = text[i] >= '0' && text[i] <= '9';
  if (ok) {
    try {
      page.after = std::stoll(text.substr(1));
    } catch (const std::exception&) {
      ok = false;
    }
  }
  if (!ok) {
    throw ApiError(
        ErrorCode::kInvalidParameter,
        "cursor: must be a next_cursor this list returned, got \"" + BriefText(text) + "\"",
        "cursor");
  }
  return page;
}

std::string CursorAfter(int64_t id) { return "c" + std::to_string(id); }

nlohmann::json NextPage(const httplib::Request& req, httplib::Response& res,
                        std::optional<int64_t> last_id) {
  if (!last_id) return nullptr;
  const std::string cursor = CursorAfter(*last_id);
  // The same request with this cursor: every other parameter kept.
  std::string query;
  for (const auto& [key, value] : req.params) {
    if (key == "cursor") continue;
    query += (query.empty() ? "" : "&") + EncodeQueryParam(key) + "=" + EncodeQueryParam(value);
  }
  query += (query.empty() ? "" : "&") + std::string("cursor=") + cursor;
  res.set_header("Link", "<" + req.path + "?" + query + ">; rel=\"next\"");
  return cursor;
}

}  // namespace needlerl::server
