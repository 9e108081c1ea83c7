// The queue's vocabulary, each in one table: job kinds (with what the server decides by a kind)
// and job states. The store's columns hold these names; /info, /metrics, the state checks and the
// JSON Schemas' and OpenAPI document's enums are these (needlerl-contract writes the kind enums;
// tests/server/vocab_test.cc holds the schemas, the document and the dashboard to them).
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
// its children), an evaluation of a checkpoint. The names are the rows of kJobKinds below.
namespace job_kind {
inline constexpr std::string_view kPrior = "prior", kTarget = "target", kAblation = "ablation",
                                  kEval = "eval";
}  // namespace job_kind

// What a job of a kind is handed besides its own spec when it runs (server/exec/attempt.h).
enum class KindInputs {
  kNone,        // nothing (it resumes from its own last checkpoint, as every run does)
  kPrior,       // the prior checkpoint its spec's "prior" names: {"job": id} or {"checkpoint": id}
  kCheckpoint,  // the checkpoint its spec's "checkpoint" names, with its "episodes" and
                // "record_episodes"
  kChildren,    // nothing: it is never run; the queue summarises its children (job_service.h)
};

// The name /api/v1/info gives `inputs`: "none", "prior", "checkpoint", "children".
constexpr std::string_view InputsName(KindInputs inputs) {
  switch (inputs) {
    case KindInputs::kPrior:
      return "prior";
    case KindInputs::kCheckpoint:
      return "checkpoint";
    case KindInputs::kChildren:
      return "children";
    case KindInputs::kNone:
      break;
  }
  return "none";
}

// One row per job kind: everything the server decides by a job's kind. A new kind is a row here
// and its schema (schema/job.<name>.schema.json); `needlerl-contract` then writes the kind enums
// of schema/job.common.schema.json and server/api/openapi.json from this table.
struct JobKind {
  std::string_view name;
  std::string_view stage;  // the learner stage it runs ("" for kChildren)
  KindInputs inputs;
  // Whether its progress and cost are the env steps it trains (steps_total; an evaluation's and
  // an ablation's are not).
  bool counts_steps;
  std::string_view result;  // the OpenAPI component its result conforms to
  std::string_view doc;     // one sentence: what a job of this kind does

  // Whether a worker runs it (every kind but one whose children are its work).
  constexpr bool runs() const { return inputs != KindInputs::kChildren; }
  // Its JSON Schema's file name: job.<name>.schema.json.
  std::string schema() const { return "job." + std::string(name) + ".schema.json"; }
};

inline constexpr auto kJobKinds = std::to_array<JobKind>({
    {job_kind::kPrior, "prior", KindInputs::kNone, true, "PriorResult",
     "A stage-1 prior: TD3+HER on NeedleReach."},
    {job_kind::kTarget, "target", KindInputs::kPrior, true, "TargetResult",
     "A stage-2 target: NeedlePickAndPlace, learning from a prior's checkpoint as its variant "
     "says."},
    {job_kind::kAblation, "", KindInputs::kChildren, false, "AblationResult",
     "An ablation: variants × seeds of targets (and optionally their prior) as its children, "
     "summarised into a study table once they have finished."},
    {job_kind::kEval, "eval", KindInputs::kCheckpoint, false, "EvalResult",
     "An evaluation: a checkpoint's policy on the test seeds, a few episodes recorded."},
});

// The row named `name`, or nullptr.
constexpr const JobKind* FindJobKind(std::string_view name) {
  for (const JobKind& kind : kJobKinds) {
    if (kind.name == name) return &kind;
  }
  return nullptr;
}

// Whether a job of `kind` is its children's summary rather than a run (false for an unknown kind).
constexpr bool IsStudyKind(std::string_view kind) {
  const JobKind* row = FindJobKind(kind);
  return row && !row->runs();
}

// What a job of `kind` is handed when it runs (kNone for an unknown kind).
constexpr KindInputs InputsOf(std::string_view kind) {
  const JobKind* row = FindJobKind(kind);
  return row ? row->inputs : KindInputs::kNone;
}

// The kinds' names, in table order.
inline constexpr std::array<std::string_view, kJobKinds.size()> kJobKindNames = [] {
  std::array<std::string_view, kJobKinds.size()> out{};
  for (size_t i = 0; i < kJobKinds.size(); ++i) out[i] = kJobKinds[i].name;
  return out;
}();

// The names of the kinds for which `pred` holds, as a JSON array's text (an SQL statement binds
// it and reads it with json_each, so that no kind is spelled in SQL).
inline std::string JobKindsJson(bool (*pred)(const JobKind&)) {
  std::string out = "[";
  for (const JobKind& kind : kJobKinds) {
    if (!pred(kind)) continue;
    if (out.size() > 1) out += ",";
    out += "\"" + std::string(kind.name) + "\"";
  }
  return out + "]";
}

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
