#include "server/http/http_semantics.h"

#include <openssl/evp.h>

#include <algorithm>
#include <cctype>
#include <optional>

namespace needlerl::server {

namespace {

std::string_view Trim(std::string_view text) {
  while (!text.empty() && (text.front() == ' ' || text.front() == '\t')) text.remove_prefix(1);
  while (!text.empty() && (text.back() == ' ' || text.back() == '\t')) text.remove_suffix(1);
  return text;
}

bool EqualsIgnoreCase(std::string_view a, std::string_view b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           return std::tolower(static_cast<unsigned char>(x)) ==
                  std::tolower(static_cast<unsigned char>(y));
         });
}

// A run of decimal digits as a number, saturating at UINT64_MAX (a position past any file);
// nothing when `text` is empty or holds anything else.
std::optional<uint64_t> Digits(std::string_view text) {
  if (text.empty()) return std::nullopt;
  uint64_t value = 0;
  for (char c : text) {
    if (c < '0' || c > '9') return std::nullopt;
    const uint64_t digit = static_cast<uint64_t>(c - '0');
    value = value > (UINT64_MAX - digit) / 10 ? UINT64_MAX : value * 10 + digit;
  }
  return value;
}

// The one range-spec of a range-set, or nothing when it has none or several. Empty list
// elements ("bytes=0-9,") are allowed and skipped (RFC 9110 §5.6.1).
std::optional<std::string_view> OnlySpec(std::string_view set) {
  std::optional<std::string_view> spec;
  for (;;) {
    const size_t comma = set.find(',');
    const std::string_view element = Trim(set.substr(0, comma));
    if (!element.empty()) {
      if (spec) return std::nullopt;
      spec = element;
    }
    if (comma == std::string_view::npos) return spec;
    set.remove_prefix(comma + 1);
  }
}

}  // namespace

RangeRequest ParseRange(std::string_view header, uint64_t size) {
  constexpr std::string_view kUnit = "bytes=";  // the unit is case-insensitive (§14.1)
  header = Trim(header);
  if (header.size() < kUnit.size() || !EqualsIgnoreCase(header.substr(0, kUnit.size()), kUnit)) {
    return {};
  }
  const std::optional<std::string_view> spec = OnlySpec(header.substr(kUnit.size()));
  const size_t dash = spec ? spec->find('-') : std::string_view::npos;
  if (dash == std::string_view::npos) return {};
  const std::string_view first_text = spec->substr(0, dash), last_text = spec->substr(dash + 1);
  if (first_text.empty()) {
    // A suffix: the last n bytes, all of them when there are fewer.
    const std::optional<uint64_t> n = Digits(last_text);
    if (!n) return {};
    if (*n == 0 || size == 0) return {RangeRequest::kUnsatisfiable};
    return {RangeRequest::kPartial, size - std::min(*n, size), size - 1};
  }
  const std::optional<uint64_t> first = Digits(first_text);
  const std::optional<uint64_t> last = last_text.empty() ? UINT64_MAX : Digits(last_text);
  if (!first || !last || *last < *first) return {};  // invalid: ignored, not unsatisfiable
  if (*first >= size) return {RangeRequest::kUnsatisfiable};
  return {RangeRequest::kPartial, *first, std::min(*last, size - 1)};
}

std::string ContentRange(const RangeRequest& range, uint64_t size) {
  if (range.kind == RangeRequest::kPartial) {
    return "bytes " + std::to_string(range.first) + "-" + std::to_string(range.last) + "/" +
           std::to_string(size);
  }
  return "bytes */" + std::to_string(size);
}

bool AcceptsGzip(std::string_view accept_encoding) {
  std::optional<bool> gzip, any;
  size_t from = 0;
  while (from <= accept_encoding.size()) {
    size_t comma = accept_encoding.find(',', from);
    if (comma == std::string_view::npos) comma = accept_encoding.size();
    std::string_view item = accept_encoding.substr(from, comma - from);
    from = comma + 1;
    // "coding" or "coding;q=0.5" (with optional whitespace around each part).
    const size_t semi = item.find(';');
    std::string coding(Trim(item.substr(0, semi)));
    std::transform(coding.begin(), coding.end(), coding.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    if (coding.empty()) continue;
    double weight = 1;
    if (semi != std::string_view::npos) {
      std::string_view param = Trim(item.substr(semi + 1));
      if (param.size() > 2 && (param[0] == 'q' || param[0] == 'Q') && param[1] == '=') {
        try {
          weight = std::stod(std::string(param.substr(2)));
        } catch (const std::exception&) {
          weight = 1;
        }
      }
    }
    if (coding == "gzip" || coding == "x-gzip") gzip = gzip.value_or(false) || weight > 0;
    if (coding == "*") any = weight > 0;
  }
  return gzip ? *gzip : any.value_or(false);
}

std::string StrongETag(std::string_view hex) {
  std::string tag(1, '"');
  tag.append(hex).push_back('"');
  return tag;
}

bool NoneMatch(std::string_view if_none_match, std::string_view etag) {
  std::string_view rest = Trim(if_none_match);
  if (rest == "*") return true;
  // A list of entity tags: each is W/ (ignored by the weak comparison) and a quoted opaque tag,
  // which holds no quote.
  for (;;) {
    while (!rest.empty() && (rest.front() == ',' || rest.front() == ' ' || rest.front() == '\t')) {
      rest.remove_prefix(1);
    }
    if (rest.substr(0, 2) == "W/") rest.remove_prefix(2);
    if (rest.empty() || rest.front() != '"') return false;
    const size_t close = rest.find('"', 1);
    if (close == std::string_view::npos) return false;
    if (rest.substr(0, close + 1) == etag) return true;
    rest.remove_prefix(close + 1);
  }
}

std::string ReprDigestSha256(std::string_view hex) {
  constexpr size_t kBytes = 32;
  if (hex.size() != 2 * kBytes) return "";
  unsigned char raw[kBytes];
  for (size_t i = 0; i < kBytes; ++i) {
    int byte = 0;
    for (char c : hex.substr(2 * i, 2)) {
      const int nibble = c >= '0' && c <= '9'   ? c - '0'
                         : c >= 'a' && c <= 'f' ? c - 'a' + 10
                         : c >= 'A' && c <= 'F' ? c - 'A' + 10
                                                : -1;
      if (nibble < 0) return "";
      byte = byte * 16 + nibble;
    }
    raw[i] = static_cast<unsigned char>(byte);
  }
  unsigned char base64[4 * ((kBytes + 2) / 3) + 1];  // EVP_EncodeBlock ends it with a NUL
  EVP_EncodeBlock(base64, raw, kBytes);
  return "sha-256=:" + std::string(reinterpret_cast<const char*>(base64)) + ":";
}

}  // namespace needlerl::server
