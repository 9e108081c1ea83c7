// The batch step's side of the Slurm executor: the /api/v1/work/{id}/ routes against a real
// server on a free port, and `needlerl work` (WorkWith over the FakeRunner) run against it.
#include <httplib.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <future>
#include <sstream>
#include <string>
#include <thread>
#include <tuple>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "server/api/http_api.h"
#include "server/cli/commands.h"
#include "server/cli/serve.h"
#include "server/common/files.h"
#include "server/exec/slurm_accounting.h"
#include "server/http/httplib_adapter.h"
#include "server/store/store.h"
#include "tests/server/fake_runner.h"

namespace needlerl::server {
namespace {

using nlohmann::json;

constexpr const char* kToken = "work-token-0123456789";
constexpr const char* kOwner = "slurm:t1";

class WorkApiTest : public ::testing::Test {
 protected:
  void SetUp() override {
    static int counter = 0;
    dir_ = std::filesystem::temp_directory_path() /
           ("needlerl_work_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_ / "web");
    store_ = std::make_unique<Store>((dir_ / "needlerl.db").string());
    ApiOptions aopts;
    aopts.token = kToken;
    aopts.data_dir = dir_;
    aopts.web_dir = dir_ / "web";
    aopts.body_limit = 64 * 1024;
    aopts.upload_limit = 1 << 20;
    aopts.limits.min_checkpoint_every = 1;  // the fake runner checkpoints every 50 steps
    api_ = std::make_unique<Api>(*store_, runner_, nullptr, aopts);
    api_->Register(http_);
    port_ = http_.bind_to_any_port("127.0.0.1");
    ASSERT_GT(port_, 0);
    listener_ = std::thread([this] { http_.listen_after_bind(); });
    client_ = std::make_unique<httplib::Client>("127.0.0.1", port_);
    client_->set_bearer_token_auth(kToken);
  }
  void TearDown() override {
    http_.stop();
    listener_.join();
    std::filesystem::remove_all(dir_);
  }

  // A prior of `steps` fake steps, claimed for a batch step as the Slurm executor would.
  Claim SubmitAndClaim(int steps = 100) {
    auto res = client_->Post(
        "/api/v1/jobs",
        json{{"kind", "prior"}, {"config", {{"steps", steps}, {"checkpoint_every", 50}}}}.dump(),
        "application/json");
    EXPECT_EQ(res->status, 201) << res->body;
    auto claim = store_->queue().ClaimNext(kOwner, 60);
    EXPECT_TRUE(claim);
    return *claim;
  }
  httplib::Headers Fence(const Claim& c) {
    return {{"X-Needlerl-Owner", c.owner}, {"X-Needlerl-Attempt", std::to_string(c.attempt)}};
  }
  std::string Work(const Claim& c, const std::string& route) {
    return "/api/v1/work/" + std::to_string(c.job_id) + route;
  }
  int PostStatus(const std::string& path, const httplib::Headers& h, const std::string& body,
                 const char* type = "application/json", std::string* out = nullptr) {
    auto res = client_->Post(path.c_str(), h, body, type);
    if (out && res) *out = res->body;
    return res ? res->status : -1;
  }
  WorkOptions StepOptions(const Claim& c) {
    WorkOptions o;
    o.server_url = "http://127.0.0.1:" + std::to_string(port_);
    o.job_id = c.job_id;
    o.attempt = c.attempt;
    o.token_file = (dir_ / "token").string();
    std::ofstream(o.token_file) << kToken << "\n";
    return o;
  }

  std::filesystem::path dir_;
  FakeRunner runner_;
  std::unique_ptr<Store> store_;
  std::unique_ptr<Api> api_;
  GuardedServer http_;
  int port_ = 0;
  std::thread listener_;
  std::unique_ptr<httplib::Client> client_;
};

TEST_F(WorkApiTest, StartHandsOutTheClaimOnlyForTheCurrentBatchAttempt) {
  Claim c = SubmitAndClaim();
  std::string body;
  ASSERT_EQ(PostStatus(Work(c, "/start"), {}, R"({"attempt": 1})", "application/json", &body), 200)
      << body;
  json start = json::parse(body);
  EXPECT_EQ(start["owner"], kOwner);
  EXPECT_EQ(start["attempt"], 1);
  EXPECT_EQ(start["spec"]["config"]["steps"], 100);
  EXPECT_TRUE(start["resume"].is_null());
  EXPECT_EQ(PostStatus(Work(c, "/start"), {}, R"({"attempt": 2})", "application/json", &body), 409);
  EXPECT_EQ(json::parse(body)["error"]["code"], "stale_attempt");
  // A job that is queued, or held by a local worker, is not a batch step's to take.
  auto res = client_->Post("/api/v1/jobs", json{{"kind", "prior"}}.dump(), "application/json");
  int64_t queued = json::parse(res->body)["id"];
  EXPECT_EQ(PostStatus("/api/v1/work/" + std::to_string(queued) + "/start", {}, "{}"), 409);
  auto local = store_->queue().ClaimNext("local:1:0", 60);
  ASSERT_TRUE(local);
  EXPECT_EQ(PostStatus("/api/v1/work/" + std::to_string(queued) + "/start", {}, "{}"), 409);
}

TEST_F(WorkApiTest, AStartWhoseInputsAreGoneFailsTheJobAsALocalWorkerWould) {
  NewJob eval;
  eval.kind = "eval";
  eval.spec = {{"kind", "eval"}, {"stage", "eval"}, {"checkpoint", 9999}, {"episodes", 5}};
  const int64_t id = store_->queue().Submit(eval)->id;
  Claim c = *store_->queue().ClaimNext(kOwner, 60);
  std::string body;
  EXPECT_EQ(PostStatus(Work(c, "/start"), {}, "{}", "application/json", &body), 409);
  EXPECT_EQ(json::parse(body)["error"]["code"], "inputs_missing") << body;
  const Job job = *store_->queue().Get(id);
  EXPECT_EQ(job.state, "failed");
  EXPECT_EQ(job.error_reason, "io_error");
  EXPECT_NE(job.error_message->find("checkpoint 9999 is gone"), std::string::npos)
      << *job.error_message;
}

TEST_F(WorkApiTest, ProgressIsFencedOnOwnerAndAttempt) {
  Claim c = SubmitAndClaim();
  std::string body = R"({"steps_done": 7, "steps_total": 100, "metrics": [["eval/x", 7, 0.25]]})";
  EXPECT_EQ(PostStatus(Work(c, "/progress"), {}, body), 400);
  EXPECT_EQ(PostStatus(Work(c, "/progress"),
                       {{"X-Needlerl-Owner", kOwner}, {"X-Needlerl-Attempt", "2"}}, body),
            409);
  std::string answer;
  ASSERT_EQ(PostStatus(Work(c, "/progress"), Fence(c), body, "application/json", &answer), 200);
  EXPECT_EQ(json::parse(answer)["cancel_requested"], false);
  Job job = *store_->queue().Get(c.job_id);
  EXPECT_EQ(job.steps_done, 7);
  EXPECT_EQ(store_->results().MetricNames(c.job_id), std::vector<std::string>{"eval/x"});
  ASSERT_TRUE(store_->queue().Cancel(c.job_id).ok());
  ASSERT_EQ(PostStatus(Work(c, "/progress"), Fence(c), body, "application/json", &answer), 200);
  EXPECT_EQ(json::parse(answer)["cancel_requested"], true);
  EXPECT_EQ(PostStatus(Work(c, "/progress"), Fence(c), R"({"metrics": [["x", 1]]})"), 400);
}

TEST_F(WorkApiTest, CheckpointsAreCheckedAgainstTheirSha256OnReceipt) {
  Claim c = SubmitAndClaim();
  std::string bytes(100 * 1024, 'c');  // over body_limit, under upload_limit
  httplib::Headers h = Fence(c);
  h.emplace("X-Checkpoint-Sha256", Sha256Hex("something else"));
  std::string path = Work(c, "/checkpoints?step=50&kind=latest");
  std::string answer;
  EXPECT_EQ(PostStatus(path, h, bytes, "application/octet-stream", &answer), 400);
  EXPECT_EQ(json::parse(answer)["error"]["code"], "checksum_mismatch");
  EXPECT_TRUE(store_->results().Checkpoints(c.job_id).empty());
  h = Fence(c);
  h.emplace("X-Checkpoint-Sha256", Sha256Hex(bytes));
  ASSERT_EQ(PostStatus(path, h, bytes, "application/octet-stream", &answer), 201) << answer;
  auto rows = store_->results().Checkpoints(c.job_id);
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0].step, 50);
  EXPECT_EQ(rows[0].sha256, Sha256Hex(bytes));
  auto download = client_->Get("/api/v1/checkpoints/" + std::to_string(rows[0].id));
  EXPECT_EQ(download->body, bytes);
  // Past the upload limit, and past body_limit on every other route.
  std::string huge(2 << 20, 'h');
  EXPECT_EQ(PostStatus(path, h, huge, "application/octet-stream"), 413);
  EXPECT_EQ(PostStatus(Work(c, "/progress"), Fence(c), "{\"x\": \"" + bytes + "\"}"), 413);
  EXPECT_EQ(
      PostStatus(Work(c, "/checkpoints?step=1&kind=other"), h, bytes, "application/octet-stream"),
      400);
}

TEST_F(WorkApiTest, TheEpisodeLogIsWrittenAtOffsetsWithoutGaps) {
  Claim c = SubmitAndClaim();
  auto put = [&](int offset, const std::string& bytes) {
    return PostStatus(Work(c, "/episode-log?offset=" + std::to_string(offset)), Fence(c), bytes,
                      "application/octet-stream");
  };
  EXPECT_EQ(put(0, "abcd"), 200);
  EXPECT_EQ(put(9, "zz"), 409);
  EXPECT_EQ(put(1, "XY"), 200);  // a resumed run replaces the tail after its checkpoint
  auto res = client_->Get(Work(c, "/episode-log").c_str(), Fence(c));
  ASSERT_EQ(res->status, 200);
  EXPECT_EQ(res->body, "aXY");
  EXPECT_EQ(client_->Get(Work(c, "/episode-log").c_str())->status, 400);
}

TEST_F(WorkApiTest, FinishIsFencedAndEndsTheAttempt) {
  Claim c = SubmitAndClaim();
  std::string answer;
  EXPECT_EQ(PostStatus(Work(c, "/finish"), Fence(c), R"({"outcome": "maybe"})"), 400);
  ASSERT_EQ(PostStatus(Work(c, "/finish"), Fence(c),
                       R"({"outcome": "succeeded", "result": {"peak_success": 0.75}})",
                       "application/json", &answer),
            200)
      << answer;
  Job job = *store_->queue().Get(c.job_id);
  EXPECT_EQ(job.state, "succeeded");
  EXPECT_EQ(job.result["peak_success"], 0.75);
  // A stale step (the same fence, again) cannot overwrite the outcome.
  EXPECT_EQ(PostStatus(Work(c, "/finish"), Fence(c), R"({"outcome": "failed"})"), 409);
  EXPECT_EQ(store_->queue().Get(c.job_id)->state, "succeeded");
}

TEST_F(WorkApiTest, ABodyFieldOfTheWrongTypeIsRefusedNamingIt) {
  Claim c = SubmitAndClaim();
  for (const auto& [route, body, field] :
       {std::tuple{"/progress", R"({"steps_done": "ten"})", "steps_done"},
        std::tuple{"/progress", R"({"steps_total": -1})", "steps_total"},
        std::tuple{"/finish", R"({"outcome": ["failed"]})", "outcome"},
        std::tuple{"/finish", R"({"outcome": "failed", "reason": 7})", "reason"},
        std::tuple{"/finish", R"({"outcome": "failed", "message": {}})", "message"}}) {
    std::string answer;
    EXPECT_EQ(PostStatus(Work(c, route), Fence(c), body, "application/json", &answer), 400) << body;
    const json error = json::parse(answer)["error"];
    EXPECT_EQ(error["code"], "invalid_body") << answer;
    EXPECT_EQ(error["field"], field) << answer;
  }
  EXPECT_EQ(store_->queue().Get(c.job_id)->state, "running");  // nothing was recorded
}

TEST_F(WorkApiTest, ABatchTargetRecordsThePriorCheckpointChosenOnValidation) {
  auto res = client_->Post(
      "/api/v1/jobs",
      json{{"kind", "prior"},
           {"config", {{"steps", 100}, {"checkpoint_every", 50}, {"val_peak_at", 50}}}}
          .dump(),
      "application/json");
  ASSERT_EQ(res->status, 201) << res->body;
  const int64_t prior = json::parse(res->body)["id"];
  Claim p = *store_->queue().ClaimNext(kOwner, 60);
  ASSERT_EQ(WorkWith(StepOptions(p), runner_), 0);
  res = client_->Post("/api/v1/jobs", json{{"kind", "target"}, {"prior", {{"job", prior}}}}.dump(),
                      "application/json");
  ASSERT_EQ(res->status, 201) << res->body;
  Claim t = *store_->queue().ClaimNext(kOwner, 60);
  ASSERT_EQ(WorkWith(StepOptions(t), runner_), 0);
  const Job target = *store_->queue().Get(t.job_id);
  ASSERT_EQ(target.state, "succeeded");
  EXPECT_EQ(runner_.prior_used(), "50");
  EXPECT_EQ(target.result["prior_checkpoint"]["job"], prior);
  EXPECT_EQ(target.result["prior_checkpoint"]["step"], 50);
  EXPECT_EQ(target.result["prior_checkpoint"]["chosen_on"], "validation success_rate");
}

TEST_F(WorkApiTest, AWorkStepRunsTheJobAndReportsEverything) {
  Claim c = SubmitAndClaim(120);
  ASSERT_EQ(WorkWith(StepOptions(c), runner_), 0);
  Job job = *store_->queue().Get(c.job_id);
  EXPECT_EQ(job.state, "succeeded");
  EXPECT_EQ(job.steps_done, 120);
  EXPECT_EQ(job.result["steps"], 120);
  auto rows = store_->results().Checkpoints(c.job_id);
  ASSERT_EQ(rows.size(), 3u);  // 50, 100 and the final one
  EXPECT_EQ(rows.back().kind, "final");
  for (const CheckpointRow& row : rows) {
    EXPECT_EQ(Sha256Hex(*ReadWholeFile(dir_ / row.path)), row.sha256);
  }
  int64_t points = 0;
  store_->results().ScanMetrics(c.job_id, "eval/success_rate", 0, 1000,
                                [&](int64_t, double) { ++points; });
  EXPECT_EQ(points, 120);
  EXPECT_EQ(*ReadWholeFile(dir_ / "episodes" / (std::to_string(c.job_id) + ".log")), "resume 0\n");
}

TEST_F(WorkApiTest, ASignalledStepCheckpointsExits75AndTheNextAttemptResumesFromIt) {
  Claim c = SubmitAndClaim(120);
  runner_.HoldAt(70);
  auto step = std::async(std::launch::async, [&] { return WorkWith(StepOptions(c), runner_); });
  // Wait (bounded) until the step is held at 70: its checkpoint at 50 has been uploaded.
  auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (store_->queue().Get(c.job_id)->steps_done < 70 &&
         std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_EQ(store_->queue().Get(c.job_id)->steps_done, 70);
  ::kill(::getpid(), SIGUSR1);  // as the --signal lead before a time limit, or a preemption
  // It exits "requeue me", never 0: Slurm's record must not say it completed.
  ASSERT_EQ(step.get(), kExitInterrupted);
  Job job = *store_->queue().Get(c.job_id);
  EXPECT_EQ(job.state, "queued");
  EXPECT_EQ(job.interrupted, 1);  // the attempt is not counted against max_attempts
  EXPECT_EQ(store_->results().LatestCheckpoint(c.job_id, false)->step, 70);
  runner_.Release();
  // The executor claims it again; the new step resumes from 70 with the episode log so far.
  auto again = store_->queue().ClaimNext(kOwner, 60);
  ASSERT_TRUE(again);
  ASSERT_EQ(WorkWith(StepOptions(*again), runner_), 0);
  EXPECT_EQ(runner_.resumed_from(), 70);
  EXPECT_EQ(store_->queue().Get(c.job_id)->state, "succeeded");
  EXPECT_EQ(*ReadWholeFile(dir_ / "episodes" / (std::to_string(c.job_id) + ".log")),
            "resume 0\nresume 70\n");
}

}  // namespace
}  // namespace needlerl::server
