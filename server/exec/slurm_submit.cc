// The Slurm executor's submissions: one sbatch per runnable job, or one job array for the
// children of an ablation that became runnable together (slurm_executor.h).
#include <map>

#include "server/common/log.h"
#include "server/exec/slurm_executor.h"
#include "server/jobs/job_service.h"
#include "server/store/job_log.h"
#include "server/store/job_vocab.h"

namespace needlerl::server {

namespace {

// `$(set -- A B C; shift "$SLURM_ARRAY_TASK_ID"; echo "$1")`: the task's entry, in POSIX sh.
std::string ByTaskIndex(const std::vector<std::string>& values) {
  std::string list;
  for (const std::string& v : values) list += " " + v;
  return "$(set --" + list + "; shift \"$SLURM_ARRAY_TASK_ID\"; echo \"$1\")";
}

}  // namespace

void SlurmExecutor::SubmitRunnable() {
  if (std::chrono::steady_clock::now() < submit_after_) return;
  // Claim what may run now, then submit the children of one ablation together.
  std::vector<Claim> claimed;
  while (!loop_.stopping() && busy_ + static_cast<int>(claimed.size()) < options_.max_submitted) {
    auto claim = ClaimRunnable(store_, owner_, options_.pending_lease_s);
    if (!claim) break;
    claimed.push_back(std::move(*claim));
  }
  std::map<int64_t, std::vector<Claim>> by_parent;  // parent id → its children claimed now
  std::vector<std::vector<Claim>> submissions;
  for (Claim& claim : claimed) {
    auto job = store_.queue().Get(claim.job_id);
    if (job && job->parent_id) {
      by_parent[*job->parent_id].push_back(std::move(claim));
    } else {
      submissions.push_back({std::move(claim)});
    }
  }
  for (auto& [parent, children] : by_parent) submissions.push_back(std::move(children));
  for (size_t i = 0; i < submissions.size(); ++i) {
    if (Submit(submissions[i])) {
      busy_ += static_cast<int>(submissions[i].size());
      continue;
    }
    // sbatch is failing: the claims not tried go back to the queue as they were.
    for (size_t j = i + 1; j < submissions.size(); ++j) {
      for (const Claim& c : submissions[j])
        store_.queue().Finish(c, Ending::kRequeued, nullptr, "",
                              "sbatch is failing; not submitted");
    }
    return;
  }
}

bool SlurmExecutor::Submit(const std::vector<Claim>& claims) {
  const Claim& first = claims.front();
  const SlurmTag tag{options_.daemon_id, first.job_id, first.attempt};
  std::vector<std::string> argv = SbatchArgs(options_, tag);
  BatchFields fields{std::to_string(first.job_id), std::to_string(first.attempt),
                     SlurmJobName(tag)};
  if (claims.size() > 1) {
    // A job array: one name and one comment listing every task's job and attempt.
    std::string list;
    std::vector<std::string> ids, attempts;
    for (const Claim& c : claims) {
      list +=
          (list.empty() ? "" : ",") + std::to_string(c.job_id) + ":" + std::to_string(c.attempt);
      ids.push_back(std::to_string(c.job_id));
      attempts.push_back(std::to_string(c.attempt));
    }
    fields = {ByTaskIndex(ids), ByTaskIndex(attempts),
              "needlerl-" + options_.daemon_id + "-array-j" + std::to_string(first.job_id)};
    for (std::string& a : argv) {
      if (a.rfind("--job-name=", 0) == 0) a = "--job-name=" + fields.job_name;
      if (a.rfind("--comment=", 0) == 0)
        a = "--comment=needlerl daemon=" + options_.daemon_id + " array=" + list;
    }
    argv.push_back(
        "--array=0-" + std::to_string(claims.size() - 1) +
        (options_.array_parallel > 0 ? "%" + std::to_string(options_.array_parallel) : ""));
  }
  const std::string& script = options_.batch_template.empty() ? std::string(kDefaultBatchTemplate)
                                                              : options_.batch_template;
  CommandResult r = run_(argv, RenderBatchScript(script, options_, fields));
  std::string slurm_id = r.out.substr(0, r.out.find_first_of(";\n"));
  if (r.exit_code != 0 || slurm_id.empty() ||
      slurm_id.find_first_not_of("0123456789") != std::string::npos) {
    std::string err = r.err.substr(0, 500);
    while (!err.empty() && (err.back() == '\n' || err.back() == ' ')) err.pop_back();
    log::Warn("sbatch failed", {{"id", first.job_id}, {"exit", r.exit_code}, {"stderr", err}});
    for (const Claim& c : claims)
      AbandonJob(store_, c, "sbatch failed (exit " + std::to_string(r.exit_code) + "): " + err);
    auto pause = options_.sbatch_backoff * (int64_t{1} << std::min(sbatch_failures_++, 6));
    submit_after_ = std::chrono::steady_clock::now() +
                    std::min<std::chrono::milliseconds>(pause, std::chrono::minutes(5));
    return false;
  }
  sbatch_failures_ = 0;
  for (size_t i = 0; i < claims.size(); ++i) {
    const Claim& c = claims[i];
    const std::string id = claims.size() > 1 ? slurm_id + "_" + std::to_string(i) : slurm_id;
    store_.queue().RecordSlurmRun({c.job_id, id, c.attempt, "PENDING"});
    run_states_[id] = "PENDING";
    const std::string how = claims.size() > 1
                                ? "in an array of " + std::to_string(claims.size()) + ", "
                                : std::string();
    store_.queue().AddEvent(c.job_id, "info",
                            "submitted to Slurm as job " + id + " (" + how +
                                SlurmJobName({options_.daemon_id, c.job_id, c.attempt}) + ")");
    log::Info("job sent to Slurm", {{"id", c.job_id}, {"attempt", c.attempt}, {"slurm_job", id}});
  }
  return true;
}

}  // namespace needlerl::server
