#include "server/exec/slurm_executor.h"

#include "server/common/data_paths.h"
#include "server/store/db.h"
#include "server/store/job_vocab.h"

#include <pwd.h>
#include <unistd.h>

#include <map>
#include <set>
#include <sstream>
#include <utility>

#include "server/common/log.h"
#include "server/exec/workers.h"
#include "server/store/job_log.h"

namespace needlerl::server {

const char* const kDefaultBatchTemplate =
    "#!/bin/sh\n"
    "#SBATCH --output={{LOG_DIR}}/%x-%j.out\n"
    "#SBATCH --open-mode=append\n"
    "# needlerl job {{JOB_ID}}, attempt {{ATTEMPT}}: the step reports to the daemon over HTTP.\n"
    "exec {{NEEDLERL}} work --server {{SERVER_URL}} --job {{JOB_ID}} --attempt {{ATTEMPT}}"
    "{{TOKEN_ARGS}}\n";

std::string SlurmJobName(const SlurmTag& tag) {
  return "needlerl-" + tag.daemon_id + "-j" + std::to_string(tag.job_id) + "-a" +
         std::to_string(tag.attempt);
}

std::string SlurmComment(const SlurmTag& tag) {
  return "needlerl daemon=" + tag.daemon_id + " job=" + std::to_string(tag.job_id) +
         " attempt=" + std::to_string(tag.attempt);
}

namespace {

// Digits only, as an integer in [1, 2^62]; nothing otherwise.
std::optional<int64_t> Number(const std::string& text) {
  if (text.empty() || text.size() > 18 || text.find_first_not_of("0123456789") != std::string::npos)
    return std::nullopt;
  int64_t n = std::stoll(text);
  if (n < 1) return std::nullopt;
  return n;
}

bool ValidDaemonId(const std::string& id) {
  return !id.empty() && id.size() <= 64 &&
         id.find_first_not_of("0123456789abcdefghijklmnopqrstuvwxyz") == std::string::npos;
}

std::string ShellQuote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

}  // namespace

std::optional<SlurmTag> ParseSlurmTag(const std::string& text) {
  SlurmTag tag;
  std::optional<int64_t> job, attempt;
  if (text.rfind("needlerl daemon=", 0) == 0) {
    // The comment: "needlerl daemon=<id> job=<n> attempt=<n>".
    std::istringstream in(text);
    std::string word, d, j, a;
    in >> word >> d >> j >> a;
    if (d.rfind("daemon=", 0) != 0 || j.rfind("job=", 0) != 0 || a.rfind("attempt=", 0) != 0)
      return std::nullopt;
    tag.daemon_id = d.substr(7);
    job = Number(j.substr(4));
    attempt = Number(a.substr(8));
  } else if (text.rfind("needlerl-", 0) == 0) {
    // The job name: "needlerl-<id>-j<n>-a<n>".
    size_t a_pos = text.rfind("-a"), j_pos = text.rfind("-j", a_pos == 0 ? 0 : a_pos - 1);
    if (a_pos == std::string::npos || j_pos == std::string::npos || j_pos < 9) return std::nullopt;
    tag.daemon_id = text.substr(9, j_pos - 9);
    job = Number(text.substr(j_pos + 2, a_pos - j_pos - 2));
    attempt = Number(text.substr(a_pos + 2));
  } else {
    return std::nullopt;
  }
  if (!ValidDaemonId(tag.daemon_id) || !job || !attempt || *attempt > 1000000) return std::nullopt;
  tag.job_id = *job;
  tag.attempt = static_cast<int>(*attempt);
  return tag;
}

std::optional<SlurmTag> SlurmTagOf(const SlurmJob& sj) {
  if (auto tag = ParseSlurmTag(sj.comment)) return tag;
  if (auto tag = ParseSlurmTag(sj.name)) return tag;
  // An array task: "needlerl daemon=<id> array=<job>:<attempt>,..." and its index in "<id>_<i>".
  std::istringstream in(sj.comment);
  std::string word, d, list;
  in >> word >> d >> list;
  const size_t underscore = sj.slurm_id.find('_');
  if (word != "needlerl" || d.rfind("daemon=", 0) != 0 || list.rfind("array=", 0) != 0 ||
      underscore == std::string::npos)
    return std::nullopt;
  const std::string index_text = sj.slurm_id.substr(underscore + 1);
  if (index_text.empty() || index_text.size() > 6 ||
      index_text.find_first_not_of("0123456789") != std::string::npos)
    return std::nullopt;
  std::istringstream tasks(list.substr(6));
  std::string task;
  for (int i = std::stoi(index_text); std::getline(tasks, task, ',');) {
    if (i-- > 0) continue;
    size_t colon = task.find(':');
    auto job = Number(task.substr(0, colon == std::string::npos ? 0 : colon));
    auto attempt = colon == std::string::npos ? std::nullopt : Number(task.substr(colon + 1));
    if (!job || !attempt || *attempt > 1000000 || !ValidDaemonId(d.substr(7))) return std::nullopt;
    return SlurmTag{d.substr(7), *job, static_cast<int>(*attempt)};
  }
  return std::nullopt;
}

std::vector<SlurmJob> ParseSqueue(const std::string& out) {
  std::vector<SlurmJob> jobs;
  std::istringstream in(out);
  std::string line;
  while (std::getline(in, line)) {
    // id|name|state|comment; the comment is last, so a '|' inside it stays in it.
    size_t a = line.find('|');
    size_t b = a == std::string::npos ? a : line.find('|', a + 1);
    size_t c = b == std::string::npos ? b : line.find('|', b + 1);
    if (c == std::string::npos) continue;
    SlurmJob job{line.substr(0, a), line.substr(a + 1, b - a - 1), line.substr(b + 1, c - b - 1),
                 line.substr(c + 1)};
    while (!job.comment.empty() && (job.comment.back() == '\r' || job.comment.back() == ' '))
      job.comment.pop_back();
    if (!job.slurm_id.empty()) jobs.push_back(std::move(job));
  }
  return jobs;
}

bool SlurmStateAlive(const std::string& state) {
  static const std::set<std::string> kAlive = {
      "PENDING",     "RUNNING",       "CONFIGURING", "SUSPENDED", "REQUEUED",  "REQUEUE_HOLD",
      "REQUEUE_FED", "RESV_DEL_HOLD", "RESIZING",    "SIGNALING", "STAGE_OUT", "STOPPED"};
  return kAlive.count(state) > 0;
}

std::string RenderBatchScript(const std::string& script, const SlurmOptions& options,
                              const SlurmTag& tag) {
  return RenderBatchScript(
      script, options,
      {std::to_string(tag.job_id), std::to_string(tag.attempt), SlurmJobName(tag)});
}

std::string RenderBatchScript(const std::string& script, const SlurmOptions& options,
                              const BatchFields& fields) {
  std::filesystem::path log_dir = data_paths::SlurmLogDir(options.data_dir, options.log_dir);
  const std::map<std::string, std::string> values = {
      {"{{NEEDLERL}}", ShellQuote(options.needlerl_path)},
      {"{{SERVER_URL}}", ShellQuote(options.server_url)},
      {"{{JOB_ID}}", fields.job_id},
      {"{{ATTEMPT}}", fields.attempt},
      {"{{TOKEN_ARGS}}",
       options.token_file.empty() ? "" : " --token-file " + ShellQuote(options.token_file)},
      {"{{LOG_DIR}}", std::filesystem::absolute(log_dir).string()},
      {"{{JOB_NAME}}", fields.job_name}};
  std::string out;
  for (size_t i = 0; i < script.size();) {
    bool replaced = false;
    if (script.compare(i, 2, "{{") == 0) {
      for (const auto& [key, value] : values) {
        if (script.compare(i, key.size(), key) == 0) {
          out += value;
          i += key.size();
          replaced = true;
          break;
        }
      }
    }
    if (!replaced) out += script[i++];
  }
  return out;
}

std::vector<std::string> SbatchArgs(const SlurmOptions& o, const SlurmTag& tag) {
  // needlerl requeues (a fresh submission resuming from the last checkpoint, with its own tag),
  // so Slurm must not: --no-requeue.
  std::vector<std::string> argv = {o.sbatch,
                                   "--parsable",
                                   "--no-requeue",
                                   "--job-name=" + SlurmJobName(tag),
                                   "--comment=" + SlurmComment(tag),
                                   "--cpus-per-task=" + std::to_string(o.cpus_per_job)};
  if (o.signal_lead_s > 0) argv.push_back("--signal=B:USR1@" + std::to_string(o.signal_lead_s));
  const std::pair<const char*, const std::string*> optional[] = {{"--partition=", &o.partition},
                                                                 {"--time=", &o.time_limit},
                                                                 {"--mem=", &o.mem},
                                                                 {"--account=", &o.account},
                                                                 {"--qos=", &o.qos}};
  for (const auto& [flag, value] : optional)
    if (!value->empty()) argv.push_back(flag + *value);
  return argv;
}

std::string CurrentUser() {
  if (const passwd* pw = ::getpwuid(::geteuid())) return pw->pw_name;
  return std::to_string(::geteuid());
}

SlurmExecutor::SlurmExecutor(Store& store, SlurmOptions options, CommandRunner run)
    : store_(store),
      options_(std::move(options)),
      run_(std::move(run)),
      owner_("slurm:" + options_.daemon_id),
      user_(options_.user.empty() ? CurrentUser() : options_.user) {}

SlurmExecutor::~SlurmExecutor() { Stop(); }

void SlurmExecutor::Start() {
  std::error_code ec;
  std::filesystem::create_directories(data_paths::SlurmLogDir(options_.data_dir, options_.log_dir),
                                      ec);
  thread_ = std::thread([this] { Loop(); });
}

void SlurmExecutor::Wake() { loop_.Wake(); }

void SlurmExecutor::Stop() {
  loop_.RequestStop();
  if (thread_.joinable()) thread_.join();
}

void SlurmExecutor::Loop() {
  loop_.Run(options_.poll, [this] {
    try {
      ReconcileOnce();
    } catch (const std::exception& e) {
      const auto* db = dynamic_cast<const DbError*>(&e);
      if (!db || db->storage_fault().ok())
        log::Error("slurm executor error", {{"error", e.what()}});
    }
    return false;  // the next pass waits for a wake-up or the poll period
  });
}

bool SlurmExecutor::ReconcileOnce() {
  // While the data directory cannot take writes, nothing is reconciled or submitted (both
  // write); each pass probes it (storage_health.h).
  if (!store_.health().Probe()) return false;
  // The listing comes first: a job submitted after it is only judged by the next pass, and a
  // step that reported its end before it is no longer running when the jobs are read.
  auto listed = ListSlurmJobs();
  if (!listed) return false;
  Reconcile(*listed);
  SubmitRunnable();
  return true;
}

std::optional<std::vector<SlurmJob>> SlurmExecutor::ListSlurmJobs() {
  // The submitting user's jobs only (ours are picked out by tag), including those that ended
  // within MinJobAge, which are then looked up in sacct or scontrol; -r: an array's tasks one
  // by one.
  CommandResult r =
      run_({options_.squeue, "-h", "-r", "-u", user_, "--states=all", "-o", "%i|%j|%T|%k"}, "");
  if (r.exit_code != 0) {
    log::Warn("squeue failed; reconciliation waits for the next pass",
              {{"exit", r.exit_code}, {"stderr", r.err.substr(0, 500)}});
    return std::nullopt;
  }
  return ParseSqueue(r.out);
}

}  // namespace needlerl::server

namespace needlerl::server {

void SlurmExecutor::ScancelUnowned(const std::map<SlurmKey, const SlurmJob*>& ours,
                                   const std::set<SlurmKey>& claimed) {
  // Live Slurm jobs that no running attempt owns: a job cancelled or deleted meanwhile
  // (scancelled at once), or an older attempt of a requeued job. The latter is given
  // stale_grace to end by itself: a step that has just reported "stopped" is exiting with the
  // status Slurm should record, and one whose claim was lost stops at its next heartbeat.
  const auto steady_now = std::chrono::steady_clock::now();
  std::map<std::string, std::chrono::steady_clock::time_point> stale;
  for (const auto& [key, sj] : ours) {
    if (!SlurmStateAlive(sj->state) || claimed.count(key)) continue;
    auto job = store_.queue().Get(key.first);
    if (!job || job->state == job_state::kCancelled) {
      Scancel(sj->slurm_id);
    } else if (job->state == job_state::kQueued || job->state == job_state::kWaiting ||
               (job->state == job_state::kRunning && job->attempts != key.second)) {
      auto since = stale_since_.find(sj->slurm_id);
      stale[sj->slurm_id] = since == stale_since_.end() ? steady_now : since->second;
      if (steady_now - stale[sj->slurm_id] >= options_.stale_grace) Scancel(sj->slurm_id);
    }
  }
  stale_since_ = std::move(stale);
}

std::map<SlurmExecutor::SlurmKey, const SlurmJob*> SlurmExecutor::Ours(
    const std::vector<SlurmJob>& listed) const {
  std::map<SlurmKey, const SlurmJob*> ours;
  for (const SlurmJob& sj : listed) {
    auto tag = SlurmTagOf(sj);
    if (!tag || tag->daemon_id != options_.daemon_id) continue;
    SlurmKey key{tag->job_id, tag->attempt};
    auto it = ours.find(key);
    if (it == ours.end() || (!SlurmStateAlive(it->second->state) && SlurmStateAlive(sj.state)))
      ours[key] = &sj;
  }
  return ours;
}

bool SlurmExecutor::ReconcileAttempt(const Job& job, const Claim& claim, const SlurmJob* sj,
                                     const std::map<std::string, SlurmFinal>& ended, double now) {
  const bool alive = sj && SlurmStateAlive(sj->state);
  if (job.cancel_requested) {
    if (alive) Scancel(sj->slurm_id);
    FinishJob(store_, claim, Ending::kCancelled, nullptr, "cancelled", "cancelled by request");
    return false;
  }
  if (!sj) {
    AbandonJob(store_, claim, "its Slurm job vanished from squeue");
    return false;
  }
  if (!alive && sj->state != "COMPLETING") {
    auto final = ended.find(sj->slurm_id);
    EndUnreported(claim, *sj, final == ended.end() ? nullptr : &final->second);
    return false;
  }
  if (sj->state == "PENDING" || sj->state == "CONFIGURING" || sj->state == "COMPLETING" ||
      sj->state.rfind("REQUEUE", 0) == 0) {
    // Waiting in Slurm's queue is not a lost worker, nor is a step Slurm is ending (its end
    // is judged once it has ended): the daemon holds the lease meanwhile.
    store_.queue().RenewLease(claim, options_.pending_lease_s, nullptr);
  } else if (job.lease_expires && *job.lease_expires < now) {
    Scancel(sj->slurm_id);
    AbandonJob(store_, claim, "Slurm job " + sj->slurm_id + " stopped renewing its lease");
    return false;
  }
  return true;
}

void SlurmExecutor::Reconcile(const std::vector<SlurmJob>& listed) {
  const std::map<std::string, SlurmFinal> ended = LookUpEnded(listed);
  const std::map<SlurmKey, const SlurmJob*> ours = Ours(listed);
  JobFilter filter;
  filter.state = "running";
  filter.limit = 1000000;
  std::set<SlurmKey> claimed;
  const double now = NowSeconds();
  int busy = 0;
  for (const Job& job : store_.queue().List(filter)) {
    if (job.lease_owner != owner_) continue;
    const Claim claim{job.id, owner_, job.attempts, job.kind, job.spec};
    const SlurmKey key{job.id, job.attempts};
    claimed.insert(key);
    auto it = ours.find(key);
    if (ReconcileAttempt(job, claim, it == ours.end() ? nullptr : it->second, ended, now)) ++busy;
  }
  ScancelUnowned(ours, claimed);
  busy_ = busy;
  // Leases of other owners that ran out (a local worker of an earlier daemon, for one).
  if (int lost = store_.queue().RecoverLeases(now); lost > 0) {
    log::Warn("requeued or failed job(s) whose lease ran out", {{"jobs", lost}});
  }
}

void SlurmExecutor::Scancel(const std::string& slurm_id) {
  CommandResult r = run_({options_.scancel, slurm_id}, "");
  if (r.exit_code != 0) {
    log::Warn("scancel failed",
              {{"slurm_job", slurm_id}, {"exit", r.exit_code}, {"stderr", r.err.substr(0, 500)}});
  }
}

}  // namespace needlerl::server
