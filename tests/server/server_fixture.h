// A real daemon in-process for tests: a fresh data directory, the store, a worker pool over the
// FakeRunner, and the API on a free loopback port, with an httplib client pointed at it.
#ifndef NEEDLERL_TESTS_SERVER_SERVER_FIXTURE_H_
#define NEEDLERL_TESTS_SERVER_SERVER_FIXTURE_H_

#include <httplib.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "server/api/http_api.h"
#include "server/exec/workers.h"
#include "server/http/httplib_adapter.h"
#include "server/store/store.h"
#include "tests/server/fake_runner.h"

namespace needlerl::server {

class ServerFixture : public ::testing::Test {
 protected:
  static constexpr const char* kToken = "test-token-0123456789";

  void SetUp() override {
    static int counter = 0;
    dir_ = std::filesystem::temp_directory_path() /
           ("needlerl_http_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_ / "web");
    store_ = std::make_unique<Store>((dir_ / "needlerl.db").string());
    WorkerOptions wopts;
    wopts.workers = 2;
    wopts.data_dir = dir_;
    wopts.owner_prefix = "test:";
    wopts.flush_every = std::chrono::milliseconds(10);
    wopts.idle_poll = std::chrono::milliseconds(20);
    pool_ = std::make_unique<WorkerPool>(*store_, Runner(), wopts);
    ApiOptions aopts;
    aopts.token = kToken;
    aopts.data_dir = dir_;
    aopts.web_dir = dir_ / "web";
    aopts.body_limit = 64 * 1024;
    aopts.sse_poll = std::chrono::milliseconds(10);
    aopts.limits.min_checkpoint_every = 1;  // the fake runner checkpoints every 50 steps
    ConfigureApi(aopts);
    api_ = std::make_unique<Api>(*store_, Runner(), pool_.get(), aopts);
    api_->Register(http_);
    port_ = http_.bind_to_any_port("127.0.0.1");
    ASSERT_GT(port_, 0);
    listener_ = std::thread([this] { http_.listen_after_bind(); });
    if (StartWorkers()) pool_->Start();
    client_ = std::make_unique<httplib::Client>("127.0.0.1", port_);
    client_->set_bearer_token_auth(kToken);
    client_->set_read_timeout(10, 0);
  }

  void TearDown() override {
    api_->StopStreams();
    runner_.Release();
    pool_->Stop();
    http_.stop();
    listener_.join();
    std::filesystem::remove_all(dir_);
  }

  nlohmann::json Post(const std::string& path, const nlohmann::json& body, int* status) {
    auto res = client_->Post(path, body.dump(), "application/json");
    *status = res ? res->status : -1;
    return res && !res->body.empty() ? nlohmann::json::parse(res->body) : nlohmann::json();
  }
  nlohmann::json Get(const std::string& path, int* status = nullptr) {
    auto res = client_->Get(path);
    if (status) *status = res ? res->status : -1;
    return res && !res->body.empty() ? nlohmann::json::parse(res->body) : nlohmann::json();
  }
  int64_t Submit(const nlohmann::json& spec) {
    int status = 0;
    nlohmann::json job = Post("/api/v1/jobs", spec, &status);
    EXPECT_EQ(status, 201) << job.dump();
    return job.value("id", int64_t{0});
  }
  // Polls the job until `done` holds (or 20 s pass, which fails the test).
  template <typename Pred>
  nlohmann::json WaitFor(int64_t id, Pred done) {
    auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    nlohmann::json job;
    while (std::chrono::steady_clock::now() < deadline) {
      job = Get("/api/v1/jobs/" + std::to_string(id));
      if (done(job)) return job;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    ADD_FAILURE() << "job " << id << " never reached the expected condition: " << job.dump();
    return job;
  }
  nlohmann::json WaitState(int64_t id, const std::string& state) {
    return WaitFor(id, [&](const nlohmann::json& j) { return j.value("state", "") == state; });
  }

  std::filesystem::path dir_;
  FakeRunner runner_;
  std::unique_ptr<Store> store_;
  std::unique_ptr<WorkerPool> pool_;
  std::unique_ptr<Api> api_;
  // The runner the workers and the API use: the FakeRunner, unless a fixture brings another.
  virtual JobRunner& Runner() { return runner_; }
  // A fixture may change the API's options before the server starts.
  virtual void ConfigureApi(ApiOptions&) {}
  // A fixture that claims jobs itself (writing rows straight into the store) keeps the workers
  // from claiming them first.
  virtual bool StartWorkers() const { return true; }

  // Connections bounded as in the daemon, with shorter header and idle timeouts.
  static ConnectionOptions TestConnections() {
    ConnectionOptions c;
    c.header_timeout = std::chrono::milliseconds(1500);
    c.keep_alive_idle = std::chrono::milliseconds(1000);
    return c;
  }
  GuardedServer http_{TestConnections()};
  int port_ = 0;
  std::thread listener_;
  std::unique_ptr<httplib::Client> client_;
};

}  // namespace needlerl::server

#endif  // NEEDLERL_TESTS_SERVER_SERVER_FIXTURE_H_
