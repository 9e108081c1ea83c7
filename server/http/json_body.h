// JSON request bodies parsed within limits (the short renderings of values that its messages and
// every other error message use are json_text.h's).
//
// nlohmann::json parses any depth, but copying, printing or destroying a deeply nested value
// recurses: a 200 kB body of 100,000 '[' overflowed the stack. ParseJsonBody first scans the text
// for nesting depth and string length (no recursion), then parses it; every failure, including
// invalid UTF-8 and numbers out of range, is an ApiError 400 malformed_json whose message says
// where, never the parser's own text or more than a short prefix of the input.
//
// Thread safety: pure functions.
#ifndef NEEDLERL_SERVER_JSON_BODY_H_
#define NEEDLERL_SERVER_JSON_BODY_H_

#include <cstddef>
#include <string_view>

#include <nlohmann/json.hpp>

namespace needlerl::server {

struct JsonLimits {
  int max_depth = 64;                   // arrays and objects inside each other
  size_t max_string_bytes = 64 * 1024;  // one string or key, as written (escapes included)
};

// The parsed body; throws ApiError (malformed_json) when `text` is not JSON within limits.
nlohmann::json ParseJsonBody(std::string_view text, const JsonLimits& limits = {});

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_JSON_BODY_H_
