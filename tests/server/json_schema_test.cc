// The compiled-in JSON Schemas: what they accept is what the schema files say (valijson), and a
// refusal names the deepest field at fault in words taken from the schema.
#include "server/jobs/json_schema.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

namespace needlerl::server {
namespace {

using nlohmann::json;

TEST(JsonSchema, EmbedsEverySchemaFileByteForByte) {
  // Every schema file (the kinds' are held to the kinds' table by tests/server/vocab_test.cc).
  size_t files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(NEEDLERL_SCHEMA_DIR)) {
    const std::string name = entry.path().filename().string();
    if (name.size() < 12 || name.compare(name.size() - 12, 12, ".schema.json") != 0) continue;
    ++files;
    const EmbeddedSchema* schema = FindSchema(name);
    ASSERT_NE(schema, nullptr) << name;
    std::ifstream in(entry.path());
    std::stringstream file;
    file << in.rdbuf();
    EXPECT_EQ(schema->text, file.str()) << name;
  }
  EXPECT_GE(files, 5u);
  EXPECT_EQ(files, EmbeddedSchemas().size());
  EXPECT_EQ(FindSchema("job.train.schema.json"), nullptr);
}

struct Refusal {
  json spec;
  std::string field, message;
};

TEST(JsonSchema, ARefusalNamesTheDeepestFieldInTheSchemasWords) {
  const Refusal kCases[] = {
      {{{"kind", "prior"}, {"max_attempts", 0}},
       "max_attempts",
       "must be an integer in [1, 10], got 0"},
      {{{"kind", "prior"}, {"colour", "red"}},
       "colour",
       "unknown field; expected one of config, depends_on, kind, "},
      {{{"kind", "target"}},
       "prior",
       "is required: {\"job\": an integer >= 1} or "
       "{\"checkpoint\": an integer >= 1}"},
      {{{"kind", "target"}, {"prior", {{"job", "x"}}}},
       "prior.job",
       "must be an integer >= 1, got \"x\""},
      {{{"kind", "ablation"}, {"variants", {"ours", "best"}}},
       "variants.1",
       "must be one of ours, her, her_bc"},
      {{{"kind", "ablation"}, {"variants", {"her", "ours", "her"}}},
       "variants.2",
       "repeats \"her\""},
      {{{"kind", "ablation"}, {"variants", json::array()}},
       "variants",
       "must be a non-empty array"},
      {{{"kind", "ablation"}, {"variants", {"ours"}}, {"seeds", 40}},
       "seeds",
       "must be an integer in [1, 32], got 40"},
      {{{"kind", "ablation"}, {"variants", {"ours"}}, {"prior", {{"train", {{"seed", -1}}}}}},
       "prior.train.seed",
       "must be an integer in [0, 9223372036854775807], got -1"},
      {{{"kind", "ablation"}, {"variants", {"ours"}}, {"prior", {{"job", 1}, {"train", {}}}}},
       "prior",
       "must be {\"job\": an integer >= 1} or {\"checkpoint\": an integer >= 1} or {\"train\": "},
      {{{"kind", "prior"}, {"config", 3}}, "config", "must be an object, got 3"},
      {{{"kind", "eval"}, {"checkpoint", 3}, {"stage", "prior"}},
       "stage",
       "must be \"eval\", got \"prior\""},
  };
  for (const Refusal& c : kCases) {
    const Status error = CheckSpecSchema(c.spec);
    ASSERT_FALSE(error.ok()) << c.spec.dump();
    EXPECT_EQ(error.field(), c.field) << c.spec.dump() << ": " << error.message();
    EXPECT_EQ(error.message().rfind(c.message, 0), 0u)
        << c.spec.dump() << ": got \"" << error.message() << "\", expected it to start \""
        << c.message << "\"";
  }
}

// A config's fields are the runner's to check (the learner's table, which the schema's config is
// made from: server/jobs/contract.h): the schema check takes any object there, so a test runner's
// own fields pass it.
TEST(JsonSchema, LeavesTheConfigsFieldsToTheRunner) {
  EXPECT_TRUE(CheckSpecSchema({{"kind", "prior"}, {"config", {{"steps", 20}}}}).ok());
  EXPECT_TRUE(
      CheckSpecSchema(
          {{"kind", "ablation"}, {"variants", {"ours"}}, {"config", {{"total_steps", 3e7}}}})
          .ok());
  const json common = json::parse(FindSchema("job.common.schema.json")->text);
  const json& documented = common["definitions"]["config"];
  EXPECT_EQ(documented["additionalProperties"], false);
  EXPECT_EQ(documented["properties"]["total_steps"]["maximum"], 20000000);
}

TEST(JsonSchema, AcceptsWhatTheSchemaAllows) {
  for (const json& spec :
       {json{{"kind", "prior"}},
        json{{"kind", "target"}, {"prior", {{"checkpoint", 2}}}, {"stage", "target"}},
        json{{"kind", "ablation"}, {"variants", {"ours", "her"}}, {"seeds", {0, 5}}},
        json{{"kind", "eval"}, {"checkpoint", 1}, {"episodes", 10000}, {"task", "NeedleReach"}}}) {
    const Status error = CheckSpecSchema(spec);
    EXPECT_TRUE(error.ok()) << spec.dump() << ": " << error.field() << ": " << error.message();
  }
}

TEST(JsonSchema, ValuesAreReadByPointer) {
  EXPECT_EQ(SchemaValue("job.common.schema.json", "/definitions/name/maxLength"), 200);
  EXPECT_THROW(SchemaValue("job.common.schema.json", "/definitions/nothing"), std::out_of_range);
  EXPECT_THROW(SchemaValue("nope.json", ""), std::out_of_range);
}

}  // namespace
}  // namespace needlerl::server
