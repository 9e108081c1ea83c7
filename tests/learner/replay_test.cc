#include "learner/replay.h"

#include <cmath>

#include <gtest/gtest.h>

#include "learner/toy_task.h"

namespace needlerl::learner {
namespace {

// Episodes whose observations encode (episode, step): obs = (1000·e + t, 0.5) so that any goal
// read from them names where it came from. Desired goals are (−1, −1) (never an achieved goal).
Episode CodedEpisode(int e, int length) {
  Episode ep;
  ep.length = length;
  for (int t = 0; t <= length; ++t) {
    ep.obs.push_back(1000.0f * e + t);
    ep.obs.push_back(0.5f);
  }
  ep.actions.assign(2 * length, 0.0f);
  ep.desired[0] = {-1, -1};
  ep.desired[1] = {-2, -2};
  return ep;
}

TEST(HerBuffer, RelabelledGoalsComeFromTheSameEpisodesFuture) {
  PointReachTask task;
  HerBuffer buffer(task.spec(), 100000);
  for (int e = 0; e < 20; ++e) buffer.Store(CodedEpisode(e, 5 + e % 7));
  Rng rng(3);
  Batch batch;
  int relabelled = 0, total = 0;
  for (int round = 0; round < 50; ++round) {
    buffer.Sample(task, 0, 256, 0.8, rng, batch);
    for (int j = 0; j < 256; ++j) {
      const int code = static_cast<int>(batch.obs(0, j));
      const int episode = code / 1000, t = code % 1000;
      EXPECT_EQ(batch.obs_next(0, j), batch.obs(0, j) + 1);
      EXPECT_EQ(batch.other_goal(0, j), -2.0f);  // the other channel is never relabelled
      if (batch.goal(0, j) == -1.0f) continue;   // kept the desired goal
      ++relabelled;
      const int goal_code = static_cast<int>(batch.goal(0, j));
      ASSERT_EQ(goal_code / 1000, episode) << "goal from another episode";
      ASSERT_GT(goal_code % 1000, t) << "goal not from the future";
      ASSERT_LE(goal_code % 1000, 5 + episode % 7) << "goal past the episode end";
    }
    total += 256;
  }
  EXPECT_NEAR(static_cast<double>(relabelled) / total, 0.8, 0.02);
}

// A task whose successes do not end episodes (the reference's protocol): the same rewards, and no
// transition is terminal.
class NonTerminalPointReach : public PointReachTask {
 public:
  NonTerminalPointReach() { spec_.success_terminates = false; }
  const TaskSpec& spec() const override { return spec_; }

 private:
  TaskSpec spec_ = PointReachTask().spec();
};

void ExpectRewardAndTermination(const PointReachTask& task) {
  PointReachTask acting;
  HerBuffer buffer(task.spec(), 100000);
  Rng rng(5);
  for (int e = 0; e < 30; ++e) {
    Episode ep;
    TaskObservation o = acting.Reset(rng.Next());
    ep.desired = o.desired;
    ep.obs = {o.obs[0], o.obs[1]};
    for (int t = 0; t < PointReachTask::kMaxSteps; ++t) {
      const std::array<float, 2> a{static_cast<float>(rng.Uniform(-1, 1)),
                                   static_cast<float>(rng.Uniform(-1, 1))};
      const TaskStep s = acting.Step(a);
      ep.actions.insert(ep.actions.end(), a.begin(), a.end());
      ep.obs.insert(ep.obs.end(), s.observation.obs.begin(), s.observation.obs.begin() + 2);
      ++ep.length;
      if (s.terminated) break;
    }
    buffer.Store(std::move(ep));
  }
  Batch batch;
  buffer.Sample(task, 0, 2048, 0.8, rng, batch);
  int successes = 0;
  for (int j = 0; j < 2048; ++j) {
    const double dx = batch.obs_next(0, j) - batch.goal(0, j);
    const double dy = batch.obs_next(1, j) - batch.goal(1, j);
    const bool success = std::sqrt(dx * dx + dy * dy) < PointReachTask::kThreshold;
    successes += success;
    ASSERT_EQ(batch.reward(0, j), success ? 0.0f : -1.0f);
    ASSERT_EQ(batch.terminated(0, j), success && task.spec().success_terminates ? 1.0f : 0.0f);
  }
  EXPECT_GT(successes, 0);  // relabelling produces some successes to learn from
}

TEST(HerBuffer, RewardAndTerminationMatchTheTask) {
  ExpectRewardAndTermination(PointReachTask());
  ExpectRewardAndTermination(NonTerminalPointReach());
}

TEST(HerBuffer, DropsOldestEpisodesWholeAndStaysCompact) {
  PointReachTask task;
  HerBuffer buffer(task.spec(), 1000);
  for (int e = 0; e < 100; ++e) buffer.Store(CodedEpisode(e, 30));
  EXPECT_LE(buffer.num_steps(), 1000);
  EXPECT_EQ(buffer.num_steps(), 33 * 30);
  EXPECT_EQ(static_cast<int>(buffer.episode(0).obs[0]) / 1000, 100 - 33);
  EXPECT_EQ(buffer.total_stored(), 100);
  // (2 obs + 2 action floats) per step, + one obs and 2 goals per episode.
  EXPECT_NEAR(buffer.BytesPerStep(), 4.0 * (4 + (2.0 + 4) / 30), 1e-9);
}

TEST(EpisodeRecord, RoundTripsAndRejectsPartialRecords) {
  std::string log;
  AppendEpisodeRecord(CodedEpisode(1, 4), log);
  AppendEpisodeRecord(CodedEpisode(2, 6), log);
  size_t offset = 0;
  auto first = ParseEpisodeRecord(log, offset);
  ASSERT_TRUE(first.has_value());
  EXPECT_EQ(first->length, 4);
  EXPECT_EQ(first->obs, CodedEpisode(1, 4).obs);
  const size_t second_start = offset;
  std::string truncated = log.substr(0, log.size() - 3);
  EXPECT_FALSE(ParseEpisodeRecord(truncated, offset).has_value());
  EXPECT_EQ(offset, second_start);
  std::string corrupt = log;
  corrupt[second_start + 20] ^= 0x40;
  EXPECT_FALSE(ParseEpisodeRecord(corrupt, offset).has_value());
  auto second = ParseEpisodeRecord(log, offset);
  ASSERT_TRUE(second.has_value());
  EXPECT_EQ(second->actions.size(), 12u);
  EXPECT_EQ(offset, log.size());
}

}  // namespace
}  // namespace needlerl::learner
