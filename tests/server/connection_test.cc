// Connections as clients reuse them and the operator's connection knobs (issue 32): a kept-alive
// connection is reused with Nagle's algorithm off, and is not 40 ms-class slower than a fresh
// one (a ratio: the API, /healthz, a static file); the queue cap holds under concurrent
// submitters; the per-client stream cap follows X-Forwarded-For behind a trusted proxy.
#include <httplib.h>

#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <fstream>
#include <future>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/server/server_fixture.h"

namespace needlerl::server {
namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

class ConnectionTest : public ServerFixture {};

// The server ends of this process's TCP connections to `port`: accepted sockets, whose local
// port is the server's and which have a peer (the listening socket has none; a client socket's
// local port is ephemeral).
std::vector<int> AcceptedSockets(int port) {
  std::vector<int> fds;
  for (const auto& entry : std::filesystem::directory_iterator("/proc/self/fd")) {
    const int fd = std::stoi(entry.path().filename().string());
    sockaddr_in local{}, peer{};
    socklen_t local_len = sizeof local, peer_len = sizeof peer;
    if (::getsockname(fd, reinterpret_cast<sockaddr*>(&local), &local_len) != 0 ||
        local.sin_family != AF_INET || ntohs(local.sin_port) != port)
      continue;
    if (::getpeername(fd, reinterpret_cast<sockaddr*>(&peer), &peer_len) != 0) continue;
    fds.push_back(fd);
  }
  return fds;
}

// Before issue 32 a response went out in two writes with Nagle's algorithm on, so on a
// kept-alive connection its second segment waited for the client's delayed ACK: ~40 ms per
// request against well under a millisecond on a fresh connection. The cause is checked without
// a clock (the ratio test below checks the effect): the connection that carried requests
// for the API, /healthz and a static file is one accepted socket, kept open between them, and
// it has Nagle's algorithm off.
TEST_F(ConnectionTest, AKeptAliveConnectionIsReusedAndHasNagleOff) {
  const int64_t id = Submit({{"kind", "prior"}, {"config", {{"steps", 20}}}});
  WaitState(id, "succeeded");
  std::ofstream(dir_ / "web" / "index.html") << "<!doctype html><title>needlerl</title>";
  httplib::Client kept("127.0.0.1", port_);
  kept.set_keep_alive(true);
  kept.set_bearer_token_auth(kToken);
  const std::vector<int> before = AcceptedSockets(port_);
  std::vector<int> during;
  for (int round = 0; round < 3; ++round) {
    for (const std::string& path : {"/api/v1/jobs/" + std::to_string(id), std::string("/healthz"),
                                    std::string("/index.html")}) {
      auto res = kept.Get(path);
      ASSERT_TRUE(res && res->status == 200) << path << ": " << (res ? res->status : -1);
      std::vector<int> now = AcceptedSockets(port_);
      std::erase_if(now, [&](int fd) { return std::ranges::count(before, fd) > 0; });
      ASSERT_EQ(now.size(), 1u) << path << ": the kept-alive client has one server socket";
      if (during.empty()) during = now;
      EXPECT_EQ(now, during) << path << ": the server kept the connection open";
      int nodelay = 0;
      socklen_t len = sizeof nodelay;
      ASSERT_EQ(::getsockopt(now[0], IPPROTO_TCP, TCP_NODELAY, &nodelay, &len), 0);
      EXPECT_NE(nodelay, 0) << path << ": Nagle's algorithm is on for an accepted socket";
    }
  }
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// The milliseconds of one GET of `path` on `client`; fails the test on an error status.
double TimedGet(httplib::Client& client, const std::string& path) {
  const auto start = Clock::now();
  auto res = client.Get(path);
  const double ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
  EXPECT_TRUE(res && res->status == 200) << path << ": " << (res ? res->status : -1);
  return ms;
}

// Before issue 32 a response went out in two writes with Nagle's algorithm on, so on a
// kept-alive connection its second segment waited for the client's delayed ACK: ~40 ms per
// request against well under a millisecond on a fresh connection. The requests alternate
// between the two kinds, so the machine's load weighs on both alike; the medians are compared
// as a ratio (a fresh connection costs a connect and an accept more, so kept-alive requests
// should be the faster; the bound of 10x leaves room for noise and is still ~10x below the old
// wait).
TEST_F(ConnectionTest, KeptAliveRequestsAreNotSlowerThanFreshOnes) {
  const int64_t id = Submit({{"kind", "prior"}, {"config", {{"steps", 20}}}});
  WaitState(id, "succeeded");
  std::ofstream(dir_ / "web" / "index.html") << "<!doctype html><title>needlerl</title>";
  httplib::Client kept("127.0.0.1", port_);
  kept.set_keep_alive(true);
  kept.set_bearer_token_auth(kToken);
  for (const std::string& path : {"/api/v1/jobs/" + std::to_string(id), std::string("/healthz"),
                                  std::string("/index.html")}) {
    std::vector<double> fresh_ms, kept_ms;
    for (int i = 0; i < 40; ++i) {
      httplib::Client fresh("127.0.0.1", port_);
      fresh.set_bearer_token_auth(kToken);
      fresh_ms.push_back(TimedGet(fresh, path));
      kept_ms.push_back(TimedGet(kept, path));
    }
    EXPECT_LT(Median(kept_ms), 10 * Median(fresh_ms))
        << path << ": kept-alive median " << Median(kept_ms) << " ms, fresh " << Median(fresh_ms)
        << " ms";
  }
}

// Training threads run below the HTTP threads (WorkerOptions::nice): a run's thread has nice 10,
// this process's other threads keep their own.
TEST_F(ConnectionTest, JobsTrainAtAHigherNiceThanTheRequestThreads) {
  const int own = ::getpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()));
  const int64_t id = Submit({{"kind", "prior"}, {"config", {{"steps", 20}}}});
  WaitState(id, "succeeded");
  EXPECT_EQ(runner_.run_nice(), std::max(own, 10));
  EXPECT_EQ(::getpriority(PRIO_PROCESS, static_cast<id_t>(::gettid())), own);
  auto res = client_->Get("/healthz");
  EXPECT_TRUE(res && res->status == 200);
}

// The queue cap is counted in the insert's transaction: 20 submitters of a study at once (each
// 22 jobs: the study, its prior and 4 variants x 5 seeds), with room for 5 studies, make exactly
// 5. Counted apart from the insert, all 20 passed the count together (a study's insert is long
// enough for the others to count meanwhile): 440 jobs against a cap of 110.
class QueueCapTest : public ServerFixture {
  void ConfigureApi(ApiOptions& options) override { options.max_queued = 5 * 22; }
  bool StartWorkers() const override { return false; }  // nothing leaves the queue
};

TEST_F(QueueCapTest, ConcurrentSubmittersAtTheCapDoNotOvershootIt) {
  std::atomic<int> created{0}, refused{0}, other{0};
  std::atomic<bool> go{false};
  std::vector<std::thread> submitters;
  for (int i = 0; i < 20; ++i) {
    submitters.emplace_back([&] {
      httplib::Client client("127.0.0.1", port_);
      client.set_bearer_token_auth(kToken);
      while (!go) std::this_thread::yield();
      auto res = client.Post("/api/v1/jobs",
                             R"({"kind": "ablation", "seeds": 5,
                                 "variants": ["ours", "her", "her_bc", "her_demo"]})",
                             "application/json");
      if (res && res->status == 201) {
        ++created;
      } else if (res && res->status == 429 &&
                 json::parse(res->body)["error"]["code"] == "queue_full") {
        ++refused;
      } else {
        ++other;
      }
    });
  }
  go = true;
  for (std::thread& t : submitters) t.join();
  EXPECT_EQ(created, 5);
  EXPECT_EQ(refused, 15);
  EXPECT_EQ(other, 0);
  int64_t pending = 0;
  for (const auto& [state, n] : store_->queue().CountByState()) {
    if (state == "waiting" || state == "queued") pending += n;
  }
  EXPECT_EQ(pending, 5 * 22);
}

// The per-client stream cap: by the peer address, or with --trust-proxy by the last address of
// X-Forwarded-For (the one the proxy added; a client cannot pass for another by the first).
class StreamCapByClientTest : public ServerFixture {
 protected:
  void ConfigureApi(ApiOptions& options) override {
    options.max_streams_per_client = 1;
    options.trust_proxy = TrustProxy();
  }
  virtual bool TrustProxy() const { return false; }
  // The status of a stream opened with `forwarded_for` (none if empty); the connection stays
  // open (in `held_`) until the test ends.
  int OpenStream(int64_t id, const std::string& forwarded_for) {
    httplib::Headers headers = {{"Authorization", std::string("Bearer ") + kToken}};
    if (!forwarded_for.empty()) headers.emplace("X-Forwarded-For", forwarded_for);
    auto client = std::make_unique<httplib::Client>("127.0.0.1", port_);
    auto status = std::make_shared<std::promise<int>>();
    auto answered = status->get_future();
    held_.emplace_back([this, status, c = client.get(), headers, id] {
      bool told = false;
      auto res = c->Get(
          "/api/v1/jobs/" + std::to_string(id) + "/events", headers,
          [&](const httplib::Response& r) {
            status->set_value(r.status);
            told = true;
            return r.status == 200;
          },
          [&](const char*, size_t) { return !done_.load(); });
      if (!told) status->set_value(res ? res->status : -1);
    });
    clients_.push_back(std::move(client));
    return answered.get();
  }
  void TearDown() override {
    done_ = true;
    api_->StopStreams();
    runner_.Release();
    for (std::thread& t : held_) t.join();
    ServerFixture::TearDown();
  }
  std::atomic<bool> done_{false};
  std::vector<std::unique_ptr<httplib::Client>> clients_;
  std::vector<std::thread> held_;
};

TEST_F(StreamCapByClientTest, WithoutTrustProxyTheForwardedForIsIgnored) {
  runner_.HoldAt(1);
  const int64_t id = Submit({{"kind", "prior"}, {"config", {{"steps", 5}}}});
  EXPECT_EQ(OpenStream(id, "192.0.2.1"), 200);
  EXPECT_EQ(OpenStream(id, "192.0.2.2"), 503);  // the same peer, 127.0.0.1
}

class TrustedProxyTest : public StreamCapByClientTest {
  bool TrustProxy() const override { return true; }
};

TEST_F(TrustedProxyTest, ClientsBehindTheProxyHaveACapEach) {
  runner_.HoldAt(1);
  const int64_t id = Submit({{"kind", "prior"}, {"config", {{"steps", 5}}}});
  EXPECT_EQ(OpenStream(id, "192.0.2.1"), 200);
  EXPECT_EQ(OpenStream(id, "192.0.2.2"), 200);
  EXPECT_EQ(OpenStream(id, "198.51.100.7, 192.0.2.1"), 503);  // the proxy says 192.0.2.1
  EXPECT_EQ(OpenStream(id, ""), 200);                         // the proxy itself
}

}  // namespace
}  // namespace needlerl::server
