// Tests of the HTTP API against a real server on a free port, with the FakeRunner as learner.
#include <httplib.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "server/common/files.h"
#include "tests/server/server_fixture.h"

namespace needlerl::server {
namespace {

using nlohmann::json;

class HttpTest : public ServerFixture {};

TEST_F(HttpTest, EveryApiCallNeedsTheToken) {
  httplib::Client anonymous("127.0.0.1", port_);
  auto res = anonymous.Get("/api/v1/jobs");
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 401);
  EXPECT_EQ(json::parse(res->body)["error"]["code"], "unauthorized");
  anonymous.set_bearer_token_auth("wrong-token-0123456789");
  EXPECT_EQ(anonymous.Post("/api/v1/jobs", "{}", "application/json")->status, 401);
  EXPECT_EQ(anonymous.Get("/healthz")->status, 200);
  int status = 0;
  Get("/api/v1/jobs", &status);
  EXPECT_EQ(status, 200);
}

TEST_F(HttpTest, PriorRunsToSuccessWithMetricsAndCheckpoints) {
  int64_t id = Submit({{"kind", "prior"}, {"config", {{"steps", 400}}}});
  json job = WaitState(id, "succeeded");
  EXPECT_EQ(job["spec"]["preset"], "fast");  // defaults are filled in
  EXPECT_EQ(job["spec"]["config"]["checkpoint_every"], 50);
  EXPECT_EQ(job["progress"]["steps_done"], 400);
  EXPECT_DOUBLE_EQ(job["result"]["peak_success"].get<double>(), 0.5);

  json all = Get("/api/v1/jobs/" + std::to_string(id) + "/metrics");
  EXPECT_EQ(all["series"]["eval/success_rate"].size(), 400u);
  EXPECT_FALSE(all["downsampled"].get<bool>());
  json few = Get("/api/v1/jobs/" + std::to_string(id) +
                 "/metrics?names=eval/success_rate&max_points=20&from=101&to=300");
  const json& points = few["series"]["eval/success_rate"];
  EXPECT_TRUE(few["downsampled"].get<bool>());
  EXPECT_LE(points.size(), 20u);
  EXPECT_EQ(points.front()[0], 101);  // the extremes of the range survive
  EXPECT_EQ(points.back()[0], 300);

  json list = Get("/api/v1/jobs/" + std::to_string(id) + "/checkpoints")["checkpoints"];
  // Every 50 steps, then the final one; of the 7 periodic ones the newest 5 are kept (the best,
  // at the last step, is the final one).
  ASSERT_EQ(list.size(), 6u);
  EXPECT_EQ(list.front()["step"], 150);
  EXPECT_EQ(list.back()["kind"], "final");
  for (const json& c : list) {
    EXPECT_TRUE(std::filesystem::exists(
        dir_ / "checkpoints" / std::to_string(id) /
        ("a1-" + c["step"].dump() + "-" + c["kind"].get<std::string>() + ".ckpt")));
  }
  EXPECT_FALSE(
      std::filesystem::exists(dir_ / "checkpoints" / std::to_string(id) / "a1-100-latest.ckpt"));
  auto res = client_->Get("/api/v1/checkpoints/" + list.back()["id"].dump());
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 200);
  EXPECT_EQ(res->body, "400");
  EXPECT_EQ(res->get_header_value("X-Checkpoint-Sha256"), Sha256Hex(res->body));
}

TEST_F(HttpTest, ErrorsHaveOneShapeAndRealStatuses) {
  auto check = [&](const httplib::Result& res, int status, const std::string& code) {
    ASSERT_TRUE(res);
    EXPECT_EQ(res->status, status) << res->body;
    json body = json::parse(res->body);
    EXPECT_EQ(body["error"]["code"], code) << res->body;
    EXPECT_TRUE(body["error"]["message"].is_string());
  };
  check(client_->Post("/api/v1/jobs", "{\"kind\": ", "application/json"), 400, "malformed_json");
  check(client_->Post("/api/v1/jobs", std::string(100 * 1024, ' '), "application/json"), 413,
        "body_too_large");
  check(client_->Get("/api/v1/jobs/999"), 404, "not_found");
  check(client_->Get("/api/v1/nothing"), 404, "not_found");
  check(client_->Get("/api/v1/jobs?limit=0"), 400, "invalid_parameter");
  check(client_->Get("/api/v1/jobs?state=sleeping"), 400, "invalid_parameter");
  check(client_->Post("/api/v1/jobs/999/cancel", "", "application/json"), 404, "not_found");
  auto bad = client_->Post("/api/v1/jobs", R"({"kind": "prior", "seed": -1})", "application/json");
  check(bad, 400, "invalid_spec");
  EXPECT_EQ(json::parse(bad->body)["error"]["field"], "seed");
}

TEST_F(HttpTest, IdempotentResubmitReturnsTheSameJob) {
  httplib::Headers headers = {{"Idempotency-Key", "run-42"}};
  json spec = {{"kind", "prior"}, {"seed", 3}};
  auto first = client_->Post("/api/v1/jobs", headers, spec.dump(), "application/json");
  auto again = client_->Post("/api/v1/jobs", headers, spec.dump(), "application/json");
  ASSERT_TRUE(first && again);
  EXPECT_EQ(first->status, 201);
  EXPECT_EQ(again->status, 200);
  EXPECT_EQ(json::parse(first->body)["id"], json::parse(again->body)["id"]);
  spec["seed"] = 4;
  auto other = client_->Post("/api/v1/jobs", headers, spec.dump(), "application/json");
  EXPECT_EQ(other->status, 409);
  EXPECT_EQ(Get("/api/v1/jobs")["jobs"].size(), 1u);
}

TEST_F(HttpTest, CancelRunningThenRetryResumesFromCheckpoint) {
  runner_.HoldAt(30);
  int64_t id = Submit({{"kind", "prior"}, {"config", {{"steps", 100}}}});
  WaitFor(id, [](const json& j) { return j["progress"]["steps_done"] == 30; });
  int status = 0;
  Post("/api/v1/jobs/" + std::to_string(id) + "/cancel", json::object(), &status);
  EXPECT_EQ(status, 200);
  json cancelled = WaitState(id, "cancelled");
  EXPECT_EQ(cancelled["error"]["reason"], "cancelled");
  Post("/api/v1/jobs/" + std::to_string(id) + "/cancel", json::object(), &status);
  EXPECT_EQ(status, 409);
  runner_.Release();
  Post("/api/v1/jobs/" + std::to_string(id) + "/retry", json::object(), &status);
  EXPECT_EQ(status, 200);
  WaitState(id, "succeeded");
  EXPECT_EQ(runner_.resumed_from(), 30);
  EXPECT_EQ(
      Get("/api/v1/jobs/" + std::to_string(id) + "/metrics")["series"]["eval/success_rate"].size(),
      100u);
}

TEST_F(HttpTest, DeleteOnlyFinishedJobsAndTheirFiles) {
  runner_.HoldAt(10);
  int64_t id = Submit({{"kind", "prior"}, {"config", {{"steps", 60}}}});
  WaitState(id, "running");
  auto busy = client_->Delete("/api/v1/jobs/" + std::to_string(id));
  EXPECT_EQ(busy->status, 409);
  runner_.Release();
  WaitState(id, "succeeded");
  auto checkpoint_dir = dir_ / "checkpoints" / std::to_string(id);
  EXPECT_TRUE(std::filesystem::exists(checkpoint_dir));
  EXPECT_EQ(client_->Delete("/api/v1/jobs/" + std::to_string(id))->status, 204);
  EXPECT_FALSE(std::filesystem::exists(checkpoint_dir));
  EXPECT_FALSE(std::filesystem::exists(dir_ / "episodes" / (std::to_string(id) + ".log")));
  int status = 0;
  Get("/api/v1/jobs/" + std::to_string(id), &status);
  EXPECT_EQ(status, 404);
}

TEST_F(HttpTest, TargetWaitsForItsPriorAndGetsItsCheckpoint) {
  runner_.HoldAt(5);
  int64_t prior = Submit({{"kind", "prior"}, {"config", {{"steps", 20}}}});
  int64_t target = Submit({{"kind", "target"}, {"prior", {{"job", prior}}}, {"variant", "her"}});
  json waiting = Get("/api/v1/jobs/" + std::to_string(target));
  EXPECT_EQ(waiting["state"], "waiting");
  EXPECT_EQ(waiting["depends_on"], json::array({prior}));
  runner_.Release();
  json done = WaitState(target, "succeeded");
  EXPECT_EQ(done["spec"]["variant"], "her");
  int status = 0;
  json bad = Post("/api/v1/jobs", {{"kind", "target"}, {"prior", {{"job", target}}}}, &status);
  EXPECT_EQ(status, 400);
  EXPECT_EQ(bad["error"]["field"], "prior.job");
}

TEST_F(HttpTest, APriorJobLendsItsBestValidatedCheckpointAndTheTargetSaysWhich) {
  // Test success peaks at step 10, validation success at step 15 (0.5 after each peak): the
  // choice reads validation, never test.
  int64_t prior = Submit(
      {{"kind", "prior"},
       {"config", {{"steps", 20}, {"checkpoint_every", 5}, {"peak_at", 10}, {"val_peak_at", 15}}}});
  int64_t target = Submit({{"kind", "target"}, {"prior", {{"job", prior}}}, {"variant", "her"}});
  json done = WaitState(target, "succeeded");
  EXPECT_EQ(runner_.prior_used(), "15");
  const json& chosen = done["result"]["prior_checkpoint"];
  EXPECT_EQ(chosen["job"], prior);
  EXPECT_EQ(chosen["step"], 15);
  EXPECT_EQ(chosen["chosen_on"], "validation success_rate");
  EXPECT_DOUBLE_EQ(chosen["value"].get<double>(), 1.0);
  auto res = client_->Get("/api/v1/jobs/" + std::to_string(target) + "/events",
                          {{"Last-Event-ID", "0-0"}});
  ASSERT_TRUE(res);
  EXPECT_NE(res->body.find("prior: checkpoint"), std::string::npos) << res->body;
  EXPECT_NE(res->body.find("step 15, latest), chosen on validation success_rate"),
            std::string::npos)
      << res->body;
}

TEST_F(HttpTest, AblationExpandsAndReports) {
  int64_t id = Submit({{"kind", "ablation"},
                       {"name", "study"},
                       {"variants", {"ours", "her"}},
                       {"seeds", 2},
                       {"config", {{"steps", 20}}}});
  json parent = Get("/api/v1/jobs/" + std::to_string(id));
  ASSERT_EQ(parent["children"].size(), 5u);  // its prior, then 2 variants × 2 seeds
  json children = Get("/api/v1/jobs?parent=" + std::to_string(id))["jobs"];
  int targets = 0;
  for (const json& c : children) {
    if (c["kind"] == "target") {
      ++targets;
      EXPECT_EQ(c["spec"]["prior"]["job"], parent["children"][0]);
    }
  }
  EXPECT_EQ(targets, 4);
  json done = WaitState(id, "succeeded");
  json report = Get("/api/v1/jobs/" + std::to_string(id) + "/report");
  EXPECT_TRUE(report["complete"].get<bool>());
  const json& ours = report["variants"]["ours"];
  EXPECT_EQ(ours["succeeded"], 2);
  // Seeds 0 and 1 peak at 0.5 and 0.6 (their last evaluations): mean 0.55, half-width
  // t(1) · s / sqrt(2) = 12.7062047 · 0.05, for the peak of the mean curve and the mean of peaks;
  // a rate's interval is cut to [0, 1] (issue 31): 0.55 - 0.635 < 0 and 0.55 + 0.635 > 1.
  EXPECT_NEAR(ours["mean_of_seed_peak_success"]["mean"].get<double>(), 0.55, 1e-9);
  EXPECT_NEAR(ours["peak_of_mean_success"]["mean"].get<double>(), 0.55, 1e-9);
  EXPECT_EQ(ours["peak_of_mean_success"]["ci95"], json::array({0.0, 1.0}));
  EXPECT_EQ(ours["peak_of_mean_success"]["step"], 20);
  EXPECT_EQ(done["result"]["variants"]["her"]["runs"], 2);
  int status = 0;
  Get("/api/v1/jobs/" + parent["children"][0].dump() + "/report", &status);
  EXPECT_EQ(status, 409);
}

TEST_F(HttpTest, GracefulStopRequeuesWithCheckpoint) {
  runner_.HoldAt(30);
  int64_t id = Submit({{"kind", "prior"}, {"config", {{"steps", 100}}}});
  WaitFor(id, [](const json& j) { return j["progress"]["steps_done"] == 30; });
  pool_->Stop();
  json job = Get("/api/v1/jobs/" + std::to_string(id));
  EXPECT_EQ(job["state"], "queued");
  EXPECT_EQ(job["attempts"], 0);
  json list = Get("/api/v1/jobs/" + std::to_string(id) + "/checkpoints")["checkpoints"];
  ASSERT_FALSE(list.empty());
  EXPECT_EQ(list.back()["step"], 30);
}

TEST_F(HttpTest, EventStreamResumesFromLastEventId) {
  int64_t id = Submit({{"kind", "prior"}, {"config", {{"steps", 20}}}});
  WaitState(id, "succeeded");
  std::string path = "/api/v1/jobs/" + std::to_string(id) + "/events";
  auto res = client_->Get(path, {{"Last-Event-ID", "0-0"}});
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 200);
  EXPECT_NE(res->body.find("event: log"), std::string::npos);
  EXPECT_NE(res->body.find("event: metrics"), std::string::npos);
  EXPECT_NE(res->body.find("\"state\":\"succeeded\""), std::string::npos);
  // Resuming from the last id sent repeats no log or metric event.
  size_t last = res->body.rfind("id: ");
  std::string id_line = res->body.substr(last + 4, res->body.find('\n', last) - last - 4);
  auto again = client_->Get(path, {{"Last-Event-ID", id_line}});
  ASSERT_TRUE(again);
  EXPECT_EQ(again->body.find("event: log"), std::string::npos) << again->body;
  EXPECT_EQ(again->body.find("event: metrics"), std::string::npos);
  EXPECT_NE(again->body.find("event: state"), std::string::npos);
}

TEST_F(HttpTest, StaticFilesStayInsideWebDir) {
  auto placeholder = client_->Get("/");
  ASSERT_TRUE(placeholder);
  EXPECT_EQ(placeholder->status, 200);
  EXPECT_NE(placeholder->body.find("needlerl"), std::string::npos);
  std::ofstream(dir_ / "web" / "app.js") << "console.log(1);";
  std::ofstream(dir_ / "secret.txt") << "secret";
  auto js = client_->Get("/app.js");
  EXPECT_EQ(js->status, 200);
  EXPECT_EQ(js->get_header_value("Content-Type"), "text/javascript; charset=utf-8");
  for (const char* escape : {"/../secret.txt", "/%2e%2e/secret.txt", "/..%2fsecret.txt"}) {
    auto res = client_->Get(escape);
    ASSERT_TRUE(res) << escape;
    EXPECT_GE(res->status, 400) << escape;
    EXPECT_EQ(res->body.find("secret\""), std::string::npos);
    EXPECT_NE(res->body, "secret");
  }
  std::filesystem::create_directory_symlink(dir_, dir_ / "web" / "up");
  EXPECT_EQ(client_->Get("/up/secret.txt")->status, 400);
}

TEST_F(HttpTest, ListPagesNewestFirst) {
  for (int i = 0; i < 5; ++i) Submit({{"kind", "prior"}, {"seed", i}, {"priority", -1}});
  json page = Get("/api/v1/jobs?limit=2");
  ASSERT_EQ(page["jobs"].size(), 2u);
  EXPECT_EQ(page["jobs"][0]["id"], 5);
  json next = Get("/api/v1/jobs?limit=2&after=" + page["next_after"].dump());
  EXPECT_EQ(next["jobs"][0]["id"], 3);
  json info = Get("/api/v1/info");
  EXPECT_EQ(info["workers"], 2);
  auto metrics = client_->Get("/metrics");
  EXPECT_NE(metrics->body.find("needlerl_jobs_submitted_total 5"), std::string::npos);
}

TEST_F(HttpTest, InfoDescribesEachTaskFromTheSim) {
  json info = Get("/api/v1/info");
  ASSERT_EQ(info["tasks"].size(), 2u);
  for (const json& task : info["tasks"]) {
    const json& fields = task["observation"]["fields"];
    ASSERT_EQ(fields.size(), 6u) << task.dump();
    int next_offset = 0;  // the fields tile the observation in order, without gaps
    for (const json& f : fields) {
      EXPECT_EQ(f["offset"], next_offset) << f.dump();
      next_offset += f["size"].get<int>();
    }
    EXPECT_EQ(next_offset, task["observation"]["size"]);
    EXPECT_EQ(fields[0]["name"], "tip_pos");
    EXPECT_EQ(task["action"]["size"], 5);
  }
  EXPECT_EQ(info["tasks"][0]["name"], "NeedleReach");
  EXPECT_EQ(info["tasks"][0]["max_steps"], 50);
  EXPECT_EQ(info["tasks"][1]["max_steps"], 100);
  EXPECT_DOUBLE_EQ(info["tasks"][1]["success_threshold_m"].get<double>(), 0.005);
  EXPECT_EQ(info["tasks"][1]["desired_goals"].size(), 2u);
  EXPECT_EQ(info["grasp_modes"],
            json({"assisted", "friction", "assisted_centred", "assisted_rechecked"}));
}

// The kinds' table as the dashboard reads it: one row per kind in `kinds` order, each with what
// its schema allows and requires and what it is handed when it runs.
TEST_F(HttpTest, InfoListsTheKindsTable) {
  const json info = Get("/api/v1/info");
  const json& table = info["kind_table"];
  ASSERT_EQ(table.size(), info["kinds"].size());
  std::map<std::string, json> rows;
  for (size_t i = 0; i < table.size(); ++i) {
    EXPECT_EQ(table[i]["name"], info["kinds"][i]);
    EXPECT_EQ(table[i]["schema"], "job." + table[i]["name"].get<std::string>() + ".schema.json");
    rows[table[i]["name"]] = table[i];
  }
  const auto has = [](const json& list, const char* name) {
    return std::find(list.begin(), list.end(), json(name)) != list.end();
  };
  EXPECT_EQ(rows["target"]["inputs"], "prior");
  EXPECT_TRUE(has(rows["target"]["required"], "prior"));
  EXPECT_TRUE(has(rows["target"]["fields"], "variant"));
  EXPECT_FALSE(has(rows["prior"]["fields"], "variant"));
  EXPECT_EQ(rows["eval"]["inputs"], "checkpoint");
  EXPECT_TRUE(has(rows["eval"]["required"], "checkpoint"));
  EXPECT_FALSE(rows["eval"]["counts_steps"]);
  EXPECT_EQ(rows["ablation"]["inputs"], "children");
  EXPECT_FALSE(rows["ablation"]["runs"]);
  EXPECT_TRUE(has(rows["ablation"]["fields"], "seeds"));
  EXPECT_TRUE(rows["prior"]["counts_steps"]);
  EXPECT_EQ(rows["prior"]["stage"], "prior");
  EXPECT_EQ(rows["prior"]["result"], "PriorResult");
  EXPECT_EQ(rows["eval"]["result"], "EvalResult");
}

}  // namespace
}  // namespace needlerl::server
