// The JSON Schemas as the contract of POST /api/v1/jobs, over HTTP with the real learner's
// normalization: GET /api/v1/schemas serves them, and every kind's normalized spec (what GET
// /api/v1/jobs/{id} returns) conforms to its schema and, posted back, is the same job.
#include <gtest/gtest.h>

#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "server/jobs/json_schema.h"
#include "server/jobs/runner.h"
#include "server/store/job_vocab.h"
#include "tests/server/server_fixture.h"

namespace needlerl::server {
namespace {

using nlohmann::json;

class SpecRoundTripTest : public ServerFixture {
 protected:
  JobRunner& Runner() override { return *learner_; }
  bool StartWorkers() const override { return false; }  // the jobs are only submitted
  void ConfigureApi(ApiOptions& options) override { options.limits = SpecLimits{}; }

  json PostWithKey(const json& spec, const std::string& key, int* status) {
    auto res =
        client_->Post("/api/v1/jobs", {{"Idempotency-Key", key}}, spec.dump(), "application/json");
    *status = res ? res->status : -1;
    return res ? json::parse(res->body) : json();
  }

  // Submits `spec` under a fresh key, then posts the spec the job reads back under the same key:
  // the server must find it the same job (200, same id), not a different spec (409) nor an
  // invalid one (400). Returns the job.
  json RoundTrip(const json& spec) {
    const std::string key = "round-trip-" + std::to_string(++keys_);
    int status = 0;
    json first = PostWithKey(spec, key, &status);
    EXPECT_EQ(status, 201) << spec.dump() << " -> " << first.dump();
    json stored = Get("/api/v1/jobs/" + std::to_string(first.value("id", 0)))["spec"];
    EXPECT_TRUE(CheckSpecSchema(stored).ok()) << "stored spec fails its schema: " << stored.dump();
    json again = PostWithKey(stored, key, &status);
    EXPECT_EQ(status, 200) << "posted back: " << stored.dump() << " -> " << again.dump();
    EXPECT_EQ(again.value("id", -1), first.value("id", 0));
    return first;
  }

  std::unique_ptr<JobRunner> learner_ = MakeLearnerRunner();
  int keys_ = 0;
};

TEST_F(SpecRoundTripTest, EveryKindsStoredSpecPostsBackAsTheSameJob) {
  const int64_t prior =
      RoundTrip({{"kind", "prior"}, {"preset", "smoke"}, {"seed", 4}, {"config", {{"tau", 0.02}}}})
          .value("id", 0);
  RoundTrip({{"kind", "target"}, {"prior", {{"job", prior}}}, {"variant", "her_bc"}});
  // A checkpoint of the prior, for the kinds that name one.
  Claim claim = *store_->queue().ClaimNext("test", 60);
  ASSERT_EQ(claim.job_id, prior);
  ASSERT_TRUE(store_->results().AddCheckpoint(claim, 100, "latest", "ckpt", 1, "00"));
  const int64_t checkpoint =
      Get("/api/v1/jobs/" + std::to_string(prior) + "/checkpoints")["checkpoints"][0]["id"];
  RoundTrip({{"kind", "target"}, {"prior", {{"checkpoint", checkpoint}}}, {"preset", "smoke"}});
  RoundTrip({{"kind", "eval"}, {"checkpoint", checkpoint}, {"episodes", 7}});
  RoundTrip({{"kind", "ablation"},
             {"variants", {"ours", "her"}},
             {"seeds", 2},
             {"preset", "smoke"},
             {"config", {{"batch_size", 64}}}});
  const json study = RoundTrip({{"kind", "ablation"},
                                {"name", "reuse"},
                                {"variants", {"preload_only"}},
                                {"prior", {{"job", prior}}}});
  EXPECT_EQ(Get("/api/v1/jobs/" + std::to_string(study.value("id", 0)))["spec"]["config"],
            json::object())
      << "an ablation's config is the overrides its runs share, not one variant's whole config";
}

TEST_F(SpecRoundTripTest, AStudysRunPostedBackIsTheSameRun) {
  int status = 0;
  json study = Post(
      "/api/v1/jobs",
      {{"kind", "ablation"}, {"variants", {"her"}}, {"seeds", 1}, {"preset", "smoke"}}, &status);
  ASSERT_EQ(status, 201) << study.dump();
  const int64_t prior = study["id"].get<int64_t>() + 1, run = prior + 1;
  json child = Get("/api/v1/jobs/" + std::to_string(run))["spec"];
  ASSERT_EQ(child["prior"], json({{"job", prior}}));
  json resubmitted = Post("/api/v1/jobs", child, &status);
  ASSERT_EQ(status, 201) << resubmitted.dump();
  EXPECT_EQ(resubmitted["spec"], child);
}

TEST_F(SpecRoundTripTest, TheSchemasAreServedAsCompiledIn) {
  json list = Get("/api/v1/schemas");
  EXPECT_EQ(list["kinds"],
            json(std::vector<std::string>(kJobKindNames.begin(), kJobKindNames.end())));
  ASSERT_EQ(list["schemas"].size(), EmbeddedSchemas().size());
  for (const json& name : list["schemas"]) {
    auto res = client_->Get("/api/v1/schemas/" + name.get<std::string>());
    ASSERT_TRUE(res);
    EXPECT_EQ(res->status, 200) << name;
    EXPECT_EQ(res->body, std::string(FindSchema(name.get<std::string>())->text));
    EXPECT_EQ(res->get_header_value("Content-Type"), "application/schema+json");
    auto again = client_->Get("/api/v1/schemas/" + name.get<std::string>(),
                              {{"If-None-Match", res->get_header_value("ETag")}});
    ASSERT_TRUE(again);
    EXPECT_EQ(again->status, 304) << name;
  }
  int status = 0;
  json missing = Get("/api/v1/schemas/job.train.schema.json", &status);
  EXPECT_EQ(status, 404);
  EXPECT_EQ(missing["error"]["field"], "name");
}

TEST_F(SpecRoundTripTest, ARefusedSpecNamesItsFieldOverHttp) {
  int status = 0;
  json refused =
      Post("/api/v1/jobs", {{"kind", "prior"}, {"config", {{"total_steps", 1e9}}}}, &status);
  EXPECT_EQ(status, 400);
  EXPECT_EQ(refused["error"]["code"], "invalid_spec");
  EXPECT_EQ(refused["error"]["field"], "config.total_steps");
  EXPECT_NE(refused["error"]["message"].get<std::string>().find("at most 20000000"),
            std::string::npos)
      << refused.dump();
  EXPECT_EQ(Get("/api/v1/jobs")["jobs"].size(), 0u) << "nothing is queued";
}

}  // namespace
}  // namespace needlerl::server
