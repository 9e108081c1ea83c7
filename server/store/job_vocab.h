// The queue's vocabulary, each in one table: job kinds and job states. The store's columns hold
// these names; /info, /metrics, the state checks and the OpenAPI document's enums are these
// (tests/server/vocab_test.cc holds the JSON Schemas and the document to them).
//
// Thread safety: constant data and pure functions.
#ifndef NEEDLERL_SERVER_JOB_VOCAB_H_
#define NEEDLERL_SERVER_JOB_VOCAB_H_

#include <array>
#include <cstddef>
#include <string>
#include <string_view>

namespace needlerl::server {

// A job's kind: a stage-1 prior, a stage-2 target, an ablation (variants × seeds of targets, as
// its children), an evaluation of a checkpoint.
namespace job_kind {
inline constexpr std::string_view kPrior = "prior", kTarget = "target", kAblation = "ablation",
                                  kEval = "eval";
inline constexpr std::array<std::string_view, 4> kAll = {kPrior, kTarget, kAblation, kEval};
}  // namespace job_kind

// A job's state. waiting: on a dependency; queued: claimable; running: leased to a worker;
// the last three are final.
namespace job_state {
inline constexpr std::string_view kWaiting = "waiting", kQueued = "queued", kRunning = "running",
                                  kSucceeded = "succeeded", kFailed = "failed",
                                  kCancelled = "cancelled";
inline constexpr std::array<std::string_view, 6> kAll = {kWaiting,   kQueued, kRunning,
                                                         kSucceeded, kFailed, kCancelled};
inline constexpr std::array<std::string_view, 3> kFinal = {kSucceeded, kFailed, kCancelled};
// Whether `state` is final: the job will not run again.
constexpr bool IsFinal(std::string_view state) {
  return state == kSucceeded || state == kFailed || state == kCancelled;
}
}  // namespace job_state

// Whether `name` is in `table` (one of the tables above).
template <size_t N>
constexpr bool OneOf(const std::array<std::string_view, N>& table, std::string_view name) {
  for (std::string_view entry : table) {
    if (entry == name) return true;
  }
  return false;
}
// "a, b, c": a table's names for a message.
template <size_t N>
std::string Listed(const std::array<std::string_view, N>& table) {
  std::string out;
  for (std::string_view entry : table) {
    if (!out.empty()) out += ", ";
    out += entry;
  }
  return out;
}

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_JOB_VOCAB_H_
