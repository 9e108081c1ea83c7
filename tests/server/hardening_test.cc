// The daemon against hostile clients, hostile web pages and held connections: one test per
// defect of issue 16 (numbered as there), against a real server on a free port.
#include <httplib.h>
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/server/raw_http.h"
#include "tests/server/server_fixture.h"

namespace needlerl::server {
namespace {

using nlohmann::json;
using std::chrono::milliseconds;

class HardeningTest : public ServerFixture {
 protected:
  // A request with the token and the given extra header lines (each ending in \r\n).
  std::string Request(const std::string& method, const std::string& target,
                      const std::string& headers = "", const std::string& body = "") {
    return method + " " + target + " HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(port_) +
           "\r\nAuthorization: Bearer " + kToken + "\r\n" + headers +
           (body.empty() ? "" : "Content-Length: " + std::to_string(body.size()) + "\r\n") +
           "\r\n" + body;
  }
  std::string JsonPost(const std::string& target, const std::string& body,
                       const std::string& headers = "") {
    return Request("POST", target, "Content-Type: application/json\r\n" + headers, body);
  }
  // The answer is in the error shape with `code`, its message short and free of parser text.
  static void ExpectError(const RawResponse& r, int status, const std::string& code) {
    EXPECT_EQ(r.status, status) << r.head << "\n" << r.body;
    EXPECT_EQ(r.head.find("EXCEPTION_WHAT"), std::string::npos) << r.head;
    json body = json::parse(r.body, nullptr, false);
    ASSERT_TRUE(body.is_object()) << r.body;
    EXPECT_EQ(body["error"]["code"], code) << r.body;
    const std::string message = body["error"].value("message", "");
    EXPECT_LE(message.size(), 400u) << message;
    EXPECT_EQ(message.find("json.exception"), std::string::npos) << message;
  }
  bool Healthy() {
    auto res = client_->Get("/healthz");
    return res && res->status == 200;
  }
};

// 1. A 200 kB body nested 100,000 deep crashed the daemon (stack overflow); at depth 10,000 the
// 400 echoed the whole value.
class DaemonBodyLimitTest : public HardeningTest {
  void ConfigureApi(ApiOptions& options) override { options.body_limit = 1 << 20; }
};

TEST_F(DaemonBodyLimitTest, D1DeepNestingIsRefusedWithAShortMessage) {
  const std::string deep = std::string(100000, '[') + std::string(100000, ']');
  ExpectError(RawExchange(port_, JsonPost("/api/v1/jobs", deep)), 400, "malformed_json");
  std::string name_nest =
      R"({"kind":"prior","name":)" + std::string(100000, '[') + std::string(100000, ']') + "}";
  ExpectError(RawExchange(port_, JsonPost("/api/v1/jobs", name_nest)), 400, "malformed_json");
  std::string config = R"({"kind":"prior","config":)";
  for (int i = 0; i < 10000; ++i) config += R"({"a":)";
  config += "1" + std::string(10000, '}') + "}";
  ExpectError(RawExchange(port_, JsonPost("/api/v1/jobs", config)), 400, "malformed_json");
  // Under the depth limit, a wrong value is named by a short prefix only.
  std::string wide = R"({"kind":"prior","name":[1)";
  for (int i = 0; i < 20000; ++i) wide += ",1";
  wide += "]}";
  ExpectError(RawExchange(port_, JsonPost("/api/v1/jobs", wide)), 400, "invalid_spec");
  EXPECT_TRUE(Healthy());
}

// 2. A cross-origin page could submit and cancel with Content-Type text/plain (no preflight), and
// a rebound DNS name could read everything.
TEST_F(HardeningTest, D2CrossSiteRequestsAndForeignHostsAreRefused) {
  const std::string spec = R"({"kind":"prior","config":{"steps":5}})";
  ExpectError(
      RawExchange(port_, Request("POST", "/api/v1/jobs", "Content-Type: text/plain\r\n", spec)),
      415, "unsupported_media_type");
  ExpectError(RawExchange(port_, Request("POST", "/api/v1/jobs",
                                         "Content-Type: application/x-www-form-urlencoded\r\n",
                                         std::string(9000, 'a'))),
              415, "unsupported_media_type");
  ExpectError(RawExchange(port_, JsonPost("/api/v1/jobs", spec, "Origin: http://evil.example\r\n")),
              403, "forbidden_origin");
  ExpectError(RawExchange(port_, Request("POST", "/api/v1/jobs/1/cancel", "Origin: null\r\n")), 403,
              "forbidden_origin");
  std::string rebound =
      "GET /api/v1/jobs HTTP/1.1\r\nHost: attacker.example:8080\r\n"
      "Authorization: Bearer " +
      std::string(kToken) + "\r\n\r\n";
  ExpectError(RawExchange(port_, rebound), 421, "misdirected_request");
  EXPECT_EQ(Get("/api/v1/jobs")["jobs"].size(), 0u);  // nothing was submitted
  // The daemon's own pages (Origin = the Host they were loaded from) and localhost still work.
  const std::string own = "Origin: http://127.0.0.1:" + std::to_string(port_) + "\r\n";
  EXPECT_EQ(RawExchange(port_, JsonPost("/api/v1/jobs", spec, own)).status, 201);
  std::string local =
      "GET /healthz HTTP/1.1\r\nHost: localhost:" + std::to_string(port_) + "\r\n\r\n";
  EXPECT_EQ(RawExchange(port_, local).status, 200);
}

class AllowOriginTest : public HardeningTest {
  void ConfigureApi(ApiOptions& options) override {
    options.allowed_origins = {"http://tools.example:3000"};
    options.server_names = {"needlerl.internal"};
  }
};

TEST_F(AllowOriginTest, D2AnAllowedOriginAndServerNameWork) {
  const std::string origin = "Origin: http://tools.example:3000\r\n";
  RawResponse preflight =
      RawExchange(port_, "OPTIONS /api/v1/jobs HTTP/1.1\r\nHost: 127.0.0.1\r\n" + origin +
                             "Access-Control-Request-Method: POST\r\n\r\n");
  EXPECT_EQ(preflight.status, 204);
  EXPECT_NE(preflight.head.find("Access-Control-Allow-Origin: http://tools.example:3000"),
            std::string::npos)
      << preflight.head;
  EXPECT_EQ(RawExchange(port_, JsonPost("/api/v1/jobs", R"({"kind":"prior"})", origin)).status,
            201);
  std::string named = "GET /healthz HTTP/1.1\r\nHost: needlerl.internal:8080\r\n\r\n";
  EXPECT_EQ(RawExchange(port_, named).status, 200);
}

// 3. Held connections took the whole API down: event streams and idle sockets each held one of
// 64 threads, slow headers were never cut off.
class StreamCapTest : public HardeningTest {
  void ConfigureApi(ApiOptions& options) override {
    options.sse_poll = milliseconds(200);  // many streams, little CPU
    options.max_streams = 100;
    options.max_streams_per_client = 100;
  }
};

TEST_F(StreamCapTest, D3HealthStaysFastWithThousandStreamsAndIdleSockets) {
  rlimit files{};  // 1,200 sockets on each side
  ASSERT_EQ(::getrlimit(RLIMIT_NOFILE, &files), 0);
  files.rlim_cur = files.rlim_max;
  ::setrlimit(RLIMIT_NOFILE, &files);
  if (files.rlim_cur < 3000)
    GTEST_SKIP() << "needs 3000 file descriptors, the limit is " << files.rlim_cur;
  runner_.HoldAt(1);
  int64_t id = Submit({{"kind", "prior"}, {"config", {{"steps", 10}}}});
  std::vector<int> sockets;
  int served = 0, refused = 0;
  for (int i = 0; i < 1000; ++i) {
    int fd = RawConnect(port_);
    ASSERT_GE(fd, 0);
    RawSend(fd, Request("GET", "/api/v1/jobs/" + std::to_string(id) + "/events"));
    RawResponse r = RawRead(fd, std::chrono::seconds(10));
    if (r.status == 200) ++served;
    if (r.status == 503) {
      ++refused;
      EXPECT_NE(r.head.find("Retry-After: "), std::string::npos);
    }
    sockets.push_back(fd);
  }
  EXPECT_EQ(served, 100);
  EXPECT_EQ(refused, 900);
  for (int i = 0; i < 200; ++i) sockets.push_back(RawConnect(port_));  // idle: never a byte
  // /healthz over a fresh connection each time, as a monitor would.
  std::vector<double> seconds;
  for (int i = 0; i < 20; ++i) {
    const auto start = std::chrono::steady_clock::now();  // connecting included
    RawResponse r = RawExchange(port_, "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n");
    EXPECT_EQ(r.status, 200);
    seconds.push_back(
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  }
  std::sort(seconds.begin(), seconds.end());
  EXPECT_LE(seconds[seconds.size() / 2], 0.1) << "median /healthz";
  EXPECT_LE(seconds.back(), 1.0) << "slowest /healthz";
  for (int fd : sockets) ::close(fd);
  runner_.Release();
}

TEST_F(HardeningTest, D3SlowHeadersAreCutOff) {
  // A header line every 300 ms: each read is quick, the request never completes. The fixture's
  // header deadline is 1.5 s; the server must close well before this client would give up.
  int fd = RawConnect(port_);
  ASSERT_GE(fd, 0);
  RawSend(fd, "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n");
  bool closed = false;  // the server answered (400) or closed
  for (int i = 0; i < 40 && !closed; ++i) {
    std::this_thread::sleep_for(milliseconds(300));  // the attack's pace, not synchronisation
    pollfd p{fd, POLLIN, 0};
    closed = !RawSend(fd, "X-Slow-" + std::to_string(i) + ": 1\r\n") || ::poll(&p, 1, 0) > 0;
  }
  ::close(fd);
  EXPECT_TRUE(closed) << "the slow request held its connection for 12 s";
  EXPECT_TRUE(Healthy());
}

// 4. Invalid UTF-8 in a path, a query or a body gave a 500 with the exception in a header.
TEST_F(HardeningTest, D4InvalidUtf8IsAnErrorWithoutInternals) {
  int64_t id = Submit({{"kind", "prior"}, {"config", {{"steps", 5}}}});
  const std::string jobs = "/api/v1/jobs/" + std::to_string(id);
  ExpectError(RawExchange(port_, Request("GET", jobs + "/metrics?max_points=%ff")), 400,
              "invalid_parameter");
  ExpectError(RawExchange(port_, Request("GET", "/api/v1/jobs?state=%ff%fe")), 400,
              "invalid_parameter");
  ExpectError(RawExchange(port_, Request("GET", "/%ff")), 404, "not_found");
  ExpectError(RawExchange(port_, Request("GET", "/api/v1/checkpoints/%ff")), 404, "not_found");
  ExpectError(RawExchange(port_, JsonPost("/api/v1/jobs", "{\"kind\":\"\xff\"}")), 400,
              "malformed_json");
  ExpectError(
      RawExchange(port_, JsonPost("/api/v1/jobs", "{\"kind\":\"prior\",\"name\":\"\xc3\"}")), 400,
      "malformed_json");
}

// 5. A number out of range was a 500 with the parser's message.
TEST_F(HardeningTest, D5NumberOverflowIsMalformedJson) {
  ExpectError(RawExchange(port_, JsonPost("/api/v1/jobs", R"({"kind":"prior","seed":1e400})")), 400,
              "malformed_json");
  ExpectError(RawExchange(port_, JsonPost("/api/v1/jobs", R"({"kind":"prior","seed":-1e999})")),
              400, "malformed_json");
}

// 6. One spec could fill the disk (a checkpoint every step, all kept); nothing capped the queue.
class SpecLimitTest : public HardeningTest {
  void ConfigureApi(ApiOptions& options) override {
    options.limits.min_checkpoint_every = 20;
    options.max_queued = 3;
  }
};

TEST_F(SpecLimitTest, D6CheckpointFloorAndQueueCap) {
  int status = 0;
  json refused =
      Post("/api/v1/jobs", {{"kind", "prior"}, {"config", {{"checkpoint_every", 1}}}}, &status);
  EXPECT_EQ(status, 400);
  EXPECT_EQ(refused["error"]["field"], "config.checkpoint_every");
  runner_.HoldAt(1);  // the two workers hold their jobs; the rest wait in the queue
  for (int i = 0; i < 2; ++i) {
    WaitState(Submit({{"kind", "prior"}, {"config", {{"steps", 5}}}}), "running");
  }
  for (int i = 0; i < 3; ++i) Submit({{"kind", "prior"}, {"config", {{"steps", 5}}}});
  auto res = client_->Post("/api/v1/jobs", R"({"kind":"prior"})", "application/json");
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 429) << res->body;
  EXPECT_EQ(json::parse(res->body)["error"]["code"], "queue_full");
  EXPECT_TRUE(res->has_header("Retry-After"));
  runner_.Release();
}

TEST_F(HardeningTest, D6PeriodicCheckpointsAreRotatedKeepingBestAndFinal) {
  // Best evaluated at step 100 (the fake's success peaks there), checkpoints every 50 steps.
  int64_t id = Submit({{"kind", "prior"}, {"config", {{"steps", 500}, {"peak_at", 100}}}});
  WaitState(id, "succeeded");
  json list = Get("/api/v1/jobs/" + std::to_string(id) + "/checkpoints")["checkpoints"];
  std::vector<int64_t> steps;
  for (const json& c : list) steps.push_back(c["step"]);
  EXPECT_EQ(steps, (std::vector<int64_t>{100, 250, 300, 350, 400, 450, 500}));
  EXPECT_EQ(list.back()["kind"], "final");
  size_t files = 0;
  for (const auto& entry :
       std::filesystem::directory_iterator(dir_ / "checkpoints" / std::to_string(id))) {
    files += entry.is_regular_file();
  }
  EXPECT_EQ(files, list.size());
}

// 7. A job depending on an already-cancelled job waited forever.
TEST_F(HardeningTest, D7DependencyOnACancelledJobEndsAtSubmission) {
  runner_.HoldAt(1);
  int64_t prior = Submit({{"kind", "prior"}, {"config", {{"steps", 5}}}});
  WaitState(prior, "running");
  ASSERT_EQ(client_->Post("/api/v1/jobs/" + std::to_string(prior) + "/cancel")->status, 200);
  WaitState(prior, "cancelled");
  runner_.Release();
  int status = 0;
  json target = Post("/api/v1/jobs", {{"kind", "target"}, {"prior", {{"job", prior}}}}, &status);
  EXPECT_EQ(status, 201);
  EXPECT_EQ(target["state"], "cancelled");
  EXPECT_EQ(target["error"]["reason"], "dependency");
  json dependent =
      Post("/api/v1/jobs", {{"kind", "prior"}, {"depends_on", {prior}}, {"config", {{"steps", 5}}}},
           &status);
  EXPECT_EQ(dependent["state"], "cancelled");
  json study = Post(
      "/api/v1/jobs",
      {{"kind", "ablation"}, {"prior", {{"job", prior}}}, {"variants", {"ours"}}, {"seeds", 1}},
      &status);
  EXPECT_EQ(status, 201);
  WaitFor(study["id"], [](const json& j) {  // summarised at once: no run can succeed
    return j.value("state", "") == "failed" || j.value("state", "") == "cancelled";
  });
}

// 8. Five-second stalls: a POST without Content-Length, an absurd or oversize Content-Length, a
// Transfer-Encoding the server does not read, a negative chunk size.
TEST_F(HardeningTest, D8BadFramingIsAnsweredAtOnce) {
  runner_.HoldAt(1);
  int64_t id = Submit({{"kind", "prior"}, {"config", {{"steps", 5}}}});
  // What `curl -X POST` sends: no Content-Length, no body.
  std::string cancel = "POST /api/v1/jobs/" + std::to_string(id) +
                       "/cancel HTTP/1.1\r\nHost: " + "127.0.0.1\r\nAuthorization: Bearer " +
                       kToken + "\r\n\r\n";
  RawResponse r = RawExchange(port_, cancel);
  EXPECT_EQ(r.status, 200) << r.body;
  EXPECT_LT(r.seconds, 2.0);
  runner_.Release();
  struct Case {
    std::string headers;
    int status;
    std::string code;
  };
  const std::vector<Case> cases = {
      {"Content-Length: 99999999999999999999\r\n", 400, "invalid_header"},
      {"Content-Length: 1073741824\r\n", 413, "body_too_large"},
      {"Content-Length: -1\r\n", 400, "invalid_header"},
      {"Transfer-Encoding: gzip\r\n", 411, "length_required"},
      {"Transfer-Encoding: chunked\r\n", 411, "length_required"},
  };
  for (const Case& c : cases) {
    std::string request =
        Request("POST", "/api/v1/jobs", "Content-Type: application/json\r\n" + c.headers) +
        (c.headers.find("chunked") != std::string::npos ? "-2\r\nxx" : "{");
    RawResponse answer = RawExchange(port_, request);
    ExpectError(answer, c.status, c.code);
    EXPECT_LT(answer.seconds, 2.0) << c.headers;
  }
}

// 9. A second daemon could bind the same port (SO_REUSEPORT); a Range beyond the body answered
// 416 with an empty body.
TEST_F(HardeningTest, D9APortInUseCannotBeBoundAgain) {
  GuardedServer second;
  EXPECT_FALSE(second.bind_to_port("127.0.0.1", port_));
  RawResponse ranged = RawExchange(
      port_, "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nRange: bytes=999999999-\r\n\r\n");
  EXPECT_EQ(ranged.status, 200);
  EXPECT_TRUE(json::parse(ranged.body, nullptr, false).is_object()) << ranged.body;
}

}  // namespace
}  // namespace needlerl::server
