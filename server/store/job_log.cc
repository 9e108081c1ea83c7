#include "server/store/job_log.h"

#include <cmath>

#include "server/common/log.h"
#include "server/store/job_vocab.h"

namespace needlerl::server {

namespace {

log::Fields OrNull(const std::optional<int64_t>& value) {
  return value ? log::Fields(*value) : log::Fields();
}

}  // namespace

void LogSubmitted(Store& store, const Job& root) {
  if (!log::Enabled(log::Level::kInfo)) return;
  log::Info("job submitted", {{"id", root.id},
                              {"kind", root.kind},
                              {"parent", OrNull(root.parent_id)},
                              {"children", root.children.size()}});
  if (root.children.empty()) return;
  JobFilter filter;
  filter.parent_id = root.id;
  filter.limit = static_cast<int>(root.children.size());
  for (const Job& child : store.queue().List(filter)) {
    log::Info(
        "job submitted",
        {{"id", child.id}, {"kind", child.kind}, {"parent", root.id}, {"state", child.state}});
  }
}

void LogClaimed(const Claim& claim, std::string_view owner) {
  log::Info("job claimed", {{"id", claim.job_id},
                            {"kind", claim.kind},
                            {"attempt", claim.attempt},
                            {"owner", std::string(owner)}});
}

void LogCheckpoint(const Claim& claim, int64_t step, std::string_view kind) {
  log::Info("job checkpoint", {{"id", claim.job_id},
                               {"attempt", claim.attempt},
                               {"step", step},
                               {"kind", std::string(kind)}});
}

void LogFinished(Store& store, int64_t job_id) {
  if (!log::Enabled(log::Level::kInfo)) return;
  const std::optional<Job> job = store.queue().Get(job_id);
  if (!job || !job->finished_at) return;
  log::Fields duration;
  if (job->started_at) duration = std::round((*job->finished_at - *job->started_at) * 1000) / 1000;
  log::Fields reason = job->error_reason ? log::Fields(*job->error_reason) : log::Fields();
  log::Fields fields = {{"id", job->id},    {"kind", job->kind},      {"state", job->state},
                        {"reason", reason}, {"duration_s", duration}, {"attempts", job->attempts}};
  if (job->error_message && !job->error_message->empty()) {
    fields["message"] = job->error_message->substr(0, 300);
  }
  log::Write(job->state == job_state::kFailed ? log::Level::kWarn : log::Level::kInfo,
             "job finished", fields);
}

void LogIfRequeued(Store& store, int64_t job_id) {
  if (!log::Enabled(log::Level::kInfo)) return;
  const std::optional<Job> job = store.queue().Get(job_id);
  if (!job || job->finished_at) return;
  log::Info("job requeued", {{"id", job->id}, {"state", job->state}, {"attempts", job->attempts}});
}

bool FinishJob(Store& store, const Claim& claim, Ending ending, const nlohmann::json& result,
               const std::string& reason, const std::string& message) {
  const bool done = store.queue().Finish(claim, ending, result, reason, message);
  if (done) LogIfRequeued(store, claim.job_id);
  return done;
}

JobQueue::Abandoned AbandonJob(Store& store, const Claim& claim, const std::string& why) {
  const JobQueue::Abandoned abandoned = store.queue().Abandon(claim, why);
  if (abandoned != JobQueue::Abandoned::kFenceLost) {
    log::Warn("job attempt abandoned",
              {{"id", claim.job_id}, {"attempt", claim.attempt}, {"why", why}});
    LogIfRequeued(store, claim.job_id);
  }
  return abandoned;
}

}  // namespace needlerl::server
