// `needlerl work --server URL --job ID`: the Slurm executor's batch step. It asks the daemon for
// its claim, fetches what the run needs (the normalized spec; the job's last checkpoint and its
// episode log for an exact resume; a target's prior, an evaluation's checkpoint, each checked
// against its sha256), runs the job through the in-process learner, and reports over
// /api/v1/work/{id}/ (http_work.cc): batched progress and metrics that also renew the lease,
// checkpoints with their sha256 (after the episode log up to them), and a fenced completion.
// SIGUSR1 (sbatch --signal=B:USR1@lead before a time limit; a preemption, with Slurm's
// preempt_send_user_signal) or SIGTERM (scancel, a preemption's grace, a time limit) stops the
// run at its next episode boundary with a checkpoint; the job goes back to the daemon's queue
// without using an attempt, and the step exits kExitInterrupted so that Slurm's record says it
// did not finish.
// Exit status: 0 succeeded, 1 failed, 2 bad options, 3 the claim was lost, kExitCancelled
// cancelled, kExitInterrupted stopped by a signal.
#include <httplib.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <mutex>
#include <thread>

#include "server/commands.h"
#include "server/files.h"
#include "server/heartbeat.h"
#include "server/runner.h"
#include "server/serve.h"
#include "server/slurm_accounting.h"

namespace needlerl::server {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr auto kRetryFor = std::chrono::minutes(5);  // a daemon restart is waited out
constexpr auto kHeartbeat = std::chrono::seconds(2);
constexpr size_t kLogChunk = size_t{64} << 20;

std::atomic<bool> g_terminate{false};
void OnTerminate(int) { g_terminate = true; }

// The step could not go on: `lost` when the daemon says the claim is no longer ours.
struct WorkError {
  std::string message;
  bool lost = false;
};

// The daemon's HTTP API with the claim's fence, retrying transport errors for a while.
class Daemon {
 public:
  Daemon(const std::string& url, const std::string& token, int64_t job_id)
      : client_(url), base_("/api/v1/work/" + std::to_string(job_id)) {
    client_.set_bearer_token_auth(token);
    client_.set_connection_timeout(10, 0);
    client_.set_read_timeout(300, 0);
    client_.set_write_timeout(300, 0);
  }
  void SetFence(const std::string& owner, int attempt) {
    headers_ = {{"X-Needlerl-Owner", owner}, {"X-Needlerl-Attempt", std::to_string(attempt)}};
  }
  // POST base_ + path; the body of a 2xx answer.
  std::string Post(const std::string& path, const std::string& body, const std::string& type,
                   const httplib::Headers& extra = {}) {
    return Call(
        path,
        [&](const httplib::Headers& h) {
          return client_.Post((base_ + path).c_str(), h, body, type.c_str());
        },
        extra);
  }
  std::string Get(const std::string& path) {
    return Call(path, [&](const httplib::Headers& h) { return client_.Get(path.c_str(), h); });
  }
  std::string GetWork(const std::string& path) { return Get(base_ + path); }

 private:
  template <typename Send>
  std::string Call(const std::string& what, Send send, const httplib::Headers& extra = {}) {
    httplib::Headers headers = headers_;
    headers.insert(extra.begin(), extra.end());
    auto deadline = std::chrono::steady_clock::now() + kRetryFor;
    auto pause = std::chrono::milliseconds(200);
    while (true) {
      std::lock_guard<std::mutex> lock(mu_);
      httplib::Result res = send(headers);
      if (res && res->status >= 200 && res->status < 300) return res->body;
      if (res && res->status < 500) {
        throw WorkError{
            what + ": the daemon answered " + std::to_string(res->status) + ": " + res->body,
            res->status == 409};
      }
      if (std::chrono::steady_clock::now() > deadline) {
        throw WorkError{
            what + ": the daemon is unreachable (" +
            (res ? "status " + std::to_string(res->status) : httplib::to_string(res.error())) +
            ")"};
      }
      std::this_thread::sleep_for(pause);  // backoff between retries, not synchronisation
      pause = std::min(pause * 2, std::chrono::milliseconds(10000));
    }
  }

  std::mutex mu_;  // one request at a time (the heartbeat and the run share the client)
  httplib::Client client_;
  std::string base_;
  httplib::Headers headers_;
};

// A checkpoint named by /start, downloaded and checked against its sha256.
std::string FetchCheckpoint(Daemon& daemon, const json& ref) {
  std::string bytes = daemon.Get("/api/v1/checkpoints/" + std::to_string(ref["id"].get<int64_t>()));
  if (Sha256Hex(bytes) != ref["sha256"].get<std::string>()) {
    throw WorkError{"checkpoint " + ref["id"].dump() + ": the download does not match its sha256"};
  }
  return bytes;
}

// The run's reports, batched: the heartbeat thread sends progress and metrics (renewing the
// lease and learning of a cancellation); checkpoints flush them first.
class Reporter {
 public:
  Reporter(Daemon& daemon, fs::path log) : daemon_(daemon), log_(std::move(log)) {}

  void AddMetrics(std::span<const learner::MetricPoint> points) {
    std::lock_guard<std::mutex> lock(mu_);
    for (const auto& p : points) pending_.push_back(json::array({p.name, p.step, p.value}));
  }
  void SetProgress(int64_t done, int64_t total) {
    std::lock_guard<std::mutex> lock(mu_);
    done_ = done;
    total_ = total;
  }
  void Flush() {
    json body;
    {
      std::lock_guard<std::mutex> lock(mu_);
      body = {{"steps_done", done_}, {"steps_total", total_}, {"metrics", std::move(pending_)}};
      pending_ = json::array();
    }
    json answer = json::parse(daemon_.Post("/progress", body.dump(), "application/json"));
    if (answer.value("cancel_requested", false)) cancel_ = true;
  }
  // The episode log up to now (all of it on the attempt's first upload: a resumed run cuts its
  // log at the checkpoint), then the checkpoint with its digest.
  void Checkpoint(int64_t step, std::string_view kind, const std::string& bytes) {
    Flush();
    std::ifstream in(log_, std::ios::binary);
    in.seekg(static_cast<std::streamoff>(log_sent_));
    std::string chunk(kLogChunk, '\0');
    while (in.read(chunk.data(), static_cast<std::streamsize>(chunk.size())) || in.gcount() > 0) {
      size_t n = static_cast<size_t>(in.gcount());
      daemon_.Post("/episode-log?offset=" + std::to_string(log_sent_), chunk.substr(0, n),
                   "application/octet-stream");
      log_sent_ += n;
    }
    daemon_.Post("/checkpoints?step=" + std::to_string(step) + "&kind=" + std::string(kind), bytes,
                 "application/octet-stream", {{"X-Checkpoint-Sha256", Sha256Hex(bytes)}});
  }
  // One heartbeat: the batch so far, which renews the lease; errors are noted, not thrown.
  void Beat() {
    try {
      Flush();
    } catch (const WorkError& e) {
      if (e.lost) lost_ = true;
      std::cerr << "needlerl work: " << e.message << "\n";
    }
  }
  bool cancelled() const { return cancel_; }
  bool lost() const { return lost_; }
  void MarkLost() { lost_ = true; }

 private:
  Daemon& daemon_;
  fs::path log_;
  uint64_t log_sent_ = 0;  // run thread only
  std::mutex mu_;
  json pending_ = json::array();  // GUARDED_BY(mu_)
  int64_t done_ = 0, total_ = 0;  // GUARDED_BY(mu_)
  std::atomic<bool> cancel_{false}, lost_{false};
};

// Builds the request from /start's answer; the episode log is downloaded into `dir`.
learner::RunRequest Prepare(Daemon& daemon, const json& start, const fs::path& dir) {
  learner::RunRequest request;
  request.spec = start["spec"];
  request.episode_log = dir / "episodes.log";
  if (!start["resume"].is_null()) {
    request.resume_checkpoint = FetchCheckpoint(daemon, start["resume"]);
    std::string log = daemon.GetWork("/episode-log");
    if (Status s = WriteFileAtomic(request.episode_log, log); !s.ok())
      throw WorkError{"episode log: " + s.message()};
  }
  if (!start["prior"].is_null()) request.prior_checkpoint = FetchCheckpoint(daemon, start["prior"]);
  if (!start["eval"].is_null()) {
    request.eval_checkpoint = FetchCheckpoint(daemon, start["eval"]);
    request.eval_episodes = start.value("eval_episodes", 100);
    request.record_episodes = start.value("record_episodes", 3);
  }
  return request;
}

// The run's hooks: reports go to `reporter` (a recording straight to the daemon); the run stops
// on a signal, a cancellation or a lost claim. A checkpoint or recording the daemon refuses
// marks the claim lost.
learner::RunHooks ReportingHooks(Daemon& daemon, Reporter& reporter) {
  learner::RunHooks hooks;
  hooks.on_metrics = [r = &reporter](std::span<const learner::MetricPoint> p) { r->AddMetrics(p); };
  hooks.on_progress = [r = &reporter](int64_t done, int64_t total) { r->SetProgress(done, total); };
  hooks.on_checkpoint = [r = &reporter](int64_t step, std::string_view kind,
                                        const std::string& bytes) {
    try {
      r->Checkpoint(step, kind, bytes);
    } catch (const WorkError& e) {
      std::cerr << "needlerl work: " << e.message << "\n";
      r->MarkLost();
    }
  };
  hooks.should_stop = [r = &reporter] { return g_terminate || r->cancelled() || r->lost(); };
  hooks.on_recorded_episode = [d = &daemon, r = &reporter](const json& episode) {
    try {
      d->Post("/recordings", episode.dump(), "application/json");
    } catch (const WorkError& e) {
      std::cerr << "needlerl work: " << e.message << "\n";
      r->MarkLost();
    }
  };
  return hooks;
}

// The body of /finish for the run's result.
json FinishBody(const learner::RunResult& result) {
  switch (result.outcome) {
    case learner::RunOutcome::kSucceeded:
      return {{"outcome", "succeeded"}, {"result", result.result}};
    case learner::RunOutcome::kFailed:
      return {{"outcome", "failed"},
              {"result", result.result},
              {"reason", result.error_reason},
              {"message", result.error_message}};
    case learner::RunOutcome::kStopped:
      return {{"outcome", "stopped"}};
  }
  return json();
}

// The step's exit code for the run's outcome; a stopped run's is the state /finish answered.
int ExitCode(learner::RunOutcome outcome, const json& finish_answer) {
  switch (outcome) {
    case learner::RunOutcome::kSucceeded:
      return 0;
    case learner::RunOutcome::kFailed:
      return 1;
    case learner::RunOutcome::kStopped:
      break;
  }
  return finish_answer.value("state", "") == "cancelled" ? kExitCancelled : kExitInterrupted;
}

// Runs the claimed job and reports its end; returns the process exit code.
int RunClaimed(Daemon& daemon, JobRunner& runner, const json& start, const fs::path& dir) {
  learner::RunRequest request = Prepare(daemon, start, dir);
  Reporter reporter(daemon, request.episode_log);
  const learner::RunHooks hooks = ReportingHooks(daemon, reporter);
  Heartbeat heartbeat(kHeartbeat, [&] { reporter.Beat(); });
  learner::RunResult result;
  try {
    result = runner.Run(request, hooks);
  } catch (const std::exception& e) {
    result = {learner::RunOutcome::kFailed, nullptr, "internal", e.what()};
  }
  heartbeat.Stop();
  if (reporter.lost()) {
    std::cerr << "needlerl work: the job is no longer ours; nothing recorded\n";
    return 3;
  }
  reporter.Flush();
  json answer = json::parse(daemon.Post("/finish", FinishBody(result).dump(), "application/json"));
  std::cerr << "needlerl work: job " << start["job_id"] << " attempt " << start["attempt"] << " "
            << answer.value("state", "?") << "\n";
  return ExitCode(result.outcome, answer);
}

}  // namespace

int Work(const WorkOptions& options) {
  auto runner = MakeLearnerRunner();
  return WorkWith(options, *runner);
}

int WorkWith(const WorkOptions& options, JobRunner& runner) {
  g_terminate = false;
  Result<std::string> token = LoadToken(options.token_file);
  if (!token.ok()) {
    std::cerr << "needlerl work: " << token.status().message() << "\n";
    return 2;
  }
  struct sigaction action {};
  action.sa_handler = OnTerminate;
  sigaction(SIGTERM, &action, nullptr);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGUSR1, &action, nullptr);
  ::signal(SIGPIPE, SIG_IGN);

  Daemon daemon(options.server_url, *token, options.job_id);
  int attempt = options.attempt;
  if (attempt == 0) {
    if (const char* env = std::getenv("NEEDLERL_ATTEMPT")) attempt = std::atoi(env);
  }
  const fs::path dir =
      fs::temp_directory_path() /
      ("needlerl-work-" + std::to_string(options.job_id) + "-" + std::to_string(::getpid()));
  int code = 1;
  try {
    json start_body = {{"attempt", attempt > 0 ? json(attempt) : json()}};
    json start = json::parse(daemon.Post("/start", start_body.dump(), "application/json"));
    daemon.SetFence(start["owner"], start["attempt"]);
    std::cerr << "needlerl work: job " << options.job_id << " attempt " << start["attempt"]
              << (start["resume"].is_null() ? "" : ", resuming") << "\n";
    fs::create_directories(dir);
    code = RunClaimed(daemon, runner, start, dir);
  } catch (const WorkError& e) {
    std::cerr << "needlerl work: job " << options.job_id << ": " << e.message << "\n";
    code = e.lost ? 3 : 1;
  } catch (const std::exception& e) {
    std::cerr << "needlerl work: job " << options.job_id << ": " << e.what() << "\n";
  }
  std::error_code ec;
  fs::remove_all(dir, ec);
  return code;
}

}  // namespace needlerl::server
