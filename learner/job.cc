#include "learner/job.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <fstream>
#include <sstream>

#include "learner/checkpoint.h"
#include "learner/config.h"
#include "learner/metric_names.h"
#include "learner/needle_task.h"
#include "learner/prior.h"
#include "learner/toy_task.h"
#include "learner/trainer.h"

namespace needlerl::learner {
namespace {

// A failed run with `error` as its reason.
RunResult Failed(Status error) {
  RunResult r;
  r.outcome = RunOutcome::kFailed;
  r.error = std::move(error);
  return r;
}

// The task of `run`: one for training, another for evaluating.
Result<std::unique_ptr<GoalTask>> MakeTask(const RunSpec& run) {
  if (run.task == "PointReach2D") {
    return std::unique_ptr<GoalTask>(std::make_unique<PointReachTask>());
  }
  const Config& config = run.config;
  return MakeNeedleTask({.pick_and_place = run.task == "NeedlePickAndPlace",
                         .success_threshold_m = config.success_threshold_m,
                         .max_steps = static_cast<int>(config.max_steps),
                         .grasp = config.grasp,
                         .terminate_on_success = config.terminate_on_success});
}

bool ReadFile(const std::filesystem::path& path, std::string& out) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  std::ostringstream s;
  s << in.rdbuf();
  out = s.str();
  return true;
}

RunResult RunEval(const RunRequest& request, const RunHooks& hooks);
RunResult RunTraining(Trainer& trainer, const RunRequest& request, const RunHooks& hooks);

}  // namespace

Result<std::unique_ptr<Trainer>> MakeTrainer(const RunSpec& run, std::string spec_json) {
  if (Status s = CheckConfig(run.config); !s.ok()) return s.WithFieldPrefix("config.");
  Result<std::unique_ptr<GoalTask>> task = MakeTask(run);
  Result<std::unique_ptr<GoalTask>> eval_task = MakeTask(run);
  if (!task.ok()) return InvalidSpecError("task", task.status().message());
  if (!eval_task.ok()) return InvalidSpecError("task", eval_task.status().message());
  if (spec_json.empty()) spec_json = run.ToJson().dump();
  return std::make_unique<Trainer>(std::move(task).value(), std::move(eval_task).value(),
                                   run.config, run.seed, run.channel(), std::move(spec_json));
}

Result<std::unique_ptr<Trainer>> MakeTrainer(const nlohmann::json& spec) {
  Result<RunSpec> run = ParseRunSpec(spec);
  if (!run.ok()) return run.status();
  return MakeTrainer(*run, spec.dump());
}

Result<nlohmann::json> NormalizeSpec(const nlohmann::json& spec) {
  Result<RunSpec> run = ParseRunSpec(spec);
  if (!run.ok()) return run.status();
  return run->ToJson();
}

namespace {

// The spec text the run's checkpoints record and are checked against: its own normalized text,
// or, when resuming, the checkpoint's, if that parses to the same run. A checkpoint written
// before a config field was added lacks the field; its text parses with the field's default,
// which is the behaviour the run had, so the run resumes (and goes on recording that text). A
// checkpoint of another run keeps its own text and the trainer refuses it, naming both.
std::string SpecTextToResume(const RunSpec& run, const RunRequest& request) {
  std::string own = run.ToJson().dump();
  if (!request.resume_checkpoint) return own;
  const Result<std::string> written = ReadCheckpointSpec(*request.resume_checkpoint);
  if (!written.ok() || *written == own) return own;
  const nlohmann::json parsed = nlohmann::json::parse(*written, nullptr, false);
  if (parsed.is_discarded()) return own;
  const Result<RunSpec> then = ParseRunSpec(parsed);
  return then.ok() && then->ToJson().dump() == own ? *written : own;
}

}  // namespace

RunResult RunJob(const RunRequest& request, const RunHooks& hooks) {
  const Result<RunSpec> parsed = ParseRunSpec(request.spec);
  if (!parsed.ok()) return Failed(parsed.status());
  const RunSpec& run = *parsed;
  if (run.stage == Stage::kEval) return RunEval(request, hooks);
  Result<std::unique_ptr<Trainer>> made = MakeTrainer(run, SpecTextToResume(run, request));
  if (!made.ok()) return Failed(made.status());
  Trainer& trainer = **made;
  if (run.stage == Stage::kTarget) {
    // Stage 2 learns from a NeedleReach prior whose shapes match the target's.
    if (!request.prior_checkpoint) {
      return Failed(
          InvalidSpecError("prior_checkpoint", "stage \"target\" needs a prior checkpoint"));
    }
    Result<Prior> loaded = LoadPrior(*request.prior_checkpoint);
    if (!loaded.ok()) return Failed(loaded.status());
    Prior& prior = *loaded;
    if (prior.spec.value("task", "") != "NeedleReach") {
      return Failed(InvalidSpecError("", "prior checkpoint: not a NeedleReach prior (its task is " +
                                             prior.spec.value("task", nlohmann::json()).dump() +
                                             ")"));
    }
    if (Status s = CheckPriorShape(prior.agent->spec(), trainer.agent().spec()); !s.ok()) {
      return Failed(s);
    }
    trainer.SetPrior(std::move(prior.agent));
  }
  return RunTraining(trainer, request, hooks);
}

Status CheckPriorShape(const TaskSpec& prior, const TaskSpec& target) {
  if (prior.obs_dim == target.obs_dim && prior.goal_dim == target.goal_dim &&
      prior.action_dim == target.action_dim && prior.action_bound == target.action_bound) {
    return Status::Ok();
  }
  const auto shape = [](const TaskSpec& s) {
    return "obs " + std::to_string(s.obs_dim) + ", goal " + std::to_string(s.goal_dim) +
           ", action " + std::to_string(s.action_dim) + " (bound " +
           std::to_string(s.action_bound) + ")";
  };
  return InvalidSpecError("", "prior checkpoint: its shapes (" + shape(prior) +
                                  ") do not match the target's (" + shape(target) + ")");
}

namespace {

// Resume: restore the state and refill the buffer from the log's first episodes_stored()
// records; `log_keep` is where they end. A failure, or std::nullopt.
std::optional<RunResult> Resume(Trainer& trainer, const RunRequest& request, size_t& log_keep) {
  log_keep = 0;
  if (!request.resume_checkpoint) return std::nullopt;
  if (Status loaded = trainer.LoadCheckpoint(*request.resume_checkpoint); !loaded.ok()) {
    return Failed(IoError("resume_checkpoint: " + loaded.message()));
  }
  std::string log;
  if (!ReadFile(request.episode_log, log) && trainer.episodes_stored() > 0) {
    return Failed(IoError("episode_log: cannot read " + request.episode_log.string()));
  }
  for (int64_t i = 0; i < trainer.episodes_stored(); ++i) {
    auto episode = ParseEpisodeRecord(log, log_keep);
    if (!episode) {
      return Failed(IoError("episode_log: " + request.episode_log.string() + " holds only " +
                            std::to_string(i) + " complete episodes, the checkpoint " +
                            std::to_string(trainer.episodes_stored())));
    }
    trainer.RestoreEpisode(std::move(*episode));
  }
  return std::nullopt;
}

// A job's episode log, opened for appending after its first `keep` bytes (a resumed run drops
// what was written after its checkpoint). A record that cannot be written whole is cut off
// again, so the log only ever holds whole records and may be appended to once more.
class EpisodeLog {
 public:
  ~EpisodeLog() {
    if (fd_ >= 0) ::close(fd_);
  }
  Status Open(const std::filesystem::path& path, size_t keep) {
    if (fd_ >= 0) ::close(fd_);
    path_ = path;
    fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_CLOEXEC, 0644);
    if (fd_ < 0) return WriteError(errno, "episode_log: cannot open " + path.string());
    struct stat st {};
    if (::fstat(fd_, &st) != 0) return WriteError(errno, "episode_log: " + path.string());
    size_ = std::min(static_cast<size_t>(st.st_size), keep);
    if (::ftruncate(fd_, static_cast<off_t>(size_)) != 0) {
      return WriteError(errno, "episode_log: cannot cut " + path.string());
    }
    return Status::Ok();
  }
  // Appends `record` whole, or leaves the log as it was and says why not.
  Status Append(const std::string& record) {
    size_t written = 0;
    while (written < record.size()) {
      const ssize_t n = ::pwrite(fd_, record.data() + written, record.size() - written,
                                 static_cast<off_t>(size_ + written));
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) {
        const Status error = WriteError(errno, "episode_log: writing " + path_.string());
        [[maybe_unused]] int cut = ::ftruncate(fd_, static_cast<off_t>(size_));
        return error;
      }
      written += static_cast<size_t>(n);
    }
    size_ += record.size();
    return Status::Ok();
  }

 private:
  std::filesystem::path path_;
  int fd_ = -1;
  size_t size_ = 0;
};

// The trainer's hooks: each episode appended to `log` (a write that fails is handed to
// hooks.on_write_error, which may wait for storage and have it tried again; otherwise the
// failure is kept in `log_failed` and stops the run), metrics and the rest handed on to the
// job's hooks.
TrainerHooks LoggingHooks(const RunHooks& hooks, EpisodeLog& log, Status& log_failed) {
  TrainerHooks th;
  th.on_episode = [&hooks, &log, &log_failed](const Episode& e) {
    std::string record;
    AppendEpisodeRecord(e, record);
    for (;;) {
      Status appended = log.Append(record);
      if (appended.ok()) return;
      if (!hooks.on_write_error || !hooks.on_write_error(appended)) {
        if (log_failed.ok()) log_failed = std::move(appended);
        return;
      }
    }
  };
  th.on_metrics = [&hooks](const std::vector<Metric>& metrics) {
    if (!hooks.on_metrics) return;
    std::vector<MetricPoint> points;
    for (const Metric& m : metrics) points.push_back({m.step, m.name, m.value});
    hooks.on_metrics(points);
  };
  th.on_progress = hooks.on_progress;
  th.on_checkpoint = hooks.on_checkpoint;
  th.should_stop = [&hooks, &log_failed] {
    return !log_failed.ok() || (hooks.should_stop && hooks.should_stop());
  };
  th.update_threads = hooks.update_threads;
  return th;
}

// Either stage: train, resuming from a checkpoint plus the episode log (cut where the
// checkpoint's episodes end, dropping a partial or extra tail written after it).
RunResult RunTraining(Trainer& trainer, const RunRequest& request, const RunHooks& hooks) {
  size_t log_keep = 0;
  if (auto failed = Resume(trainer, request, log_keep)) return *failed;
  EpisodeLog log;
  for (Status opened = log.Open(request.episode_log, log_keep); !opened.ok();
       opened = log.Open(request.episode_log, log_keep)) {
    if (!hooks.on_write_error || !hooks.on_write_error(opened)) return Failed(opened);
  }
  Status log_failed;
  const TrainerHooks th = LoggingHooks(hooks, log, log_failed);
  const TrainResult result = trainer.Run(th);
  if (!log_failed.ok()) return Failed(log_failed);
  if (result.outcome == TrainOutcome::kDiverged) return Failed(DivergedError(result.message));
  RunResult r;
  r.outcome =
      result.outcome == TrainOutcome::kStopped ? RunOutcome::kStopped : RunOutcome::kSucceeded;
  r.result = trainer.Summary();
  return r;
}

// Evaluate a checkpoint: deterministic episodes on the test seeds (learner/seeds.h), a few of them
// recorded.
RunResult RunEval(const RunRequest& request, const RunHooks& hooks) {
  if (!request.eval_checkpoint) {
    return Failed(InvalidSpecError("eval_checkpoint", "stage \"eval\" needs a checkpoint"));
  }
  const Result<std::string> spec_text = ReadCheckpointSpec(*request.eval_checkpoint);
  if (!spec_text.ok()) return Failed(spec_text.status());
  const nlohmann::json spec =
      nlohmann::json::parse(*spec_text, nullptr, /*allow_exceptions=*/false);
  if (spec.is_discarded() || !spec.contains("stage")) {
    return Failed(IoError("eval_checkpoint: its spec is unreadable"));
  }
  const Result<RunSpec> run = ParseRunSpec(spec);
  if (!run.ok()) return Failed(run.status());
  // The trainer holds the checkpoint's own spec text, which it checks the checkpoint against.
  Result<std::unique_ptr<Trainer>> made = MakeTrainer(*run, spec.dump());
  if (!made.ok()) return Failed(made.status());
  Trainer& trainer = **made;
  if (Status loaded = trainer.LoadCheckpoint(*request.eval_checkpoint); !loaded.ok()) {
    return Failed(IoError("eval_checkpoint: " + loaded.message()));
  }
  const EvalResult e =
      trainer.Evaluate(request.eval_episodes, request.record_episodes, hooks.on_recorded_episode);
  const int64_t step = trainer.env_steps();
  std::vector<MetricPoint> points = {{step, metric::kEvalSuccessRate, e.success_rate},
                                     {step, metric::kEvalEpisodeLength, e.mean_length},
                                     {step, metric::kEvalReturn, e.mean_return}};
  const bool target = run->stage == Stage::kTarget;
  if (target) {
    points.push_back({step, metric::kEvalLiftRate, e.lift_rate});
    points.push_back({step, metric::kEvalHoldRate, e.hold_rate});
    points.push_back({step, metric::kEvalSlipRate, e.slip_rate});
  }
  if (hooks.on_metrics) hooks.on_metrics(points);
  RunResult r;
  r.outcome = RunOutcome::kSucceeded;
  r.result = {{"success_rate", e.success_rate},
              {"mean_episode_length", e.mean_length},
              {"mean_return", e.mean_return},
              {"episodes", request.eval_episodes},
              {"checkpoint_step", step},
              {"checkpoint_spec", spec},
              {"seed_range", "test"}};
  if (target) {
    r.result["lift_rate"] = e.lift_rate;
    r.result["hold_rate"] = e.hold_rate;
    r.result["slip_rate"] = e.slip_rate;
  }
  return r;
}

}  // namespace
Result<Prior> LoadPrior(std::string_view checkpoint) {
  const Result<std::string> spec_text = ReadCheckpointSpec(checkpoint);
  if (!spec_text.ok()) return InvalidSpecError("", "prior " + spec_text.status().message());
  nlohmann::json spec = nlohmann::json::parse(*spec_text, nullptr, /*allow_exceptions=*/false);
  const Result<RunSpec> run = ParseRunSpec(spec);
  if (!run.ok()) return InvalidSpecError("", "prior checkpoint: " + run.status().ToString());
  if (run->stage != Stage::kPrior) {
    return InvalidSpecError("", "prior checkpoint: not the checkpoint of a stage \"prior\" job");
  }
  Result<std::unique_ptr<Trainer>> made = MakeTrainer(*run, spec.dump());
  if (!made.ok()) return InvalidSpecError("", "prior checkpoint: " + made.status().ToString());
  Trainer& trainer = **made;
  if (Status loaded = trainer.LoadCheckpoint(checkpoint); !loaded.ok()) {
    return InvalidSpecError("", "prior " + loaded.message());
  }
  Prior prior;
  prior.steps = trainer.env_steps();
  prior.agent = std::make_unique<Td3>(std::move(trainer.agent()));
  prior.spec = std::move(spec);
  return prior;
}

}  // namespace needlerl::learner
