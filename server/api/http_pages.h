// Cursor pagination of the API's lists: `?cursor=...&limit=N` in, a page of at most N
// items out with `next_cursor` in the body and, when there is a next page, an RFC 8288
// `Link: <...>; rel="next"` header whose URL repeats the request's other parameters.
// The cursor is opaque to clients: "c" and the id of the last item of the previous page.
// Internal to server/; include only from .cc files that already use httplib.
#ifndef NEEDLERL_SERVER_HTTP_PAGES_H_
#define NEEDLERL_SERVER_HTTP_PAGES_H_

#include <httplib.h>

#include <cstdint>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

namespace needlerl::server {

struct PageRequest {
  std::optional<int64_t> after;  // the id the cursor names; nothing for the first page
  int limit = 0;
};

// Reads `cursor` and `limit` (default_limit when absent, at most max_limit); throws a 400
// ApiError naming the field when either is malformed or out of range.
PageRequest ReadPage(const httplib::Request& req, int default_limit, int max_limit);

// The cursor after an item with this id.
std::string CursorAfter(int64_t id);

// For a page whose last item has id `last_id`, when there is a next page (else nothing): sets the
// Link header and returns the cursor as JSON; without a next page returns null.
nlohmann::json NextPage(const httplib::Request& req, httplib::Response& res,
                        std::optional<int64_t> last_id);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_HTTP_PAGES_H_
