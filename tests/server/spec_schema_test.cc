// The server's validation (with the real learner's NormalizeSpec) against the expectations of
// spec_cases.json, which schema_check.mjs also checks against the JSON Schemas in schema/.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include <nlohmann/json.hpp>

#include "server/jobs/runner.h"
#include "server/jobs/spec.h"

namespace needlerl::server {
namespace {

TEST(SpecSchemaTest, ServerAgreesWithTheSharedCases) {
  std::ifstream in(NEEDLERL_SPEC_CASES);
  ASSERT_TRUE(in) << "cannot read " << NEEDLERL_SPEC_CASES;
  nlohmann::json cases = nlohmann::json::parse(in)["cases"];
  ASSERT_GT(cases.size(), 10u);
  auto runner = MakeLearnerRunner();
  SpecContext context;
  context.job_kind = [](int64_t id) -> std::optional<std::string> {
    if (id == 1) return "prior";
    if (id == 2) return "target";
    return std::nullopt;
  };
  context.checkpoint_job_kind = [](int64_t id) -> std::optional<std::string> {
    if (id == 7) return std::string("prior");
    return std::nullopt;
  };
  for (const auto& c : cases) {
    auto result = ValidateSpec(c["spec"], *runner, context);
    bool valid = result.ok();
    std::string why = valid ? "" : result.status().field() + ": " + result.status().message();
    EXPECT_EQ(valid, c["valid"].get<bool>()) << c["name"] << " " << why;
  }
}

// The committed study specs (learner/studies/*.json) validate, as the study daemon that runs them
// sees them: its job 2 is the fast prior several of them name. The grasp studies' targets carry
// their grasp mode.
TEST(SpecSchemaTest, TheCommittedStudySpecsAreValid) {
  auto runner = MakeLearnerRunner();
  SpecContext context;
  context.job_kind = [](int64_t id) -> std::optional<std::string> {
    if (id == 2) return "prior";
    return std::nullopt;
  };
  context.checkpoint_job_kind = [](int64_t) -> std::optional<std::string> { return std::nullopt; };
  int checked = 0;
  for (const auto& entry : std::filesystem::directory_iterator(NEEDLERL_STUDIES_DIR)) {
    if (entry.path().extension() != ".json") continue;
    std::ifstream in(entry.path());
    const nlohmann::json spec = nlohmann::json::parse(in);
    auto result = ValidateSpec(spec, *runner, context);
    ASSERT_TRUE(result.ok()) << entry.path() << ": " << result.status().ToString();
    ++checked;
    const std::string name = entry.path().filename().string();
    if (name.rfind("grasp_", 0) != 0) continue;
    const std::string grasp = spec["config"]["grasp"];
    EXPECT_EQ(result->children.size(), 35u) << name;  // 7 variants x 5 seeds, the prior named
    for (const NewJob& child : result->children) {
      EXPECT_EQ(child.spec["config"]["grasp"], grasp) << name;
    }
  }
  EXPECT_GE(checked, 8);
}

}  // namespace
}  // namespace needlerl::server
