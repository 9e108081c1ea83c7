// `needlerl run SPEC.json` and `needlerl eval CHECKPOINT`: jobs in the foreground, no daemon.
// A run uses the same store, worker code and file layout as the daemon, in --out DIR, so its
// metrics and checkpoints can be inspected (or served) the same way.
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <iterator>
#include <mutex>
#include <string>

#include "base/exit_codes.h"
#include "learner/metric_names.h"
#include "server/cli/commands.h"
#include "server/common/data_paths.h"
#include "server/common/files.h"
#include "server/common/log.h"
#include "server/exec/workers.h"
#include "server/jobs/job_service.h"
#include "server/jobs/runner.h"
#include "server/jobs/spec.h"
#include "server/store/job_vocab.h"
#include "server/store/store.h"

namespace needlerl::server {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::atomic<bool> g_interrupted{false};
void OnInterrupt(int) { g_interrupted = true; }

// Prints progress of the running job: a redrawn bar on a terminal, plain lines otherwise.
class ProgressRunner : public JobRunner {
 public:
  explicit ProgressRunner(JobRunner& inner) : inner_(inner), tty_(::isatty(STDERR_FILENO)) {}

  Result<json> Normalize(const json& spec) const override { return inner_.Normalize(spec); }

  learner::RunResult Run(const learner::RunRequest& request,
                         const learner::RunHooks& hooks) override {
    start_ = std::chrono::steady_clock::now();
    last_line_fraction_ = -1;
    learner::RunHooks wrapped = hooks;
    wrapped.on_metrics = [&](std::span<const learner::MetricPoint> points) {
      for (const auto& p : points) {
        if (p.name == learner::metric::kEvalSuccessRate) {
          success_ = p.value;
          if (!tty_) std::cerr << "step " << p.step << ": success " << p.value << "\n";
        }
      }
      hooks.on_metrics(points);
    };
    wrapped.on_progress = [&](int64_t done, int64_t total) {
      Draw(done, total);
      hooks.on_progress(done, total);
    };
    learner::RunResult result = inner_.Run(request, wrapped);
    if (tty_) std::cerr << "\n";
    return result;
  }

 private:
  void Draw(int64_t done, int64_t total) {
    if (total <= 0) return;
    double fraction = std::min(1.0, static_cast<double>(done) / static_cast<double>(total));
    double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    double eta = fraction > 0 ? elapsed / fraction * (1 - fraction) : 0;
    if (!tty_) {
      // One plain line per tenth of the run.
      if (fraction - last_line_fraction_ < 0.1 && fraction < 1.0) return;
      last_line_fraction_ = fraction;
      std::fprintf(stderr, "%lld/%lld steps (%.0f%%), eta %.0f s\n", static_cast<long long>(done),
                   static_cast<long long>(total), 100 * fraction, eta);
      return;
    }
    auto now = std::chrono::steady_clock::now();
    if (now - last_draw_ < std::chrono::milliseconds(100) && fraction < 1.0) return;
    last_draw_ = now;
    constexpr int kWidth = 30;
    int filled = static_cast<int>(fraction * kWidth);
    std::string bar = std::string(filled, '#') + std::string(kWidth - filled, '.');
    std::fprintf(stderr, "\r[%s] %lld/%lld steps  success %s  eta %.0f s   ", bar.c_str(),
                 static_cast<long long>(done), static_cast<long long>(total),
                 success_ < 0 ? "-" : std::to_string(success_).substr(0, 4).c_str(), eta);
  }

  JobRunner& inner_;
  bool tty_;
  double success_ = -1;
  double last_line_fraction_ = -1;
  std::chrono::steady_clock::time_point start_, last_draw_;
};

void PrintSummary(Store& store, int64_t id, const fs::path& out) {
  Job job = *store.queue().Get(id);
  std::cout << "job " << job.id << " (" << job.kind << ") " << job.state << "\n";
  if (job.error_reason)
    std::cout << "  error: " << *job.error_reason << ": " << job.error_message.value_or("") << "\n";
  if (job.result.is_object()) {
    for (const char* key : {"peak_success", "final_success", "steps_to_90pct_peak",
                            "mean_episode_length", "success_rate", "steps", "wall_s"}) {
      if (job.result.contains(key)) std::cout << "  " << key << ": " << job.result[key] << "\n";
    }
  }
  if (auto ckpt = store.results().LatestCheckpoint(id, true)) {
    std::cout << "  checkpoint: " << (out / ckpt->path).string() << " (sha256 " << ckpt->sha256
              << ")\n";
  }
  std::cout << "  metrics and checkpoints in " << out.string() << " (needlerl.db)\n";
}

// The store's lookups for the spec's references (none without a store: a new --out has no
// jobs or checkpoints to name).
SpecContext ContextOf(Store* store) {
  SpecContext context;
  context.job_kind = [store](int64_t id) -> std::optional<std::string> {
    auto job = store ? store->queue().Get(id) : std::nullopt;
    if (!job) return std::nullopt;
    return job->kind;
  };
  context.checkpoint_job_kind = [store](int64_t id) -> std::optional<std::string> {
    auto row = store ? store->results().GetCheckpoint(id) : std::nullopt;
    auto job = row ? store->queue().Get(row->job_id) : std::nullopt;
    if (!job) return std::nullopt;
    return job->kind;
  };
  return context;
}

// The spec file's text ("-": standard input), or why it cannot be read.
Result<std::string> ReadSpecText(const std::string& path) {
  if (path != "-") return ReadWholeFile(path);
  return std::string(std::istreambuf_iterator<char>(std::cin), std::istreambuf_iterator<char>());
}

// The spec of `options` read, parsed, validated and submitted to `store`: --out's existing
// one, else one made only now that the spec is known to be good (a bad spec creates nothing).
// 0 with the job's id in `id`, or the exit code after saying why not.
int SubmitRun(const RunOptions& options, const JobRunner& learner, std::optional<Store>& store,
              int64_t* id) {
  const std::string source =
      options.spec_path == "-" ? "standard input" : "'" + options.spec_path + "'";
  const Result<std::string> text = ReadSpecText(options.spec_path);
  if (!text.ok()) {
    std::cerr << "needlerl run: cannot read the spec " << source << "\n";
    return exit_code::kNotFound;
  }
  json spec = json::parse(*text, nullptr, false);
  if (spec.is_discarded()) {
    std::cerr << "needlerl run: " << source << " is not valid JSON\n";
    return exit_code::kDataError;
  }
  const fs::path out_dir = options.out_dir;
  std::error_code ec;
  if (fs::exists(data_paths::Database(out_dir), ec)) {
    store.emplace(data_paths::Database(out_dir).string());
  }
  Result<ValidatedSpec> validated =
      ValidateSpec(spec, learner, ContextOf(store ? &*store : nullptr));
  if (!validated.ok()) {
    std::cerr << "needlerl run: invalid spec: " << validated.status().ToString() << "\n";
    return ExitCodeFor(validated.status().code());
  }
  if (!store) {
    fs::create_directories(out_dir, ec);
    if (ec) {
      std::cerr << "needlerl run: cannot create --out '" << out_dir.string()
                << "': " << ec.message() << "\n";
      return exit_code::kIoError;
    }
    store.emplace(data_paths::Database(out_dir).string());
  }
  const Result<JobQueue::Submitted> submitted =
      store->queue().Submit(validated->root, validated->children);
  if (!submitted.ok()) {
    std::cerr << "needlerl run: invalid spec: " << submitted.status().ToString() << "\n";
    return ExitCodeFor(submitted.status().code());
  }
  *id = submitted->id;
  return exit_code::kOk;
}

}  // namespace

int RunForeground(const RunOptions& options) {
  auto learner = MakeLearnerRunner();
  std::optional<Store> opened;
  int64_t id = 0;
  if (int code = SubmitRun(options, *learner, opened, &id); code != exit_code::kOk) return code;
  Store& store = *opened;
  const fs::path out = options.out_dir;
  std::signal(SIGINT, OnInterrupt);
  std::signal(SIGTERM, OnInterrupt);
  ProgressRunner runner(*learner);
  WorkerOptions wopts;
  wopts.data_dir = out;
  wopts.owner_prefix = "run:";
  wopts.threads_per_job = options.threads;
  // This command reports each job itself; of the daemon's log (the job lifecycle at info) only
  // warnings and errors are worth adding.
  log::Init({log::Level::kWarn, log::Format::kText, nullptr});
  // Jobs run one after another (an ablation's prior, then its runs) until none is left.
  while (!g_interrupted) {
    auto claim = ClaimRunnable(store, wopts.owner_prefix + "0", wopts.lease_s);
    if (!claim) break;
    std::cerr << "running job " << claim->job_id << " (" << claim->kind
              << (claim->spec.value("name", "").empty() ? "" : ", " + claim->spec.value("name", ""))
              << ")\n";
    ExecuteClaim(store, runner, wopts, *claim, g_interrupted);
  }
  PrintSummary(store, id, out);
  if (g_interrupted) {
    std::cerr << "needlerl run: interrupted; checkpointed, `needlerl serve --data " << out.string()
              << "` resumes it\n";
    return exit_code::kTryAgain;
  }
  const std::string state = store.queue().Get(id)->state;
  if (state == job_state::kSucceeded) return exit_code::kOk;
  return state == job_state::kCancelled ? exit_code::kJobCancelled : exit_code::kJobFailed;
}

int EvalCheckpoint(const EvalOptions& options) {
  Result<std::string> bytes = ReadWholeFile(options.checkpoint_path);
  if (!bytes.ok()) {
    std::cerr << "needlerl eval: cannot read checkpoint '" << options.checkpoint_path << "'\n";
    return exit_code::kNotFound;
  }
  auto learner = MakeLearnerRunner();
  const Result<json> normalized = learner->Normalize({{"stage", "eval"}});
  if (!normalized.ok()) {
    std::cerr << "needlerl eval: " << normalized.status().field() << ": "
              << normalized.status().message() << "\n";
    return exit_code::kDataError;
  }
  fs::path temp = fs::temp_directory_path() / ("needlerl-eval-" + std::to_string(::getpid()));
  fs::create_directories(temp);
  learner::RunRequest request;
  request.spec = *normalized;
  request.episode_log = temp / "episodes.log";
  request.eval_checkpoint = std::move(*bytes);
  request.eval_episodes = options.episodes;
  request.record_episodes = 0;
  learner::RunHooks hooks;
  hooks.on_metrics = [](std::span<const learner::MetricPoint>) {};
  hooks.on_progress = [](int64_t, int64_t) {};
  hooks.on_checkpoint = [](int64_t, std::string_view, const std::string&) {};
  hooks.should_stop = [] { return false; };
  hooks.on_recorded_episode = [](const json&) {};
  learner::RunResult result = learner->Run(request, hooks);
  fs::remove_all(temp);
  if (result.outcome != learner::RunOutcome::kSucceeded) {
    std::cerr << "needlerl eval: " << result.error.code_name() << ": " << result.error.ToString()
              << "\n";
    return exit_code::kJobFailed;
  }
  std::cout << result.result.dump(2) << "\n";
  return 0;
}

}  // namespace needlerl::server
