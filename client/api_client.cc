#include "client/api_client.h"

#include <httplib.h>
#include <openssl/evp.h>
#include <strings.h>

#include <algorithm>
#include <condition_variable>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <mutex>
#include <thread>

namespace needlerl::client {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string Env(const char* name) {
  const char* value = std::getenv(name);
  return value ? value : "";
}

// The token in `path`, without the newline a token file usually ends with.
Result<std::string> ReadTokenFile(const std::string& path, const std::string& source) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return IoError(source + " '" + path + "' cannot be read");
  std::string token((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  while (!token.empty() && (token.back() == '\n' || token.back() == '\r' || token.back() == ' '))
    token.pop_back();
  if (token.empty()) return InvalidArgumentError(source + " '" + path + "' is empty");
  return token;
}

// Splits "scheme://host[:port][/prefix]" into the part httplib connects to and the prefix.
Status SplitUrl(const std::string& url, std::string* origin, std::string* prefix) {
  const bool http = url.rfind("http://", 0) == 0, https = url.rfind("https://", 0) == 0;
  const size_t host_at = http ? 7 : 8;
  if ((!http && !https) || url.size() <= host_at || url[host_at] == '/') {
    return InvalidArgumentError("--url: must be http://HOST[:PORT][/PATH] or https://..., got '" +
                                url + "'");
  }
  const size_t slash = url.find('/', host_at);
  *origin = url.substr(0, slash);
  *prefix = slash == std::string::npos ? "" : url.substr(slash);
  while (!prefix->empty() && prefix->back() == '/') prefix->pop_back();
  return Status::Ok();
}

// The sha256 of a file, in lowercase hex; empty when it cannot be read.
std::string FileSha256(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return "";
  std::unique_ptr<EVP_MD_CTX, decltype(&EVP_MD_CTX_free)> ctx(EVP_MD_CTX_new(), EVP_MD_CTX_free);
  EVP_DigestInit_ex(ctx.get(), EVP_sha256(), nullptr);
  std::vector<char> chunk(1 << 16);
  while (in) {
    in.read(chunk.data(), static_cast<std::streamsize>(chunk.size()));
    if (in.gcount() > 0)
      EVP_DigestUpdate(ctx.get(), chunk.data(), static_cast<size_t>(in.gcount()));
  }
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int length = 0;
  EVP_DigestFinal_ex(ctx.get(), digest, &length);
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  for (unsigned int i = 0; i < length; ++i) {
    out += kHex[digest[i] >> 4];
    out += kHex[digest[i] & 15];
  }
  return out;
}

// Feeds Server-Sent Events text in as it arrives and hands out each whole event.
class EventParser {
 public:
  // False when `on_event` asked to stop.
  bool Feed(const char* data, size_t n, const std::function<bool(Event&)>& on_event) {
    buffer_.append(data, n);
    size_t end;
    while ((end = buffer_.find('\n')) != std::string::npos) {
      std::string line = buffer_.substr(0, end);
      buffer_.erase(0, end + 1);
      if (!line.empty() && line.back() == '\r') line.pop_back();
      if (line.empty()) {
        // A blank line ends an event (comments alone make none).
        if (has_data_) {
          Event event{id_, type_.empty() ? "message" : type_, json::parse(data_, nullptr, false)};
          if (event.data.is_discarded()) event.data = nullptr;
          type_.clear(), data_.clear(), has_data_ = false;
          if (!on_event(event)) return false;
        }
        continue;
      }
      if (line[0] == ':') continue;
      const size_t colon = line.find(':');
      const std::string field = line.substr(0, colon);
      std::string value = colon == std::string::npos ? "" : line.substr(colon + 1);
      if (!value.empty() && value[0] == ' ') value.erase(0, 1);
      if (field == "id") id_ = value;
      if (field == "event") type_ = value;
      if (field == "data") {
        data_ += (has_data_ ? "\n" : "") + value;
        has_data_ = true;
      }
    }
    return true;
  }

 private:
  std::string buffer_, id_, type_, data_;
  bool has_data_ = false;
};

std::string Header(const httplib::Headers& headers, const std::string& name) {
  for (const auto& [key, value] : headers) {
    if (strcasecmp(key.c_str(), name.c_str()) == 0) return value;
  }
  return "";
}

}  // namespace

Result<Connection> ResolveConnection(const std::string& url_flag, const std::string& token_file) {
  Connection c;
  if (!url_flag.empty()) {
    c.url = url_flag;
  } else if (std::string env = Env("NEEDLERL_URL"); !env.empty()) {
    c.url = env;
  }
  while (c.url.size() > 1 && c.url.back() == '/') c.url.pop_back();
  std::string origin, prefix;
  if (Status s = SplitUrl(c.url, &origin, &prefix); !s.ok()) return s;
  if (!token_file.empty()) {
    Result<std::string> token = ReadTokenFile(token_file, "--token-file");
    if (!token.ok()) return token.status();
    c.token = *token;
  } else if (std::string env = Env("NEEDLERL_TOKEN_FILE"); !env.empty()) {
    Result<std::string> token = ReadTokenFile(env, "NEEDLERL_TOKEN_FILE");
    if (!token.ok()) return token.status();
    c.token = *token;
  } else {
    c.token = Env("NEEDLERL_TOKEN");
  }
  return c;
}

Status StatusOfReply(int http_status, const std::string& body) {
  if (http_status >= 200 && http_status < 300) return Status::Ok();
  const json parsed = json::parse(body, nullptr, false);
  if (parsed.is_object() && parsed.contains("error") && parsed["error"].is_object()) {
    const json& e = parsed["error"];
    const std::string name = e.value("code", "");
    ErrorCode code = CodeFromName(name).value_or(ErrorCode::kInternal);
    std::string message = e.value("message", "");
    if (code == ErrorCode::kUnauthorized) {
      message += " (pass --token-file, or set NEEDLERL_TOKEN_FILE or NEEDLERL_TOKEN)";
    }
    return Status(code, message, e.value("field", ""));
  }
  const std::string brief = body.substr(0, 200);
  const ErrorCode code = http_status >= 500   ? ErrorCode::kUnavailable
                         : http_status == 404 ? ErrorCode::kNotFound
                         : http_status == 401 ? ErrorCode::kUnauthorized
                                              : ErrorCode::kHttpError;
  return Status(code, "the daemon answered " + std::to_string(http_status) +
                          (brief.empty() ? "" : ": " + brief));
}

struct ApiClient::Reply {
  int status = 0;
  std::string body;
  httplib::Headers headers;
  httplib::Error error = httplib::Error::Success;
};

ApiClient::ApiClient(Connection connection, std::chrono::seconds retry_for)
    : connection_(std::move(connection)), retry_for_(retry_for) {
  std::string origin;
  SplitUrl(connection_.url, &origin, &prefix_).ok();
  http_ = std::make_unique<httplib::Client>(origin);
  http_->set_connection_timeout(10, 0);
  http_->set_read_timeout(120, 0);
  http_->set_write_timeout(60, 0);
  if (!connection_.token.empty()) http_->set_bearer_token_auth(connection_.token);
}

ApiClient::~ApiClient() = default;

Result<ApiClient::Reply> ApiClient::Send(const std::string& what,
                                         const std::function<Reply(httplib::Client&)>& send) {
  const auto deadline = std::chrono::steady_clock::now() + retry_for_;
  auto pause = std::chrono::milliseconds(200);
  while (true) {
    Reply reply = send(*http_);
    // Only a connection that was never made is retried: the request cannot have been acted on.
    if (reply.error != httplib::Error::Connection) {
      if (reply.error == httplib::Error::Success) return reply;
      return Status(ErrorCode::kUnavailable, what + ": the daemon at " + connection_.url +
                                                 " did not answer (" +
                                                 httplib::to_string(reply.error) + ")");
    }
    if (std::chrono::steady_clock::now() + pause > deadline) {
      return Status(ErrorCode::kUnavailable,
                    what + ": cannot reach the daemon at " + connection_.url +
                        " (connection refused or timed out; is `needlerl serve` running? "
                        "--url or NEEDLERL_URL names another)");
    }
    std::this_thread::sleep_for(pause);  // backoff before the next attempt
    pause = std::min(pause * 2, std::chrono::milliseconds(2000));
  }
}

namespace {

// A reply from httplib's result.
template <typename Reply>
Reply ToReply(const httplib::Result& res) {
  Reply reply;
  reply.error = res.error();
  if (res) {
    reply.status = res->status;
    reply.body = res->body;
    reply.headers = res->headers;
  }
  return reply;
}

Result<json> JsonOf(const std::string& what, int status, const std::string& body) {
  if (Status s = StatusOfReply(status, body); !s.ok()) return s;
  if (body.empty()) return json(nullptr);
  json parsed = json::parse(body, nullptr, false);
  if (parsed.is_discarded()) {
    return Status(ErrorCode::kUnavailable, what + ": the daemon's answer is not JSON");
  }
  return parsed;
}

}  // namespace

Result<json> ApiClient::Get(const std::string& path) {
  Result<Reply> reply = Send("GET " + path, [&](httplib::Client& http) {
    return ToReply<Reply>(http.Get(Path(path).c_str()));
  });
  if (!reply.ok()) return reply.status();
  return JsonOf("GET " + path, reply->status, reply->body);
}

Result<json> ApiClient::Post(const std::string& path, const json& body,
                             const std::map<std::string, std::string>& headers) {
  httplib::Headers h(headers.begin(), headers.end());
  const std::string text = body.is_null() ? "" : body.dump();
  Result<Reply> reply = Send("POST " + path, [&](httplib::Client& http) {
    return ToReply<Reply>(body.is_null()
                              ? http.Post(Path(path).c_str(), h, "", "")
                              : http.Post(Path(path).c_str(), h, text, "application/json"));
  });
  if (!reply.ok()) return reply.status();
  return JsonOf("POST " + path, reply->status, reply->body);
}

Status ApiClient::Delete(const std::string& path) {
  Result<Reply> reply = Send("DELETE " + path, [&](httplib::Client& http) {
    return ToReply<Reply>(http.Delete(Path(path).c_str()));
  });
  if (!reply.ok()) return reply.status();
  return StatusOfReply(reply->status, reply->body);
}

namespace {

// Calls http.stop() at `deadline` unless destroyed first (a Follow that ended in time).
class Watchdog {
 public:
  Watchdog(httplib::Client& http, std::optional<std::chrono::steady_clock::time_point> deadline)
      : http_(http) {
    if (!deadline) return;
    thread_ = std::thread([this, at = *deadline] {
      std::unique_lock<std::mutex> lock(mu_);
      if (!cv_.wait_until(lock, at, [this] { return done_; })) {
        fired_ = true;
        http_.stop();
      }
    });
  }
  ~Watchdog() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      done_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
  }
  bool fired() {
    std::lock_guard<std::mutex> lock(mu_);
    return fired_;
  }

 private:
  httplib::Client& http_;
  std::mutex mu_;
  std::condition_variable cv_;
  bool done_ = false, fired_ = false;
  std::thread thread_;
};

}  // namespace

Result<bool> ApiClient::Follow(const std::string& path, std::string& last_event_id,
                               const std::function<bool(const Event&)>& on_event,
                               std::chrono::seconds reconnect_for,
                               std::optional<std::chrono::steady_clock::time_point> deadline,
                               bool end_is_done) {
  auto lost_since = std::chrono::steady_clock::now();
  auto pause = std::chrono::milliseconds(200);
  while (true) {
    bool stopped = false;
    int status = 0;
    std::string error_body;
    EventParser parser;
    httplib::Headers headers = {{"Accept", "text/event-stream"}};
    if (!last_event_id.empty()) headers.emplace("Last-Event-ID", last_event_id);
    Watchdog watchdog(*http_, deadline);
    const httplib::Result res = http_->Get(
        Path(path).c_str(), headers,
        [&](const httplib::Response& response) {
          status = response.status;
          if (status == 200) lost_since = std::chrono::steady_clock::now();
          return true;
        },
        [&](const char* data, size_t n) {
          if (status != 200) {
            error_body.append(data, n);
            return true;
          }
          return parser.Feed(data, n, [&](Event& event) {
            if (!event.id.empty()) last_event_id = event.id;
            pause = std::chrono::milliseconds(200);
            if (!on_event(event)) stopped = true;
            return !stopped;
          });
        });
    if (stopped) return true;
    if (watchdog.fired()) return false;
    // The daemon ended the stream itself (a finished job, everything sent).
    if (end_is_done && res && status == 200) return true;
    if (status != 0 && status != 200) {
      Status refused = StatusOfReply(status, error_body);
      // A full stream table clears as other streams end: wait for a slot as for a restart.
      if (refused.code() != ErrorCode::kTooManyStreams &&
          refused.code() != ErrorCode::kUnavailable) {
        return refused;
      }
    }
    // The stream ended before the caller had what it wanted (a daemon stopping, or gone):
    // reconnect from the last event, unless the daemon has been away too long.
    const auto now = std::chrono::steady_clock::now();
    if (now - lost_since > reconnect_for) {
      return Status(ErrorCode::kUnavailable,
                    "GET " + path + ": the event stream from " + connection_.url +
                        " was lost and the daemon did not come back within " +
                        std::to_string(reconnect_for.count()) + " s");
    }
    if (deadline && now + pause >= *deadline) return false;
    std::this_thread::sleep_for(pause);  // backoff before reconnecting
    pause = std::min(pause * 2, std::chrono::milliseconds(5000));
  }
}

Result<DownloadResult> ApiClient::Download(const std::string& path, const std::string& file,
                                           const std::string& want_sha256) {
  const std::string part = file + ".part";
  std::error_code ec;
  const bool had_part = fs::exists(part, ec) && fs::file_size(part, ec) > 0;
  Result<DownloadResult> result = DownloadOnce(path, part, want_sha256, had_part);
  if (!result.ok() && had_part && result.status().code() == ErrorCode::kChecksumMismatch) {
    result = DownloadOnce(path, part, want_sha256, false);  // the kept bytes were not these
  }
  if (!result.ok()) return result;
  fs::rename(part, file, ec);
  fs::remove(part + ".etag", ec);
  if (ec) return IoError("cannot rename '" + part + "' to '" + file + "': " + ec.message());
  return result;
}

namespace {

// Whether the file `part` downloaded from `path` is whole: a 206 answer continued it at `offset`
// (its Content-Range says so), and the file hashes to each non-empty digest of `wants` (the
// daemon's header, the caller's); on a digest mismatch the file and its ETag are removed, so that
// the next try starts over.
Status CheckReceived(const std::string& path, const std::string& part, int status, int64_t offset,
                     const std::string& content_range, std::initializer_list<std::string> wants) {
  if (status == 206 && content_range.rfind("bytes " + std::to_string(offset) + "-", 0) != 0) {
    return Status(ErrorCode::kChecksumMismatch, "GET " + path + ": the daemon resumed at '" +
                                                    content_range + "', not byte " +
                                                    std::to_string(offset));
  }
  const std::string got = FileSha256(part);
  for (const std::string& want : wants) {
    if (!want.empty() && got != want) {
      std::error_code ec;
      fs::remove(part, ec);
      fs::remove(part + ".etag", ec);
      return Status(ErrorCode::kChecksumMismatch, "GET " + path + ": the file's sha256 is " + got +
                                                      ", the checkpoint's is " + want);
    }
  }
  return Status::Ok();
}

}  // namespace

Result<DownloadResult> ApiClient::DownloadOnce(const std::string& path, const std::string& part,
                                               const std::string& want_sha256, bool resume) {
  std::error_code ec;
  const std::string etag_file = part + ".etag";
  int64_t offset = resume ? static_cast<int64_t>(fs::file_size(part, ec)) : 0;
  std::string etag;
  if (resume) std::getline(std::ifstream(etag_file), etag);
  if (ec || etag.empty()) offset = 0;  // bytes of unknown origin are not continued
  httplib::Headers headers;
  if (offset > 0) {
    headers.emplace("Range", "bytes=" + std::to_string(offset) + "-");
    headers.emplace("If-Range", etag);
  }
  std::ofstream out;
  int status = 0;
  std::string error_body, sha256, content_range;
  httplib::Result res = http_->Get(
      Path(path).c_str(), headers,
      [&](const httplib::Response& response) {
        status = response.status;
        if (status != 200 && status != 206) return true;
        sha256 = Header(response.headers, "X-Checkpoint-Sha256");
        content_range = Header(response.headers, "Content-Range");
        // 206 continues the partial file; 200 (the file changed, or no range) starts it over.
        const bool append = status == 206;
        if (!append) offset = 0;
        out.open(part,
                 append ? std::ios::binary | std::ios::app : std::ios::binary | std::ios::trunc);
        std::ofstream(etag_file, std::ios::trunc) << Header(response.headers, "ETag") << "\n";
        return static_cast<bool>(out);
      },
      [&](const char* data, size_t n) {
        if (status != 200 && status != 206) {
          error_body.append(data, n);
          return true;
        }
        out.write(data, static_cast<std::streamsize>(n));
        return static_cast<bool>(out);
      });
  if (!res && res.error() != httplib::Error::Canceled) {
    return Status(ErrorCode::kUnavailable, "GET " + path + ": the download from " +
                                               connection_.url + " was cut off (" +
                                               httplib::to_string(res.error()) +
                                               "); run the same command again to continue it");
  }
  if (status != 200 && status != 206) return StatusOfReply(status, error_body);
  out.close();
  if (!out) return IoError("cannot write '" + part + "'");
  if (Status checked =
          CheckReceived(path, part, status, offset, content_range, {sha256, want_sha256});
      !checked.ok()) {
    return checked;
  }
  DownloadResult result;
  result.bytes_total = static_cast<int64_t>(fs::file_size(part, ec));
  result.bytes_resumed = status == 206 ? offset : 0;
  result.sha256 = sha256;
  return result;
}

}  // namespace needlerl::client
