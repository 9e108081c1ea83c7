#include "server/http/http_guard.h"

#include <arpa/inet.h>
#include <httplib.h>

#include <algorithm>
#include <cctype>
#include <regex>

#include "server/common/json_text.h"

namespace needlerl::server {

namespace {

std::string Lower(std::string text) {
  std::transform(text.begin(), text.end(), text.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return text;
}

bool IsIpLiteral(const std::string& host) {
  unsigned char buffer[16];
  return ::inet_pton(AF_INET, host.c_str(), buffer) == 1 ||
         ::inet_pton(AF_INET6, host.c_str(), buffer) == 1;
}

bool HostAllowed(const std::string& host_header, const GuardOptions& options) {
  if (host_header.empty()) return true;  // HTTP/1.0 without Host: not a browser
  const std::string host = HostName(host_header);
  if (IsIpLiteral(host) || host == "localhost") return true;
  if (host.size() > 10 && host.compare(host.size() - 10, 10, ".localhost") == 0) return true;
  return std::any_of(options.server_names.begin(), options.server_names.end(),
                     [&](const std::string& name) { return Lower(name) == host; });
}

bool OriginAllowed(const std::string& origin, const std::string& host_header,
                   const GuardOptions& options) {
  if (OriginListed(origin, options)) return true;
  // Same origin: the page was served by this daemon under the name it now sends to.
  const std::string lower = Lower(origin);
  for (const char* scheme : {"http://", "https://"}) {
    if (lower.rfind(scheme, 0) == 0)
      return lower.substr(std::string(scheme).size()) == Lower(host_header);
  }
  return false;
}

bool SameToken(const std::string& a, const std::string& b) {
  // Constant time, so the token cannot be guessed byte by byte from response times.
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i] ^ b[i]);
  return diff == 0;
}

// The framing of the body, before any of it is read.
std::optional<Refusal> CheckFraming(const httplib::Request& req, const GuardOptions& options) {
  if (req.has_header("Transfer-Encoding")) {
    return Refusal{Status(ErrorCode::kLengthRequired,
                          "Transfer-Encoding is not accepted; send the body with a Content-Length"),
                   true};
  }
  if (!req.has_header("Content-Length")) return std::nullopt;
  const std::string length = req.get_header_value("Content-Length");
  if (length.empty() || length.size() > 18 ||
      length.find_first_not_of("0123456789") != std::string::npos ||
      req.get_header_value_count("Content-Length") != 1) {
    return Refusal{Status(ErrorCode::kInvalidHeader,
                          "Content-Length: must be one decimal number of bytes, got \"" +
                              BriefText(length, 24) + "\""),
                   true};
  }
  const size_t limit =
      IsUploadRoute(req.method, req.path) ? options.upload_limit : options.body_limit;
  if (std::stoull(length) > limit) {
    return Refusal{
        Status(ErrorCode::kBodyTooLarge,
               "request body of " + length + " bytes exceeds " + std::to_string(limit) + " bytes"),
        true};
  }
  return std::nullopt;
}

bool HasBody(const httplib::Request& req) {
  const std::string length = req.get_header_value("Content-Length");
  return !length.empty() && length.find_first_not_of('0') != std::string::npos;
}

}  // namespace

std::string HostName(const std::string& authority) {
  std::string host = Lower(authority);
  if (!host.empty() && host.front() == '[') {
    size_t close = host.find(']');
    return close == std::string::npos ? host : host.substr(1, close - 1);
  }
  size_t colon = host.find(':');
  if (colon != std::string::npos && host.find(':', colon + 1) == std::string::npos) {
    host = host.substr(0, colon);
  }
  while (!host.empty() && host.back() == '.') host.pop_back();
  return host;
}

bool OriginListed(const std::string& origin, const GuardOptions& options) {
  return std::any_of(options.allowed_origins.begin(), options.allowed_origins.end(),
                     [&](const std::string& allowed) {
                       return allowed == "*" || Lower(allowed) == Lower(origin);
                     });
}

bool IsUploadRoute(const std::string& method, const std::string& path) {
  static const std::regex kUpload(R"(/api/v1/work/\d+/(checkpoints|episode-log|recordings))");
  return method == "POST" && std::regex_match(path, kUpload);
}

std::optional<Refusal> CheckRequest(const httplib::Request& req, const GuardOptions& options) {
  const std::string host = req.get_header_value("Host");
  if (!HostAllowed(host, options)) {
    return Refusal{Status(ErrorCode::kMisdirectedRequest,
                          "Host: \"" + BriefText(host) +
                              "\" is not a name of this daemon (an IP address, localhost or a "
                              "--server-name)"),
                   true};
  }
  if (auto framing = CheckFraming(req, options)) return framing;
  const bool safe = req.method == "GET" || req.method == "HEAD" || req.method == "OPTIONS";
  if (!safe && req.has_header("Origin") &&
      !OriginAllowed(req.get_header_value("Origin"), host, options)) {
    return Refusal{Status(ErrorCode::kForbiddenOrigin,
                          "Origin: \"" + BriefText(req.get_header_value("Origin")) +
                              "\" may not change this daemon's state (see --allow-origin)")};
  }
  // (A CORS preflight carries no credentials; OPTIONS serves nothing else.)
  if (!options.token.empty() && req.method != "OPTIONS" && req.path.rfind("/api/", 0) == 0) {
    const std::string auth = req.get_header_value("Authorization");
    if (auth.rfind("Bearer ", 0) != 0 || !SameToken(auth.substr(7), options.token)) {
      return Refusal{Status(ErrorCode::kUnauthorized,
                            "a valid 'Authorization: Bearer <token>' header is required")};
    }
  }
  if (!safe && HasBody(req) && !IsUploadRoute(req.method, req.path)) {
    std::string type = Lower(req.get_header_value("Content-Type"));
    type = type.substr(0, type.find(';'));
    while (!type.empty() && type.back() == ' ') type.pop_back();
    if (type != "application/json") {
      return Refusal{Status(ErrorCode::kUnsupportedMediaType,
                            "Content-Type: must be application/json, got \"" +
                                BriefText(req.get_header_value("Content-Type")) + "\""),
                     true};
    }
  }
  return std::nullopt;
}

}  // namespace needlerl::server
