// Cursor pagination of every list (issue 20): for jobs, a job's checkpoints and its recorded
// episodes, pages join to the whole list, `Link: <...>; rel="next"` is there exactly when a next
// page is, and a bad cursor or limit is a 400 naming the field. Against a real server on a free
// port, with rows written straight into its store.
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "server/store/store.h"
#include "tests/server/server_fixture.h"

namespace needlerl::server {
namespace {

using nlohmann::json;

class PaginationTest : public ServerFixture {
 protected:
  bool StartWorkers() const override { return false; }

  // A claimed job with `n` checkpoints and `n` recorded episodes.
  int64_t JobWithRows(int n) {
    NewJob job;
    job.kind = "prior";
    job.spec = {{"kind", "prior"}};
    EXPECT_TRUE(store_->queue().Submit(job).ok());
    Claim c = *store_->queue().ClaimNext("test", 60);
    for (int i = 0; i < n; ++i) {
      store_->results().AddCheckpoint(c, 10 * i, "latest", "ckpt" + std::to_string(i), 1, "00");
      store_->results().AddRecording(c, json{{"episode", i}}.dump());
    }
    return c.job_id;
  }

  // Follows the list at `path` page by page with `limit`, checking the Link header against
  // next_cursor on each, and returns every item of `key` in order.
  json FollowPages(const std::string& path, const std::string& key, int limit, int* pages) {
    json all = json::array();
    std::string url =
        path + (path.find('?') == std::string::npos ? "?" : "&") + "limit=" + std::to_string(limit);
    for (*pages = 0; *pages < 100; ++*pages) {
      auto res = client_->Get(url);
      EXPECT_TRUE(res && res->status == 200) << url << (res ? ": " + res->body : "");
      if (!res || res->status != 200) break;
      json body = json::parse(res->body);
      EXPECT_LE(body[key].size(), static_cast<size_t>(limit));
      for (const json& item : body[key]) all.push_back(item);
      if (body["next_cursor"].is_null()) {
        EXPECT_FALSE(res->has_header("Link")) << url;
        ++*pages;
        break;
      }
      const std::string next = body["next_cursor"].get<std::string>();
      const std::string link = res->get_header_value("Link");
      EXPECT_NE(link.find("cursor=" + next), std::string::npos) << link;
      EXPECT_NE(link.find("limit=" + std::to_string(limit)), std::string::npos) << link;
      EXPECT_EQ(link.substr(link.find('>')), ">; rel=\"next\"") << link;
      url = link.substr(1, link.find('>') - 1);
    }
    return all;
  }

  void ExpectBadParameter(const std::string& url, const std::string& field) {
    auto res = client_->Get(url);
    ASSERT_TRUE(res);
    EXPECT_EQ(res->status, 400) << url;
    json error = json::parse(res->body)["error"];
    EXPECT_EQ(error["code"], "invalid_parameter") << url;
    EXPECT_EQ(error["field"], field) << url;
    EXPECT_EQ(error["message"].get<std::string>().rfind(field + ":", 0), 0u) << error.dump();
  }
};

TEST_F(PaginationTest, CheckpointsAndEpisodesPagesJoinToTheWholeList) {
  const std::string job = "/api/v1/jobs/" + std::to_string(JobWithRows(5));
  const json whole_checkpoints = json::parse(client_->Get(job + "/checkpoints")->body);
  ASSERT_EQ(whole_checkpoints["checkpoints"].size(), 5u);
  EXPECT_TRUE(whole_checkpoints["next_cursor"].is_null());
  int pages = 0;
  EXPECT_EQ(FollowPages(job + "/checkpoints", "checkpoints", 2, &pages),
            whole_checkpoints["checkpoints"]);
  EXPECT_EQ(pages, 3);
  // A page that ends exactly at the end has no next page.
  EXPECT_EQ(FollowPages(job + "/checkpoints", "checkpoints", 5, &pages).size(), 5u);
  EXPECT_EQ(pages, 1);

  const json whole_episodes = json::parse(client_->Get(job + "/episodes")->body);
  ASSERT_EQ(whole_episodes["episodes"].size(), 5u);
  EXPECT_EQ(FollowPages(job + "/episodes", "episodes", 3, &pages), whole_episodes["episodes"]);
  EXPECT_EQ(pages, 2);
  EXPECT_EQ(whole_episodes["episodes"][4]["episode"], 4);
}

TEST_F(PaginationTest, JobsPagesNewestFirstKeepTheFilters) {
  for (int i = 0; i < 6; ++i) JobWithRows(0);
  const json whole = json::parse(client_->Get("/api/v1/jobs")->body)["jobs"];
  ASSERT_EQ(whole.size(), 6u);
  int pages = 0;
  EXPECT_EQ(FollowPages("/api/v1/jobs", "jobs", 4, &pages), whole);
  EXPECT_EQ(pages, 2);
  // The filter rides along in the Link.
  const json running = FollowPages("/api/v1/jobs?state=running&kind=prior", "jobs", 1, &pages);
  EXPECT_EQ(running, whole);
  EXPECT_EQ(pages, 6);
}

TEST_F(PaginationTest, BadCursorOrLimitNamesTheField) {
  const std::string job = "/api/v1/jobs/" + std::to_string(JobWithRows(1));
  for (const std::string& list :
       std::vector<std::string>{"/api/v1/jobs", job + "/checkpoints", job + "/episodes"}) {
    for (const char* cursor : {"", "x", "c", "c-1", "c01", "c1x", "c99999999999999999999"}) {
      ExpectBadParameter(list + "?cursor=" + cursor, "cursor");
    }
    for (const char* limit : {"0", "-1", "ten", "100001"}) {
      ExpectBadParameter(list + "?limit=" + limit, "limit");
    }
  }
  ExpectBadParameter(job + "/checkpoints?limit=1001", "limit");
  ExpectBadParameter(job + "/episodes?limit=101", "limit");
  EXPECT_EQ(client_->Get(job + "/checkpoints?limit=1000")->status, 200);
}

}  // namespace
}  // namespace needlerl::server
