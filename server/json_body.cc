#include "server/json_body.h"

#include <string>

#include "server/http_error.h"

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

std::string SafeDump(const json& value) {
  return value.dump(-1, ' ', false, json::error_handler_t::replace);
}

namespace {

// The length of the valid UTF-8 sequence at text[i], or 0 when the bytes there are not one.
size_t Utf8Length(std::string_view text, size_t i) {
  const auto byte = [&](size_t k) { return static_cast<unsigned char>(text[k]); };
  const unsigned char c = byte(i);
  if (c < 0x80) return 1;
  size_t n = c >= 0xC2 && c <= 0xDF   ? 2
             : c >= 0xE0 && c <= 0xEF ? 3
             : c >= 0xF0 && c <= 0xF4 ? 4
                                      : 0;
  if (n == 0 || i + n > text.size()) return 0;
  for (size_t k = 1; k < n; ++k) {
    if ((byte(i + k) & 0xC0) != 0x80) return 0;
  }
  // No overlong forms, surrogates or code points above U+10FFFF.
  if ((c == 0xE0 && byte(i + 1) < 0xA0) || (c == 0xED && byte(i + 1) > 0x9F) ||
      (c == 0xF0 && byte(i + 1) < 0x90) || (c == 0xF4 && byte(i + 1) > 0x8F)) {
    return 0;
  }
  return n;
}

}  // namespace

std::string BriefText(std::string_view text, size_t max_chars) {
  std::string out;
  for (size_t i = 0; i < text.size();) {
    size_t n = Utf8Length(text, i);
    std::string_view piece = n ? text.substr(i, n) : std::string_view("\xEF\xBF\xBD");
    if (out.size() + piece.size() > max_chars) return out + "...";
    out += piece;
    i += n ? n : 1;
  }
  return out;
}

std::string Brief(const json& value, size_t max_chars) {
  std::string out = SafeDump(value);
  if (out.size() <= max_chars) return out;
  size_t cut = max_chars;
  while (cut > 0 && (static_cast<unsigned char>(out[cut]) & 0xC0) == 0x80) --cut;
  return out.substr(0, cut) + "...";
}

}  // namespace needlerl::server
