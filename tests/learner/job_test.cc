// The server-facing API on the toy task: spec validation, determinism, checkpoints, exact resume.
#include "learner/job.h"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <tuple>
#include <vector>

#include <unistd.h>

#include <gtest/gtest.h>

#include "learner/checkpoint.h"
#include "learner/kernels.h"
#include "learner/prior.h"
#include "learner/toy_task.h"
#include "learner/trainer.h"
#include "tests/learner/job_fixture.h"

namespace needlerl::learner {
namespace {

nlohmann::json ToySpec() {
  return {{"stage", "prior"},
          {"preset", "smoke"},
          {"seed", 7},
          {"task", "PointReach2D"},
          {"config",
           {{"total_steps", 4000},
            {"preload_steps", 500},
            {"eval_every", 1000},
            {"eval_episodes", 10},
            {"checkpoint_every", 1500},
            {"hidden_units", 32},
            {"batch_size", 64},
            {"updates_per_step", 0.5}}}};
}

TEST(NormalizeSpec, FillsEveryDefault) {
  auto out = NormalizeSpec({{"stage", "prior"}});
  ASSERT_TRUE(out.ok());
  const nlohmann::json& spec = *out;
  EXPECT_EQ(spec["preset"], "fast");
  EXPECT_EQ(spec["seed"], 0);
  EXPECT_EQ(spec["task"], "NeedleReach");
  EXPECT_EQ(spec["config"]["batch_size"], 256);
  EXPECT_EQ(spec["config"]["her_k"], 4);
  EXPECT_EQ(spec["config"]["success_threshold_m"], 0.0008);
  EXPECT_EQ(spec["config"]["grasp"], "assisted_rechecked");
  // Normalizing is idempotent.
  auto again = NormalizeSpec(spec);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(*again, spec);
  auto target = NormalizeSpec({{"stage", "target"}});
  EXPECT_EQ((*target)["variant"], "ours");
}

TEST(NormalizeSpec, TargetVariantsArePresetsAndFieldsOverride) {
  auto spec = [](const nlohmann::json& s) { return NormalizeSpec(s).value(); };
  const nlohmann::json ours = spec({{"stage", "target"}, {"preset", "smoke"}});
  EXPECT_EQ(ours["task"], "NeedlePickAndPlace");
  EXPECT_EQ(ours["config"]["preload_source"], "prior");
  EXPECT_EQ(ours["config"]["prior_guidance"], true);
  EXPECT_EQ(ours["config"]["bc"], false);
  EXPECT_EQ(ours["config"]["q_filter"], false);
  EXPECT_EQ(ours["config"]["epsilon_decay_steps"], 0);  // the whole stage
  EXPECT_EQ(ours["config"]["success_threshold_m"], 0.005);
  EXPECT_EQ(spec(ours), ours);  // idempotent
  const nlohmann::json demo = spec({{"stage", "target"}, {"variant", "her_demo_bc"}});
  EXPECT_EQ(demo["config"]["preload_source"], "planner");
  EXPECT_EQ(demo["config"]["bc"], true);
  // Any field is overridable.
  const nlohmann::json mixed = spec(
      {{"stage", "target"}, {"variant", "her"}, {"config", {{"bc", true}, {"q_filter", true}}}});
  EXPECT_EQ(mixed["config"]["preload_source"], "random");
  EXPECT_EQ(mixed["config"]["bc"], true);
  EXPECT_EQ(mixed["config"]["q_filter"], true);
  // Priors have the stage-2 fields too, at values that need no prior.
  const nlohmann::json prior = spec({{"stage", "prior"}});
  EXPECT_EQ(prior["config"]["preload_source"], "random");
  EXPECT_EQ(prior["config"]["prior_guidance"], false);
}

TEST(NormalizeSpec, ErrorsNameTheFieldAndTheRange) {
  auto error = [](const nlohmann::json& spec) {
    auto out = NormalizeSpec(spec);
    EXPECT_FALSE(out.ok()) << spec.dump();
    return out.status();
  };
  Status e = error({{"stage", "prior"}, {"config", {{"batch_size", -5}}}});
  EXPECT_EQ(e.field(), "config.batch_size");
  EXPECT_EQ(e.message(), "must be an integer in [1, 65536], got -5");
  e = error({{"stage", "prior"}, {"config", {{"gamma", 1.5}}}});
  EXPECT_EQ(e.field(), "config.gamma");
  EXPECT_NE(e.message().find("[0, 0.9999]"), std::string::npos);
  EXPECT_EQ(error({{"stage", "prior"}, {"config", {{"nope", 1}}}}).field(), "config.nope");
  EXPECT_EQ(error({{"stage", "prior"}, {"colour", 1}}).field(), "colour");
  EXPECT_EQ(error({{"stage", "later"}}).field(), "stage");
  EXPECT_EQ(error({{"stage", "prior"}, {"preset", 3}}).field(), "preset");
  EXPECT_EQ(error({{"stage", "prior"}, {"seed", -1}}).field(), "seed");
  EXPECT_EQ(error({{"stage", "prior"}, {"variant", "ours"}}).field(), "variant");
  EXPECT_EQ(error({{"stage", "target"}, {"variant", "mine"}}).field(), "variant");
  EXPECT_EQ(error({{"stage", "prior"}, {"config", {{"hidden_layers", 2.5}}}}).field(),
            "config.hidden_layers");
  e = error({{"stage", "target"}, {"config", {{"preload_source", "expert"}}}});
  EXPECT_EQ(e.field(), "config.preload_source");
  EXPECT_EQ(e.message(), "must be one of \"random\", \"prior\", \"planner\", got \"expert\"");
  e = error({{"stage", "target"}, {"config", {{"grasp", "glue"}}}});
  EXPECT_EQ(e.field(), "config.grasp");
  EXPECT_EQ(e.message(),
            "must be one of \"assisted\", \"friction\", \"assisted_centred\", "
            "\"assisted_rechecked\", got \"glue\"");
  e = error({{"stage", "target"}, {"config", {{"bc", 1}}}});
  EXPECT_EQ(e.message(), "must be a boolean, got 1");
  EXPECT_EQ(error({{"stage", "prior"}, {"config", {{"preload_source", "prior"}}}}).field(),
            "config.preload_source");
  EXPECT_EQ(error({{"stage", "prior"}, {"config", {{"prior_guidance", true}}}}).field(),
            "config.prior_guidance");
  EXPECT_EQ(error({{"stage", "prior"},
                   {"task", "PointReach2D"},
                   {"config", {{"preload_source", "planner"}}}})
                .field(),
            "config.preload_source");
}

TEST(RunJob, SameSpecAndSeedGiveIdenticalMetrics) {
  Collected a, b;
  const RunResult ra = RunJob({.spec = ToySpec(), .episode_log = TempLog("det_a")}, a.Hooks());
  const RunResult rb = RunJob({.spec = ToySpec(), .episode_log = TempLog("det_b")}, b.Hooks());
  ASSERT_EQ(ra.outcome, RunOutcome::kSucceeded) << ra.error.ToString();
  ASSERT_EQ(rb.outcome, RunOutcome::kSucceeded) << rb.error.ToString();
  ASSERT_GT(a.metrics.size(), 20u);
  EXPECT_EQ(a.metrics, b.metrics);
  // A different seed gives a different run.
  nlohmann::json other = ToySpec();
  other["seed"] = 8;
  Collected c;
  RunJob({.spec = other, .episode_log = TempLog("det_c")}, c.Hooks());
  EXPECT_NE(a.metrics, c.metrics);
  // Checkpoints: "latest" every checkpoint_every steps at episode boundaries, then "final".
  ASSERT_GE(a.checkpoints.size(), 3u);
  EXPECT_GE(a.checkpoints[0].first, 1500);
  EXPECT_EQ(a.checkpoints[0].second, "latest");
  EXPECT_EQ(a.checkpoints.back().second, "final");
  EXPECT_GE(ra.result["steps"].get<int64_t>(), 4000);
}

// The metrics of a run stopped in `first` and resumed in `second`, in order.
auto Joined(const Collected& first, const Collected& second) {
  auto joined = first.metrics;
  joined.insert(joined.end(), second.metrics.begin(), second.metrics.end());
  return joined;
}

// The toy run stopped at step >= 2300 (between checkpoints and evaluations, after the preload),
// its episodes in `log` and what it reported in `first`.
RunResult RunToyToStep2300(const std::filesystem::path& log, Collected& first) {
  RunHooks hooks = first.Hooks();
  int64_t done = 0;
  hooks.on_progress = [&done](int64_t steps, int64_t) { done = steps; };
  hooks.should_stop = [&done] { return done >= 2300; };
  return RunJob({.spec = ToySpec(), .episode_log = log}, hooks);
}

TEST(RunJob, ResumedRunEqualsTheUninterruptedOne) {
  Collected full;
  const RunResult rf = RunJob({.spec = ToySpec(), .episode_log = TempLog("full")}, full.Hooks());
  ASSERT_EQ(rf.outcome, RunOutcome::kSucceeded) << rf.error.ToString();

  const auto log = TempLog("resume");
  Collected first;
  const RunResult stopped = RunToyToStep2300(log, first);
  ASSERT_EQ(stopped.outcome, RunOutcome::kStopped);
  ASSERT_EQ(first.checkpoints.back().second, "latest");
  const std::string checkpoint = first.last_checkpoint;
  // A partial record after the checkpoint (a crash mid-write) is cut off on resume.
  {
    std::ofstream out(log, std::ios::binary | std::ios::app);
    out << "NEPL partial";
  }
  Collected second;
  const RunResult resumed = RunJob(
      {.spec = ToySpec(), .episode_log = log, .resume_checkpoint = checkpoint}, second.Hooks());
  ASSERT_EQ(resumed.outcome, RunOutcome::kSucceeded) << resumed.error.ToString();
  EXPECT_EQ(Joined(first, second), full.metrics);
  EXPECT_EQ(resumed.result["peak_success"], rf.result["peak_success"]);
  EXPECT_EQ(resumed.result["updates"], rf.result["updates"]);
}

// A run records its precision and kernel path. Stopped on the AVX2 path (a child process with
// NEEDLERL_ISA=avx2) and resumed here on this CPU's best, it records both paths, and its curve
// is the uninterrupted run's: fp32 and bf16 give the same bits on every path but AMX.
// The child of AResumeOnAnotherPath…: runs `spec` to step 2300 and leaves its checkpoint and
// metrics in `dir`.
void RunToStep2300Into(const nlohmann::json& spec, const std::string& dir) {
  Collected first;
  RunHooks hooks = first.Hooks();
  int64_t done = 0;
  hooks.on_progress = [&](int64_t steps, int64_t) { done = steps; };
  hooks.should_stop = [&] { return done >= 2300; };
  RunJob({.spec = spec, .episode_log = dir + "/episodes.log"}, hooks);
  std::ofstream(dir + "/checkpoint", std::ios::binary) << first.last_checkpoint;
  std::ofstream metrics(dir + "/metrics");
  for (const auto& [step, name, value] : first.metrics) {
    metrics << step << " " << name << " " << nlohmann::json(value).dump() << "\n";
  }
}

// The metrics RunToStep2300Into wrote into `dir`.
std::vector<std::tuple<int64_t, std::string, double>> ReadMetrics(
    const std::filesystem::path& dir) {
  std::vector<std::tuple<int64_t, std::string, double>> read;
  std::ifstream metrics(dir / "metrics");
  int64_t step = 0;
  std::string name, value;
  while (metrics >> step >> name >> value) {
    read.emplace_back(step, name, nlohmann::json::parse(value).get<double>());
  }
  return read;
}

TEST(RunJob, AResumeOnAnotherPathIsRecordedAndChangesNoBit) {
  const char* stop_into = std::getenv("NEEDLERL_TEST_STOP_INTO");
  nlohmann::json spec = ToySpec();
  spec["config"]["precision"] = std::getenv("NEEDLERL_TEST_PRECISION") != nullptr
                                    ? std::getenv("NEEDLERL_TEST_PRECISION")
                                    : "bf16";
  if (stop_into != nullptr) {  // the child
    RunToStep2300Into(spec, stop_into);
    return;
  }
  if (kernels::Isa() == "avx2" || kernels::Isa() == "generic" || kernels::AmxActive()) {
    GTEST_SKIP() << "this CPU's path (" << kernels::Isa()
                 << ") is not a second path of our kernels";
  }
  for (const char* precision : {"fp32", "bf16"}) {
    SCOPED_TRACE(precision);
    spec["config"]["precision"] = precision;
    const std::filesystem::path dir =
        TempLog(std::string("other_path_") + precision).parent_path() /
        (std::string("other_path_") + precision);
    std::filesystem::create_directories(dir);
    const std::string command =
        "NEEDLERL_ISA=avx2 NEEDLERL_TEST_PRECISION=" + std::string(precision) +
        " NEEDLERL_TEST_STOP_INTO=" + dir.string() + " /proc/" + std::to_string(::getpid()) +
        "/exe --gtest_filter=RunJob.AResumeOnAnotherPath* >/dev/null";
    ASSERT_EQ(std::system(command.c_str()), 0) << command;
    std::ifstream in(dir / "checkpoint", std::ios::binary);
    const std::string checkpoint((std::istreambuf_iterator<char>(in)), {});
    ASSERT_FALSE(checkpoint.empty());

    Collected full, second;
    const RunResult uninterrupted = RunJob(
        {.spec = spec, .episode_log = TempLog(std::string("full_") + precision)}, full.Hooks());
    const RunResult resumed =
        RunJob({.spec = spec, .episode_log = dir / "episodes.log", .resume_checkpoint = checkpoint},
               second.Hooks());
    ASSERT_EQ(resumed.outcome, RunOutcome::kSucceeded) << resumed.error.ToString();
    EXPECT_EQ(resumed.result["precision"], precision);
    EXPECT_EQ(resumed.result["kernel_path"], kernels::Isa());
    ASSERT_EQ(resumed.result["kernel_paths"].size(), 2u) << resumed.result["kernel_paths"];
    EXPECT_EQ(resumed.result["kernel_paths"][0]["path"], "avx2");
    EXPECT_EQ(resumed.result["kernel_paths"][0]["from_step"], 0);
    EXPECT_EQ(resumed.result["kernel_paths"][1]["path"], kernels::Isa());
    EXPECT_GE(resumed.result["kernel_paths"][1]["from_step"].get<int64_t>(), 2300);
    EXPECT_EQ(uninterrupted.result["kernel_paths"].size(), 1u);
    // The child's metrics, then ours, are the uninterrupted run's, bit for bit.
    std::vector<std::tuple<int64_t, std::string, double>> joined = ReadMetrics(dir);
    joined.insert(joined.end(), second.metrics.begin(), second.metrics.end());
    EXPECT_EQ(joined, full.metrics);
  }
}

TEST(RunJob, ResumeWithAShortLogIsAnError) {
  const auto log = TempLog("short");
  Collected first;
  RunHooks hooks = first.Hooks();
  hooks.should_stop = [&] { return !first.metrics.empty(); };
  RunJob({.spec = ToySpec(), .episode_log = log}, hooks);
  std::filesystem::resize_file(log, std::filesystem::file_size(log) / 2);
  const RunResult r = RunJob(
      {.spec = ToySpec(), .episode_log = log, .resume_checkpoint = first.last_checkpoint}, {});
  EXPECT_EQ(r.error.code_name(), "io_error");
  EXPECT_NE(r.error.ToString().find("complete episodes"), std::string::npos) << r.error.ToString();
}

// `checkpoint` with its spec record's text replaced by `spec` (a checkpoint as another build
// would have written it).
std::string WithSpecText(const std::string& checkpoint, const std::string& spec) {
  const Result<CheckpointPayload> payload = UnwrapCheckpoint(checkpoint);
  EXPECT_TRUE(payload.ok()) << payload.status().ToString();
  ByteReader in(payload->bytes);
  ByteWriter out;
  while (in.ok() && !in.at_end()) {
    const std::string tag = in.GetString("tag");
    const std::string record(in.Take(in.Get<uint64_t>("size"), "record"));
    ByteWriter replaced;
    replaced.PutString(spec);
    out.PutString(tag);
    out.PutString(tag == "spec" ? replaced.bytes() : record);
  }
  EXPECT_TRUE(in.ok()) << in.status().ToString();
  return WrapCheckpoint(out.bytes());
}

// A checkpoint written before a config field existed lacks it in its spec text. Parsed, that
// text is the same run (the field's default is what the run did), so the job resumes and its
// curve is the uninterrupted run's; a checkpoint whose spec is another run is still refused.
TEST(RunJob, ResumesACheckpointWrittenBeforeAConfigFieldExisted) {
  Collected full;
  const RunResult rf = RunJob({.spec = ToySpec(), .episode_log = TempLog("full")}, full.Hooks());
  ASSERT_EQ(rf.outcome, RunOutcome::kSucceeded) << rf.error.ToString();
  const auto log = TempLog("older");
  Collected first;
  ASSERT_EQ(RunToyToStep2300(log, first).outcome, RunOutcome::kStopped);
  nlohmann::json older = NormalizeSpec(ToySpec()).value();
  ASSERT_EQ(older["config"].erase("planner_noise"), 1u);
  const std::string checkpoint = WithSpecText(first.last_checkpoint, older.dump());

  Collected second;
  const RunResult resumed = RunJob(
      {.spec = ToySpec(), .episode_log = log, .resume_checkpoint = checkpoint}, second.Hooks());
  ASSERT_EQ(resumed.outcome, RunOutcome::kSucceeded) << resumed.error.ToString();
  EXPECT_EQ(Joined(first, second), full.metrics);
  // It goes on recording the text it resumed from.
  EXPECT_EQ(ReadCheckpointSpec(second.last_checkpoint).value(), older.dump());

  nlohmann::json other = older;
  other["config"]["hidden_units"] = 64;
  const RunResult refused =
      RunJob({.spec = ToySpec(),
              .episode_log = log,
              .resume_checkpoint = WithSpecText(first.last_checkpoint, other.dump())},
             {});
  EXPECT_NE(refused.error.ToString().find("different spec"), std::string::npos)
      << refused.error.ToString();
}

TEST(Checkpoint, RoundTripsAndRejectsDamage) {
  Collected c;
  RunJob({.spec = ToySpec(), .episode_log = TempLog("ckpt")}, c.Hooks());
  const std::string bytes = c.last_checkpoint;
  const auto spec = NormalizeSpec(ToySpec()).value();
  Config config = *Preset("smoke");
  (void)ApplyConfigJson(spec["config"], config);
  const auto make = [&] {
    return Trainer(std::make_unique<PointReachTask>(), std::make_unique<PointReachTask>(), config,
                   7, 0, spec.dump());
  };
  Trainer t = make();
  ASSERT_TRUE(t.LoadCheckpoint(bytes).ok());
  EXPECT_EQ(t.SaveCheckpoint(), bytes);
  EXPECT_GE(t.env_steps(), 4000);

  std::string corrupt = bytes;
  corrupt[corrupt.size() / 2] ^= 0x01;
  EXPECT_NE(make().LoadCheckpoint(corrupt).message().find("checksum"), std::string::npos);
  EXPECT_NE(make().LoadCheckpoint(bytes.substr(0, bytes.size() - 10)).message().find("truncated"),
            std::string::npos);
  EXPECT_NE(make().LoadCheckpoint("hello").message().find("magic"), std::string::npos);
  std::string future = bytes;
  future[8] = 99;  // format version
  EXPECT_NE(make().LoadCheckpoint(future).message().find("version"), std::string::npos);
  Trainer other(std::make_unique<PointReachTask>(), std::make_unique<PointReachTask>(), config, 7,
                0, "another spec");
  EXPECT_NE(other.LoadCheckpoint(bytes).message().find("different spec"), std::string::npos);

  // An evaluation job on the checkpoint reproduces the run's final evaluation.
  Collected e;
  const RunResult er = RunJob({.spec = {{"stage", "eval"}},
                               .episode_log = TempLog("eval"),
                               .eval_checkpoint = bytes,
                               .eval_episodes = 10},
                              e.Hooks());
  ASSERT_EQ(er.outcome, RunOutcome::kSucceeded) << er.error.ToString();
  double final_success = -1;
  for (const auto& [step, name, value] : c.metrics) {
    if (name == "eval/success_rate") final_success = value;
  }
  EXPECT_EQ(er.result["success_rate"].get<double>(), final_success);
}

TEST(Trainer, NonFiniteLossEndsTheRunAsDiverged) {
  Config config = *Preset("smoke");
  config.total_steps = 2000;
  config.preload_steps = 200;
  Trainer t(std::make_unique<PointReachTask>(), std::make_unique<PointReachTask>(), config, 1, 0,
            "toy");
  t.agent().critic(0).params()[3] = std::numeric_limits<float>::quiet_NaN();
  const TrainResult r = t.Run({});
  EXPECT_EQ(r.outcome, TrainOutcome::kDiverged);
  EXPECT_NE(r.message.find("critic_loss is nan at step"), std::string::npos) << r.message;
}

TEST(Prior, LoadsFrozenAgentAndGuidesWithItsCritic) {
  Collected c;
  // fp32: the finite differences below need a loss that is smooth at a 3e-3 step (bf16's
  // rounded operands make it a staircase).
  nlohmann::json spec = ToySpec();
  spec["config"]["precision"] = "fp32";
  RunJob({.spec = spec, .episode_log = TempLog("prior")}, c.Hooks());
  EXPECT_NE(LoadPrior("junk").status().message().find("magic"), std::string::npos);
  Result<Prior> loaded = LoadPrior(c.last_checkpoint);
  ASSERT_TRUE(loaded.ok()) << loaded.status().message();
  Prior& prior = *loaded;
  EXPECT_GE(prior.steps, 4000);
  EXPECT_GT(prior.agent->normalizer().count(), 0);

  // The guidance term: L = −ε mean Qⁿ(obs, g1, a), q_weight 1 − ε, dL/da by the prior critic.
  Rng rng(4);
  Batch batch;
  batch.Resize(prior.agent->spec(), 8);
  MatrixT<float> actions(2, 8), grad = MatrixT<float>::Zero(2, 8);
  for (float& v : batch.obs.reshaped()) v = static_cast<float>(rng.Uniform(-1, 1));
  for (float& v : batch.other_goal.reshaped()) v = static_cast<float>(rng.Uniform(-1, 1));
  for (float& v : actions.reshaped()) v = static_cast<float>(rng.Uniform(-0.9, 0.9));
  PriorCriticGuidance guidance(*prior.agent);
  guidance.set_epsilon(0.25);
  EXPECT_DOUBLE_EQ(guidance.q_weight(), 0.75);
  const auto loss_at = [&](const MatrixT<float>& a) {
    double sum = 0;
    for (int j = 0; j < 8; ++j) {
      sum += prior.agent->Q(std::span<const float>(batch.obs.col(j).data(), 2),
                            std::span<const float>(batch.other_goal.col(j).data(), 2),
                            std::span<const float>(a.col(j).data(), 2));
    }
    return -0.25 * sum / 8;
  };
  const double loss = guidance.AddGradient(batch, actions, grad);
  EXPECT_NEAR(loss, loss_at(actions), 1e-5);
  const float h = 3e-3f;  // float loss: a coarse step, and a tolerance to match
  for (int k = 0; k < 2; ++k) {
    MatrixT<float> up = actions, down = actions;
    up(k, 3) += h;
    down(k, 3) -= h;
    const double numeric = (loss_at(up) - loss_at(down)) / (2 * h);
    EXPECT_NEAR(grad(k, 3), numeric, 0.05 * std::abs(numeric) + 5e-4) << "action " << k;
  }
}

}  // namespace
}  // namespace needlerl::learner
