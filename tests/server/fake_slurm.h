// A fake Slurm for the executor's tests, and a fixture with an executor wired to it.
#ifndef NEEDLERL_TESTS_SERVER_FAKE_SLURM_H_
#define NEEDLERL_TESTS_SERVER_FAKE_SLURM_H_

#include <unistd.h>

#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "server/exec/slurm_executor.h"
#include "tests/server/fake_runner.h"

namespace needlerl::server {

// Slurm as the executor sees it: an in-memory queue behind the executor's command runner that
// answers sbatch, squeue, scancel, sacct and scontrol as the real tools do. Jobs keep their
// state until a test changes it; `vanish` drops one from squeue's listing altogether (a
// controller that lost it). sacct answers from `sacct_out` unless `accounting` is off, as on a
// cluster without slurmdbd; scontrol from `exit_codes`.
class FakeSlurm {
 public:
  struct Submission {
    std::vector<std::string> argv;
    std::string script, name, comment, id;
  };

  CommandResult operator()(const std::vector<std::string>& argv, const std::string& input) {
    calls.push_back(argv);
    if (argv[0] == "fake-sbatch") {
      if (fail_sbatch) return {1, "", "sbatch: error: Batch job submission failed"};
      Submission s{argv, input, Flag(argv, "--job-name="), Flag(argv, "--comment="),
                   std::to_string(next_id++)};
      submissions.push_back(s);
      // A job array --array=0-N[%M] lists as tasks <id>_0 ... <id>_N (squeue -r).
      const std::string array = Flag(argv, "--array=0-");
      for (int i = 0; i <= (array.empty() ? 0 : std::stoi(array)); ++i) {
        const std::string id = array.empty() ? s.id : s.id + "_" + std::to_string(i);
        order.push_back(id);
        jobs[id] = {id, s.name, "PENDING", s.comment};
      }
      return {0, s.id + "\n", ""};
    }
    if (argv[0] == "fake-squeue") {
      if (fail_squeue) return {1, "", "squeue: error: Unable to contact slurm controller"};
      std::string out;
      for (const std::string& id : order) {
        auto it = jobs.find(id);
        if (it == jobs.end()) continue;
        const SlurmJob& j = it->second;
        out += j.slurm_id + "|" + j.name + "|" + j.state + "|" + j.comment + "\n";
      }
      return {0, out, ""};
    }
    if (argv[0] == "fake-sacct") {
      if (!accounting) return {1, "", "Slurm accounting storage is disabled\n"};
      return {0, sacct_out, ""};
    }
    if (argv[0] == "fake-scontrol") {
      auto it = jobs.find(argv.back());
      if (it == jobs.end()) return {1, "", "slurm_load_jobs error: Invalid job id specified"};
      const SlurmJob& j = it->second;
      return {0,
              "JobId=" + j.slurm_id + " JobName=" + j.name + " UserId=u(1) JobState=" + j.state +
                  " Reason=None ExitCode=" + exit_codes[j.slurm_id] +
                  " RunTime=00:01:05 NodeList=node3 StdOut=" + StdOut(j.slurm_id) + "\n",
              ""};
    }
    if (argv[0] == "fake-scancel") {
      cancelled.push_back(argv.at(1));
      auto it = jobs.find(argv.at(1));
      if (it != jobs.end()) it->second.state = "CANCELLED";
      return {0, "", ""};
    }
    return {127, "", "unknown tool " + argv[0]};
  }

  static std::string Flag(const std::vector<std::string>& argv, const std::string& prefix) {
    for (const std::string& a : argv)
      if (a.rfind(prefix, 0) == 0) return a.substr(prefix.size());
    return "";
  }
  void SetState(const std::string& id, const std::string& state) { jobs.at(id).state = state; }
  void Vanish(const std::string& id) { jobs.erase(id); }
  std::string StdOut(const std::string& id) {
    return stdout_paths.count(id) ? stdout_paths[id] : "/nonexistent/" + id + ".out";
  }

  std::vector<std::vector<std::string>> calls;
  std::vector<Submission> submissions;
  std::vector<std::string> cancelled, order;
  std::map<std::string, SlurmJob> jobs;
  int next_id = 100;
  bool fail_sbatch = false, fail_squeue = false;
  bool accounting = true;
  std::string sacct_out;
  std::map<std::string, std::string> stdout_paths;  // scontrol's StdOut=, by Slurm id
  std::map<std::string, std::string> exit_codes;    // scontrol's ExitCode=, e.g. "75:0"
};

class SlurmExecutorTest : public ::testing::Test {
 protected:
  void SetUp() override {
    static int counter = 0;
    dir_ = std::filesystem::temp_directory_path() /
           ("needlerl_slurm_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
    store_ = std::make_unique<Store>((dir_ / "needlerl.db").string());
    SlurmOptions o;
    o.daemon_id = "d0a1";
    o.server_url = "http://head:8080";
    o.needlerl_path = "/opt/needlerl/bin/needlerl";
    o.token_file = "/etc/needlerl/token";
    o.partition = "gpu";
    o.cpus_per_job = 2;
    o.sbatch = "fake-sbatch";
    o.squeue = "fake-squeue";
    o.scancel = "fake-scancel";
    o.sacct = "fake-sacct";
    o.scontrol = "fake-scontrol";
    o.user = "alice";
    o.time_limit = "12:00:00";
    o.mem = "4G";
    o.data_dir = dir_;
    executor_ = std::make_unique<SlurmExecutor>(
        *store_, o, [this](const std::vector<std::string>& argv, const std::string& input) {
          return slurm_(argv, input);
        });
  }
  void TearDown() override {
    executor_.reset();
    std::filesystem::remove_all(dir_);
  }

  int64_t SubmitPrior(int max_attempts = 3) {
    NewJob job;
    job.kind = "prior";
    job.name = "p";
    job.spec = {{"kind", "prior"}, {"stage", "prior"}, {"config", {{"steps", 10}}}};
    job.max_attempts = max_attempts;
    return store_->queue().Submit(job)->id;
  }
  Job Get(int64_t id) { return *store_->queue().Get(id); }
  bool HasEvent(int64_t id, const std::string& needle) {
    for (const EventRow& e : store_->queue().Events(id, 0))
      if (e.message.find(needle) != std::string::npos) return true;
    return false;
  }

  std::filesystem::path dir_;
  FakeRunner runner_;
  FakeSlurm slurm_;
  std::unique_ptr<Store> store_;
  std::unique_ptr<SlurmExecutor> executor_;
};

}  // namespace needlerl::server

#endif  // NEEDLERL_TESTS_SERVER_FAKE_SLURM_H_
