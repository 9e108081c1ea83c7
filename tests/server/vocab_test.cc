// Each vocabulary is one table in the library that owns it (learner/variants.h, learner/config.h,
// sim/env.h, server/store/job_vocab.h, base/status.h's error codes); the JSON Schemas' enums, the
// OpenAPI document's and the dashboard must agree with those tables, never hold copies that can
// drift.
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "base/status.h"
#include "learner/config.h"
#include "learner/variants.h"
#include "server/api/openapi.h"
#include "server/http/http_error.h"
#include "server/jobs/contract.h"
#include "server/jobs/json_schema.h"
#include "server/store/db.h"
#include "server/store/job_vocab.h"
#include "sim/env.h"

namespace needlerl::server {
namespace {

using nlohmann::json;

template <typename Range>
std::vector<std::string> Strings(const Range& range) {
  std::vector<std::string> out;
  for (const auto& item : range) out.emplace_back(item);
  return out;
}

std::vector<std::string> VariantNames() {
  std::vector<std::string> out;
  for (const learner::Variant& v : learner::Variants()) out.emplace_back(v.name);
  return out;
}

json Common() { return json::parse(FindSchema("job.common.schema.json")->text); }

// A kind's member of the OpenAPI document's JobOfKind: "prior" → "PriorJob".
std::string JobOfKindMember(const JobKind& kind) {
  std::string name(kind.name);
  name[0] = static_cast<char>(std::toupper(static_cast<unsigned char>(name[0])));
  return name + "Job";
}

// The text of every script of the dashboard, by file name.
std::map<std::string, std::string> Scripts() {
  std::map<std::string, std::string> out;
  for (const auto& entry : std::filesystem::directory_iterator(NEEDLERL_WEB_JS_DIR)) {
    if (entry.path().extension() != ".js") continue;
    std::ifstream in(entry.path());
    std::stringstream text;
    text << in.rdbuf();
    out[entry.path().filename().string()] = text.str();
  }
  return out;
}

TEST(Vocabulary, TheJobSchemasEnumsAreTheTables) {
  const json defs = Common()["definitions"];
  EXPECT_EQ(defs["kind"]["enum"].get<std::vector<std::string>>(), Strings(kJobKindNames));
  EXPECT_EQ(defs["variant"]["enum"].get<std::vector<std::string>>(), VariantNames());
  EXPECT_EQ(defs["preset"]["enum"].get<std::vector<std::string>>(),
            Strings(learner::PresetNames()));
  const json& config = defs["config"]["properties"];
  EXPECT_EQ(config["preload_source"]["enum"].get<std::vector<std::string>>(),
            Strings(learner::PreloadSourceNames()));
  EXPECT_EQ(config["grasp"]["enum"].get<std::vector<std::string>>(),
            Strings(sim::GraspModeNames()));
  EXPECT_EQ(SchemaKinds(), Strings(kJobKindNames));
}

// The job schema's config has every field of the learner's one field table, none else, each with
// the range this server enforces (server/jobs/contract.h; contract.generated checks the whole
// text).
TEST(Vocabulary, TheSchemasConfigFieldsAreTheLearnersTable) {
  const json common = Common();
  const json& properties = common["definitions"]["config"]["properties"];
  const json fields = EnforcedConfigFields(learner::Config(), SpecLimits{});
  EXPECT_EQ(common["definitions"]["config"]["additionalProperties"], false);
  EXPECT_EQ(properties.size(), fields.size());
  int compared = 0;
  for (const json& row : fields) {
    const std::string name = row["name"];
    ASSERT_TRUE(properties.contains(name)) << "the schema lacks config." << name;
    for (const char* key : {"type", "minimum", "maximum", "enum"}) {
      if (!row.contains(key)) continue;
      EXPECT_EQ(properties[name][key], row[key]) << "config." << name << " " << key;
      ++compared;
    }
  }
  EXPECT_GE(compared, 2 * static_cast<int>(fields.size()));
  // The server's own limits are in it: at most max_config_steps steps, the checkpoint floor.
  EXPECT_EQ(properties["total_steps"]["maximum"], SpecLimits{}.max_config_steps);
  EXPECT_EQ(properties["checkpoint_every"]["minimum"], SpecLimits{}.min_checkpoint_every);
}

// Each row of the kinds' table is its schema's: the schema exists with the row's kind and stage as
// constants, and requires the input the row says the kind is handed.
TEST(Vocabulary, EveryKindRowIsItsSchemas) {
  for (const JobKind& kind : kJobKinds) {
    const EmbeddedSchema* file = FindSchema(kind.schema());
    ASSERT_NE(file, nullptr) << kind.name << ": no " << kind.schema();
    const json schema = json::parse(file->text);
    const json& properties = schema["properties"];
    EXPECT_EQ(properties["kind"]["const"], kind.name);
    const auto required = schema["required"].get<std::vector<std::string>>();
    const auto requires_field = [&](const std::string& field) {
      return std::find(required.begin(), required.end(), field) != required.end();
    };
    EXPECT_EQ(requires_field("prior"), kind.inputs == KindInputs::kPrior) << kind.name;
    EXPECT_EQ(requires_field("checkpoint"), kind.inputs == KindInputs::kCheckpoint) << kind.name;
    if (kind.runs()) {
      EXPECT_EQ(properties["stage"]["const"], kind.stage) << kind.name;
    } else {
      EXPECT_EQ(kind.stage, "") << kind.name;
      EXPECT_FALSE(properties.contains("stage")) << kind.name;
      EXPECT_FALSE(kind.counts_steps) << kind.name;
    }
    EXPECT_FALSE(kind.doc.empty()) << kind.name;
  }
}

// The kinds are the table's alone: the database, migrated to the newest schema, names none of
// them (no CHECK, default or trigger listing kinds), so a new kind is a row and its schema, with
// no migration; and it stores a job of a kind no row has yet, leaving the API to refuse one.
TEST(Vocabulary, TheDatabaseHoldsNoListOfKinds) {
  Db db(":memory:");
  db.Migrate();
  Stmt objects(db, "SELECT name, sql FROM sqlite_master WHERE sql IS NOT NULL");
  int count = 0;
  while (objects.Step()) {
    ++count;
    for (std::string_view kind : kJobKindNames) {
      EXPECT_EQ(objects.Text(1).find("'" + std::string(kind) + "'"), std::string::npos)
          << objects.Text(0) << " names the kind " << kind;
    }
  }
  EXPECT_GT(count, 0);
  db.Exec(
      "INSERT INTO jobs (kind, spec, state, created_at, updated_at) VALUES "
      "('not_a_kind_yet', '{}', 'queued', 1, 1)");
  EXPECT_EQ(db.Changes(), 1);
}

TEST(Vocabulary, TheOpenApiDocumentsEnumsAreTheTables) {
  const json schemas = json::parse(OpenApiDocument())["components"]["schemas"];
  EXPECT_EQ(schemas["JobKind"]["enum"].get<std::vector<std::string>>(), Strings(kJobKindNames));
  std::vector<std::string> runs, members;
  for (const JobKind& kind : kJobKinds) {
    if (kind.runs()) runs.emplace_back(kind.name);
    const json& member = schemas[JobOfKindMember(kind)];
    EXPECT_EQ(member["properties"]["kind"]["const"], kind.name);
    const std::string result = member["properties"]["result"]["oneOf"][0]["$ref"];
    EXPECT_TRUE(schemas.contains(result.substr(result.rfind('/') + 1))) << result;
    members.push_back("#/components/schemas/" + JobOfKindMember(kind));
  }
  EXPECT_EQ(schemas["JobRunKind"]["enum"].get<std::vector<std::string>>(), runs);
  std::vector<std::string> one_of;
  for (const json& ref : schemas["JobOfKind"]["oneOf"]) one_of.push_back(ref["$ref"]);
  EXPECT_EQ(one_of, members);
  EXPECT_EQ(schemas["WorkClaim"]["properties"]["kind"]["$ref"], "#/components/schemas/JobRunKind");
  EXPECT_EQ(schemas["JobState"]["enum"].get<std::vector<std::string>>(), Strings(job_state::kAll));
  const json& row = schemas["Info"]["properties"]["variant_table"]["items"]["properties"];
  EXPECT_EQ(row["preload_source"]["enum"].get<std::vector<std::string>>(),
            Strings(learner::PreloadSourceNames()));
}

// The error codes the document names are rows of base/status.h's table: each error response lists
// its codes ("a, b or c: what they mean"), and they answer with that response's HTTP status.
TEST(Vocabulary, TheOpenApiDocumentsErrorCodesAreTheTable) {
  const json doc = json::parse(OpenApiDocument());
  std::map<std::string, std::set<int>> statuses;  // response name -> the statuses it is used for
  for (const auto& [path, operations] : doc["paths"].items()) {
    for (const auto& [method, operation] : operations.items()) {
      if (!operation.is_object() || !operation.contains("responses")) continue;
      for (const auto& [status, response] : operation["responses"].items()) {
        if (!response.contains("$ref") || status == "default") continue;
        const std::string ref = response["$ref"];
        statuses[ref.substr(ref.rfind('/') + 1)].insert(std::stoi(status));
      }
    }
  }
  int listed = 0;
  for (const auto& [name, response] : doc["components"]["responses"].items()) {
    if (!statuses.count(name)) continue;
    const std::string head = response["description"].get<std::string>().substr(
        0, response["description"].get<std::string>().find(':'));
    static const std::regex kWord("[a-z][a-z_]*");
    for (auto it = std::sregex_iterator(head.begin(), head.end(), kWord);
         it != std::sregex_iterator(); ++it) {
      if (it->str() == "or") continue;
      const std::optional<ErrorCode> code = CodeFromName(it->str());
      ASSERT_TRUE(code) << name << " lists " << it->str() << ", not in kErrorCodes";
      EXPECT_EQ(statuses[name], std::set<int>{HttpStatus(*code)}) << name << ": " << it->str();
      ++listed;
    }
  }
  EXPECT_GE(listed, 10);
  // A failed step's reasons, and the reasons a job may show.
  const json& finish = doc["paths"]["/api/v1/work/{id}/finish"]["post"]["requestBody"]["content"]
                          ["application/json"]["schema"]["properties"]["reason"]["enum"];
  for (const json& reason : finish) EXPECT_TRUE(CodeFromName(reason.get<std::string>())) << reason;
  for (const json& reason :
       doc["components"]["schemas"]["JobError"]["properties"]["reason"]["examples"]) {
    EXPECT_TRUE(CodeFromName(reason.get<std::string>())) << reason;
  }
}

TEST(Vocabulary, EveryVariantRowIsWhole) {
  for (const learner::Variant& v : learner::Variants()) {
    learner::Config c;
    ASSERT_TRUE(learner::ApplyVariant(v.name, c)) << v.name;
    EXPECT_EQ(c.preload_source, learner::PreloadSourceName(v.preload)) << v.name;
    EXPECT_EQ(c.bc, v.bc) << v.name;
    EXPECT_EQ(c.prior_guidance, v.guidance) << v.name;
    EXPECT_NE(v.figures, 0u) << v.name << " is drawn in no figure";
    EXPECT_TRUE(std::regex_match(std::string(v.color), std::regex("#[0-9a-f]{6}"))) << v.name;
    EXPECT_FALSE(v.doc.empty()) << v.name;
    if (v.paper_peak) {
      EXPECT_TRUE(*v.paper_peak >= 0 && *v.paper_peak <= 1) << v.name;
    }
  }
}

// The dashboard reads variants from GET /api/v1/info: no script names one.
TEST(Vocabulary, TheDashboardHoldsNoCopyOfTheVariants) {
  const std::map<std::string, std::string> scripts = Scripts();
  for (const auto& [file, text] : scripts) {
    for (const std::string& name : VariantNames()) {
      for (const char quote : {'\'', '"', '`'}) {
        const std::string literal = quote + name + quote;
        EXPECT_EQ(text.find(literal), std::string::npos)
            << file << " names the variant " << literal;
      }
    }
  }
  EXPECT_GT(scripts.size(), 5u);
}

// The dashboard reads the kinds, and which fields each allows, from GET /api/v1/info (kinds,
// kind_table): no script lists kinds, or keys a table by them.
TEST(Vocabulary, TheDashboardHoldsNoListOfTheKinds) {
  std::string names;
  for (std::string_view name : kJobKindNames)
    names += (names.empty() ? "" : "|") + std::string(name);
  const std::string quoted = "['\"`](" + names + ")['\"`]";
  const std::regex list("\\[\\s*" + quoted + "\\s*,\\s*" + quoted);  // ['prior', 'target' ...
  const std::regex keyed("\\{\\s*(" + names + ")\\s*:\\s*\\[");      // {prior: [...
  for (const auto& [file, text] : Scripts()) {
    EXPECT_FALSE(std::regex_search(text, list)) << file << " lists job kinds";
    EXPECT_FALSE(std::regex_search(text, keyed)) << file << " keys a table by job kind";
  }
}

// The dashboard shows a job as its kind's row in kind_table says (web/js/model.js: IsStudy,
// Trains, IsEvaluation, LearnsFromPrior), so that a new kind shows as its row says: no script
// compares a kind with a kind's name.
TEST(Vocabulary, TheDashboardComparesNoKindWithAName) {
  std::string names;
  for (std::string_view name : kJobKindNames)
    names += (names.empty() ? "" : "|") + std::string(name);
  const std::string quoted = "['\"`](" + names + ")['\"`]";
  // job.kind === 'eval', (raw.kind ?? spec.kind) !== "ablation", 'target' === j.kind ...
  const std::regex compared("kind\\)?\\s*[!=]==?\\s*" + quoted + "|" + quoted +
                            "\\s*[!=]==?\\s*[\\w.]*kind\\b");
  for (const auto& [file, text] : Scripts()) {
    std::smatch found;
    EXPECT_FALSE(std::regex_search(text, found, compared))
        << file << " compares a kind with a name: " << found.str();
  }
}

}  // namespace
}  // namespace needlerl::server
