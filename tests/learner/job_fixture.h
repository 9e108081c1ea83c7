// Helpers shared by the job tests: per-process episode logs and a hook set that collects what a
// run reports.
#ifndef NEEDLERL_TESTS_LEARNER_JOB_FIXTURE_H_
#define NEEDLERL_TESTS_LEARNER_JOB_FIXTURE_H_

#include <unistd.h>

#include <filesystem>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "learner/job.h"

namespace needlerl::learner {

// Episode logs live in one directory per test process, removed when the process exits.
inline std::filesystem::path TempLog(const std::string& name) {
  struct Dir {
    std::filesystem::path path = std::filesystem::temp_directory_path() /
                                 ("needlerl_job_test_" + std::to_string(::getpid()));
    Dir() { std::filesystem::create_directories(path); }
    ~Dir() {
      std::error_code ec;
      std::filesystem::remove_all(path, ec);
    }
  };
  static Dir dir;
  const auto path = dir.path / (name + ".log");
  std::filesystem::remove(path);
  return path;
}

struct Collected {
  std::vector<std::tuple<int64_t, std::string, double>> metrics;  // perf/ excluded
  std::vector<std::pair<int64_t, std::string>> checkpoints;       // (step, kind)
  std::string last_checkpoint;
  RunHooks Hooks() {
    RunHooks h;
    h.on_metrics = [this](std::span<const MetricPoint> points) {
      for (const MetricPoint& p : points) {
        if (p.name.rfind("perf/", 0) != 0) metrics.emplace_back(p.step, p.name, p.value);
      }
    };
    h.on_checkpoint = [this](int64_t step, std::string_view kind, const std::string& bytes) {
      checkpoints.emplace_back(step, std::string(kind));
      last_checkpoint = bytes;
    };
    return h;
  }
};

}  // namespace needlerl::learner

#endif  // NEEDLERL_TESTS_LEARNER_JOB_FIXTURE_H_
