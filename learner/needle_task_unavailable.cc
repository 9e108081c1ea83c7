// Built instead of needle_task.cc while the tree has no sim::Env implementation yet.
#include "learner/needle_task.h"

namespace needlerl::learner {

std::variant<std::unique_ptr<GoalTask>, std::string> MakeNeedleTask(const NeedleTaskOptions&) {
  return std::string("the needle tasks need sim::Env, which this build does not include yet");
}

}  // namespace needlerl::learner
