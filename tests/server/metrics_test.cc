// GET /metrics scraped from a real server after known requests (issue 20): request durations by
// route template and method, responses by the status sent (never -1), streams apart, jobs by
// state, job wall times by kind, workers by executor, the process metrics; and the whole
// exposition through the Prometheus Python client's parser.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "server/api/process_metrics.h"
#include "tests/server/server_fixture.h"

namespace needlerl::server {
namespace {

using nlohmann::json;

// Sample lines of an exposition, "name{labels}" → value (comments left out).
std::map<std::string, double> Samples(const std::string& text) {
  std::map<std::string, double> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] == '#') continue;
    const size_t space = line.rfind(' ');
    out[line.substr(0, space)] = std::stod(line.substr(space + 1));
  }
  return out;
}

// The samples of an exposition's counters and histograms (the families declared "# TYPE name
// counter|histogram"): what Prometheus' rate() reads, which must never go down.
std::map<std::string, double> MonotonicSamples(const std::string& text) {
  std::vector<std::string> families;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    std::istringstream words(line);
    std::string hash, type, name, kind;
    if (words >> hash >> type >> name >> kind && hash == "#" && type == "TYPE" &&
        (kind == "counter" || kind == "histogram")) {
      families.push_back(name);
    }
  }
  std::map<std::string, double> out;
  for (const auto& [sample, value] : Samples(text)) {
    const std::string name = sample.substr(0, sample.find('{'));
    for (const std::string& f : families) {
      if (name == f || name == f + "_bucket" || name == f + "_sum" || name == f + "_count") {
        out[sample] = value;
      }
    }
  }
  return out;
}

// Runs `command` with `input` on its standard input; its exit status, and what it printed (both
// streams) in `output`.
int RunWithInput(const std::filesystem::path& dir, const std::string& command,
                 const std::string& input, std::string* output) {
  const std::string file = (dir / "stdin.txt").string();
  std::ofstream(file) << input;
  const std::string line = command + " < " + file + " 2>&1";
  std::unique_ptr<FILE, int (*)(FILE*)> pipe(::popen(line.c_str(), "r"), ::pclose);
  if (!pipe) return -1;
  char buffer[4096];
  for (size_t n; (n = std::fread(buffer, 1, sizeof buffer, pipe.get())) > 0;) {
    output->append(buffer, n);
  }
  return ::pclose(pipe.release());
}

class MetricsTest : public ServerFixture {
 protected:
  std::string Scrape() {
    auto res = client_->Get("/metrics");
    EXPECT_TRUE(res && res->status == 200);
    return res ? res->body : "";
  }
  // Scrapes until `ready` holds: a request is recorded just after its response is written, so
  // one answered on another connection may not be counted yet when the scrape arrives.
  template <typename Pred>
  std::map<std::string, double> ScrapeUntil(Pred ready, std::string* text = nullptr) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    std::string body;
    std::map<std::string, double> samples;
    do {
      body = Scrape();
      samples = Samples(body);
    } while (!ready(samples) && std::chrono::steady_clock::now() < deadline);
    EXPECT_TRUE(ready(samples)) << body;
    if (text) *text = body;
    return samples;
  }
  // Known traffic: a job submitted and run, asked for 3 times and once under an unknown id, a
  // HEAD, an event stream, a method without a route, and a request without the token. Returns the
  // job's id.
  int64_t MakeTraffic() {
    const int64_t id = Submit({{"kind", "prior"}, {"config", {{"steps", 20}}}});
    WaitState(id, "succeeded");
    const std::string job = "/api/v1/jobs/" + std::to_string(id);
    for (int i = 0; i < 2; ++i) Get(job);  // with WaitState's, at least 3
    Get("/api/v1/jobs/999999");
    EXPECT_EQ(client_->Head("/api/v1/info")->status, 200);
    EXPECT_EQ(client_->Get(job + "/events")->status, 200);  // ends: the job has finished
    EXPECT_EQ(client_->Put(job, "{}", "application/json")->status, 405);
    httplib::Client anonymous("127.0.0.1", port_);
    EXPECT_EQ(anonymous.Get("/api/v1/info")->status, 401);
    return id;
  }
};

constexpr const char* kJobGet =
    "needlerl_http_request_duration_seconds_count{route=\"/api/v1/jobs/{id}\",method=\"GET\","
    "code=\"200\"}";

TEST_F(MetricsTest, SeriesCarryRouteTemplatesMethodsAndTheStatusesSent) {
  MakeTraffic();
  // Every request above counted (the last ones may be recorded just after the scrape asked).
  const std::map<std::string, double> expected = {
      {"needlerl_http_responses_total{route=\"/api/v1/jobs\",method=\"POST\",code=\"201\"}", 1},
      {"needlerl_http_responses_total{route=\"/api/v1/jobs/{id}\",method=\"GET\",code=\"404\"}", 1},
      {"needlerl_http_responses_total{route=\"/api/v1/info\",method=\"HEAD\",code=\"200\"}", 1},
      {"needlerl_http_responses_total{route=\"(unrouted)\",method=\"PUT\",code=\"405\"}", 1},
      {"needlerl_http_responses_total{route=\"(unrouted)\",method=\"GET\",code=\"401\"}", 1},
      // The stream: a response by the status it sent, but no duration.
      {"needlerl_http_responses_total{route=\"/api/v1/jobs/{id}/events\",method=\"GET\","
       "code=\"200\"}",
       1},
      {"needlerl_http_streams_total", 1},
      {"needlerl_http_request_duration_seconds_count{route=\"/api/v1/jobs\",method=\"POST\","
       "code=\"201\"}",
       1},
      {"needlerl_http_request_duration_seconds_count{route=\"/api/v1/jobs/{id}\",method=\"GET\","
       "code=\"404\"}",
       1},
      {"needlerl_http_request_duration_seconds_count{route=\"/api/v1/info\",method=\"HEAD\","
       "code=\"200\"}",
       1},
      {"needlerl_http_request_duration_seconds_count{route=\"(unrouted)\",method=\"PUT\","
       "code=\"405\"}",
       1},
      {"needlerl_http_request_duration_seconds_count{route=\"(unrouted)\",method=\"GET\","
       "code=\"401\"}",
       1},
  };
  std::string text;
  auto s = ScrapeUntil(
      [&](const auto& m) {
        for (const auto& [key, value] : expected) {
          if (!m.count(key) || m.at(key) != value) return false;
        }
        return m.count(kJobGet) && m.at(kJobGet) >= 3;
      },
      &text);
  // Request durations: by template, never by the raw path; each series' +Inf bucket is its count,
  // and a route that never streams has as many durations as responses.
  ASSERT_TRUE(s.count(kJobGet)) << text;
  EXPECT_GE(s[kJobGet], 3);  // WaitState's polls and two more
  EXPECT_EQ(s["needlerl_http_request_duration_seconds_bucket{route=\"/api/v1/jobs/{id}\","
              "method=\"GET\",code=\"200\",le=\"+Inf\"}"],
            s[kJobGet]);
  EXPECT_EQ(
      s["needlerl_http_responses_total{route=\"/api/v1/jobs/{id}\",method=\"GET\",code=\"200\"}"],
      s[kJobGet]);
  EXPECT_EQ(text.find("route=\"/api/v1/jobs/1\""), std::string::npos);
  EXPECT_EQ(text.find("duration_seconds_count{route=\"/api/v1/jobs/{id}/events\""),
            std::string::npos);  // a stream
  EXPECT_EQ(text.find("code=\"-1\""), std::string::npos);
  EXPECT_EQ(s["needlerl_http_streams_open"], 0);
  // The scrape itself is counted once it is written: a later one sees it.
  ScrapeUntil([](const auto& m) {
    return m.count(
               "needlerl_http_responses_total{route=\"/metrics\",method=\"GET\",code=\"200\"}") > 0;
  });
}

TEST_F(MetricsTest, JobsWorkersAndProcess) {
  MakeTraffic();
  // The worker leaves its busy count just after it has recorded the end.
  auto s = ScrapeUntil([](const auto& m) {
    const std::string busy = "needlerl_workers_busy{executor=\"local\"}";
    return m.count("needlerl_jobs{state=\"succeeded\"}") && m.count(busy) && m.at(busy) == 0;
  });
  EXPECT_EQ(s["needlerl_jobs{state=\"succeeded\"}"], 1);
  EXPECT_EQ(s["needlerl_jobs{state=\"queued\"}"], 0);
  EXPECT_EQ(s["needlerl_job_duration_seconds_count{kind=\"prior\"}"], 1);
  EXPECT_EQ(s["needlerl_job_duration_seconds_bucket{kind=\"prior\",le=\"+Inf\"}"], 1);
  EXPECT_EQ(s["needlerl_job_duration_seconds_bucket{kind=\"prior\",le=\"10\"}"], 1);  // 20 steps
  EXPECT_EQ(s["needlerl_job_duration_seconds_count{kind=\"target\"}"], 0);
  EXPECT_EQ(s["needlerl_jobs_finished_total{kind=\"prior\",state=\"succeeded\"}"], 1);
  EXPECT_EQ(s["needlerl_jobs_finished_total{kind=\"prior\",state=\"failed\"}"], 0);
  EXPECT_GE(s["needlerl_job_duration_seconds_sum{kind=\"prior\"}"], 0);
  EXPECT_EQ(s["needlerl_workers{executor=\"local\"}"], 2);
  EXPECT_EQ(s["needlerl_workers_busy{executor=\"local\"}"], 0);
  EXPECT_EQ(s["needlerl_executor_max_jobs{executor=\"local\"}"], 2);
  EXPECT_EQ(s.count("needlerl_workers"), 0u);  // always labelled
  // The process: this test binary's own /proc/self.
  const double now = NowSeconds();
  EXPECT_GT(s["process_resident_memory_bytes"], 1 << 20);
  EXPECT_GT(s["process_virtual_memory_bytes"], s["process_resident_memory_bytes"]);
  EXPECT_GE(s["process_open_fds"], 3);
  EXPECT_GT(s["process_cpu_seconds_total"], 0);
  EXPECT_LE(s["process_start_time_seconds"], now + 1);
  EXPECT_GT(s["process_start_time_seconds"], now - 3600);
}

TEST(ProcessMetricsTest, ReadsThisProcess) {
  auto before = ReadProcessStats();
  ASSERT_TRUE(before);
  // CPU time grows with work; descriptors with files opened.
  volatile double x = 0;
  for (int i = 0; i < 50000000; ++i) x = x + i * 1e-9;
  std::ifstream a("/proc/self/stat"), b("/proc/self/statm");
  auto after = ReadProcessStats();
  ASSERT_TRUE(after);
  EXPECT_GT(after->cpu_seconds, before->cpu_seconds);
  EXPECT_EQ(after->open_fds, before->open_fds + 2);
  EXPECT_EQ(after->start_time_s, before->start_time_s);
}

// The Prometheus Python client's parser (Debian's python3-prometheus-client) reads the whole
// exposition; the script also checks what the parser lets pass: each sample once, histogram
// buckets cumulative with +Inf equal to _count.
constexpr const char* kParseScript = R"(
import sys
from prometheus_client.parser import text_string_to_metric_families
seen, families = set(), {}
for family in text_string_to_metric_families(sys.stdin.read()):
    families[family.name] = family.type
    buckets = {}
    for s in family.samples:
        key = (s.name, tuple(sorted(s.labels.items())))
        assert key not in seen, key
        seen.add(key)
        labels = tuple(sorted((k, v) for k, v in s.labels.items() if k != 'le'))
        if s.name.endswith('_bucket'):
            buckets.setdefault(labels, []).append((float(s.labels['le']), s.value))
        if s.name.endswith('_count') and family.type == 'histogram':
            b = sorted(buckets[labels])
            assert b[-1][0] == float('inf') and b[-1][1] == s.value, (labels, b, s.value)
            assert all(x[1] <= y[1] for x, y in zip(b, b[1:])), b
for name, kind in sorted(families.items()):
    print(name, kind)
)";

TEST_F(MetricsTest, TheWholeExpositionParsesAsPrometheusText) {
  MakeTraffic();
  const std::string text = Scrape();
  const std::string script = (dir_ / "parse.py").string();
  std::ofstream(script) << kParseScript;
  // The system's python3, where Debian installs the client (deploy/setup.sh).
  std::string out;
  ASSERT_EQ(RunWithInput(dir_, "/usr/bin/python3 " + script, text, &out), 0)
      << "the parser refused the exposition (is python3-prometheus-client installed? "
         "deploy/setup.sh installs it):\n"
      << out << "\n--- exposition:\n"
      << text;
  for (const char* family : {"needlerl_http_request_duration_seconds histogram",
                             "needlerl_http_responses counter", "needlerl_http_streams counter",
                             "needlerl_jobs gauge", "needlerl_job_duration_seconds histogram",
                             "needlerl_jobs_finished counter", "needlerl_workers gauge",
                             "process_cpu_seconds counter", "process_resident_memory_bytes gauge",
                             "process_open_fds gauge", "process_start_time_seconds gauge"}) {
    EXPECT_NE(out.find(std::string(family) + "\n"), std::string::npos) << family << "\n" << out;
  }
}

// Prometheus' own linter (promtool, Debian's package prometheus: deploy/setup.sh) finds nothing
// to say about the exposition: names, units, HELP and TYPE lines, histogram and counter suffixes.
TEST_F(MetricsTest, PromtoolCheckMetricsIsClean) {
  MakeTraffic();
  const std::string text = Scrape();
  std::string out;
  EXPECT_EQ(RunWithInput(dir_, "promtool check metrics", text, &out), 0)
      << "promtool (deploy/setup.sh installs package prometheus) refused it:\n"
      << out;
  EXPECT_EQ(out, "") << text;
}

// Deleting a finished job removes its rows, but not what was counted while it ran: every sample
// of every counter and histogram is as large after the delete as before (issue 28: the job
// duration histogram was read from the rows, and its _count went from 2 to 1).
TEST_F(MetricsTest, ADeleteNeverLowersACounter) {
  const int64_t succeeded = MakeTraffic();
  // A second job cancelled while it runs: it ran, so it has a wall time too.
  runner_.HoldAt(10);
  const int64_t cancelled = Submit({{"kind", "prior"}, {"config", {{"steps", 20}}}});
  WaitState(cancelled, "running");
  int status = 0;
  Post("/api/v1/jobs/" + std::to_string(cancelled) + "/cancel", nlohmann::json::object(), &status);
  ASSERT_EQ(status, 200);
  WaitState(cancelled, "cancelled");
  const auto ready = [](const std::map<std::string, double>& m) {
    const std::string busy = "needlerl_workers_busy{executor=\"local\"}";
    const std::string ended = "needlerl_jobs{state=\"cancelled\"}";
    return m.count(busy) && m.at(busy) == 0 && m.count(ended) && m.at(ended) == 1;
  };
  std::string text;
  ScrapeUntil(ready, &text);
  const std::map<std::string, double> before = MonotonicSamples(text);
  ASSERT_EQ(before.at("needlerl_job_duration_seconds_count{kind=\"prior\"}"), 2) << text;
  ASSERT_EQ(before.at("needlerl_jobs_finished_total{kind=\"prior\",state=\"cancelled\"}"), 1);
  for (int64_t id : {succeeded, cancelled}) {
    auto res = client_->Delete("/api/v1/jobs/" + std::to_string(id));
    ASSERT_TRUE(res);
    ASSERT_EQ(res->status, 204) << res->body;
  }
  // Once both deletes are recorded: the jobs are gone (a gauge may fall), no counter did.
  const std::string deleted =
      "needlerl_http_responses_total{route=\"/api/v1/jobs/{id}\",method=\"DELETE\",code=\"204\"}";
  const auto after =
      ScrapeUntil([&](const auto& m) { return m.count(deleted) && m.at(deleted) == 2; }, &text);
  EXPECT_EQ(after.at("needlerl_jobs{state=\"succeeded\"}"), 0);
  EXPECT_EQ(after.at("needlerl_jobs{state=\"cancelled\"}"), 0);
  const std::map<std::string, double> now = MonotonicSamples(text);
  for (const auto& [sample, value] : before) {
    ASSERT_TRUE(now.count(sample)) << sample << " is gone after the delete";
    EXPECT_GE(now.at(sample), value) << sample;
  }
  EXPECT_EQ(now.at("needlerl_job_duration_seconds_count{kind=\"prior\"}"), 2);
}

}  // namespace
}  // namespace needlerl::server
