#include "server/cli/cli_commands.h"

#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "base/cli_checks.h"
#include "base/exit_codes.h"
#include "client/cli.h"
#include "learner/bench.h"
#include "learner/kernels.h"
#include "learner/version.h"
#include "server/cli/commands.h"
#include "server/common/install_paths.h"
#include "sim/bench.h"
#include "sim/env.h"

namespace needlerl::server {
namespace {

constexpr const char* kVersion = "0.1.0";

std::string VersionText() {
  return std::string("needlerl ") + kVersion + "\n" + "  ODE          " + sim::OdeVersion() + "\n" +
         "  Eigen        " + learner::EigenVersion() + "\n" + "  OpenBLAS     " +
         learner::kernels::BlasName() + "\n" + "  SQLite       " + SqliteVersion() + "\n" +
         "  cpp-httplib  " + HttplibVersion() + "\n" + "  nlohmann-json " + JsonVersion() + "\n" +
         "  spdlog       " + SpdlogVersion() + "\n" + "  CLI11        " + CLI11_VERSION + "\n" +
         "  OpenSSL      " + OpensslVersion() + "\n" + "  vector ISA   " + learner::VectorIsa() +
         " (the build's baseline)\n" + "  kernels      " + learner::kernels::IsaReport() + "\n" +
         "  precision    " + learner::kernels::PrecisionName(learner::kernels::NativePrecision()) +
         " by default here (config.precision \"auto\"; a spec may pin fp32 or bf16)";
}

// Every subcommand's options, and its node in the parser (true once it is the one parsed). The
// parser keeps references to the options: a Commands must stay where it was made.
struct Commands {
  ServeOptions serve;
  RunOptions run;
  EvalOptions eval;
  std::string bench_what = "sim";
  WorkOptions work;
  ExportStudyOptions export_study;
  StudyReportOptions report;
  client::JobCli job;
  CLI::App* serve_cmd = nullptr;
  CLI::App* run_cmd = nullptr;
  CLI::App* eval_cmd = nullptr;
  CLI::App* bench_cmd = nullptr;
  CLI::App* work_cmd = nullptr;
  CLI::App* export_cmd = nullptr;
  CLI::App* report_cmd = nullptr;
  CLI::App* version_cmd = nullptr;
};

constexpr const char* kDataHelp =
    "data directory (SQLite DB, checkpoints) [$STATE_DIRECTORY under systemd (the service: "
    "/var/lib/needlerl), else $XDG_DATA_HOME/needlerl, i.e. ~/.local/share/needlerl]";

// serve: where it listens, its data, its workers, its token and web files, the executor.
void AddServeBasics(CLI::App* cmd, ServeOptions& serve) {
  cmd->add_option("--listen", serve.listen, "host:port to listen on")
      ->envname("NEEDLERL_LISTEN")
      ->capture_default_str();
  cmd->add_option("--data", serve.data_dir, kDataHelp)->envname("NEEDLERL_DATA");
  cmd->add_option("--workers", serve.workers, "worker threads (0: one per core)")
      ->envname("NEEDLERL_WORKERS")
      ->check(cli::IntIn(0, 256))
      ->capture_default_str();
  cmd->add_option("--threads-per-job", serve.threads_per_job,
                  "threads of each job's TD3 updates (0: the cores shared by the running "
                  "jobs, rechecked every episode; results do not depend on it)")
      ->check(cli::IntIn(0, 64))
      ->capture_default_str();
  cmd->add_option("--worker-nice", serve.worker_nice,
                  "nice value training threads run at, so requests are answered while every "
                  "core trains (0: the daemon's own)")
      ->check(cli::IntIn(0, 19))
      ->capture_default_str();
  cmd->add_option("--token-file", serve.token_file,
                  "file holding the bearer token every /api request must carry");
  cmd->add_option("--web", serve.web_dir,
                  "directory of the dashboard's static files [the installed ones: "
                  "BINARY/../share/needlerl/web, or the source tree's web/]")
      ->envname("NEEDLERL_WEB");
  cmd->add_option("--executor", serve.executor, "where jobs run")
      ->check(cli::OneOf({"local", "slurm"}))
      ->capture_default_str();
}

// serve: the Slurm executor's sbatch, squeue and scancel and what every submission asks for.
void AddServeSlurm(CLI::App* cmd, ServeOptions& serve) {
  cmd->add_option("--slurm-partition", serve.slurm_partition, "Slurm partition for jobs");
  cmd->add_option("--slurm-cpus-per-job", serve.slurm_cpus_per_job, "CPUs per Slurm job")
      ->check(cli::IntIn(1, 1024))
      ->capture_default_str();
  cmd->add_option("--slurm-server-url", serve.slurm_server_url,
                  "URL batch steps reach the daemon at (default: from --listen)");
  cmd->add_option("--slurm-template", serve.slurm_template, "batch script template file");
  cmd->add_option("--sbatch", serve.sbatch, "sbatch to run (default $NEEDLERL_SBATCH, PATH)");
  cmd->add_option("--squeue", serve.squeue, "squeue to run (default $NEEDLERL_SQUEUE, PATH)");
  cmd->add_option("--scancel", serve.scancel, "scancel to run (default $NEEDLERL_SCANCEL, PATH)");
  cmd->add_option("--slurm-poll", serve.slurm_poll_s,
                  "seconds between Slurm reconciliations (squeue, then sacct) [30]")
      ->check(cli::NumberIn(0.1, 600.0));
  cmd->add_option("--slurm-poll-ms", serve.slurm_poll_ms, "the same in milliseconds")
      ->check(cli::IntIn(100, 600000))
      ->capture_default_str();
  cmd->add_option("--slurm-time", serve.slurm_time,
                  "sbatch --time for every job (e.g. 24:00:00); jobs that reach it are "
                  "checkpointed and requeued");
  cmd->add_option("--slurm-mem", serve.slurm_mem,
                  "sbatch --mem for every job (e.g. 4G); a job over it fails as "
                  "out_of_memory");
  cmd->add_option("--slurm-account", serve.slurm_account, "sbatch --account");
  cmd->add_option("--slurm-qos", serve.slurm_qos, "sbatch --qos");
  cmd->add_option("--slurm-signal-lead", serve.slurm_signal_lead_s,
                  "seconds before the time limit that Slurm sends the step SIGUSR1 to "
                  "checkpoint and exit (sbatch --signal=B:USR1@N); 0: none")
      ->check(cli::IntIn(0, 65535))
      ->capture_default_str();
  cmd->add_option("--slurm-array-parallel", serve.slurm_array_parallel,
                  "tasks of an ablation's job array running at once (--array=0-N%M); "
                  "0: no limit")
      ->check(cli::IntIn(0, 100000))
      ->capture_default_str();
  cmd->add_option("--slurm-max-in-flight", serve.slurm_max_in_flight,
                  "Slurm jobs pending or running at once")
      ->check(cli::IntIn(1, 100000))
      ->capture_default_str();
}

// serve: who may use the API and how much it queues.
void AddServeAccess(CLI::App* cmd, ServeOptions& serve) {
  cmd->add_option("--allow-origin", serve.allow_origin,
                  "an origin (scheme://host[:port], or *) whose pages may submit, cancel, "
                  "retry or delete jobs besides the daemon's own (repeatable)");
  cmd->add_option("--server-name", serve.server_name,
                  "a host name the daemon answers to besides IP addresses and localhost "
                  "(repeatable)");
  cmd->add_option("--max-queued", serve.max_queued,
                  "waiting or queued jobs at most; a submission beyond is answered 429")
      ->check(cli::IntIn(1, 1000000))
      ->capture_default_str();
}

// serve: the limits on connections and event streams.
void AddServeConnections(CLI::App* cmd, ServeOptions& serve) {
  cmd->add_option("--max-streams", serve.max_streams,
                  "event streams (GET /jobs/{id}/events) open at once; beyond, 503")
      ->check(cli::IntIn(1, 100000))
      ->capture_default_str();
  cmd->add_option("--max-streams-per-client", serve.max_streams_per_client,
                  "event streams open at once from one client address; beyond, 503")
      ->check(cli::IntIn(1, 100000))
      ->capture_default_str();
  cmd->add_option("--header-timeout", serve.header_timeout_s,
                  "seconds a client has to send a request's line and headers; then the "
                  "connection is closed")
      ->check(cli::NumberIn(0.1, 3600.0))
      ->capture_default_str();
  cmd->add_flag("--trust-proxy", serve.trust_proxy,
                "behind a reverse proxy: a client is the last address of X-Forwarded-For "
                "(for the per-client stream cap and the access log)");
}

// serve: the daemon's log.
void AddServeLog(CLI::App* cmd, ServeOptions& serve) {
  cmd->add_option("--log-level", serve.log_level,
                  "lowest level of the log on stderr (request lines are info, health and "
                  "metrics scrapes debug)")
      ->check(cli::OneOf({"trace", "debug", "info", "warn", "error", "off"}))
      ->capture_default_str();
  cmd->add_option("--log-format", serve.log_format,
                  "log lines as text (key=value fields) or json (one object per line)")
      ->check(cli::OneOf({"text", "json"}))
      ->capture_default_str();
}

CLI::App* AddServe(CLI::App& app, ServeOptions& serve) {
  auto* cmd = app.add_subcommand("serve", "Run the daemon: HTTP API, dashboard, job queue");
  AddServeBasics(cmd, serve);
  AddServeSlurm(cmd, serve);
  AddServeAccess(cmd, serve);
  AddServeConnections(cmd, serve);
  AddServeLog(cmd, serve);
  return cmd;
}

CLI::App* AddRun(CLI::App& app, RunOptions& run) {
  auto* cmd = app.add_subcommand("run", "Run one job in the foreground, no daemon");
  cmd->add_option("spec", run.spec_path, "job spec (JSON file, or - for standard input)")
      ->required();
  cmd->add_option("--out", run.out_dir,
                  "directory for metrics and checkpoints (made once the spec is valid)")
      ->capture_default_str();
  cmd->add_option("--threads", run.threads,
                  "threads of the TD3 updates (0: every core; results do not depend on it)")
      ->check(cli::IntIn(0, 64))
      ->capture_default_str();
  return cmd;
}

CLI::App* AddEval(CLI::App& app, EvalOptions& eval) {
  auto* cmd = app.add_subcommand("eval", "Evaluate a stored policy");
  cmd->add_option("checkpoint", eval.checkpoint_path, "checkpoint file")->required();
  cmd->add_option("--episodes", eval.episodes, "evaluation episodes")
      ->check(cli::IntIn(1, 100000))
      ->capture_default_str();
  return cmd;
}

CLI::App* AddBench(CLI::App& app, std::string& bench_what) {
  auto* cmd = app.add_subcommand("bench", "Benchmarks; prints one JSON object");
  cmd->add_option("what", bench_what, "what to measure")
      ->check(cli::OneOf({"sim", "learner", "server"}))
      ->capture_default_str();
  return cmd;
}

CLI::App* AddWork(CLI::App& app, WorkOptions& work) {
  auto* cmd = app.add_subcommand("work", "Run one job for a remote daemon (Slurm batch step)");
  cmd->add_option("--server", work.server_url, "daemon URL")->required();
  cmd->add_option("--job", work.job_id, "job id")->required()->check(cli::IntIn(1, INT64_MAX));
  cmd->add_option("--token-file", work.token_file, "file holding the daemon's token");
  cmd->add_option("--attempt", work.attempt, "the attempt the batch job was submitted for")
      ->check(cli::IntIn(1, 1000000));
  return cmd;
}

CLI::App* AddExportStudy(CLI::App& app, ExportStudyOptions& export_study) {
  auto* cmd = app.add_subcommand(
      "export-study", "Write an ablation's report and curves as a study directory (read-only)");
  cmd->add_option("--data", export_study.data_dir, std::string("the daemon's ") + kDataHelp)
      ->envname("NEEDLERL_DATA");
  cmd->add_option("--job", export_study.job_id, "the ablation's job id")
      ->required()
      ->check(cli::IntIn(1, INT64_MAX));
  cmd->add_option("--out", export_study.out_dir, "the study directory to write")->required();
  return cmd;
}

CLI::App* AddReport(CLI::App& app, StudyReportOptions& report) {
  auto* cmd = app.add_subcommand("report", "Render a study directory as Fig. 4 (SVG) and table.md");
  cmd->add_option("--study", report.study_dir, "a study directory (export-study)")->required();
  cmd->add_option("--out", report.out_dir, "where the figures and table go")->required();
  return cmd;
}

// Every subcommand, in the order --help lists them.
void AddCommands(CLI::App& app, Commands& c) {
  c.serve_cmd = AddServe(app, c.serve);
  c.run_cmd = AddRun(app, c.run);
  c.eval_cmd = AddEval(app, c.eval);
  c.bench_cmd = AddBench(app, c.bench_what);
  c.work_cmd = AddWork(app, c.work);
  c.export_cmd = AddExportStudy(app, c.export_study);
  c.report_cmd = AddReport(app, c.report);
  client::AddJobCommand(app, c.job);
  c.version_cmd = app.add_subcommand(
      "version", "Print versions of needlerl and its libraries, and the kernels it runs");
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) {
    if (sub->get_footer().empty()) sub->footer("Exit status: the table in `needlerl --help`.");
    sub->fallthrough();  // --config may follow the subcommand
  }
}

// Runs the subcommand that was parsed; its exit code.
int RunParsed(const Commands& c) {
  if (*c.serve_cmd) return Serve(c.serve);
  if (*c.run_cmd) return RunForeground(c.run);
  if (*c.eval_cmd) return EvalCheckpoint(c.eval);
  if (*c.work_cmd) return Work(c.work);
  if (*c.export_cmd) return ExportStudyCommand(c.export_study);
  if (*c.report_cmd) return StudyReportCommand(c.report);
  if (*c.job.command) return client::RunParsedJob(c.job);
  if (*c.version_cmd) {
    std::cout << VersionText() << "\n";
    return exit_code::kOk;
  }
  if (*c.bench_cmd) {
    if (c.bench_what == "sim") return sim::RunBench(std::cout);
    if (c.bench_what == "learner") return learner::RunBench(std::cout);
    return RunBench(std::cout);
  }
  return exit_code::kUsage;
}

// The deepest command parsed ("needlerl job list": its parser and its words), where a parse
// error happened.
struct ParsedCommand {
  const CLI::App* app = nullptr;
  std::string words;
};
ParsedCommand DeepestCommand(const CLI::App& app) {
  ParsedCommand at{&app, app.get_name()};
  while (true) {
    const std::vector<const CLI::App*> parsed =
        at.app->get_subcommands([](const CLI::App* s) { return s->parsed(); });
    if (parsed.empty()) return at;
    at.app = parsed.front();
    at.words += " " + at.app->get_name();
  }
}

// A word of argv that names no subcommand where one was expected, the command it followed
// ("needlerl job") and that command's parser.
struct UnknownSubcommand {
  std::string word, command;
  const CLI::App* under = nullptr;
};
UnknownSubcommand FindUnknownSubcommand(CLI::App& app, int argc, char** argv) {
  CLI::App* at = &app;
  std::string command = app.get_name();
  for (int i = 1; i < argc; ++i) {
    const std::string word = argv[i];
    if (word.empty() || word[0] == '-') return {};  // an option: CLI11's message says it
    try {
      at = at->get_subcommand(word);
    } catch (const CLI::OptionNotFound&) {
      if (at->get_require_subcommand_min() == 0) return {};
      return {word, command, at};
    }
    command += " " + word;
  }
  return {};
}

// The names of `app`'s subcommands, "a, b or c".
std::string SubcommandNames(const CLI::App& app) {
  std::vector<std::string> names;
  for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; })) {
    names.push_back(sub->get_name());
  }
  std::string out;
  for (size_t i = 0; i < names.size(); ++i) {
    out += (i == 0 ? "" : i + 1 == names.size() ? " or " : ", ") + names[i];
  }
  return out;
}

// What a parse error prints, and its exit code.
int ReportParseError(CLI::App& app, const CLI::ParseError& e, int argc, char** argv) {
  if (const UnknownSubcommand unknown = FindUnknownSubcommand(app, argc, argv); unknown.under) {
    std::cerr << unknown.command << ": unknown subcommand '" << unknown.word << "'; it must be "
              << SubcommandNames(*unknown.under) << " (" << unknown.command << " --help)\n";
    return exit_code::kUsage;
  }
  const ParsedCommand deepest = DeepestCommand(app);
  const std::string& command = deepest.words;
  if (dynamic_cast<const CLI::FileError*>(&e) || dynamic_cast<const CLI::ConfigError*>(&e)) {
    std::cerr << command << ": config file: " << e.what() << "\n";
    return exit_code::kConfig;
  }
  if (deepest.app->get_require_subcommand_min() > 0 &&
      dynamic_cast<const CLI::RequiredError*>(&e)) {
    std::cerr << command << ": a subcommand is required: " << SubcommandNames(*deepest.app) << " ("
              << command << " --help)\n";
    return exit_code::kUsage;
  }
  std::cerr << command << ": " << e.what() << " (" << command << " --help)\n";
  return exit_code::kUsage;
}

// The config file: --config FILE, else $NEEDLERL_CONFIG (which must exist), else the user's
// when it exists. False (after saying why) when $NEEDLERL_CONFIG names no file.
bool AddConfig(CLI::App& app) {
  CLI::Option* config = app.set_config(
      "--config", "",
      "TOML file of options, a section per subcommand ([serve] listen = \"...\", [job] url = "
      "\"...\") [$NEEDLERL_CONFIG, else $XDG_CONFIG_HOME/needlerl/config.toml if it exists]");
  const std::string file = DefaultConfigFile();
  std::error_code ec;
  const bool exists = !file.empty() && std::filesystem::is_regular_file(file, ec);
  if (std::getenv("NEEDLERL_CONFIG") && !exists) {
    std::cerr << "needlerl: NEEDLERL_CONFIG: no file '" << file << "'\n";
    return false;
  }
  if (exists) config->default_str(file);
  app.allow_config_extras(CLI::config_extras_mode::error);
  return true;
}

}  // namespace

int RunCommandLine(int argc, char** argv) {
  CLI::App app{"needlerl: learn surgical needle pick-and-place with TD3 + HER, as a service"};
  app.name("needlerl");
  app.require_subcommand(1);
  app.set_version_flag("--version", VersionText, "Print the versions (as `needlerl version`)");
  app.footer(ExitCodeTable());
  if (!AddConfig(app)) return exit_code::kConfig;
  Commands commands;
  AddCommands(app, commands);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    return ReportParseError(app, e, argc, argv);
  }
  return RunParsed(commands);
}

}  // namespace needlerl::server
