// The policy the queue applies above the store's mechanics: which claims executors get, and
// the summary of a study.
//
// An ablation is a study, not a run: it waits for its children, and once they have all ended
// the queue itself writes its report (AblationReport) and finishes it — succeeded when any run
// succeeded, failed otherwise. No executor ever holds one: ClaimRunnable summarises every study
// that is ready, then claims a run. A summary holds its job under an owner starting with
// kStudyOwnerPrefix for the moment it takes, so a daemon that died in one requeues it at its
// next start (RecoverAfterRestart), and any worker recovers it once its lease runs out.
//
// Thread safety: as the Store's (any thread); two callers never summarise the same study.
#ifndef NEEDLERL_SERVER_JOB_SERVICE_H_
#define NEEDLERL_SERVER_JOB_SERVICE_H_

#include <optional>
#include <string>

#include "server/store.h"

namespace needlerl::server {

inline constexpr char kStudyOwnerPrefix[] = "study:";

// Summarises the studies whose runs have all ended; returns how many.
int SummarizeReadyStudies(Store& store);

// SummarizeReadyStudies, then the queued run (any kind but ablation) of highest priority,
// claimed for `owner` and logged (LogClaimed), or nothing.
std::optional<Claim> ClaimRunnable(Store& store, const std::string& owner, double lease_s);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_JOB_SERVICE_H_
