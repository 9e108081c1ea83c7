// The daemon's log (server/common/log.h): the formats and levels, the access line of a request, and
// a job's lifecycle lines, read through a sink the test installs.
#include "server/common/log.h"

#include <algorithm>
#include <chrono>
#include <mutex>
#include <regex>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/server/server_fixture.h"

namespace needlerl::server {
namespace {

using nlohmann::json;

// Installs a sink that keeps every line; the default log (text, info, stderr) comes back after.
class LogCapture {
 public:
  LogCapture(log::Level level, log::Format format) {
    log::Init({level, format, [this](std::string_view line) {
                 std::lock_guard<std::mutex> lock(mu_);
                 lines_.emplace_back(line);
               }});
  }
  ~LogCapture() { log::Init({}); }

  std::vector<std::string> Lines() {
    std::lock_guard<std::mutex> lock(mu_);
    return lines_;
  }
  // The lines as JSON objects (each line must be one).
  std::vector<json> Records() {
    std::vector<json> out;
    for (const std::string& line : Lines()) {
      EXPECT_TRUE(!line.empty() && line.back() == '\n') << line;
      EXPECT_EQ(std::count(line.begin(), line.end(), '\n'), 1) << line;
      json record = json::parse(line, nullptr, false);
      EXPECT_TRUE(record.is_object()) << line;
      if (record.is_object()) out.push_back(std::move(record));
    }
    return out;
  }
  // Waits (up to 20 s, which fails the test) for a record that `match` accepts; the server writes
  // a request's line after its response, so a client may read the response first.
  template <typename Pred>
  json WaitFor(Pred match) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    while (std::chrono::steady_clock::now() < deadline) {
      for (const json& record : Records()) {
        if (match(record)) return record;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    ADD_FAILURE() << "no such log line among:\n" << Joined();
    return json();
  }
  std::string Joined() {
    std::string out;
    for (const std::string& line : Lines()) out += line;
    return out;
  }

 private:
  std::mutex mu_;
  std::vector<std::string> lines_;
};

TEST(Log, JsonFormatWritesOneObjectPerLineWithTheFields) {
  LogCapture capture(log::Level::kInfo, log::Format::kJson);
  log::Info("job submitted", {{"id", 7}, {"kind", "prior"}, {"parent", nullptr}});
  log::Warn("two\nlines \"quoted\"", {{"msg", "a field named like a member"}});
  const std::vector<json> records = capture.Records();
  ASSERT_EQ(records.size(), 2u) << capture.Joined();
  const std::regex iso(R"(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z)");
  for (const json& r : records) {
    ASSERT_TRUE(r.contains("ts") && r["ts"].is_string()) << r.dump();
    EXPECT_TRUE(std::regex_match(r["ts"].get<std::string>(), iso)) << r["ts"];
  }
  EXPECT_EQ(records[0]["level"], "info");
  EXPECT_EQ(records[0]["msg"], "job submitted");
  EXPECT_EQ(records[0]["id"], 7);
  EXPECT_EQ(records[0]["kind"], "prior");
  EXPECT_TRUE(records[0].contains("parent") && records[0]["parent"].is_null());
  EXPECT_EQ(records[1]["level"], "warn");
  EXPECT_EQ(records[1]["msg"], "two\nlines \"quoted\"");
  EXPECT_EQ(records[1]["field_msg"], "a field named like a member");
}

TEST(Log, TextFormatWritesTimestampLevelMessageAndPairs) {
  LogCapture capture(log::Level::kInfo, log::Format::kText);
  log::Info("request", {{"method", "GET"}, {"status", 200}, {"note", "two words"}});
  log::Error("a\nb");
  const std::vector<std::string> lines = capture.Lines();
  ASSERT_EQ(lines.size(), 2u) << capture.Joined();
  EXPECT_TRUE(std::regex_match(
      lines[0], std::regex(R"(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z info request method=GET )"
                           R"(status=200 note="two words"\n)")))
      << lines[0];
  EXPECT_NE(lines[1].find(" error a\\nb\n"), std::string::npos) << lines[1];
}

TEST(Log, WarnLevelSuppressesInfoAndBelow) {
  LogCapture capture(log::Level::kWarn, log::Format::kJson);
  EXPECT_FALSE(log::Enabled(log::Level::kInfo));
  log::Debug("debug line");
  log::Info("info line");
  log::Warn("warn line");
  log::Error("error line");
  const std::vector<json> records = capture.Records();
  ASSERT_EQ(records.size(), 2u) << capture.Joined();
  EXPECT_EQ(records[0]["msg"], "warn line");
  EXPECT_EQ(records[1]["msg"], "error line");
}

TEST(Log, OffWritesNothing) {
  LogCapture capture(log::Level::kOff, log::Format::kText);
  log::Error("error line");
  EXPECT_TRUE(capture.Lines().empty()) << capture.Joined();
}

TEST(Log, ParsesTheOptionNames) {
  EXPECT_EQ(log::ParseLevel("trace"), log::Level::kTrace);
  EXPECT_EQ(log::ParseLevel("warn"), log::Level::kWarn);
  EXPECT_EQ(log::ParseLevel("off"), log::Level::kOff);
  EXPECT_FALSE(log::ParseLevel("warning"));
  EXPECT_EQ(log::ParseFormat("json"), log::Format::kJson);
  EXPECT_FALSE(log::ParseFormat("yaml"));
}

// The fixture with its workers started by the test, once the log is captured and the job is
// submitted (so that the order of the lines is the order of the events).
class LogServerTest : public ServerFixture {
 protected:
  bool StartWorkers() const override { return false; }
};

TEST_F(LogServerTest, RequestWritesAnAccessLineWithTheRouteTemplate) {
  LogCapture capture(log::Level::kInfo, log::Format::kJson);
  int status = 0;
  Get("/api/v1/jobs/424242", &status);
  ASSERT_EQ(status, 404);
  const json line = capture.WaitFor([](const json& r) {
    return r.value("msg", "") == "request" && r.value("path", "") == "/api/v1/jobs/424242";
  });
  EXPECT_EQ(line["level"], "info");
  EXPECT_EQ(line["method"], "GET");
  EXPECT_EQ(line["route"], "/api/v1/jobs/{id}");
  EXPECT_EQ(line["status"], 404);
  EXPECT_GT(line["bytes"].get<int64_t>(), 0);  // the error body
  EXPECT_TRUE(line["ms"].is_number()) << line.dump();
  EXPECT_EQ(line["client"], "127.0.0.1");
}

TEST_F(LogServerTest, HealthChecksAreLoggedAtDebugOnly) {
  auto count_health = [](const std::vector<json>& records) {
    return std::count_if(records.begin(), records.end(),
                         [](const json& r) { return r.value("route", "") == "/healthz"; });
  };
  {
    LogCapture capture(log::Level::kInfo, log::Format::kJson);
    // One connection: its requests are served, and logged, one after another.
    client_->set_keep_alive(true);
    ASSERT_TRUE(client_->Get("/healthz"));
    ASSERT_TRUE(client_->Get("/api/v1/info"));
    capture.WaitFor([](const json& r) { return r.value("route", "") == "/api/v1/info"; });
    EXPECT_EQ(count_health(capture.Records()), 0) << capture.Joined();
  }
  LogCapture capture(log::Level::kDebug, log::Format::kJson);
  ASSERT_TRUE(client_->Get("/healthz"));
  const json line =
      capture.WaitFor([](const json& r) { return r.value("route", "") == "/healthz"; });
  EXPECT_EQ(line["level"], "debug");
  EXPECT_EQ(line["status"], 200);
}

TEST_F(LogServerTest, EventStreamWritesOneLineWhenItEnds) {
  const int64_t id = Submit({{"kind", "prior"}, {"config", {{"steps", 10}}}});
  pool_->Start();
  WaitState(id, "succeeded");
  LogCapture capture(log::Level::kInfo, log::Format::kJson);
  // The stream of a finished job sends what there is and ends.
  auto res = client_->Get("/api/v1/jobs/" + std::to_string(id) + "/events");
  ASSERT_TRUE(res);
  ASSERT_EQ(res->status, 200);
  const json line = capture.WaitFor(
      [](const json& r) { return r.value("route", "") == "/api/v1/jobs/{id}/events"; });
  EXPECT_EQ(line["msg"], "stream ended");
  EXPECT_EQ(line["status"], 200);
  EXPECT_EQ(line["bytes"], res->body.size());
  EXPECT_GT(res->body.size(), 0u);
}

TEST_F(LogServerTest, JobRunWritesSubmittedClaimedCheckpointFinishedInOrder) {
  LogCapture capture(log::Level::kInfo, log::Format::kJson);
  const int64_t id =
      Submit({{"kind", "prior"}, {"config", {{"steps", 100}, {"checkpoint_every", 50}}}});
  ASSERT_GT(id, 0);
  pool_->Start();
  WaitState(id, "succeeded");
  capture.WaitFor([&](const json& r) { return r.value("msg", "") == "job finished"; });

  // The lifecycle lines of this job, in the order written.
  std::vector<json> lines;
  for (const json& r : capture.Records()) {
    if (r.value("msg", "").rfind("job ", 0) == 0 && r.value("id", int64_t{0}) == id) {
      lines.push_back(r);
    }
  }
  std::vector<std::string> messages;
  for (const json& r : lines) messages.push_back(r["msg"]);
  const std::vector<std::string> expected = {"job submitted", "job claimed", "job checkpoint",
                                             "job checkpoint", "job finished"};
  ASSERT_EQ(messages, expected) << capture.Joined();
  EXPECT_EQ(lines[0]["kind"], "prior");
  EXPECT_TRUE(lines[0]["parent"].is_null());
  EXPECT_EQ(lines[1]["attempt"], 1);
  EXPECT_EQ(lines[1]["owner"].get<std::string>().rfind("test:", 0), 0u) << lines[1].dump();
  EXPECT_EQ(lines[2]["step"], 50);
  EXPECT_EQ(lines[2]["kind"], "latest");
  EXPECT_EQ(lines[3]["step"], 100);
  EXPECT_EQ(lines[3]["kind"], "final");
  EXPECT_EQ(lines[4]["state"], "succeeded");
  EXPECT_TRUE(lines[4]["reason"].is_null());
  EXPECT_TRUE(lines[4]["duration_s"].is_number()) << lines[4].dump();
  for (const json& r : lines) EXPECT_EQ(r["level"], "info") << r.dump();
}

TEST_F(LogServerTest, FailedJobFinishesWithItsReasonAtWarn) {
  LogCapture capture(log::Level::kInfo, log::Format::kJson);
  // A target of the fake runner's failing seed: it fails at step 5 (diverged).
  const int64_t prior = Submit({{"kind", "prior"}, {"config", {{"steps", 10}}}});
  runner_.FailSeed(0);
  const int64_t target = Submit({{"kind", "target"}, {"prior", {{"job", prior}}}});
  pool_->Start();
  WaitState(target, "failed");
  const json line = capture.WaitFor([&](const json& r) {
    return r.value("msg", "") == "job finished" && r.value("id", int64_t{0}) == target;
  });
  EXPECT_EQ(line["level"], "warn");
  EXPECT_EQ(line["state"], "failed");
  EXPECT_EQ(line["reason"], "diverged");
}

// Every job that reaches a final state logs "job finished" once, whatever ended it: a cancel of
// a queued job, a dependency that did not succeed (a waiting job cancelled by it, and one
// submitted after it had ended, which is cancelled at submission), the children of an ablation
// cancelled with it.
TEST_F(LogServerTest, EveryEndedJobLogsItsEndOnceWhateverEndedIt) {
  LogCapture capture(log::Level::kInfo, log::Format::kJson);
  const int64_t first = Submit({{"kind", "prior"}, {"config", {{"steps", 10}}}});
  const int64_t waiting =
      Submit({{"kind", "prior"}, {"config", {{"steps", 10}}}, {"depends_on", {first}}});
  const int64_t study = Submit({{"kind", "ablation"},
                                {"prior", {{"job", first}}},
                                {"variants", {"ours", "her"}},
                                {"seeds", json::array({0})}});
  ASSERT_EQ(client_->Post("/api/v1/jobs/" + std::to_string(first) + "/cancel")->status, 200);
  const int64_t late =
      Submit({{"kind", "prior"}, {"config", {{"steps", 10}}}, {"depends_on", {first}}});
  ASSERT_TRUE(first > 0 && waiting > 0 && study > 0 && late > 0);
  pool_->Start();  // the study, its runs cancelled, is summarised by a worker
  WaitState(study, "failed");
  std::vector<int64_t> ended = {first, waiting, late, study};
  const json children = Get("/api/v1/jobs/" + std::to_string(study))["children"];
  for (int64_t child : children) ended.push_back(child);
  ASSERT_EQ(ended.size(), 6u);
  capture.WaitFor([&](const json& r) {
    return r.value("msg", "") == "job finished" && r.value("id", int64_t{0}) == study;
  });
  for (int64_t id : ended) {
    int lines = 0;
    std::string state;
    for (const json& r : capture.Records()) {
      if (r.value("msg", "") != "job finished" || r.value("id", int64_t{0}) != id) continue;
      ++lines;
      state = r.value("state", "");
    }
    EXPECT_EQ(lines, 1) << "job " << id << ":\n" << capture.Joined();
    EXPECT_EQ(state, id == study ? "failed" : "cancelled") << "job " << id;
  }
}

}  // namespace
}  // namespace needlerl::server
