// A spec parsed once (learner/run_spec.h): the typed spec is the normalized JSON, its names come
// from the learner's tables, and a Config set in code with a name that is none of a field's
// values is an error naming the field, never a default in its place.
#include <gtest/gtest.h>

#include <memory>
#include <stdexcept>
#include <string>

#include "learner/config.h"
#include "learner/job.h"
#include "learner/run_spec.h"
#include "learner/toy_task.h"
#include "learner/trainer.h"

namespace needlerl::learner {
namespace {

TEST(RunSpec, ParsesOnceIntoTypesAndWritesTheNormalizedSpecBack) {
  const nlohmann::json spec = {{"stage", "target"},
                               {"preset", "smoke"},
                               {"seed", 7},
                               {"variant", "her"},
                               {"config", {{"batch_size", 64}}}};
  const Result<RunSpec> run = ParseRunSpec(spec);
  ASSERT_TRUE(run.ok()) << run.status().ToString();
  EXPECT_EQ(run->stage, Stage::kTarget);
  EXPECT_EQ(run->channel(), 1);
  EXPECT_EQ(run->preset, "smoke");
  EXPECT_EQ(run->seed, 7u);
  EXPECT_EQ(run->variant, "her");
  EXPECT_EQ(run->task, "NeedlePickAndPlace");
  EXPECT_EQ(run->config.batch_size, 64);
  EXPECT_EQ(run->config.preload_source, "random");  // her's, over the target preset's "ours"
  EXPECT_NE(run->config.precision, "auto");         // resolved to this CPU's
  EXPECT_EQ(run->ToJson(), NormalizeSpec(spec).value());
  // The normalized spec parses to the same run.
  const Result<RunSpec> again = ParseRunSpec(run->ToJson());
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->ToJson(), run->ToJson());
}

TEST(RunSpec, StagesAndPresetsAreTheTablesNames) {
  for (size_t i = 0; i < StageNames().size(); ++i) {
    EXPECT_EQ(StageName(static_cast<Stage>(i)), StageNames()[i]);
  }
  for (std::string_view preset : PresetNames()) {
    EXPECT_TRUE(ParseRunSpec({{"stage", "prior"}, {"preset", preset}}).ok()) << preset;
  }
  const Status stage = ParseRunSpec({{"stage", "later"}}).status();
  EXPECT_EQ(stage.field(), "stage");
  EXPECT_EQ(stage.message(), "must be one of \"prior\", \"target\", \"eval\", got \"later\"");
  const Status preset = ParseRunSpec({{"stage", "prior"}, {"preset", "quick"}}).status();
  EXPECT_EQ(preset.field(), "preset");
  EXPECT_EQ(preset.message(), "must be one of \"paper\", \"fast\", \"smoke\", got \"quick\"");
}

TEST(CheckConfig, ABadNameIsAnErrorNamingTheFieldAndItsValues) {
  Config config;
  EXPECT_TRUE(CheckConfig(config).ok());
  config.precision = "fp16";
  Status e = CheckConfig(config);
  EXPECT_EQ(e.code(), ErrorCode::kInvalidSpec);
  EXPECT_EQ(e.field(), "precision");
  EXPECT_EQ(e.message(), "must be one of \"auto\", \"fp32\", \"bf16\", got \"fp16\"");
  config = Config();
  config.preload_source = "planer";
  e = CheckConfigField(config, "preload_source");
  EXPECT_EQ(e.field(), "preload_source");
  EXPECT_EQ(e.message(), "must be one of \"random\", \"prior\", \"planner\", got \"planer\"");
  config.batch_size = 0;
  EXPECT_EQ(CheckConfig(config).field(), "batch_size");  // ranges too, in declaration order
}

// MakeTrainer returns the error; a Trainer built directly throws it (it used to run the
// default: fp32 networks, random preloads).
TEST(CheckConfig, NoTrainerRunsADefaultInPlaceOfABadName) {
  RunSpec run = ParseRunSpec({{"stage", "prior"}, {"task", "PointReach2D"}}).value();
  run.config.precision = "fp16";
  const Status made = MakeTrainer(run).status();
  EXPECT_EQ(made.field(), "config.precision");
  EXPECT_NE(made.message().find("\"fp32\", \"bf16\""), std::string::npos) << made.message();
  const auto build = [](const Config& config) {
    Trainer trainer(std::make_unique<PointReachTask>(), std::make_unique<PointReachTask>(), config,
                    1, /*channel=*/0, "{}");
  };
  for (const char* field : {"precision", "preload_source"}) {
    Config config = ParseRunSpec({{"stage", "prior"}}).value().config;
    (std::string(field) == "precision" ? config.precision : config.preload_source) = "nope";
    try {
      build(config);
      ADD_FAILURE() << field << " \"nope\" made a trainer";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("got \"nope\""), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace needlerl::learner
