#include "client/cli.h"

#include <cstdint>

#include "base/cli_checks.h"
#include "base/exit_codes.h"

namespace needlerl::client {

namespace {

constexpr int64_t kMaxId = INT64_MAX;

// Every action's footer: where the connection options are.
constexpr const char* kConnectionFooter =
    "Connection (before or after the action): --url URL (else $NEEDLERL_URL, else "
    "http://127.0.0.1:8080), --token-file FILE (else $NEEDLERL_TOKEN_FILE, else the token in "
    "$NEEDLERL_TOKEN), --json. Exit status: the table in `needlerl --help`.";

CLI::App* Action(JobCli& cli, const std::string& name, const std::string& description) {
  CLI::App* sub = cli.command->add_subcommand(name, description);
  // --url, --token-file and --json are the parent's, and may follow the action.
  sub->fallthrough();
  sub->footer(kConnectionFooter);
  cli.actions.emplace_back(name, sub);
  return sub;
}

void AddIds(CLI::App* sub, JobOptions& o, bool many) {
  sub->add_option("id", o.ids, many ? "job id(s)" : "job id")
      ->required()
      ->expected(1, many ? 1000 : 1)
      ->check(cli::IntIn(1, kMaxId));
}

void AddSubmit(JobCli& cli) {
  JobOptions& o = cli.options;
  CLI::App* sub = Action(cli, "submit", "Submit a job spec (JSON) from FILE, or - for stdin");
  sub->add_option("spec", o.spec_file, "the spec file, or - to read standard input")->required();
  sub->add_flag("--wait", o.wait,
                "wait until the job ends; exit with its outcome as `job wait` does");
  sub->add_option("--timeout", o.timeout_s, "with --wait: give up after this many seconds (75)")
      ->check(cli::NumberIn(0, 1e9));
  sub->add_flag("--dry-run", o.dry_run,
                "store nothing: print the normalised spec's runs, env steps, updates and the "
                "estimated core-hours and wall time on the daemon's machine");
  sub->add_option("--parallel", o.parallel,
                  "with --dry-run: workers (or Slurm nodes) the wall time assumes [the daemon's]")
      ->check(cli::IntIn(1, 100000));
  sub->add_option("--idempotency-key", o.idempotency_key,
                  "the submission's Idempotency-Key (default: a random one); the same key "
                  "returns the job it made");
}

void AddList(JobCli& cli) {
  JobOptions& o = cli.options;
  CLI::App* sub = Action(cli, "list", "List jobs, newest first");
  sub->add_option("--state", o.state, "only jobs in this state")
      ->check(cli::OneOf({"waiting", "queued", "running", "succeeded", "failed", "cancelled"}));
  // The daemon's kinds (GET /api/v1/info): it answers an unknown one with invalid_parameter.
  sub->add_option("--kind", o.kind, "only jobs of this kind (the daemon's: GET /api/v1/info)");
  sub->add_option("--parent", o.parent, "only the runs of this ablation")
      ->check(cli::IntIn(1, kMaxId));
  sub->add_option("--limit", o.limit, "jobs per page")
      ->check(cli::IntIn(1, 500))
      ->capture_default_str();
  sub->add_flag("--all", o.all, "every page, not only the first");
}

void AddFollowers(JobCli& cli) {
  JobOptions& o = cli.options;
  AddIds(Action(cli, "status", "A job's state, progress, times, result and error"), o, true);
  CLI::App* logs = Action(cli, "logs", "A job's event log");
  AddIds(logs, o, false);
  logs->add_flag("-f,--follow", o.follow,
                 "keep printing until the job ends (reconnects after a daemon restart)");
  CLI::App* wait =
      Action(cli, "wait", "Wait until a job ends; exit 0 succeeded, 1 failed, 4 cancelled");
  AddIds(wait, o, false);
  wait->add_option("--timeout", o.timeout_s, "give up after this many seconds (exit 75)")
      ->check(cli::NumberIn(0, 1e9));
}

void AddActions(JobCli& cli) {
  JobOptions& o = cli.options;
  // `stop` as `ray job stop` and `scancel` users reach for it.
  AddIds(Action(cli, "cancel",
                "Cancel jobs: at once when not running, at the next episode boundary when "
                "running")
             ->alias("stop"),
         o, true);
  AddIds(Action(cli, "retry", "Requeue failed or cancelled jobs (they resume from a checkpoint)"),
         o, true);
  AddIds(Action(cli, "delete", "Delete finished jobs and their files"), o, true);
}

void AddFiles(JobCli& cli) {
  JobOptions& o = cli.options;
  CLI::App* download =
      Action(cli, "download",
             "Download a job's checkpoint (its final one by default), resuming a partial download "
             "(FILE.part) and checking its sha256");
  AddIds(download, o, false);
  download->add_option("--checkpoint", o.checkpoint, "the checkpoint id (see --list)")
      ->check(cli::IntIn(1, kMaxId));
  download->add_option("-o,--output", o.output,
                       "the file to write [needlerl-jobID-stepS-KIND.ckpt]");
  download->add_flag("--list", o.list_checkpoints, "list the job's checkpoints instead");
  CLI::App* report = Action(cli, "report", "An ablation's table: per variant, mean and 95 % CI");
  AddIds(report, o, false);
  report->add_option("--format", o.format, "md, csv or json")
      ->check(cli::OneOf({"md", "csv", "json"}))
      ->capture_default_str();
}

}  // namespace

void AddJobCommand(CLI::App& app, JobCli& cli) {
  cli.command = app.add_subcommand(
      "job",
      "The daemon's jobs from a shell, over its REST API: submit, list, status, logs, "
      "wait, cancel, retry, delete, download, report");
  cli.command->require_subcommand(1);
  JobOptions& o = cli.options;
  cli.command->add_option("--url", o.url, "the daemon [$NEEDLERL_URL, else http://127.0.0.1:8080]");
  cli.command->add_option("--token-file", o.token_file,
                          "file holding the daemon's bearer token [$NEEDLERL_TOKEN_FILE, else "
                          "the token in $NEEDLERL_TOKEN]");
  cli.command->add_flag("--json", o.json, "print the API's JSON instead of text");
  cli.command->footer("Exit status: the table in `needlerl --help`.");
  AddSubmit(cli);
  AddList(cli);
  AddFollowers(cli);
  AddActions(cli);
  AddFiles(cli);
}

int RunParsedJob(const JobCli& cli) {
  for (const auto& [name, sub] : cli.actions) {
    if (sub->parsed()) return RunJobCommand(name, cli.options);
  }
  return exit_code::kUsage;
}

}  // namespace needlerl::client
