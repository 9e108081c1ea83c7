// The server's validation (with the real learner's NormalizeSpec) against the expectations of
// spec_cases.json, which schema_check.mjs also checks against the JSON Schemas in schema/.
#include <gtest/gtest.h>

#include <fstream>
#include <string>

#include <nlohmann/json.hpp>

#include "server/runner.h"
#include "server/spec.h"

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

}  // namespace
}  // namespace needlerl::server
