#include "server/jobs/json_schema.h"

#include <algorithm>
#include <map>
#include <memory>
#include <regex>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <valijson/adapters/nlohmann_json_adapter.hpp>
#include <valijson/schema.hpp>
#include <valijson/schema_parser.hpp>
#include <valijson/validation_results.hpp>
#include <valijson/validator.hpp>

#include "server/common/json_text.h"
#include "server/store/job_vocab.h"

namespace needlerl::server {

using nlohmann::json;

namespace {

constexpr std::string_view kCommon = "job.common.schema.json";

// The schema of a row of kJobKinds.
std::string SchemaFile(const std::string& kind) { return FindJobKind(kind)->schema(); }

// Every schema parsed, and the job kinds' schemas (a schema per row of kJobKinds) compiled by
// valijson.
struct Compiled {
  std::map<std::string, json, std::less<>> docs;
  std::vector<std::string> kinds;
  std::map<std::string, std::unique_ptr<valijson::Schema>> validators;
};

// A "$ref" names a file of schema/ by its $id ("https://.../schema/job.common.schema.json") or
// its bare name; either way the last path segment is the file.
std::string RefFile(const std::string& uri) {
  const std::string doc = uri.substr(0, uri.find('#'));
  return doc.substr(doc.find_last_of('/') + 1);
}

Compiled Compile() {
  Compiled out;
  for (const EmbeddedSchema& s : EmbeddedSchemas()) {
    out.docs.emplace(std::string(s.name), json::parse(s.text));
  }
  for (const json& kind :
       out.docs.find(kCommon)->second.at("/definitions/kind/enum"_json_pointer)) {
    out.kinds.push_back(kind.get<std::string>());
  }
  using Adapter = valijson::adapters::NlohmannJsonAdapter;
  // A spec's config is the runner's to check (the learner's field table, worded by it), so the
  // validators take any object there; the schema documents that same table
  // (server/jobs/contract.h).
  json relaxed = out.docs.find(kCommon)->second;
  relaxed["definitions"]["config"] = {{"type", "object"}};
  auto fetch = [&out, &relaxed](const std::string& uri) -> const json* {
    if (RefFile(uri) == kCommon) return new json(relaxed);
    auto it = out.docs.find(RefFile(uri));
    return it == out.docs.end() ? nullptr : new json(it->second);
  };
  auto free = [](const json* doc) { delete doc; };
  valijson::SchemaParser parser(valijson::SchemaParser::kDraft7);
  for (const JobKind& row : kJobKinds) {
    const std::string kind(row.name);
    auto schema = std::make_unique<valijson::Schema>();
    parser.populateSchema(Adapter(out.docs.at(SchemaFile(kind))), *schema,
                          std::function<const json*(const std::string&)>(fetch),
                          std::function<void(const json*)>(free));
    out.validators.emplace(kind, std::move(schema));
  }
  return out;
}

const Compiled& Schemas() {
  static const Compiled compiled = Compile();
  return compiled;
}

// --- Wording a failure from the schema ------------------------------------------------------

// A subschema and the file it sits in (a "$ref" without a file part stays in that file).
struct Node {
  const json* schema;
  const json* doc;
};

Node Resolve(Node n) {
  while (n.schema->is_object() && n.schema->contains("$ref")) {
    const std::string ref = (*n.schema)["$ref"];
    const size_t hash = ref.find('#');
    const std::string file = RefFile(ref.substr(0, hash));
    if (!file.empty()) n.doc = &Schemas().docs.at(file);
    const std::string pointer = hash == std::string::npos ? "" : ref.substr(hash + 1);
    n.schema = &n.doc->at(json::json_pointer(pointer));
  }
  return n;
}

std::string Join(const std::vector<std::string>& words, const std::string& by) {
  std::string out;
  for (const std::string& w : words) out += (out.empty() ? "" : by) + w;
  return out;
}

std::string Plain(const json& v) { return v.is_string() ? v.get<std::string>() : v.dump(); }

std::string Describe(Node n);

std::string DescribeNumber(const json& s, const std::string& noun) {
  const bool lo = s.contains("minimum"), hi = s.contains("maximum");
  if (lo && hi) return noun + " in [" + s["minimum"].dump() + ", " + s["maximum"].dump() + "]";
  if (lo) return noun + " >= " + s["minimum"].dump();
  if (hi) return noun + " at most " + s["maximum"].dump();
  return noun;
}

std::string DescribeArray(Node n) {
  const json& s = *n.schema;
  std::string out = s.value("minItems", 0) >= 1 ? "a non-empty array" : "an array";
  if (s.contains("items")) out += " of " + Describe({&s["items"], n.doc});
  std::vector<std::string> notes;
  if (s.contains("maxItems")) notes.push_back("at most " + s["maxItems"].dump());
  if (s.value("uniqueItems", false)) notes.push_back("no repeats");
  return notes.empty() ? out : out + " (" + Join(notes, ", ") + ")";
}

std::string DescribeObject(Node n) {
  const json& s = *n.schema;
  if (!s.contains("required")) return "an object";
  std::vector<std::string> fields;
  for (const json& key : s["required"]) {
    const json* property = s.contains("properties") && s["properties"].contains(key)
                               ? &s["properties"][key.get<std::string>()]
                               : nullptr;
    fields.push_back(key.dump() + ": " + (property ? Describe({property, n.doc}) : "a value"));
  }
  return "{" + Join(fields, ", ") + "}";
}

// What a value must be to satisfy `n`, in words.
std::string Describe(Node n) {
  n = Resolve(n);
  const json& s = *n.schema;
  for (const char* any : {"oneOf", "anyOf"}) {
    if (!s.contains(any)) continue;
    std::vector<std::string> choices;
    for (const json& alternative : s[any]) choices.push_back(Describe({&alternative, n.doc}));
    return Join(choices, " or ");
  }
  if (s.contains("const")) return s["const"].dump();
  if (s.contains("enum")) {
    std::vector<std::string> values;
    for (const json& v : s["enum"]) values.push_back(Plain(v));
    return "one of " + Join(values, ", ");
  }
  const std::string type = s.value("type", "");
  if (type == "integer") return DescribeNumber(s, "an integer");
  if (type == "number") return DescribeNumber(s, "a number");
  if (type == "boolean") return "true or false";
  if (type == "string") {
    return s.contains("maxLength") ? "a string of at most " + s["maxLength"].dump() + " characters"
                                   : "a string";
  }
  if (type == "array") return DescribeArray(n);
  if (type == "object" || s.contains("properties")) return DescribeObject(n);
  return s.value("description", "a valid value");
}

bool TypeFits(const json& s, const json& v) {
  const std::string type = s.value("type", s.contains("properties") ? "object" : "");
  if (type.empty()) return true;
  if (type == "object") return v.is_object();
  if (type == "array") return v.is_array();
  if (type == "integer") return v.is_number_integer();
  if (type == "number") return v.is_number();
  if (type == "string") return v.is_string();
  if (type == "boolean") return v.is_boolean();
  return true;
}

// The alternatives of a oneOf/anyOf `v` was meant for: of a type that fits, and (for objects)
// whose required fields it has. `n` itself when it has no alternatives.
std::vector<Node> Alternatives(Node n, const json& v) {
  n = Resolve(n);
  const json& s = *n.schema;
  const char* any = s.contains("oneOf") ? "oneOf" : s.contains("anyOf") ? "anyOf" : nullptr;
  if (!any) return {n};
  std::vector<Node> out;
  for (const json& alternative : s[any]) {
    Node a = Resolve({&alternative, n.doc});
    if (!TypeFits(*a.schema, v)) continue;
    bool has_required = true;
    for (const json& key : a.schema->value("required", json::array())) {
      has_required &= v.is_object() && v.contains(key.get<std::string>());
    }
    if (has_required) out.push_back(a);
  }
  return out;
}

// The subschema of member `key` of `v` under `n`, if `n` says what it is.
std::optional<Node> Member(Node n, const json& v, const std::string& key) {
  std::vector<Node> candidates = Alternatives(n, v);
  if (candidates.size() != 1) return std::nullopt;
  const json& s = *candidates[0].schema;
  if (v.is_array() && s.contains("items")) return Node{&s["items"], candidates[0].doc};
  if (!v.is_object()) return std::nullopt;
  if (s.contains("properties") && s["properties"].contains(key)) {
    return Node{&s["properties"][key], candidates[0].doc};
  }
  // (Bound to a name: items() of a temporary would outlive it in the loop.)
  const json patterns = s.value("patternProperties", json::object());
  for (const auto& [pattern, sub] : patterns.items()) {
    if (std::regex_search(key, std::regex(pattern))) {
      return Node{&s["patternProperties"][pattern], candidates[0].doc};
    }
  }
  return std::nullopt;
}

std::string Dotted(const std::string& field, const std::string& key) {
  return field.empty() ? key : field + "." + key;
}

// The error for `v` at `field`, which fails `n` at this level (not in a member).
Status ExplainHere(Node n, const json& v, const std::string& field) {
  std::vector<Node> candidates = Alternatives(n, v);
  if (candidates.size() == 1) {
    const json& s = *candidates[0].schema;
    if (v.is_object()) {
      const json properties = s.value("properties", json::object());
      for (const json& key : s.value("required", json::array())) {
        const std::string name = key.get<std::string>();
        if (v.contains(name)) continue;
        const json any = json::object();
        const json* property = properties.contains(name) ? &properties[name] : &any;
        return InvalidSpecError(Dotted(field, name),
                                "is required: " + Describe({property, candidates[0].doc}));
      }
      // Only "additionalProperties": false refuses a member no keyword describes.
      const bool closed = s.contains("additionalProperties") &&
                          s["additionalProperties"].is_boolean() && !s["additionalProperties"];
      for (const auto& [key, value] : v.items()) {
        if (Member(candidates[0], v, key) || !closed) continue;
        std::vector<std::string> known;
        for (const auto& [name, sub] : properties.items()) known.push_back(name);
        return InvalidSpecError(Dotted(field, key),
                                "unknown field; expected one of " + Join(known, ", "));
      }
    }
    if (v.is_array() && s.value("uniqueItems", false)) {
      for (size_t j = 1; j < v.size(); ++j) {
        if (std::find(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(j), v[j]) !=
            v.begin() + static_cast<std::ptrdiff_t>(j)) {
          return InvalidSpecError(Dotted(field, std::to_string(j)), "repeats " + Brief(v[j]));
        }
      }
    }
  }
  return InvalidSpecError(field, "must be " + Describe(candidates.size() == 1 ? candidates[0] : n) +
                                     ", got " + Brief(v));
}

// Member `key` of an object, or element `key` (decimal) of an array; null when there is none.
const json* Child(const json& v, const std::string& key) {
  if (v.is_object()) return v.contains(key) ? &v[key] : nullptr;
  if (!v.is_array() || key.empty() || key.find_first_not_of("0123456789") != std::string::npos) {
    return nullptr;
  }
  const size_t index = std::stoul(key);
  return index < v.size() ? &v[index] : nullptr;
}

// valijson's path of a failure ("<root>", "[prior]", "[train]", ...) as member names.
std::vector<std::string> PathOf(const std::vector<std::string>& context) {
  std::vector<std::string> out;
  for (const std::string& part : context) {
    if (part.size() >= 2 && part.front() == '[' && part.back() == ']') {
      out.push_back(part.substr(1, part.size() - 2));
    }
  }
  return out;
}

}  // namespace

const EmbeddedSchema* FindSchema(std::string_view name) {
  for (const EmbeddedSchema& s : EmbeddedSchemas()) {
    if (s.name == name) return &s;
  }
  return nullptr;
}

const std::vector<std::string>& SchemaKinds() { return Schemas().kinds; }

const json& SchemaValue(std::string_view schema, const std::string& pointer) {
  auto it = Schemas().docs.find(schema);
  if (it == Schemas().docs.end()) throw std::out_of_range("no schema " + std::string(schema));
  try {
    return it->second.at(json::json_pointer(pointer));
  } catch (const json::exception&) {
    throw std::out_of_range("no value at " + pointer + " in " + std::string(schema));
  }
}

Status CheckSpecSchema(const json& spec) {
  const Compiled& compiled = Schemas();
  const std::string kind = spec.at("kind");
  valijson::Validator validator;
  valijson::ValidationResults results;
  valijson::adapters::NlohmannJsonAdapter target(spec);
  if (validator.validate(*compiled.validators.at(kind), target, &results)) return Status::Ok();
  // The deepest failure is the value at fault; the ones above it only say a part failed.
  std::vector<std::string> deepest;
  valijson::ValidationResults::Error error;
  std::string fallback;
  while (results.popError(error)) {
    std::vector<std::string> path = PathOf(error.context);
    if (fallback.empty() || path.size() > deepest.size()) {
      deepest = std::move(path);
      fallback = error.description;
    }
  }
  Node node{&compiled.docs.at(SchemaFile(kind)), &compiled.docs.at(SchemaFile(kind))};
  const json* value = &spec;
  std::string field;
  for (const std::string& key : deepest) {
    const json* member = Child(*value, key);
    std::optional<Node> sub = member ? Member(node, *value, key) : std::nullopt;
    if (!sub) break;
    node = *sub;
    value = member;
    field = Dotted(field, key);
  }
  const Status out = ExplainHere(node, *value, field);
  return out.message().empty() ? InvalidSpecError(out.field(), fallback) : out;
}

}  // namespace needlerl::server
