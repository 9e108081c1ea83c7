// Tests of job spec validation: normalization per kind and a table of bad specs, each naming the
// field at fault.
#include "server/jobs/spec.h"

#include <gtest/gtest.h>

#include <string>
#include <utility>
#include <vector>

#include "tests/server/fake_runner.h"

namespace needlerl::server {
namespace {

using nlohmann::json;

class SpecTest : public ::testing::Test {
 protected:
  SpecTest() {
    context_.job_kind = [](int64_t id) -> std::optional<std::string> {
      if (id == 1) return "prior";
      if (id == 2) return "target";
      return std::nullopt;
    };
    context_.checkpoint_job_kind = [](int64_t id) -> std::optional<std::string> {
      if (id == 7) return "prior";
      if (id == 9) return "target";
      return std::nullopt;
    };
  }
  Result<ValidatedSpec> Validate(const json& spec) {
    SpecLimits limits;
    limits.min_checkpoint_every = 1;  // the fake runner checkpoints every 50 steps
    return ValidateSpec(spec, runner_, context_, limits);
  }
  FakeRunner runner_;
  SpecContext context_;
};

TEST_F(SpecTest, PriorIsNormalizedWithDefaults) {
  auto v = Validate({{"kind", "prior"}, {"name", "p"}});
  ASSERT_TRUE(v.ok());
  const json& spec = v->root.spec;
  EXPECT_EQ(spec["kind"], "prior");
  EXPECT_EQ(spec["stage"], "prior");
  EXPECT_EQ(spec["priority"], 0);
  EXPECT_EQ(spec["max_attempts"], 3);
  EXPECT_EQ(spec["preset"], "fast");
  EXPECT_EQ(spec["config"]["steps"], 100);
  EXPECT_EQ(LearningPart(spec), json({{"stage", "prior"},
                                      {"preset", "fast"},
                                      {"seed", 0},
                                      {"config", {{"steps", 100}, {"checkpoint_every", 50}}}}));
}

TEST_F(SpecTest, TargetDependsOnItsPriorJob) {
  auto v = Validate({{"kind", "target"}, {"prior", {{"job", 1}}}});
  ASSERT_TRUE(v.ok());
  const NewJob& job = v->root;
  EXPECT_EQ(job.depends_on, std::vector<int64_t>{1});
  EXPECT_EQ(job.spec["variant"], "ours");
  EXPECT_EQ(job.spec["prior"], json({{"job", 1}}));
}

TEST_F(SpecTest, AblationExpandsIntoPriorAndRuns) {
  auto v = Validate({{"kind", "ablation"}, {"variants", {"ours", "her"}}, {"seeds", {3, 5}}});
  ASSERT_TRUE(v.ok());
  const auto& out = *v;
  ASSERT_EQ(out.children.size(), 5u);
  EXPECT_EQ(out.children[0].kind, "prior");
  EXPECT_EQ(out.children[4].spec["variant"], "her");
  EXPECT_EQ(out.children[4].spec["seed"], 5);
  EXPECT_EQ(out.children[4].sibling_refs,
            (std::vector<std::pair<std::string, int>>{{"/prior", 0}}));
  // Seed-major, so the first runs to finish cover every variant.
  std::vector<std::pair<std::string, int64_t>> order;
  for (size_t i = 1; i < out.children.size(); ++i) {
    order.emplace_back(out.children[i].spec["variant"], out.children[i].spec["seed"]);
  }
  EXPECT_EQ(order, (std::vector<std::pair<std::string, int64_t>>{
                       {"ours", 3}, {"her", 3}, {"ours", 5}, {"her", 5}}));
  EXPECT_EQ(out.root.spec["seeds"], json({3, 5}));
  auto reuse = Validate({{"kind", "ablation"}, {"variants", {"ours"}}, {"prior", {{"job", 1}}}});
  ASSERT_TRUE(reuse.ok());
  EXPECT_EQ(reuse->children.size(), 3u);  // default 3 seeds, no prior
  EXPECT_EQ(reuse->children[0].depends_on, std::vector<int64_t>{1});
}

struct BadSpec {
  const char* what;
  json spec;
  const char* field;
  const char* message_part;
};

// Each refused spec, the field its error names and a part of its message.
const BadSpec kBadSpecs[] = {
    {"not an object", json::array(), "", "JSON object"},
    {"no kind", json::object(), "kind", "required"},
    {"unknown kind", {{"kind", "train"}}, "kind", "must be one of"},
    {"wrong type", {{"kind", "prior"}, {"priority", "high"}}, "priority", "integer"},
    {"float for int", {{"kind", "prior"}, {"max_attempts", 1.5}}, "max_attempts", "integer"},
    {"out of range", {{"kind", "prior"}, {"max_attempts", 0}}, "max_attempts", "[1, 10]"},
    {"unknown field", {{"kind", "prior"}, {"colour", "red"}}, "colour", "unknown field"},
    {"learner field", {{"kind", "prior"}, {"seed", -2}}, "seed", "[0, 9223372036854775807]"},
    {"learner config", {{"kind", "prior"}, {"config", {{"lr", 1}}}}, "config.lr", "unknown"},
    {"too many steps",
     {{"kind", "prior"}, {"config", {{"steps", 30000000}}}},
     "config.steps",
     "at most"},
    {"name too long", {{"kind", "prior"}, {"name", std::string(300, 'x')}}, "name", "at most"},
    {"missing prior", {{"kind", "target"}}, "prior", "required"},
    {"prior not found",
     {{"kind", "target"}, {"prior", {{"job", 99}}}},
     "prior.job",
     "does not exist"},
    {"prior of wrong kind",
     {{"kind", "target"}, {"prior", {{"job", 2}}}},
     "prior.job",
     "expected a prior"},
    {"prior checkpoint gone",
     {{"kind", "target"}, {"prior", {{"checkpoint", 8}}}},
     "prior.checkpoint",
     "does not exist"},
    // Issue 31: a target's checkpoint as a prior fails only when the run starts; refused here.
    {"prior checkpoint of a target",
     {{"kind", "target"}, {"prior", {{"checkpoint", 9}}}},
     "prior.checkpoint",
     "is a target job's, expected a prior's checkpoint"},
    {"ablation prior checkpoint of a target",
     {{"kind", "ablation"}, {"variants", {"ours"}}, {"prior", {{"checkpoint", 9}}}},
     "prior.checkpoint",
     "expected a prior's checkpoint"},
    {"bad variant",
     {{"kind", "target"}, {"prior", {{"job", 1}}}, {"variant", "best"}},
     "variant",
     "must be one of"},
    {"eval without checkpoint", {{"kind", "eval"}}, "checkpoint", "required"},
    {"eval episodes",
     {{"kind", "eval"}, {"checkpoint", 7}, {"episodes", 0}},
     "episodes",
     "[1, 10000]"},
    {"no variants", {{"kind", "ablation"}, {"variants", json::array()}}, "variants", "non-empty"},
    {"repeated variant",
     {{"kind", "ablation"}, {"variants", {"her", "her"}}},
     "variants.1",
     "repeats"},
    {"ablation bad variant",
     {{"kind", "ablation"}, {"variants", {"ours", "best"}}},
     "variants.1",
     "must be one of"},
    {"too large study",
     {{"kind", "ablation"}, {"variants", {"ours", "her", "her_bc"}}, {"seeds", 30}},
     "variants",
     "at most 64"},
    {"bad train prior",
     {{"kind", "ablation"}, {"variants", {"ours"}}, {"prior", {{"train", {{"seed", "x"}}}}}},
     "prior.train.seed",
     "[0, 9223372036854775807]"},
    {"depends_on type", {{"kind", "prior"}, {"depends_on", {"a"}}}, "depends_on.0", "integer"},
};

TEST_F(SpecTest, BadSpecsNameTheField) {
  for (const BadSpec& c : kBadSpecs) {
    auto v = Validate(c.spec);
    ASSERT_FALSE(v.ok()) << c.what;
    const Status e = v.status();
    EXPECT_EQ(e.field(), c.field) << c.what << ": " << e.message();
    EXPECT_NE(e.message().find(c.message_part), std::string::npos) << c.what << ": " << e.message();
  }
}

}  // namespace
}  // namespace needlerl::server
