// One claimed job on a local worker: its attempt (attempt.h) on the store directly, checkpoint
// files read from and written to the data directory.
#include <filesystem>

#include "server/attempt.h"
#include "server/data_paths.h"
#include "server/workers.h"

namespace needlerl::server {

void ExecuteClaim(Store& store, JobRunner& runner, const WorkerOptions& options, const Claim& claim,
                  const std::atomic<bool>& shutdown) {
  StoreChannel channel(store, claim,
                       {options.data_dir, options.lease_s, options.keep_checkpoints,
                        StoreChannel::OnStop::kRequeue});
  try {
    auto inputs = ResolveInputs(store, claim);
    if (auto* fault = std::get_if<AttemptFault>(&inputs)) {
      channel.Finish(FailedOutcome(*fault));
      return;
    }
    std::filesystem::create_directories(data_paths::EpisodesDir(options.data_dir));
    const learner::RunRequest request = MakeRequest(
        std::get<AttemptInputs>(inputs),
        [&](const CheckpointRow& row) { return ReadCheckpointFile(options.data_dir, row); },
        data_paths::EpisodeLog(options.data_dir, claim.job_id));
    AttemptRunOptions run;
    run.heartbeat = options.flush_every;
    run.stop = [&shutdown] { return shutdown.load(); };
    run.update_threads = [&options] { return UpdateThreads(options); };
    RunAttempt(runner, request, channel, run);
  } catch (const AttemptFault& fault) {
    channel.Finish(FailedOutcome(fault));
  } catch (const std::exception& e) {
    channel.Finish(FailedOutcome({"internal", e.what()}));
  }
}

}  // namespace needlerl::server
