// GET /metrics scraped from a real server after known requests (issue 20): request durations by
// route template and method, responses by the status sent (never -1), streams apart, jobs by
// state, job wall times by kind, workers by executor, the process metrics; and the whole
// exposition through the Prometheus Python client's parser.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <thread>

#include "server/process_metrics.h"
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
  // HEAD, an event stream, a method without a route, and a request without the token.
  void MakeTraffic() {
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
  }
};

constexpr const char* kJobGet =
    "needlerl_http_request_duration_seconds_count{route=\"/api/v1/jobs/{id}\",method=\"GET\"}";

TEST_F(MetricsTest, SeriesCarryRouteTemplatesAndTheStatusesSent) {
  MakeTraffic();
  // Every request above counted (the last ones may be recorded just after the scrape asked).
  const std::map<std::string, double> expected = {
      {"needlerl_http_responses_total{code=\"201\"}", 1},
      {"needlerl_http_responses_total{code=\"401\"}", 1},
      {"needlerl_http_responses_total{code=\"404\"}", 1},
      {"needlerl_http_responses_total{code=\"405\"}", 1},
      {"needlerl_http_streams_total", 1},
      {"needlerl_http_request_duration_seconds_count{route=\"/api/v1/jobs\",method=\"POST\"}", 1},
      {"needlerl_http_request_duration_seconds_count{route=\"/api/v1/info\",method=\"HEAD\"}", 1},
      {"needlerl_http_request_duration_seconds_count{route=\"(unrouted)\",method=\"PUT\"}",
       1},  // 405
      {"needlerl_http_request_duration_seconds_count{route=\"(unrouted)\",method=\"GET\"}",
       1},  // 401
  };
  std::string text;
  auto s = ScrapeUntil(
      [&](const auto& m) {
        for (const auto& [key, value] : expected) {
          if (!m.count(key) || m.at(key) != value) return false;
        }
        return m.count(kJobGet) && m.at(kJobGet) >= 4;
      },
      &text);
  // Request durations: by template, never by the raw path; each series' +Inf bucket is its count.
  ASSERT_TRUE(s.count(kJobGet)) << text;
  EXPECT_GE(s[kJobGet], 4);  // WaitState's polls, two more and the unknown id
  EXPECT_EQ(s["needlerl_http_request_duration_seconds_bucket{route=\"/api/v1/jobs/{id}\","
              "method=\"GET\",le=\"+Inf\"}"],
            s[kJobGet]);
  EXPECT_EQ(text.find("route=\"/api/v1/jobs/1\""), std::string::npos);
  EXPECT_EQ(text.find("route=\"/api/v1/jobs/{id}/events\""), std::string::npos);  // a stream
  // Responses by the status sent: the stream's is 200, no -1.
  EXPECT_EQ(text.find("code=\"-1\""), std::string::npos);
  EXPECT_GE(s["needlerl_http_responses_total{code=\"200\"}"], s[kJobGet]);
  EXPECT_EQ(s["needlerl_http_streams_open"], 0);
  // The scrape itself is counted once it is written: a later one sees it.
  ScrapeUntil([](const auto& m) {
    return m.count(
               "needlerl_http_request_duration_seconds_count{route=\"/metrics\","
               "method=\"GET\"}") > 0;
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
  const std::string script = (dir_ / "parse.py").string(), input = (dir_ / "metrics.txt").string();
  std::ofstream(script) << kParseScript;
  std::ofstream(input) << text;
  // The system's python3, where Debian installs the client (deploy/setup.sh).
  const std::string command = "/usr/bin/python3 " + script + " < " + input + " 2>&1";
  std::unique_ptr<FILE, int (*)(FILE*)> pipe(::popen(command.c_str(), "r"), ::pclose);
  ASSERT_TRUE(pipe);
  std::string out;
  char buffer[4096];
  for (size_t n; (n = std::fread(buffer, 1, sizeof buffer, pipe.get())) > 0;) out.append(buffer, n);
  const int status = ::pclose(pipe.release());
  ASSERT_EQ(status, 0) << "the parser refused the exposition (is python3-prometheus-client "
                          "installed? deploy/setup.sh installs it):\n"
                       << out << "\n--- exposition:\n"
                       << text;
  for (const char* family :
       {"needlerl_http_request_duration_seconds histogram", "needlerl_http_responses counter",
        "needlerl_http_streams counter", "needlerl_jobs gauge",
        "needlerl_job_duration_seconds histogram", "needlerl_workers gauge",
        "process_cpu_seconds counter", "process_resident_memory_bytes gauge",
        "process_open_fds gauge", "process_start_time_seconds gauge"}) {
    EXPECT_NE(out.find(std::string(family) + "\n"), std::string::npos) << family << "\n" << out;
  }
}

}  // namespace
}  // namespace needlerl::server
