// The daemon's REST API (/api/v1) as `needlerl job` uses it, and nothing else of the daemon:
// JSON requests, a job's Server-Sent Events (resumed with Last-Event-ID after a dropped
// connection) and ranged downloads. Every failure is a Status: the daemon's error body as it
// answered it ({"error": {"code", "message", "field"}}), or kUnavailable when the daemon cannot
// be reached; base/exit_codes.h turns either into the process's exit code.
//
// A request whose connection could not be made is retried with backoff for a while (a daemon
// being restarted); a submission carries an Idempotency-Key, so retrying it never makes two jobs.
//
// Thread safety: an ApiClient is used by one thread.
#ifndef NEEDLERL_CLIENT_API_CLIENT_H_
#define NEEDLERL_CLIENT_API_CLIENT_H_

#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "base/status.h"

namespace httplib {
class Client;
}  // namespace httplib

namespace needlerl::client {

// Where the daemon is and what proves the caller may use it.
struct Connection {
  std::string url = "http://127.0.0.1:8080";  // scheme://host[:port][/prefix]
  std::string token;                          // bearer token; empty: none sent
};

// The connection from the flags, else the environment: --url, else $NEEDLERL_URL, else
// http://127.0.0.1:8080; the token in --token-file, else in $NEEDLERL_TOKEN_FILE, else
// $NEEDLERL_TOKEN, else none. An unusable URL is an invalid_argument error naming --url; a token
// file that cannot be read an io_error naming it.
Result<Connection> ResolveConnection(const std::string& url_flag, const std::string& token_file);

// One Server-Sent Event: its id ("" when it had none), type ("message" when unnamed) and data,
// parsed as JSON (null when the data is not JSON).
struct Event {
  std::string id;
  std::string type;
  nlohmann::json data;
};

// What a ranged download did.
struct DownloadResult {
  int64_t bytes_total = 0;    // the file's size
  int64_t bytes_resumed = 0;  // bytes kept from an earlier, partial download
  std::string sha256;         // the digest the daemon sent (X-Checkpoint-Sha256)
};

class ApiClient {
 public:
  // `retry_for`: how long a request whose connection fails is retried.
  explicit ApiClient(Connection connection,
                     std::chrono::seconds retry_for = std::chrono::seconds(10));
  ~ApiClient();
  ApiClient(const ApiClient&) = delete;
  ApiClient& operator=(const ApiClient&) = delete;

  const std::string& url() const { return connection_.url; }

  // GET `path` (from /api/v1 on, query included): the JSON of a 2xx answer.
  Result<nlohmann::json> Get(const std::string& path);
  // POST `body` (nothing when null) with extra `headers`: the JSON of a 2xx answer (null for an
  // empty one, as a 204 has).
  Result<nlohmann::json> Post(const std::string& path, const nlohmann::json& body = nullptr,
                              const std::map<std::string, std::string>& headers = {});
  // DELETE `path`: OK for a 2xx answer.
  Status Delete(const std::string& path);

  // Reads the event stream at `path`, handing each event to `on_event`, until it returns false
  // (the caller has what it wanted): then true. A stream that ends or drops before that is
  // reopened with Last-Event-ID (the last event's id, kept in `last_event_id`) after a backoff,
  // for as long as the daemon comes back within `reconnect_for` of losing it; with
  // `end_is_done`, a stream the daemon ends (it does once a finished job's events are all sent)
  // is the end too (true). False when `deadline` passed first; an error when the daemon refused
  // the stream or stayed away.
  Result<bool> Follow(const std::string& path, std::string& last_event_id,
                      const std::function<bool(const Event&)>& on_event,
                      std::chrono::seconds reconnect_for,
                      std::optional<std::chrono::steady_clock::time_point> deadline = {},
                      bool end_is_done = false);

  // Downloads `path` into `file` + ".part", continuing a partial one with Range and If-Range
  // (`etag`: the validator the partial bytes were fetched under, kept beside them in
  // `file` + ".part.etag"), checks the whole file's sha256 against the daemon's
  // X-Checkpoint-Sha256 and `want_sha256` (when not empty), then renames it to `file`. A digest
  // that does not match after a resumed download starts it over once; then it is a
  // checksum_mismatch error (the partial file is removed).
  Result<DownloadResult> Download(const std::string& path, const std::string& file,
                                  const std::string& want_sha256);

 private:
  struct Reply;
  // Sends one request through `send`, retrying a connection that could not be made; the reply
  // of the daemon, or unavailable.
  Result<Reply> Send(const std::string& what, const std::function<Reply(httplib::Client&)>& send);
  // One attempt of Download from `offset` bytes of the partial file (0: from scratch).
  Result<DownloadResult> DownloadOnce(const std::string& path, const std::string& part,
                                      const std::string& want_sha256, bool resume);
  std::string Path(const std::string& path) const { return prefix_ + path; }

  Connection connection_;
  std::string prefix_;  // the URL's path, before every request's
  std::chrono::seconds retry_for_;
  std::unique_ptr<httplib::Client> http_;
};

// The daemon's answer as a Status: OK for 2xx; the error body's code, message and field; or,
// for a body that is not the error shape, an error by the HTTP status naming it.
Status StatusOfReply(int http_status, const std::string& body);

}  // namespace needlerl::client

#endif  // NEEDLERL_CLIENT_API_CLIENT_H_
