// needlerl: the command line. Parses flags with CLI11 and hands each subcommand to the library
// that implements it; nothing else lives here.
#include <cstdlib>
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>

#include "learner/bench.h"
#include "learner/kernels.h"
#include "learner/version.h"
#include "server/commands.h"
#include "sim/bench.h"
#include "sim/env.h"

namespace {

namespace srv = needlerl::server;

constexpr const char* kVersion = "0.1.0";

int PrintVersion() {
  std::cout << "needlerl " << kVersion << "\n"
            << "  ODE          " << needlerl::sim::OdeVersion() << "\n"
            << "  Eigen        " << needlerl::learner::EigenVersion() << "\n"
            << "  SQLite       " << srv::SqliteVersion() << "\n"
            << "  cpp-httplib  " << srv::HttplibVersion() << "\n"
            << "  nlohmann-json " << srv::JsonVersion() << "\n"
            << "  vector ISA   " << needlerl::learner::VectorIsa() << " (the build's baseline)\n"
            << "  kernels      " << needlerl::learner::kernels::IsaReport() << "\n"
            << "  precision    "
            << needlerl::learner::kernels::PrecisionName(
                   needlerl::learner::kernels::NativePrecision())
            << " by default here (config.precision \"auto\"; a spec may pin fp32 or bf16)\n"
            << "  BLAS         " << needlerl::learner::kernels::BlasName() << "\n";
  return 0;
}

// Every subcommand's options, and its node in the parser (true once it is the one parsed). The
// parser keeps references to the options: a Commands must stay where it was made.
struct Commands {
  srv::ServeOptions serve;
  srv::RunOptions run;
  srv::EvalOptions eval;
  std::string bench_what = "sim";
  srv::WorkOptions work;
  srv::ExportStudyOptions export_study;
  srv::StudyReportOptions report;
  CLI::App* serve_cmd = nullptr;
  CLI::App* run_cmd = nullptr;
  CLI::App* eval_cmd = nullptr;
  CLI::App* bench_cmd = nullptr;
  CLI::App* work_cmd = nullptr;
  CLI::App* export_cmd = nullptr;
  CLI::App* report_cmd = nullptr;
  CLI::App* version_cmd = nullptr;
};

// serve: where it listens, its data, its workers, its token and web files, the executor.
void AddServeBasics(CLI::App* cmd, srv::ServeOptions& serve) {
  cmd->add_option("--listen", serve.listen, "host:port to listen on")->capture_default_str();
  cmd->add_option("--data", serve.data_dir, "data directory (SQLite DB, checkpoints)")
      ->capture_default_str();
  cmd->add_option("--workers", serve.workers, "worker threads (0: one per core)")
      ->check(CLI::Range(0, 256))
      ->capture_default_str();
  cmd->add_option("--threads-per-job", serve.threads_per_job,
                  "threads of each job's TD3 updates (0: the cores shared by the running "
                  "jobs, rechecked every episode; results do not depend on it)")
      ->check(CLI::Range(0, 64))
      ->capture_default_str();
  cmd->add_option("--worker-nice", serve.worker_nice,
                  "nice value training threads run at, so requests are answered while every "
                  "core trains (0: the daemon's own)")
      ->check(CLI::Range(0, 19))
      ->capture_default_str();
  cmd->add_option("--token-file", serve.token_file,
                  "file holding the bearer token every /api request must carry");
  cmd->add_option("--web", serve.web_dir, "directory of the dashboard's static files")
      ->capture_default_str();
  cmd->add_option("--executor", serve.executor, "where jobs run")
      ->check(CLI::IsMember({"local", "slurm"}))
      ->capture_default_str();
}

// serve: the Slurm executor's sbatch, squeue and scancel and what every submission asks for.
void AddServeSlurm(CLI::App* cmd, srv::ServeOptions& serve) {
  cmd->add_option("--slurm-partition", serve.slurm_partition, "Slurm partition for jobs");
  cmd->add_option("--slurm-cpus-per-job", serve.slurm_cpus_per_job, "CPUs per Slurm job")
      ->check(CLI::Range(1, 1024))
      ->capture_default_str();
  cmd->add_option("--slurm-server-url", serve.slurm_server_url,
                  "URL batch steps reach the daemon at (default: from --listen)");
  cmd->add_option("--slurm-template", serve.slurm_template, "batch script template file");
  cmd->add_option("--sbatch", serve.sbatch, "sbatch to run (default $NEEDLERL_SBATCH, PATH)");
  cmd->add_option("--squeue", serve.squeue, "squeue to run (default $NEEDLERL_SQUEUE, PATH)");
  cmd->add_option("--scancel", serve.scancel, "scancel to run (default $NEEDLERL_SCANCEL, PATH)");
  cmd->add_option("--slurm-poll", serve.slurm_poll_s,
                  "seconds between Slurm reconciliations (squeue, then sacct) [30]")
      ->check(CLI::Range(0.1, 600.0));
  cmd->add_option("--slurm-poll-ms", serve.slurm_poll_ms, "the same in milliseconds")
      ->check(CLI::Range(100, 600000))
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
      ->check(CLI::Range(0, 65535))
      ->capture_default_str();
  cmd->add_option("--slurm-array-parallel", serve.slurm_array_parallel,
                  "tasks of an ablation's job array running at once (--array=0-N%M); "
                  "0: no limit")
      ->check(CLI::Range(0, 100000))
      ->capture_default_str();
  cmd->add_option("--slurm-max-in-flight", serve.slurm_max_in_flight,
                  "Slurm jobs pending or running at once")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
}

// serve: who may use the API and how much it queues.
void AddServeAccessAndLog(CLI::App* cmd, srv::ServeOptions& serve) {
  cmd->add_option("--allow-origin", serve.allow_origin,
                  "an origin (scheme://host[:port], or *) whose pages may submit, cancel, "
                  "retry or delete jobs besides the daemon's own (repeatable)");
  cmd->add_option("--server-name", serve.server_name,
                  "a host name the daemon answers to besides IP addresses and localhost "
                  "(repeatable)");
  cmd->add_option("--max-queued", serve.max_queued,
                  "waiting or queued jobs at most; a submission beyond is answered 429")
      ->check(CLI::Range(1, 1000000))
      ->capture_default_str();
}

// serve: the limits on connections and event streams.
void AddServeConnections(CLI::App* cmd, srv::ServeOptions& serve) {
  cmd->add_option("--max-streams", serve.max_streams,
                  "event streams (GET /jobs/{id}/events) open at once; beyond, 503")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  cmd->add_option("--max-streams-per-client", serve.max_streams_per_client,
                  "event streams open at once from one client address; beyond, 503")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  cmd->add_option("--header-timeout", serve.header_timeout_s,
                  "seconds a client has to send a request's line and headers; then the "
                  "connection is closed")
      ->check(CLI::Range(0.1, 3600.0))
      ->capture_default_str();
  cmd->add_flag("--trust-proxy", serve.trust_proxy,
                "behind a reverse proxy: a client is the last address of X-Forwarded-For "
                "(for the per-client stream cap and the access log)");
}

// serve: the daemon's log.
void AddServeLog(CLI::App* cmd, srv::ServeOptions& serve) {
  cmd->add_option("--log-level", serve.log_level,
                  "lowest level of the log on stderr (request lines are info, health and "
                  "metrics scrapes debug)")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}))
      ->capture_default_str();
  cmd->add_option("--log-format", serve.log_format,
                  "log lines as text (key=value fields) or json (one object per line)")
      ->check(CLI::IsMember({"text", "json"}))
      ->capture_default_str();
}

CLI::App* AddServe(CLI::App& app, srv::ServeOptions& serve) {
  auto* cmd = app.add_subcommand("serve", "Run the daemon: HTTP API, dashboard, job queue");
  AddServeBasics(cmd, serve);
  AddServeSlurm(cmd, serve);
  AddServeAccessAndLog(cmd, serve);
  AddServeConnections(cmd, serve);
  AddServeLog(cmd, serve);
  return cmd;
}

CLI::App* AddRun(CLI::App& app, srv::RunOptions& run) {
  auto* run_cmd = app.add_subcommand("run", "Run one job in the foreground, no daemon");
  run_cmd->add_option("spec", run.spec_path, "job spec (JSON file)")->required();
  run_cmd->add_option("--out", run.out_dir, "directory for metrics and checkpoints")
      ->capture_default_str();
  run_cmd
      ->add_option("--threads", run.threads,
                   "threads of the TD3 updates (0: every core; results do not depend on it)")
      ->check(CLI::Range(0, 64))
      ->capture_default_str();
  return run_cmd;
}

CLI::App* AddEval(CLI::App& app, srv::EvalOptions& eval) {
  auto* eval_cmd = app.add_subcommand("eval", "Evaluate a stored policy");
  eval_cmd->add_option("checkpoint", eval.checkpoint_path, "checkpoint file")->required();
  eval_cmd->add_option("--episodes", eval.episodes, "evaluation episodes")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  return eval_cmd;
}

CLI::App* AddBench(CLI::App& app, std::string& bench_what) {
  auto* bench_cmd = app.add_subcommand("bench", "Benchmarks; prints one JSON object");
  bench_cmd->add_option("what", bench_what, "what to measure")
      ->check(CLI::IsMember({"sim", "learner", "server"}))
      ->capture_default_str();
  return bench_cmd;
}

CLI::App* AddWork(CLI::App& app, srv::WorkOptions& work) {
  auto* work_cmd = app.add_subcommand("work", "Run one job for a remote daemon (Slurm batch step)");
  work_cmd->add_option("--server", work.server_url, "daemon URL")->required();
  work_cmd->add_option("--job", work.job_id, "job id")->required();
  work_cmd->add_option("--token-file", work.token_file, "file holding the daemon's token");
  work_cmd->add_option("--attempt", work.attempt, "the attempt the batch job was submitted for")
      ->check(CLI::Range(1, 1000000));
  return work_cmd;
}

CLI::App* AddExportStudy(CLI::App& app, srv::ExportStudyOptions& export_study) {
  auto* export_cmd = app.add_subcommand(
      "export-study", "Write an ablation's report and curves as a study directory (read-only)");
  export_cmd->add_option("--data", export_study.data_dir, "the daemon's data directory")
      ->capture_default_str();
  export_cmd->add_option("--job", export_study.job_id, "the ablation's job id")->required();
  export_cmd->add_option("--out", export_study.out_dir, "the study directory to write")->required();
  return export_cmd;
}

CLI::App* AddReport(CLI::App& app, srv::StudyReportOptions& report) {
  auto* report_cmd =
      app.add_subcommand("report", "Render a study directory as Fig. 4 (SVG) and table.md");
  report_cmd->add_option("--study", report.study_dir, "a study directory (export-study)")
      ->required();
  report_cmd->add_option("--out", report.out_dir, "where the figures and table go")->required();
  return report_cmd;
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
  c.version_cmd = app.add_subcommand("version", "Print versions of needlerl and its libraries");
}

// Runs the subcommand that was parsed; its exit code.
int RunParsed(const Commands& c) {
  if (*c.serve_cmd) return srv::Serve(c.serve);
  if (*c.run_cmd) return srv::RunForeground(c.run);
  if (*c.eval_cmd) return srv::EvalCheckpoint(c.eval);
  if (*c.work_cmd) return srv::Work(c.work);
  if (*c.export_cmd) return srv::ExportStudyCommand(c.export_study);
  if (*c.report_cmd) return srv::StudyReportCommand(c.report);
  if (*c.version_cmd) return PrintVersion();
  if (*c.bench_cmd) {
    if (c.bench_what == "sim") return needlerl::sim::RunBench(std::cout);
    if (c.bench_what == "learner") return needlerl::learner::RunBench(std::cout);
    return srv::RunBench(std::cout);
  }
  return EXIT_FAILURE;
}

}  // namespace

int main(int argc, char** argv) {
  // Before anything else: the BLAS's load-time threads would not block the daemon's signals.
  (void)needlerl::learner::kernels::Isa();
  CLI::App app{"needlerl: learn surgical needle pick-and-place with TD3 + HER, as a service"};
  app.require_subcommand(1);
  app.set_version_flag("--version", kVersion);
  Commands commands;
  AddCommands(app, commands);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    // A bad option of the daemon is a configuration error: its unit does not restart on one.
    return code != 0 && commands.serve_cmd->parsed() ? srv::kExitConfig : code;
  }
  return RunParsed(commands);
}
