// A seeded fuzzer against a real server on a free port: hostile bodies, paths and queries, request
// framing and methods, a few hundred requests per category (NEEDLERL_FUZZ_CASES overrides the
// count; NEEDLERL_FUZZ_SEED the seed). Every answer must come, within a bound, with a status below
// 500, and every error in the shared shape without the parser's or an exception's text.
#include <httplib.h>

#include <algorithm>
#include <cstdlib>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/server/raw_http.h"
#include "tests/server/server_fixture.h"

namespace needlerl::server {
namespace {

using nlohmann::json;

int Cases() {
  const char* env = std::getenv("NEEDLERL_FUZZ_CASES");
  return env ? std::max(1, std::atoi(env)) : 300;
}

// Values a hostile client would try, as JSON text.
const std::vector<std::string> kNastyValues = {"1e400",
                                               "-1e400",
                                               "99999999999999999999999",
                                               "-0",
                                               "1.5",
                                               "null",
                                               "true",
                                               "\"\"",
                                               "\"\\u0000\"",
                                               "\"\\ud800\"",
                                               "\"\xff\xfe\"",
                                               "\"\xc3\"",
                                               "\"\xed\xa0\x80\"",
                                               "[]",
                                               "{}",
                                               "\"" + std::string(70000, 'a') + "\"",
                                               "18446744073709551616",
                                               "-9223372036854775809",
                                               "{\"job\": 1}",
                                               "{\"checkpoint\": -1}",
                                               "[1, 2, 3]",
                                               "\"paper\"",
                                               "\"smoke\"",
                                               "0",
                                               "-1"};
const std::vector<std::string> kKeys = {"kind",
                                        "name",
                                        "preset",
                                        "seed",
                                        "config",
                                        "prior",
                                        "variants",
                                        "seeds",
                                        "depends_on",
                                        "priority",
                                        "max_attempts",
                                        "checkpoint",
                                        "episodes",
                                        "record_episodes",
                                        "task",
                                        "variant",
                                        "steps",
                                        "checkpoint_every",
                                        "total_steps",
                                        "\xff",
                                        ""};

class FuzzTest : public ServerFixture {
 protected:
  void ConfigureApi(ApiOptions& options) override {
    options.body_limit = 1 << 20;  // the daemon's
  }

  std::string Pick(const std::vector<std::string>& list) {
    return list[std::uniform_int_distribution<size_t>(0, list.size() - 1)(rng_)];
  }
  int Int(int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng_); }

  // A JSON-ish body: a spec with nasty values, nesting of any depth, or a mutated valid spec.
  std::string Body() {
    switch (Int(0, 4)) {
      case 0: {
        std::string out = "{\"kind\": " + Pick({"\"prior\"", "\"target\"", "\"ablation\"",
                                                "\"eval\"", "\"x\"", "1e400"});
        for (int i = Int(0, 5); i > 0; --i)
          out += ", \"" + Pick(kKeys) + "\": " + Pick(kNastyValues);
        return out + "}";
      }
      case 1: {
        int depth = Int(1, 3) == 1 ? Int(60, 70) : Int(1, 200000);
        std::string open = Int(0, 1) ? "[" : "{\"a\":";
        std::string close = open == "[" ? "]" : "}";
        std::string out;
        for (int i = 0; i < depth && out.size() < 900000; ++i) out += open;
        size_t n = out.size() / open.size();
        out += "1";
        for (size_t i = 0; i < n; ++i) out += close;
        return R"({"kind":"prior","config":)" + out + "}";
      }
      case 2: {
        std::string out = R"({"kind": "prior", "preset": "smoke", "config": {"steps": 20}})";
        for (int i = Int(1, 6); i > 0; --i) {
          size_t at = static_cast<size_t>(Int(0, static_cast<int>(out.size()) - 1));
          int op = Int(0, 2);
          if (op == 0) out[at] = static_cast<char>(Int(0, 255));
          if (op == 1) out.insert(at, 1, static_cast<char>(Int(0, 255)));
          if (op == 2) out.erase(at, 1);
        }
        return out;
      }
      case 3: {
        std::string out(static_cast<size_t>(Int(0, 300)), '\0');
        for (char& c : out) c = static_cast<char>(Int(0, 255));
        return out;
      }
      default:
        return "{\"kind\": \"target\", \"prior\": " + Pick(kNastyValues) +
               ", \"variant\": " + Pick(kNastyValues) + "}";
    }
  }

  std::string PercentBytes() {
    std::string out;
    for (int i = Int(1, 4); i > 0; --i) {
      char hex[4];
      std::snprintf(hex, sizeof hex, "%%%02x", Int(0, 255));
      out += hex;
    }
    return out;
  }

  std::string Target() {
    static const std::vector<std::string> kRoutes = {"/api/v1/jobs",
                                                     "/api/v1/jobs/1",
                                                     "/api/v1/jobs/1/metrics",
                                                     "/api/v1/jobs/1/events",
                                                     "/api/v1/jobs/1/checkpoints",
                                                     "/api/v1/checkpoints/1",
                                                     "/api/v1/jobs/1/report",
                                                     "/api/v1/jobs/1/episodes",
                                                     "/api/v1/info",
                                                     "/healthz",
                                                     "/metrics",
                                                     "/",
                                                     "/index.html",
                                                     "/api/v1/work/1/start",
                                                     "/api/v1/work/1/progress",
                                                     "/api/v1/work/1/checkpoints",
                                                     "/api/v1/work/1/episode-log",
                                                     "/api/v1/work/1/finish",
                                                     "/api/v1/jobs/1/cancel",
                                                     "/api/v1/jobs/1/retry",
                                                     "/../etc/passwd",
                                                     "/%2e%2e/%2e%2e/etc/passwd",
                                                     "/api/v2/x"};
    std::string path = Pick(kRoutes);
    if (Int(0, 3) == 0) path += "/" + PercentBytes();
    if (Int(0, 4) == 0) path.replace(path.find_last_of('/') + 1, std::string::npos, PercentBytes());
    if (Int(0, 1)) {
      static const std::vector<std::string> kParams = {
          "max_points", "from",  "to",     "names",         "state", "kind",
          "limit",      "after", "parent", "last_event_id", "step",  "offset"};
      static const std::vector<std::string> kValues = {"0",
                                                       "-1",
                                                       "1",
                                                       "2",
                                                       "100001",
                                                       "99999999999999999999",
                                                       "%ff",
                                                       "abc",
                                                       "",
                                                       "1e3",
                                                       "eval/success_rate",
                                                       "running",
                                                       "1-1",
                                                       "%00"};
      path += "?";
      for (int i = Int(1, 3); i > 0; --i) {
        path += Pick(kParams) + "=" + (Int(0, 3) ? Pick(kValues) : PercentBytes()) + "&";
      }
    }
    return path;
  }

  std::string Headers() {
    static const std::vector<std::string> kLines = {
        "Content-Type: application/json\r\n",
        "Content-Type: text/plain\r\n",
        "Content-Type: application/x-www-form-urlencoded\r\n",
        "Content-Type: multipart/form-data; boundary=x\r\n",
        "Origin: http://evil.example\r\n",
        "Origin: null\r\n",
        "Range: bytes=999999999-\r\n",
        "Range: bytes=x\r\n",
        "Range: bytes=0-1,2-3\r\n",
        "Expect: 100-continue\r\n",
        "Connection: close\r\n",
        "Accept-Encoding: gzip, br\r\n",
        "X-Needlerl-Owner: slurm:x\r\n",
        "X-Needlerl-Attempt: 99999999999\r\n",
        "Idempotency-Key: \xff\r\n",
        "Last-Event-ID: 99999999999999999999-1\r\n",
        "Authorization: Bearer wrong\r\n"};
    std::string out;
    for (int i = Int(0, 3); i > 0; --i) out += Pick(kLines);
    return out;
  }

  // Sends one complete request and checks its answer.
  void Check(const std::string& request, const std::string& what) {
    RawResponse r = RawExchange(port_, request, std::chrono::seconds(10));
    ++requests_;
    max_seconds_ = std::max(max_seconds_, r.seconds);
    ASSERT_GT(r.status, 0) << what << ": no answer";
    EXPECT_LT(r.status, 500) << what << "\n" << r.head << "\n" << r.body.substr(0, 300);
    EXPECT_LT(r.seconds, 2.0) << what;
    EXPECT_EQ(r.head.find("EXCEPTION"), std::string::npos) << what << "\n" << r.head;
    // (A body compressed for an Accept-Encoding is not looked into.)
    const bool opaque = r.head.find("text/event-stream") != std::string::npos ||
                        r.head.find("Content-Encoding: ") != std::string::npos;
    if (r.status >= 400 && !opaque && request.rfind("HEAD ", 0) != 0) {
      json body = json::parse(r.body, nullptr, false);
      ASSERT_TRUE(body.is_object() && body.contains("error"))
          << what << ": " << request.substr(0, 300) << "\n"
          << r.head;
      EXPECT_TRUE(body["error"]["code"].is_string()) << r.body;
      const std::string message = body["error"].value("message", "");
      EXPECT_LE(message.size(), 400u) << what;
      EXPECT_EQ(message.find("json.exception"), std::string::npos) << what << ": " << message;
    }
  }

  std::string Auth() { return std::string("Authorization: Bearer ") + kToken + "\r\n"; }
  std::string Host() { return "Host: 127.0.0.1:" + std::to_string(port_) + "\r\n"; }

  void RunCategory(const std::function<std::string()>& make, const std::string& name) {
    for (int i = 0; i < Cases() && !HasFatalFailure(); ++i)
      Check(make(), name + " #" + std::to_string(i));
    auto res = client_->Get("/healthz");
    ASSERT_TRUE(res && res->status == 200) << "the server stopped answering after " << name;
  }

  std::mt19937 rng_{static_cast<std::mt19937::result_type>(
      std::getenv("NEEDLERL_FUZZ_SEED") ? std::atoi(std::getenv("NEEDLERL_FUZZ_SEED")) : 16)};

  // The four categories of request, one per call.
  // Bodies: specs with nasty values, deep nesting, mutations, random bytes.
  std::string BodyRequest() {
    std::string body = Body();
    return "POST /api/v1/jobs HTTP/1.1\r\n" + Host() + Auth() +
           "Content-Type: application/json\r\nContent-Length: " + std::to_string(body.size()) +
           "\r\n\r\n" + body;
  }
  // Paths and queries: every route, percent-encoded bytes, bad parameters.
  std::string PathRequest() {
    return "GET " + Target() + " HTTP/1.1\r\n" + Host() + Auth() + Headers() + "\r\n";
  }
  // Framing: Content-Length and Transfer-Encoding of every kind, with bodies to match.
  std::string FramingRequest() {
    static const std::vector<std::string> kLengths = {
        "0", "5", "-1", "99999999999999999999", "1073741824", "abc", "5, 5", "", " 5", "+5"};
    // At least as long as any length declared below that is not refused outright, so that no
    // request is left waiting for bytes that never come.
    std::string body = Body().substr(0, 200);
    body.resize(std::max<size_t>(body.size(), 16), ' ');
    std::string framing;
    switch (Int(0, 3)) {
      case 0:
        framing = "Content-Length: " + Pick(kLengths) + "\r\n";
        break;
      case 1:
        framing = "Transfer-Encoding: " + Pick({"chunked", "gzip", "chunked, gzip", "x"}) + "\r\n";
        break;
      case 2:
        framing = "Content-Length: 1\r\nContent-Length: 2\r\n";
        break;
      default:
        framing = "Content-Length: " + std::to_string(body.size()) + "\r\n";
        break;
    }
    std::string method = Pick({"POST", "PUT", "PATCH", "DELETE"});
    return method + " " + Target() + " HTTP/1.1\r\n" + Host() + Auth() + Headers() + framing +
           "\r\n" + body;
  }
  // Methods, hosts and origins on every route, bodies of any type.
  std::string MethodRequest() {
    std::string method = Pick({"GET", "HEAD", "POST", "PUT", "DELETE", "OPTIONS", "PATCH", "TRACE",
                               "CONNECT", "BREW", "get"});
    std::string host = Int(0, 2) ? Host()
                                 : "Host: " +
                                       Pick({"attacker.example", "localhost", "[::1]:1", "\xff",
                                             "127.0.0.1.evil.example", ""}) +
                                       "\r\n";
    std::string body = Int(0, 1) ? Body().substr(0, 1000) : "";
    std::string version = Int(0, 9) ? "HTTP/1.1" : Pick({"HTTP/1.0", "HTTP/2", "HTTP/9"});
    return method + " " + Target() + " " + version + "\r\n" + host + Auth() + Headers() +
           "Content-Length: " + std::to_string(body.size()) + "\r\n\r\n" + body;
  }

  int requests_ = 0;
  double max_seconds_ = 0;
};

TEST_F(FuzzTest, HostileInputGetsPromptErrorsInTheErrorShape) {
  RunCategory([&] { return BodyRequest(); }, "body");
  RunCategory([&] { return PathRequest(); }, "path");
  RunCategory([&] { return FramingRequest(); }, "framing");
  RunCategory([&] { return MethodRequest(); }, "method");
  std::cout << "fuzz: " << requests_ << " requests, slowest answer " << max_seconds_ << " s\n";
}

}  // namespace
}  // namespace needlerl::server
