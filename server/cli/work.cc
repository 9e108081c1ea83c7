// `needlerl work --server URL --job ID`: the Slurm executor's batch step. It runs one claimed job
// on a compute node and reports to the daemon over the worker protocol (http_work.h), so that a
// job Slurm runs ends in the store as one a local worker runs does (attempt.h: the same inputs,
// checkpoints and outcomes).
//
// The step takes its claim and inputs from /start, downloads what the run needs (the job's last
// checkpoint and episode log for an exact resume, a target's prior, an evaluation's checkpoint;
// each checked against its sha256), runs the in-process learner, and reports batched progress
// and metrics (which renew the lease), checkpoints (after the episode log up to them) and a
// fenced end. SIGUSR1 (sbatch --signal before a time limit, a preemption) or SIGTERM (scancel)
// stops the run at its next episode boundary with a checkpoint: the job goes back to the queue
// without using an attempt.
// Exit status (base/exit_codes.h): 0 succeeded, 1 failed, 3 the claim was lost, 4
// (kExitCancelled) cancelled, 75 (kExitInterrupted) stopped by a signal, 78 an unreadable token.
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
#include <stdexcept>
#include <thread>

#include "server/cli/commands.h"
#include "server/cli/serve.h"
#include "server/common/files.h"
#include "server/exec/attempt.h"
#include "server/exec/slurm_accounting.h"
#include "server/jobs/runner.h"

namespace needlerl::server {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr auto kRetryFor = std::chrono::minutes(5);  // a daemon restart is waited out
constexpr auto kHeartbeat = std::chrono::seconds(2);
constexpr size_t kLogChunk = size_t{64} << 20;

std::atomic<bool> g_terminate{false};
void OnTerminate(int) { g_terminate = true; }

// The code of an error body ({"error": {"code": ...}}), or empty.
std::string ErrorCodeOf(const std::string& body) {
  const json parsed = json::parse(body, nullptr, /*allow_exceptions=*/false);
  if (!parsed.is_object() || !parsed.contains("error") || !parsed["error"].is_object() ||
      !parsed["error"].value("code", json()).is_string()) {
    return "";
  }
  return parsed["error"]["code"].get<std::string>();
}

// The error of a daemon's refusal (status, body) of `what`: lease_lost when the claim is no
// longer ours (409), checkpoint_corrupt when the daemon says so, io_error otherwise.
Status Refusal(const std::string& what, int status, const std::string& body) {
  const std::string message =
      what + ": the daemon answered " + std::to_string(status) + ": " + body;
  if (status == 409) return Status(ErrorCode::kLeaseLost, message);
  if (ErrorCodeOf(body) == CodeName(ErrorCode::kCheckpointCorrupt)) {
    return Status(ErrorCode::kCheckpointCorrupt, message);
  }
  return IoError(message);
}

// The answer of a daemon call, or a failure thrown (to the heartbeat, which tries again; to
// RunAttempt, which leaves the job to the daemon's lease recovery).
json ParsedOrThrow(const Result<std::string>& answer) {
  if (!answer.ok()) throw std::runtime_error(answer.status().message());
  return json::parse(*answer);
}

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
  // POST base_ + path; the body of a 2xx answer, or the error (Refusal's, or unavailable when
  // the daemon cannot be reached for kRetryFor).
  Result<std::string> Post(const std::string& path, const std::string& body,
                           const std::string& type, const httplib::Headers& extra = {}) {
    return Call(
        path,
        [&](const httplib::Headers& h) {
          return client_.Post((base_ + path).c_str(), h, body, type.c_str());
        },
        extra);
  }
  Result<std::string> Get(const std::string& path) {
    return Call(path, [&](const httplib::Headers& h) { return client_.Get(path.c_str(), h); });
  }
  Result<std::string> GetWork(const std::string& path) { return Get(base_ + path); }

 private:
  template <typename Send>
  Result<std::string> Call(const std::string& what, Send send, const httplib::Headers& extra = {}) {
    httplib::Headers headers = headers_;
    headers.insert(extra.begin(), extra.end());
    auto deadline = std::chrono::steady_clock::now() + kRetryFor;
    auto pause = std::chrono::milliseconds(200);
    while (true) {
      std::lock_guard<std::mutex> lock(mu_);
      httplib::Result res = send(headers);
      if (res && res->status >= 200 && res->status < 300) return res->body;
      if (res && (res->status < 500 || ErrorCodeOf(res->body) == "checkpoint_corrupt")) {
        return Refusal(what, res->status, res->body);
      }
      // 507: the daemon's disk is full or read-only; the step waits as long as the daemon does.
      if (res && res->status == 507) deadline = std::chrono::steady_clock::now() + kRetryFor;
      if (std::chrono::steady_clock::now() > deadline) {
        return Status(ErrorCode::kUnavailable, what + ": the daemon is unreachable (" +
                                                   (res ? "status " + std::to_string(res->status)
                                                        : httplib::to_string(res.error())) +
                                                   ")");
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

// The daemon as the attempt's channel (attempt.h): progress and metrics (which renew the
// lease), checkpoints after the episode log up to them, recordings, the end. A refusal of the
// claim (409) is a lost claim; another error of a checkpoint or recording is logged and loses
// it too (the daemon would not know of that state).
class DaemonChannel : public AttemptChannel {
 public:
  DaemonChannel(Daemon& daemon, fs::path log) : daemon_(daemon), log_(std::move(log)) {}

  Answer Report(const std::optional<Progress>& progress) override {
    json body = json::object();  // a heartbeat only
    if (progress) {
      json points = json::array();
      for (const MetricRow& m : progress->metrics) {
        points.push_back(json::array({m.name, m.step, m.value}));
      }
      body = {{"steps_done", progress->done},
              {"steps_total", progress->total},
              {"metrics", std::move(points)}};
    }
    const Result<std::string> answer = daemon_.Post("/progress", body.dump(), "application/json");
    if (!answer.ok() && answer.status().code() == ErrorCode::kLeaseLost) return {false, false};
    if (!answer.ok()) std::cerr << "needlerl work: " << answer.status().message() << "\n";
    return {true, ParsedOrThrow(answer).value("cancel_requested", false)};
  }
  // The episode log up to now (all of it on the attempt's first upload: a resumed run cuts its
  // log at the checkpoint), then the checkpoint with its digest.
  // Whatever went wrong, the daemon does not have this state: the claim is given up.
  Status Checkpoint(int64_t step, std::string_view kind, const std::string& bytes) override {
    Status sent = SendLog();
    if (sent.ok()) {
      sent =
          daemon_
              .Post("/checkpoints?step=" + std::to_string(step) + "&kind=" + std::string(kind),
                    bytes, "application/octet-stream", {{"X-Checkpoint-Sha256", Sha256Hex(bytes)}})
              .status();
    }
    if (sent.ok()) return sent;
    std::cerr << "needlerl work: " << sent.message() << "\n";
    return Status(ErrorCode::kLeaseLost, sent.message());
  }
  bool Record(const json& episode) override {
    const Status sent = daemon_.Post("/recordings", episode.dump(), "application/json").status();
    if (!sent.ok()) std::cerr << "needlerl work: " << sent.message() << "\n";
    return sent.ok();
  }
  std::optional<std::string> Finish(const AttemptOutcome& outcome) override {
    const Result<std::string> answer =
        daemon_.Post("/finish", OutcomeJson(outcome).dump(), "application/json");
    if (!answer.ok() && answer.status().code() == ErrorCode::kLeaseLost) return std::nullopt;
    return ParsedOrThrow(answer).value("state", "?");
  }

 private:
  // The episode log from where the last upload ended, in chunks; the first refusal is the error.
  Status SendLog() {
    std::ifstream in(log_, std::ios::binary);
    in.seekg(static_cast<std::streamoff>(log_sent_));
    std::string chunk(kLogChunk, '\0');
    while (in.read(chunk.data(), static_cast<std::streamsize>(chunk.size())) || in.gcount() > 0) {
      size_t n = static_cast<size_t>(in.gcount());
      const Status sent = daemon_
                              .Post("/episode-log?offset=" + std::to_string(log_sent_),
                                    chunk.substr(0, n), "application/octet-stream")
                              .status();
      if (!sent.ok()) return sent;
      log_sent_ += n;
    }
    return Status::Ok();
  }

  Daemon& daemon_;
  fs::path log_;
  uint64_t log_sent_ = 0;  // run thread only
};

// A checkpoint named by /start, downloaded and checked against its sha256.
Result<std::string> FetchCheckpoint(Daemon& daemon, const CheckpointRow& row) {
  Result<std::string> bytes = daemon.Get("/api/v1/checkpoints/" + std::to_string(row.id));
  if (!bytes.ok()) {
    if (bytes.status().code() == ErrorCode::kUnavailable) return IoError(bytes.status().message());
    return bytes;
  }
  if (Sha256Hex(*bytes) != row.sha256) {
    return Status(ErrorCode::kCheckpointCorrupt, "checkpoint " + std::to_string(row.id) +
                                                     ": the download does not match its sha256");
  }
  return bytes;
}

// Builds the request from /start's answer; the episode log is downloaded into `dir`.
Result<learner::RunRequest> Prepare(Daemon& daemon, const json& start, const fs::path& dir) {
  const AttemptInputs inputs = InputsFromJson(start);
  const fs::path log = dir / "episodes.log";
  if (inputs.resume) {
    const Result<std::string> episodes = daemon.GetWork("/episode-log");
    if (!episodes.ok()) return episodes.status();
    if (Status s = WriteFileAtomic(log, *episodes); !s.ok()) {
      return s.WithMessagePrefix("episode log: ");
    }
  }
  return MakeRequest(
      inputs, [&daemon](const CheckpointRow& row) { return FetchCheckpoint(daemon, row); }, log);
}

// The step's exit code for the attempt's end.
int ExitCode(const AttemptEnd& end) {
  if (!end.state) return exit_code::kClaimLost;
  switch (end.outcome.kind) {
    case AttemptOutcome::Kind::kSucceeded:
      return 0;
    case AttemptOutcome::Kind::kFailed:
      return 1;
    case AttemptOutcome::Kind::kStopped:
      break;
  }
  return *end.state == "cancelled" ? kExitCancelled : kExitInterrupted;
}

// Runs the claimed job and reports its end; returns the process exit code.
int RunClaimed(Daemon& daemon, JobRunner& runner, const json& start, const fs::path& dir) {
  const Result<learner::RunRequest> request = Prepare(daemon, start, dir);
  if (!request.ok()) {
    // Nothing ran: the daemon's lease runs out and the job is given to another attempt.
    std::cerr << "needlerl work: job " << start["job_id"] << ": " << request.status().ToString()
              << "\n";
    return request.status().code() == ErrorCode::kLeaseLost ? exit_code::kClaimLost
                                                            : exit_code::kJobFailed;
  }
  DaemonChannel channel(daemon, request->episode_log);
  AttemptRunOptions run;
  run.heartbeat = kHeartbeat;
  run.stop = [] { return g_terminate.load(); };
  const AttemptEnd end = RunAttempt(runner, *request, channel, run);
  if (!end.state) {
    std::cerr << "needlerl work: the job is no longer ours; nothing recorded\n";
  } else {
    std::cerr << "needlerl work: job " << start["job_id"] << " attempt " << start["attempt"] << " "
              << *end.state << "\n";
  }
  return ExitCode(end);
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
    return exit_code::kConfig;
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
  const json start_body = {{"attempt", attempt > 0 ? json(attempt) : json()}};
  const Result<std::string> started = daemon.Post("/start", start_body.dump(), "application/json");
  if (!started.ok()) {
    std::cerr << "needlerl work: job " << options.job_id << ": " << started.status().message()
              << "\n";
    return started.status().code() == ErrorCode::kLeaseLost ? exit_code::kClaimLost
                                                            : exit_code::kJobFailed;
  }
  int code = exit_code::kJobFailed;
  try {
    const json start = json::parse(*started);
    daemon.SetFence(start["owner"], start["attempt"]);
    std::cerr << "needlerl work: job " << options.job_id << " attempt " << start["attempt"]
              << (start["resume"].is_null() ? "" : ", resuming") << "\n";
    fs::create_directories(dir);
    code = RunClaimed(daemon, runner, start, dir);
  } catch (const std::exception& e) {
    std::cerr << "needlerl work: job " << options.job_id << ": " << e.what() << "\n";
  }
  std::error_code ec;
  fs::remove_all(dir, ec);
  return code;
}

}  // namespace needlerl::server
