// One claimed job on a local worker: its attempt (attempt.h) on the store directly, checkpoint
// files read from and written to the data directory.
#include <exception>
#include <filesystem>

#include "server/common/data_paths.h"
#include "server/exec/attempt.h"
#include "server/exec/workers.h"
#include "server/store/db.h"

namespace needlerl::server {

void ExecuteClaim(Store& store, JobRunner& runner, const WorkerOptions& options, const Claim& claim,
                  const std::atomic<bool>& shutdown) {
  StoreChannel channel(store, claim,
                       {options.data_dir, options.lease_s, options.keep_checkpoints,
                        StoreChannel::OnStop::kRequeue});
  try {
    Result<AttemptInputs> inputs = ResolveInputs(store, claim);
    if (!inputs.ok()) {
      channel.Finish(FailedOutcome(inputs.status()));
      return;
    }
    std::filesystem::create_directories(data_paths::EpisodesDir(options.data_dir));
    Result<learner::RunRequest> request = MakeRequest(
        *inputs,
        [&](const CheckpointRow& row) { return ReadCheckpointFile(options.data_dir, row); },
        data_paths::EpisodeLog(options.data_dir, claim.job_id));
    if (!request.ok()) {
      channel.Finish(FailedOutcome(request.status()));
      return;
    }
    AttemptRunOptions run;
    run.heartbeat = options.flush_every;
    run.stop = [&shutdown] { return shutdown.load(); };
    run.update_threads = [&options] { return UpdateThreads(options); };
    RunAttempt(runner, *request, channel, run);
  } catch (const DbError& e) {
    if (e.storage_fault().ok()) {
      channel.Finish(FailedOutcome(InternalError(e.what())));
      return;
    }
    // The store could not take the attempt's first writes (its inputs' events): the attempt is
    // given back once it can, and runs again from the queue. Given up (a shutdown), the job is
    // left to the next start.
    while (channel.WaitForStorage(e.storage_fault(), [&shutdown] { return shutdown.load(); })) {
      try {
        channel.Finish({AttemptOutcome::Kind::kStopped, nullptr, Status::Ok()});
        return;
      } catch (const DbError& again) {
        if (again.storage_fault().ok()) throw;
      }
    }
  } catch (const std::exception& e) {
    // The database failing under the attempt (DbError), or a bug: recorded if it still can be.
    channel.Finish(FailedOutcome(InternalError(e.what())));
  }
}

}  // namespace needlerl::server
