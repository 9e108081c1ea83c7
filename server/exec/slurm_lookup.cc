// The Slurm executor's look-ups of ended Slurm jobs and what it does with them
// (slurm_executor.h, slurm_accounting.h).
#include <fstream>
#include <set>

#include "server/common/data_paths.h"
#include "server/common/log.h"
#include "server/exec/slurm_executor.h"
#include "server/store/job_log.h"

namespace needlerl::server {

namespace {

constexpr size_t kOutputTail = 64 * 1024;  // bytes of a step's output searched for a memory kill

// The last kOutputTail bytes of a file, or nothing.
std::string Tail(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) return "";
  const std::streamoff size = in.tellg();
  const std::streamoff from = std::max<std::streamoff>(0, size - kOutputTail);
  in.seekg(from);
  std::string text(static_cast<size_t>(size - from), '\0');
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  return text;
}

bool IsOurs(const SlurmJob& sj, const std::string& daemon_id, SlurmTag* tag) {
  auto t = SlurmTagOf(sj);
  if (!t || t->daemon_id != daemon_id) return false;
  *tag = *t;
  return true;
}

std::string Bytes(int64_t b) { return std::to_string((b + (1 << 19)) >> 20) + " MiB"; }

}  // namespace

std::map<std::string, SlurmFinal> SlurmExecutor::Sacct(const std::vector<std::string>& ids) {
  std::string list;
  for (const std::string& id : ids) list += (list.empty() ? "" : ",") + id;
  CommandResult r = run_({options_.sacct, "--parsable2", "--noheader", "-j", list, "-o",
                          "JobID,JobName,State,ExitCode,NodeList,Elapsed,MaxRSS"},
                         "");
  // Without accounting sacct says so, on either stream and with either status.
  if ((r.out + r.err).find("accounting storage is disabled") != std::string::npos) {
    log::Info("Slurm accounting is disabled; ended jobs are looked up with scontrol");
    sacct_disabled_ = true;
    return {};
  }
  if (r.exit_code != 0) {
    log::Warn("sacct failed; ended jobs are looked up with scontrol this pass",
              {{"exit", r.exit_code}, {"stderr", r.err.substr(0, 500)}});
    return {};
  }
  return ParseSacct(r.out);
}

SlurmFinal SlurmExecutor::Scontrol(const SlurmJob& sj) {
  CommandResult r = run_({options_.scontrol, "show", "job", "-o", sj.slurm_id}, "");
  std::optional<SlurmFinal> final = r.exit_code == 0 ? ParseScontrolJob(r.out) : std::nullopt;
  // What squeue said is all there is when the controller no longer knows the job.
  return final ? *final : SlurmFinal{sj.slurm_id, sj.name, sj.state};
}

std::map<std::string, SlurmFinal> SlurmExecutor::LookUpEnded(const std::vector<SlurmJob>& listed) {
  std::vector<const SlurmJob*> fresh;
  std::set<std::string> still_listed;
  for (const SlurmJob& sj : listed) {
    SlurmTag tag;
    if (!IsOurs(sj, options_.daemon_id, &tag)) continue;
    still_listed.insert(sj.slurm_id);
    if (SlurmStateAlive(sj.state) || sj.state == "COMPLETING") {
      RecordRun(tag, sj);
    } else if (!ended_.count(sj.slurm_id)) {
      fresh.push_back(&sj);
    }
  }
  // Jobs squeue no longer lists (after MinJobAge) are forgotten.
  std::erase_if(ended_, [&](const auto& e) { return !still_listed.count(e.first); });
  std::erase_if(run_states_, [&](const auto& e) { return !still_listed.count(e.first); });
  if (fresh.empty()) return ended_;
  std::map<std::string, SlurmFinal> found;
  if (!sacct_disabled_) {
    std::vector<std::string> ids;
    for (const SlurmJob* sj : fresh) ids.push_back(sj->slurm_id);
    found = Sacct(ids);
  }
  for (const SlurmJob* sj : fresh) {
    SlurmFinal final = found.count(sj->slurm_id) ? found[sj->slurm_id] : Scontrol(*sj);
    if (final.state.empty()) final.state = sj->state;
    // Memory enforced by polling leaves the job FAILED; slurmstepd's line in the output says why.
    std::filesystem::path out = final.stdout_path;
    if (out.empty())
      out = data_paths::SlurmLogDir(options_.data_dir, options_.log_dir) /
            (sj->name + "-" + sj->slurm_id + ".out");
    if (final.state != "COMPLETED") {
      if (auto rss = MemoryKillRss(Tail(out))) {
        final.state = "OUT_OF_MEMORY";
        final.max_rss_bytes = std::max(final.max_rss_bytes.value_or(0), *rss);
      }
    }
    SlurmTag tag;
    IsOurs(*sj, options_.daemon_id, &tag);
    store_.queue().RecordSlurmRun({tag.job_id, sj->slurm_id, tag.attempt, final.state,
                                   final.exit_code, final.node, final.elapsed_s,
                                   final.max_rss_bytes});
    run_states_[sj->slurm_id] = final.state;
    ended_[sj->slurm_id] = std::move(final);
  }
  return ended_;
}

void SlurmExecutor::RecordRun(const SlurmTag& tag, const SlurmJob& sj) {
  auto it = run_states_.find(sj.slurm_id);
  if (it != run_states_.end() && it->second == sj.state) return;
  store_.queue().RecordSlurmRun({tag.job_id, sj.slurm_id, tag.attempt, sj.state});
  run_states_[sj.slurm_id] = sj.state;
}

void SlurmExecutor::EndUnreported(const Claim& claim, const SlurmJob& sj, const SlurmFinal* final) {
  const std::string what = "Slurm job " + sj.slurm_id;
  const SlurmFinal seen = final ? *final : SlurmFinal{sj.slurm_id, sj.name, sj.state};
  std::string how = seen.state;
  if (seen.exit_code) how += " (exit " + std::to_string(*seen.exit_code) + ")";
  switch (ClassifySlurmEnd(seen, false)) {
    case SlurmEnd::kInterrupted:
      if (store_.queue().Interrupt(claim, what + " ended " + how) !=
          JobQueue::Abandoned::kFenceLost)
        LogIfRequeued(store_, claim.job_id);
      return;
    case SlurmEnd::kOutOfMemory: {
      std::string message = what + " exceeded its memory limit" +
                            (options_.mem.empty() ? "" : " (--mem " + options_.mem + ")");
      if (seen.max_rss_bytes) message += "; peak RSS " + Bytes(*seen.max_rss_bytes);
      nlohmann::json result = {{"max_rss_bytes", seen.max_rss_bytes
                                                     ? nlohmann::json(*seen.max_rss_bytes)
                                                     : nlohmann::json()}};
      FinishJob(store_, claim, Ending::kFailed, result, "out_of_memory", message);
      return;
    }
    case SlurmEnd::kLost:
      AbandonJob(store_, claim, what + " ended " + how + " without reporting");
      return;
  }
}

}  // namespace needlerl::server
