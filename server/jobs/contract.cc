#include "server/jobs/contract.h"

#include <algorithm>
#include <cctype>
#include <set>
#include <string_view>
#include <vector>

#include "server/store/job_vocab.h"

namespace needlerl::server {

using nlohmann::json;
using nlohmann::ordered_json;

namespace {

constexpr std::string_view kCommon = "job.common.schema.json";
constexpr std::string_view kPrefix = "JobSpec";

bool EndsWith(std::string_view s, std::string_view end) {
  return s.size() >= end.size() && s.substr(s.size() - end.size()) == end;
}

// "max_attempts" → "MaxAttempts".
std::string Camel(std::string_view snake) {
  std::string out;
  bool upper = true;
  for (char c : snake) {
    if (c == '_') {
      upper = true;
      continue;
    }
    out += upper ? static_cast<char>(std::toupper(static_cast<unsigned char>(c))) : c;
    upper = false;
  }
  return out;
}

// Rewrites every "$ref" under `node` from "job.common.schema.json#/definitions/X" (or
// "#/definitions/X" inside the common schema) to the component JobSpecX, collecting the X.
void Rewrite(ordered_json& node, std::set<std::string>& used) {
  if (node.is_array()) {
    for (ordered_json& item : node) Rewrite(item, used);
    return;
  }
  if (!node.is_object()) return;
  for (auto& [key, value] : node.items()) {
    if (key == "$ref" && value.is_string()) {
      const std::string ref = value.get<std::string>();
      const size_t hash = ref.find('#');
      const std::string file = ref.substr(0, hash), pointer = ref.substr(hash + 1);
      if ((file.empty() || EndsWith(file, kCommon)) && pointer.rfind("/definitions/", 0) == 0) {
        const std::string name = pointer.substr(std::string_view("/definitions/").size());
        used.insert(name);
        value = "#/components/schemas/" + std::string(kPrefix) + Camel(name);
      }
    } else {
      Rewrite(value, used);
    }
  }
}

// A schema document as a component: without the draft-07 "$schema" and the served "$id".
ordered_json AsComponent(ordered_json schema, std::set<std::string>& used) {
  schema.erase("$schema");
  schema.erase("$id");
  Rewrite(schema, used);
  return schema;
}

std::string Indented(const std::string& text, const std::string& by) {
  std::string out;
  for (char c : text) {
    out += c;
    if (c == '\n') out += by;
  }
  return out;
}

// The kinds as OpenAPI components (server/store/job_vocab.h's table): JobKind, JobRunKind (the
// kinds a worker runs), JobOfKind (one of <Kind>Job: a job's kind, spec and result).
ordered_json KindComponents() {
  ordered_json all = ordered_json::array(), runs = ordered_json::array();
  ordered_json one_of = ordered_json::array(), members = ordered_json::object();
  for (const JobKind& kind : kJobKinds) {
    const std::string name(kind.name), member = Camel(name) + "Job";
    all.push_back(name);
    if (kind.runs()) runs.push_back(name);
    one_of.push_back({{"$ref", "#/components/schemas/" + member}});
    members[member] = {
        {"type", "object"},
        {"description", std::string(kind.doc) + " Its kind, spec and result."},
        {"required", {"kind", "spec", "result"}},
        {"properties",
         {{"kind", {{"const", name}}},
          {"spec", {{"$ref", "#/components/schemas/" + std::string(kPrefix) + Camel(name)}}},
          {"result",
           {{"oneOf",
             {{{"$ref", "#/components/schemas/" + std::string(kind.result)}},
              {{"type", "null"}}}}}}}}};
  }
  ordered_json out = {
      {"JobKind", {{"enum", all}}},
      {"JobRunKind",
       {{"description", "The kinds a worker runs (the others are summarised from their children)."},
        {"enum", runs}}},
      {"JobOfKind",
       {{"description",
         "A job's kind with the spec and result of that kind (each member's `kind` is a constant, "
         "so a client narrows on it). `spec` is the spec as stored: the one submitted, validated, "
         "with its defaults filled in (posted again, it makes the same job). `result` is what the "
         "job produced, null until it succeeded (a failed job may hold what there is of it); on "
         "the Slurm executor it also lists in `slurm` every Slurm job that ran an attempt, and a "
         "job that failed out_of_memory has `max_rss_bytes`."},
        {"oneOf", one_of}}}};
  for (auto& [name, schema] : members.items()) out[name] = schema;
  return out;
}

}  // namespace

ordered_json KindEnum() {
  ordered_json names = ordered_json::array();
  for (std::string_view name : kJobKindNames) names.push_back(name);
  return names;
}

json EnforcedConfigFields(const learner::Config& defaults, const SpecLimits& limits) {
  json rows = learner::ConfigFieldsJson(defaults);
  for (json& row : rows) {
    const std::string name = row["name"];
    if (!row.contains("minimum")) continue;
    double lo = row["minimum"], hi = row["maximum"];
    if (EndsWith(name, "steps")) hi = std::min(hi, static_cast<double>(limits.max_config_steps));
    if (name == "checkpoint_every") {
      lo = std::max(lo, static_cast<double>(limits.min_checkpoint_every));
    }
    if (row["type"] == "integer") {
      row["minimum"] = static_cast<int64_t>(lo);
      row["maximum"] = static_cast<int64_t>(hi);
    } else {
      row["minimum"] = lo;
      row["maximum"] = hi;
    }
  }
  return rows;
}

ordered_json ConfigSchema(const SpecLimits& limits) {
  ordered_json properties = ordered_json::object();
  for (const json& row : EnforcedConfigFields(learner::DefaultConfig(), limits)) {
    ordered_json field = {{"type", row["type"]}};
    if (row.contains("enum")) field["enum"] = row["enum"];
    if (row.contains("minimum")) {
      field["minimum"] = row["minimum"];
      field["maximum"] = row["maximum"];
    }
    std::string doc = row["doc"];
    const std::string name = row["name"];
    if (EndsWith(name, "steps") && row["maximum"] == limits.max_config_steps) {
      doc += " (at most " + std::to_string(limits.max_config_steps) + " on this server)";
    }
    if (name == "checkpoint_every") {
      doc += " (at least " + std::to_string(limits.min_checkpoint_every) +
             " on this server: every checkpoint is a file on disk; GET /api/v1/info, "
             "limits.checkpoint_every)";
    }
    field["description"] = doc;
    properties[row["name"].get<std::string>()] = std::move(field);
  }
  return {{"type", "object"},
          {"description",
           "hyperparameter overrides (learner.md): every field of the learner's config with the "
           "range this server enforces, made from learner/config.cc's table by needlerl-contract "
           "(GET /api/v1/info lists the same, with the fast preset's defaults); a field left out "
           "takes its preset's value, and a target's variant sets preload_source, prior_guidance "
           "and bc"},
          {"additionalProperties", false},
          {"properties", std::move(properties)}};
}

ordered_json BundledJobSchemas(const std::map<std::string, ordered_json>& docs) {
  const ordered_json& common = docs.at(std::string(kCommon));
  std::set<std::string> used;
  ordered_json kinds = ordered_json::object();
  ordered_json one_of = ordered_json::array(), mapping = ordered_json::object();
  for (const JobKind& kind : kJobKinds) {
    const std::string name = std::string(kPrefix) + Camel(kind.name);
    kinds[name] = AsComponent(docs.at(kind.schema()), used);
    one_of.push_back({{"$ref", "#/components/schemas/" + name}});
    mapping[std::string(kind.name)] = "#/components/schemas/" + name;
  }
  // The definitions the kinds use, and those these use in turn, in the common schema's order.
  std::map<std::string, ordered_json> definitions;
  for (;;) {
    std::vector<std::string> todo;
    for (const std::string& name : used) {
      if (!definitions.count(name)) todo.push_back(name);
    }
    if (todo.empty()) break;
    for (const std::string& name : todo) {
      definitions[name] = AsComponent(common.at("definitions").at(name), used);
    }
  }
  ordered_json out = {
      {std::string(kPrefix),
       {{"description",
         "A job spec as POST /api/v1/jobs takes it, one schema per kind (the JSON Schemas served "
         "under /api/v1/schemas/, bundled here by needlerl-contract)."},
        {"oneOf", one_of},
        {"discriminator", {{"propertyName", "kind"}, {"mapping", mapping}}}}}};
  for (auto& [name, schema] : kinds.items()) out[name] = schema;
  for (const auto& [name, schema] : common.at("definitions").items()) {
    if (definitions.count(name)) out[std::string(kPrefix) + Camel(name)] = definitions[name];
  }
  const ordered_json kinds_own = KindComponents();
  for (const auto& [name, schema] : kinds_own.items()) out[name] = schema;
  return out;
}

Result<std::string> SpliceComponents(const std::string& openapi_text,
                                     const ordered_json& components) {
  const std::string marker = "\n      \"" + std::string(kPrefix) + "\": {";
  const std::string tail = "\n    }\n  }\n}\n";
  if (!EndsWith(openapi_text, tail)) {
    return InternalError(
        "openapi.json: expected components/schemas to be the document's last member, its text "
        "ending in \"\\n    }\\n  }\\n}\\n\"");
  }
  const size_t start = openapi_text.find(marker);
  const std::string head = start == std::string::npos
                               ? openapi_text.substr(0, openapi_text.size() - tail.size()) + ","
                               : openapi_text.substr(0, start);
  std::string block;
  for (const auto& [name, schema] : components.items()) {
    if (!block.empty()) block += ",";
    block += "\n      " + json(name).dump() + ": " + Indented(schema.dump(2), "      ");
  }
  std::string out = head + block + tail;
  const ordered_json parsed = ordered_json::parse(out, nullptr, /*allow_exceptions=*/false);
  if (parsed.is_discarded()) return InternalError("openapi.json: the spliced text is not JSON");
  for (const auto& [name, schema] : components.items()) {
    if (parsed["components"]["schemas"][name] != schema) {
      return InternalError("openapi.json: components/schemas/" + name + " did not splice");
    }
  }
  return out;
}

}  // namespace needlerl::server
