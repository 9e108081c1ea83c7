// Loading a converged stage-1 prior for stage 2: its actor, critics and normalizer, frozen.
//
// Thread safety: the returned agent is not thread-safe; its owner uses it from one thread.
#ifndef NEEDLERL_LEARNER_PRIOR_H_
#define NEEDLERL_LEARNER_PRIOR_H_

#include <memory>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "base/status.h"
#include "learner/td3.h"

namespace needlerl::learner {

struct Prior {
  std::unique_ptr<Td3> agent;  // actor, critics, targets, normalizer as checkpointed
  nlohmann::json spec;         // the prior job's normalized spec
  int64_t steps = 0;           // environment steps the prior was trained for
};

// Reads a stage-1 ("prior") checkpoint; else an invalid_spec error whose message names what is
// wrong with it.
Result<Prior> LoadPrior(std::string_view checkpoint);

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_PRIOR_H_
