// Stage-2 ("target") jobs through RunJob: every variant runs, its metrics are there, a target run
// is deterministic and resumes exactly, and a bad prior is a clear invalid_spec error; the needle
// task's goals and grasp modes.
#include <array>
#include <fstream>
#include <iterator>
#include <set>

#include <gtest/gtest.h>

#include "learner/config.h"
#include "learner/job.h"
#include "learner/metric_names.h"
#include "learner/needle_task.h"
#include "learner/replay.h"
#include "learner/trainer.h"
#include "learner/variants.h"
#include "tests/learner/job_fixture.h"

namespace needlerl::learner {
namespace {

// A tiny NeedleReach prior, trained once per test process (what it learned does not matter here).
const std::string& ReachPrior() {
  static const std::string bytes = [] {
    Collected c;
    const RunResult r = RunJob({.spec = {{"stage", "prior"},
                                         {"preset", "smoke"},
                                         {"seed", 1},
                                         {"config",
                                          {{"total_steps", 600},
                                           {"preload_steps", 200},
                                           {"hidden_units", 16},
                                           {"batch_size", 32},
                                           {"max_steps", 20},
                                           {"eval_every", 600},
                                           {"eval_episodes", 2}}}},
                                .episode_log = TempLog("reach_prior")},
                               c.Hooks());
    EXPECT_EQ(r.outcome, RunOutcome::kSucceeded) << r.error.ToString();
    return c.last_checkpoint;
  }();
  return bytes;
}

nlohmann::json TargetSpec(const std::string& variant, nlohmann::json extra = {}) {
  nlohmann::json config = {{"total_steps", 1200}, {"preload_steps", 400},   {"max_steps", 20},
                           {"hidden_units", 16},  {"batch_size", 32},       {"eval_every", 400},
                           {"eval_episodes", 3},  {"checkpoint_every", 500}};
  if (extra.is_object()) config.update(extra);
  return {{"stage", "target"},
          {"preset", "smoke"},
          {"seed", 5},
          {"variant", variant},
          {"config", config}};
}

RunResult RunTarget(const nlohmann::json& spec, const std::string& log, Collected& c,
                    std::optional<std::string> resume = std::nullopt) {
  return RunJob({.spec = spec,
                 .episode_log = TempLog(log),
                 .resume_checkpoint = std::move(resume),
                 .prior_checkpoint = ReachPrior()},
                c.Hooks());
}

std::set<std::string> Names(const Collected& c) {
  std::set<std::string> names;
  for (const auto& [step, name, value] : c.metrics) names.insert(name);
  return names;
}

TEST(TargetJob, EveryVariantRunsWithItsMetrics) {
  for (const Variant& row : Variants()) {
    const std::string variant(row.name);
    Collected c;
    const RunResult r = RunTarget(TargetSpec(variant), std::string("variant_") + variant, c);
    ASSERT_EQ(r.outcome, RunOutcome::kSucceeded) << variant << ": " << r.error.ToString();
    EXPECT_GE(r.result["steps"].get<int64_t>(), 1200) << variant;
    EXPECT_TRUE(r.result.contains("final_lift_rate")) << variant;
    const std::set<std::string> names = Names(c);
    // What each of the paper's variants changes is checked against learner.md's table in
    // transfer_test (Variants.*); here every row's switches show in its metrics.
    const bool guided = row.guidance;
    const bool bc = row.bc;
    for (const char* always :
         {"eval/success_rate", "eval/lift_rate", "preload/lift_rate", "train/lift_rate",
          "train/mean_q", "train/prior_q", "train/actor_loss"}) {
      EXPECT_TRUE(names.count(always)) << variant << " lacks " << always;
    }
    EXPECT_EQ(names.count("train/epsilon"), guided ? 1u : 0u) << variant;
    EXPECT_EQ(names.count("train/bc_loss"), bc ? 1u : 0u) << variant;
    // Every metric emitted is in the one table of metrics (/info lists it).
    for (const std::string& name : names) {
      bool listed = false;
      for (const MetricInfo& m : Metrics()) listed |= m.name == name;
      EXPECT_TRUE(listed) << variant << " emits " << name << ", not in learner/metric_names.h";
    }
    // ε decays from 1 to 0 over the 800 steps after the preload.
    if (guided) {
      double first = -1, last = -1;
      for (const auto& [step, name, value] : c.metrics) {
        if (name != "train/epsilon") continue;
        if (first < 0) first = value;
        last = value;
      }
      EXPECT_GT(first, 0.4) << variant;
      EXPECT_EQ(last, 0.0) << variant;
    }
  }
}

TEST(TargetJob, SameSpecAndSeedGiveIdenticalMetrics) {
  Collected a, b, c;
  ASSERT_EQ(RunTarget(TargetSpec("ours"), "det_a", a).outcome, RunOutcome::kSucceeded);
  ASSERT_EQ(RunTarget(TargetSpec("ours"), "det_b", b).outcome, RunOutcome::kSucceeded);
  ASSERT_GT(a.metrics.size(), 20u);
  EXPECT_EQ(a.metrics, b.metrics);
  nlohmann::json other = TargetSpec("ours");
  other["seed"] = 6;
  RunTarget(other, "det_c", c);
  EXPECT_NE(a.metrics, c.metrics);
}

// Stopped after the preload, resumed from the checkpoint plus the log: the same curve, for the
// prior-preloaded guided variant and for a planner-preloaded, Q-filtered BC one (its demo buffer
// is rebuilt from the log).
TEST(TargetJob, ResumedRunEqualsTheUninterruptedOne) {
  for (const nlohmann::json& spec :
       {TargetSpec("ours"), TargetSpec("her_demo_bc", {{"q_filter", true}})}) {
    Collected full;
    const RunResult rf = RunTarget(spec, "full", full);
    ASSERT_EQ(rf.outcome, RunOutcome::kSucceeded) << rf.error.ToString();

    const auto log = TempLog("resume");
    Collected first;
    RunHooks hooks = first.Hooks();
    int64_t done = 0;
    hooks.on_progress = [&](int64_t steps, int64_t) { done = steps; };
    hooks.should_stop = [&] { return done >= 700; };
    const RunResult stopped =
        RunJob({.spec = spec, .episode_log = log, .prior_checkpoint = ReachPrior()}, hooks);
    ASSERT_EQ(stopped.outcome, RunOutcome::kStopped);
    Collected second;
    const RunResult resumed = RunJob({.spec = spec,
                                      .episode_log = log,
                                      .resume_checkpoint = first.last_checkpoint,
                                      .prior_checkpoint = ReachPrior()},
                                     second.Hooks());
    ASSERT_EQ(resumed.outcome, RunOutcome::kSucceeded) << resumed.error.ToString();
    auto joined = first.metrics;
    joined.insert(joined.end(), second.metrics.begin(), second.metrics.end());
    EXPECT_EQ(joined, full.metrics) << spec["variant"];
    EXPECT_EQ(resumed.result["preload_lift_rate"], rf.result["preload_lift_rate"]);
    EXPECT_EQ(resumed.result["updates"], rf.result["updates"]);
  }
}

// train/lift_rate is the lifted share of the agent's own episodes that ended within eval_every
// steps of the evaluation, preloaded ones excluded: recomputed here from the episode log. The
// planner's preload lifts the needle, so counting preloaded episodes would show.
TEST(TargetJob, TrainLiftRateCountsTheAgentsRecentEpisodesOnly) {
  const nlohmann::json spec =
      TargetSpec("her_demo", {{"max_steps", 60}, {"preload_steps", 600}, {"total_steps", 2400}});
  const auto log = TempLog("train_lift");
  Collected c;
  const RunResult r =
      RunJob({.spec = spec, .episode_log = log, .prior_checkpoint = ReachPrior()}, c.Hooks());
  ASSERT_EQ(r.outcome, RunOutcome::kSucceeded) << r.error.ToString();

  std::ifstream in(log, std::ios::binary);
  const std::string data((std::istreambuf_iterator<char>(in)), {});
  const TaskSpec task = MakeNeedleTask({.pick_and_place = true}).value()->spec();
  std::vector<std::pair<int64_t, bool>> agent_episodes;  // (end step, lifted)
  int64_t steps = 0, preload_lifted = 0;
  size_t offset = 0;
  while (std::optional<Episode> e = ParseEpisodeRecord(data, offset)) {
    const bool preloaded = steps < 600;
    steps += e->length;
    if (preloaded) {
      preload_lifted += Trainer::NeedleLifted(task, *e);
    } else {
      agent_episodes.emplace_back(steps, Trainer::NeedleLifted(task, *e));
    }
  }
  ASSERT_GT(preload_lifted, 0) << "the test needs lifted preload episodes";
  int checked = 0;
  for (const auto& [step, name, value] : c.metrics) {
    if (name != "train/lift_rate") continue;
    int n = 0, lifted = 0;
    for (const auto& [end, l] : agent_episodes) {
      if (end > step - 400 && end <= step) {
        ++n;
        lifted += l;
      }
    }
    ASSERT_GT(n, 0) << step;
    EXPECT_DOUBLE_EQ(value, static_cast<double>(lifted) / n) << step;
    ++checked;
  }
  EXPECT_GE(checked, 3);
}

TEST(TargetJob, EvaluatingATargetCheckpointReportsTheLiftRate) {
  Collected c;
  ASSERT_EQ(RunTarget(TargetSpec("her"), "eval_src", c).outcome, RunOutcome::kSucceeded);
  Collected e;
  const RunResult r = RunJob({.spec = {{"stage", "eval"}},
                              .episode_log = TempLog("eval"),
                              .eval_checkpoint = c.last_checkpoint,
                              .eval_episodes = 3},
                             e.Hooks());
  ASSERT_EQ(r.outcome, RunOutcome::kSucceeded) << r.error.ToString();
  EXPECT_TRUE(r.result.contains("lift_rate"));
  double final_success = -1;
  for (const auto& [step, name, value] : c.metrics) {
    if (name == "eval/success_rate") final_success = value;
  }
  EXPECT_EQ(r.result["success_rate"].get<double>(), final_success);
}

TEST(TargetJob, BadPriorsAreInvalidSpecErrors) {
  const auto fails = [](std::optional<std::string> prior, const std::string& expected) {
    const RunResult r = RunJob(
        {.spec = TargetSpec("her"), .episode_log = TempLog("bad"), .prior_checkpoint = prior}, {});
    EXPECT_EQ(r.outcome, RunOutcome::kFailed);
    EXPECT_EQ(r.error.code_name(), "invalid_spec");
    EXPECT_NE(r.error.ToString().find(expected), std::string::npos) << r.error.ToString();
  };
  fails(std::nullopt, "needs a prior checkpoint");
  fails("not a checkpoint", "magic");
  // A prior of the 2-D toy task is a stage-1 checkpoint, but not a NeedleReach prior.
  Collected toy;
  RunJob({.spec = {{"stage", "prior"},
                   {"preset", "smoke"},
                   {"task", "PointReach2D"},
                   {"config", {{"total_steps", 300}, {"preload_steps", 100}, {"eval_every", 300}}}},
          .episode_log = TempLog("toy")},
         toy.Hooks());
  fails(toy.last_checkpoint, "not a NeedleReach prior");
  // A target's checkpoint is not a prior's.
  Collected target;
  RunTarget(TargetSpec("her", {{"total_steps", 500}}), "target_as_prior", target);
  fails(target.last_checkpoint, "not the checkpoint of a stage \"prior\" job");
  // Shapes: the toy task's (2-D) against the needle tasks' (17-D observations).
  TaskSpec toy_shape{.obs_dim = 2, .goal_dim = 2, .action_dim = 2};
  TaskSpec needle{.obs_dim = 17, .goal_dim = 3, .action_dim = 5, .action_bound = 0.5};
  EXPECT_TRUE(CheckPriorShape(needle, needle).ok());
  const std::string e = CheckPriorShape(toy_shape, needle).message();
  EXPECT_NE(e.find("do not match"), std::string::npos) << e;
  EXPECT_NE(e.find("obs 2, goal 2"), std::string::npos) << e;
}

TEST(NeedleTask, GoalsAreTheDocumentedObservationSlices) {
  auto task = MakeNeedleTask({.success_threshold_m = Preset("smoke")->success_threshold_m}).value();
  const TaskSpec& spec = task->spec();
  const TaskObservation o = task->Reset(3);
  for (int k = 0; k < 3; ++k) {
    // g1 (the needle point now) is the observation's needle_point slice.
    EXPECT_FLOAT_EQ(o.obs[spec.desired_offset[0] + k], o.desired[0][k]);
  }
  std::array<float, 5> a{0.5f, 0, -0.5f, 0, 0};
  const TaskStep s = task->Step(a);
  const std::span<const float> tip(s.observation.obs.data() + spec.achieved_offset[0], 3);
  EXPECT_EQ(task->IsSuccess(0, tip, std::span<const float>(s.observation.desired[0]).first(3)),
            s.success);
}

TEST(NeedleTask, GraspModeIsChecked) {
  const Status glue = MakeNeedleTask({.pick_and_place = true, .grasp = "glue"}).status();
  EXPECT_EQ(glue.code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(glue.field(), "grasp");
  EXPECT_NE(glue.message().find("got \"glue\""), std::string::npos) << glue.message();
  for (const char* mode : {"assisted", "assisted_centred", "friction"}) {
    EXPECT_TRUE(MakeNeedleTask({.pick_and_place = true, .grasp = mode}).ok()) << mode;
  }
}

}  // namespace
}  // namespace needlerl::learner
