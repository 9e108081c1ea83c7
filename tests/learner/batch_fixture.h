// Shared by the TD3 and stage-2 unit tests: a small task shape and a random batch of it.
#ifndef NEEDLERL_TESTS_LEARNER_BATCH_FIXTURE_H_
#define NEEDLERL_TESTS_LEARNER_BATCH_FIXTURE_H_

#include "learner/replay.h"
#include "learner/rng.h"
#include "learner/task.h"

namespace needlerl::learner::test_support {

// 6 observation values, 3-value goals, 2 actions bounded by 0.5, 10-step episodes.
inline TaskSpec Spec() {
  TaskSpec s;
  s.obs_dim = 6;
  s.goal_dim = 3;
  s.action_dim = 2;
  s.action_bound = 0.5;
  s.max_steps = 10;
  return s;
}

// n samples with uniform observations, goals and actions; every third one terminal (reward 0).
inline Batch RandomBatch(int n, Rng& rng) {
  Batch b;
  b.Resize(Spec(), n);
  for (auto* m : {&b.obs, &b.obs_next, &b.goal, &b.other_goal}) {
    for (float& v : m->reshaped()) v = static_cast<float>(rng.Uniform(-1, 1));
  }
  for (float& v : b.action.reshaped()) v = static_cast<float>(rng.Uniform(-0.5, 0.5));
  for (int j = 0; j < n; ++j) {
    b.terminated(0, j) = j % 3 == 0;
    b.reward(0, j) = b.terminated(0, j) - 1;
  }
  return b;
}

}  // namespace needlerl::learner::test_support

#endif  // NEEDLERL_TESTS_LEARNER_BATCH_FIXTURE_H_
