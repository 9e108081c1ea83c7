// Short, safe renderings of JSON values and raw text for messages: an error naming a bad value
// quotes a bounded prefix of it, always valid UTF-8, and never throws for what it quotes.
//
// Thread safety: pure functions.
#ifndef NEEDLERL_SERVER_JSON_TEXT_H_
#define NEEDLERL_SERVER_JSON_TEXT_H_

#include <cstddef>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace needlerl::server {

// At most `max_chars` bytes of `value` as JSON (invalid UTF-8 replaced), with "..." when cut.
std::string Brief(const nlohmann::json& value, size_t max_chars = 60);
// The same for raw text (a path, a query parameter): valid UTF-8, at most `max_chars` bytes.
std::string BriefText(std::string_view text, size_t max_chars = 60);
// `value` dumped as JSON with invalid UTF-8 replaced (U+FFFD), never throwing for it.
std::string SafeDump(const nlohmann::json& value);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_JSON_TEXT_H_
