#include "server/http/json_body.h"

#include <string>

#include "server/http/http_error.h"

namespace needlerl::server {

using nlohmann::json;

namespace {

[[noreturn]] void Malformed(const std::string& what) {
  throw ApiError(ErrorCode::kMalformedJson, "request body is not valid JSON: " + what);
}

// One pass over the text: nesting depth and string lengths, strings and escapes skipped.
void ScanShape(std::string_view text, const JsonLimits& limits) {
  int depth = 0;
  bool in_string = false, escaped = false;
  size_t string_start = 0;
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_string) {
      if (escaped) {
        escaped = false;
      } else if (c == '\\') {
        escaped = true;
      } else if (c == '"') {
        in_string = false;
      }
      if (in_string && i - string_start > limits.max_string_bytes) {
        Malformed("the string at byte " + std::to_string(string_start) + " is longer than " +
                  std::to_string(limits.max_string_bytes) + " bytes");
      }
      continue;
    }
    if (c == '"') {
      in_string = true;
      string_start = i;
    } else if (c == '[' || c == '{') {
      if (++depth > limits.max_depth) {
        Malformed("nested deeper than " + std::to_string(limits.max_depth) + " levels at byte " +
                  std::to_string(i));
      }
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
}

}  // namespace

json ParseJsonBody(std::string_view text, const JsonLimits& limits) {
  ScanShape(text, limits);
  try {
    return json::parse(text);
  } catch (const json::parse_error& e) {
    std::string why = std::string(e.what()).find("UTF-8") != std::string::npos ? "invalid UTF-8"
                                                                               : "a syntax error";
    Malformed(why + " at byte " + std::to_string(e.byte));
  } catch (const json::out_of_range&) {
    Malformed("a number is out of range (at most about 1.8e308)");
  } catch (const json::exception&) {
    Malformed("it cannot be parsed");
  }
}

}  // namespace needlerl::server
