#include "server/spec.h"

#include <algorithm>
#include <cstdint>
#include <string>
#include <utility>

#include "server/json_body.h"

namespace needlerl::server {

using nlohmann::json;

namespace {

// Thrown inside this file only; ValidateSpec returns it as a SpecError.
struct SpecFault {
  std::string field;
  std::string message;
};

[[noreturn]] void Fault(const std::string& field, const std::string& message) {
  throw SpecFault{field, message};
}

std::string Join(const std::vector<std::string>& words) {
  std::string out;
  for (const std::string& w : words) out += (out.empty() ? "" : ", ") + w;
  return out;
}

void CheckKeys(const json& obj, const std::vector<std::string>& allowed,
               const std::string& prefix) {
  for (const auto& [key, value] : obj.items()) {
    if (std::find(allowed.begin(), allowed.end(), key) == allowed.end()) {
      Fault(prefix + key, "unknown field; expected one of " + Join(allowed));
    }
  }
}

int64_t GetInt(const json& obj, const std::string& key, int64_t lo, int64_t hi,
               std::optional<int64_t> fallback, const std::string& field) {
  if (!obj.contains(key)) {
    if (!fallback)
      Fault(field,
            "is required (an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "])");
    return *fallback;
  }
  const json& v = obj[key];
  std::string expected = "must be an integer in [" + std::to_string(lo) + ", " +
                         std::to_string(hi) + "], got " + Brief(v);
  if (!v.is_number_integer()) Fault(field, expected);
  int64_t value =
      v.is_number_unsigned() && v.get<uint64_t>() > INT64_MAX ? hi + 1 : v.get<int64_t>();
  if (value < lo || value > hi) Fault(field, expected);
  return value;
}

int64_t GetInt(const json& arr, size_t index, int64_t lo, int64_t hi,
               std::optional<int64_t> fallback, const std::string& field) {
  json wrapper = {{"v", arr[index]}};
  return GetInt(wrapper, "v", lo, hi, fallback, field);
}

std::string GetString(const json& obj, const std::string& key, size_t max_chars,
                      const std::string& field) {
  if (!obj.contains(key)) return "";
  const json& v = obj[key];
  if (!v.is_string()) Fault(field, "must be a string, got " + Brief(v));
  std::string s = v.get<std::string>();
  if (s.size() > max_chars) {
    Fault(field, "must be at most " + std::to_string(max_chars) + " characters, got " +
                     std::to_string(s.size()));
  }
  return s;
}

const std::vector<std::string> kCommonKeys = {"kind", "name", "priority", "max_attempts",
                                              "depends_on"};

std::vector<std::string> With(std::vector<std::string> keys, std::vector<std::string> more) {
  keys.insert(keys.end(), more.begin(), more.end());
  return keys;
}

// Fills the server fields every kind shares into `job` and its normalized spec.
NewJob Common(const json& spec, const std::string& kind, const SpecLimits& limits) {
  NewJob job;
  job.kind = kind;
  job.name = GetString(spec, "name", limits.max_name_chars, "name");
  job.priority = static_cast<int>(
      GetInt(spec, "priority", -limits.max_priority, limits.max_priority, 0, "priority"));
  job.max_attempts =
      static_cast<int>(GetInt(spec, "max_attempts", 1, limits.max_attempts, 3, "max_attempts"));
  if (spec.contains("depends_on")) {
    const json& deps = spec["depends_on"];
    if (!deps.is_array()) Fault("depends_on", "must be an array of job ids, got " + Brief(deps));
    if (deps.size() > static_cast<size_t>(limits.max_depends_on)) {
      Fault("depends_on", "must list at most " + std::to_string(limits.max_depends_on) + " jobs");
    }
    for (size_t i = 0; i < deps.size(); ++i) {
      job.depends_on.push_back(
          GetInt(deps, i, 1, INT64_MAX, std::nullopt, "depends_on." + std::to_string(i)));
    }
  }
  job.spec = {{"kind", kind},
              {"name", job.name},
              {"priority", job.priority},
              {"max_attempts", job.max_attempts},
              {"depends_on", job.depends_on}};
  return job;
}

// Hands the learning part to the runner and checks the server's own size limits on the result.
json NormalizeLearning(const json& learning, const JobRunner& runner, const SpecLimits& limits,
                       const std::string& field_prefix) {
  auto normalized = runner.Normalize(learning);
  if (auto* error = std::get_if<SpecError>(&normalized)) {
    Fault(field_prefix + error->field, error->message);
  }
  json out = std::get<json>(std::move(normalized));
  if (out.contains("config") && out["config"].is_object() &&
      out["config"].contains("checkpoint_every")) {
    const json& every = out["config"]["checkpoint_every"];
    if (every.is_number() &&
        every.get<double>() < static_cast<double>(limits.min_checkpoint_every)) {
      Fault(field_prefix + "config.checkpoint_every",
            "must be at least " + std::to_string(limits.min_checkpoint_every) +
                " on this server (every checkpoint is a file on disk), got " + Brief(every));
    }
  }
  if (out.contains("config") && out["config"].is_object()) {
    for (const auto& [key, value] : out["config"].items()) {
      bool is_steps = key.size() >= 5 && key.compare(key.size() - 5, 5, "steps") == 0;
      if (is_steps && value.is_number() && value.get<double>() > limits.max_config_steps) {
        Fault(field_prefix + "config." + key, "must be at most " +
                                                  std::to_string(limits.max_config_steps) +
                                                  " on this server, got " + Brief(value));
      }
    }
  }
  return out;
}

json PickLearning(const json& spec, const std::string& stage,
                  const std::vector<std::string>& keys) {
  json learning = {{"stage", stage}};
  for (const std::string& key : keys) {
    if (spec.contains(key)) learning[key] = spec[key];
  }
  return learning;
}

// A reference to a prior: {"job": id} (which the job then depends on) or {"checkpoint": id}.
json PriorReference(const json& ref, const SpecContext& context, NewJob* job, bool allow_train) {
  if (!ref.is_object() || ref.size() != 1) {
    Fault("prior", std::string("must be an object with exactly one of \"job\", \"checkpoint\"") +
                       (allow_train ? ", \"train\"" : "") + ", got " + Brief(ref));
  }
  if (ref.contains("job")) {
    int64_t id = GetInt(ref, "job", 1, INT64_MAX, std::nullopt, "prior.job");
    auto kind = context.job_kind(id);
    if (!kind) Fault("prior.job", "job " + std::to_string(id) + " does not exist");
    if (*kind != "prior") {
      Fault("prior.job", "job " + std::to_string(id) + " is a " + *kind + " job, expected a prior");
    }
    if (std::find(job->depends_on.begin(), job->depends_on.end(), id) == job->depends_on.end()) {
      job->depends_on.push_back(id);
    }
    return {{"job", id}};
  }
  if (ref.contains("checkpoint")) {
    int64_t id = GetInt(ref, "checkpoint", 1, INT64_MAX, std::nullopt, "prior.checkpoint");
    if (!context.checkpoint_exists(id)) {
      Fault("prior.checkpoint", "checkpoint " + std::to_string(id) + " does not exist");
    }
    return {{"checkpoint", id}};
  }
  if (allow_train && ref.contains("train")) return nullptr;  // the caller expands it
  Fault("prior." + ref.begin().key(), allow_train
                                          ? "unknown field; expected one of job, checkpoint, train"
                                          : "unknown field; expected one of job, checkpoint");
}

ValidatedSpec Prior(const json& spec, const JobRunner& runner, const SpecLimits& limits) {
  CheckKeys(spec, With(kCommonKeys, {"preset", "seed", "task", "config"}), "");
  ValidatedSpec out{Common(spec, "prior", limits), {}};
  out.root.spec.update(NormalizeLearning(
      PickLearning(spec, "prior", {"preset", "seed", "task", "config"}), runner, limits, ""));
  return out;
}

ValidatedSpec Target(const json& spec, const JobRunner& runner, const SpecContext& context,
                     const SpecLimits& limits) {
  CheckKeys(spec, With(kCommonKeys, {"prior", "preset", "seed", "variant", "config"}), "");
  ValidatedSpec out{Common(spec, "target", limits), {}};
  if (!spec.contains("prior")) {
    Fault("prior", "is required: {\"job\": id} of a prior job or {\"checkpoint\": id}");
  }
  json prior = PriorReference(spec["prior"], context, &out.root, false);
  out.root.spec["depends_on"] = out.root.depends_on;
  out.root.spec["prior"] = prior;
  out.root.spec.update(NormalizeLearning(
      PickLearning(spec, "target", {"preset", "seed", "variant", "config"}), runner, limits, ""));
  return out;
}

ValidatedSpec Eval(const json& spec, const JobRunner& runner, const SpecContext& context,
                   const SpecLimits& limits) {
  CheckKeys(
      spec,
      With(kCommonKeys, {"checkpoint", "episodes", "record_episodes", "preset", "seed", "config"}),
      "");
  ValidatedSpec out{Common(spec, "eval", limits), {}};
  int64_t checkpoint = GetInt(spec, "checkpoint", 1, INT64_MAX, std::nullopt, "checkpoint");
  if (!context.checkpoint_exists(checkpoint)) {
    Fault("checkpoint", "checkpoint " + std::to_string(checkpoint) + " does not exist");
  }
  out.root.spec["checkpoint"] = checkpoint;
  out.root.spec["episodes"] =
      GetInt(spec, "episodes", 1, limits.max_eval_episodes, 100, "episodes");
  out.root.spec["record_episodes"] =
      GetInt(spec, "record_episodes", 0, limits.max_record_episodes, 3, "record_episodes");
  out.root.spec.update(NormalizeLearning(PickLearning(spec, "eval", {"preset", "seed", "config"}),
                                         runner, limits, ""));
  return out;
}

std::vector<std::string> Variants(const json& spec) {
  if (!spec.contains("variants")) Fault("variants", "is required: a non-empty array of variants");
  const json& v = spec["variants"];
  if (!v.is_array() || v.empty()) Fault("variants", "must be a non-empty array, got " + Brief(v));
  std::vector<std::string> out;
  for (size_t i = 0; i < v.size(); ++i) {
    std::string field = "variants." + std::to_string(i);
    if (!v[i].is_string()) Fault(field, "must be a string, got " + Brief(v[i]));
    if (std::find(out.begin(), out.end(), v[i].get<std::string>()) != out.end()) {
      Fault(field, "repeats " + Brief(v[i]));
    }
    out.push_back(v[i].get<std::string>());
  }
  return out;
}

std::vector<int64_t> Seeds(const json& spec, const SpecLimits& limits) {
  if (!spec.contains("seeds") || spec["seeds"].is_number()) {
    int64_t n = GetInt(spec, "seeds", 1, limits.max_seeds, 3, "seeds");
    std::vector<int64_t> out;
    for (int64_t i = 0; i < n; ++i) out.push_back(i);
    return out;
  }
  const json& s = spec["seeds"];
  if (!s.is_array() || s.empty() || s.size() > static_cast<size_t>(limits.max_seeds)) {
    Fault("seeds", "must be a count or a non-empty array of at most " +
                       std::to_string(limits.max_seeds) + " seeds, got " + Brief(s));
  }
  std::vector<int64_t> out;
  for (size_t i = 0; i < s.size(); ++i) {
    int64_t seed = GetInt(s, i, 0, INT32_MAX, std::nullopt, "seeds." + std::to_string(i));
    if (std::find(out.begin(), out.end(), seed) != out.end()) {
      Fault("seeds." + std::to_string(i), "repeats " + std::to_string(seed));
    }
    out.push_back(seed);
  }
  return out;
}

// An ablation: an optional prior of its own, then one target per variant × seed depending on it.
ValidatedSpec Ablation(const json& spec, const JobRunner& runner, const SpecContext& context,
                       const SpecLimits& limits) {
  CheckKeys(spec, With(kCommonKeys, {"variants", "seeds", "prior", "preset", "config"}), "");
  ValidatedSpec out{Common(spec, "ablation", limits), {}};
  std::vector<std::string> variants = Variants(spec);
  std::vector<int64_t> seeds = Seeds(spec, limits);
  if (variants.size() * seeds.size() > static_cast<size_t>(limits.max_runs)) {
    Fault("variants", "variants × seeds must be at most " + std::to_string(limits.max_runs) +
                          ", got " + std::to_string(variants.size() * seeds.size()));
  }
  json prior_spec = spec.value("prior", json{{"train", json::object()}});
  NewJob target_template;  // carries the dependency a {"job": id} prior adds
  json prior = PriorReference(prior_spec, context, &target_template, true);
  target_template.depends_on.insert(target_template.depends_on.end(), out.root.depends_on.begin(),
                                    out.root.depends_on.end());
  if (prior.is_null()) {
    const json& train = prior_spec["train"];
    if (!train.is_object()) Fault("prior.train", "must be an object, got " + Brief(train));
    CheckKeys(train, {"preset", "seed", "config"}, "prior.train.");
    NewJob child = Common(json::object(), "prior", limits);
    child.name = out.root.name + "/prior";
    child.spec["name"] = child.name;
    child.priority = out.root.priority;
    child.max_attempts = out.root.max_attempts;
    child.depends_on = out.root.depends_on;
    child.spec.update(NormalizeLearning(PickLearning(train, "prior", {"preset", "seed", "config"}),
                                        runner, limits, "prior.train."));
    child.spec["priority"] = child.priority;
    child.spec["max_attempts"] = child.max_attempts;
    child.spec["depends_on"] = child.depends_on;
    prior = {{"train", LearningPart(child.spec)}};
    out.children.push_back(std::move(child));
  }
  // Seed-major: every variant's first seed queues before any second seed, so a study cut short
  // (or read while it runs) compares all its variants.
  for (int64_t seed : seeds) {
    for (size_t v = 0; v < variants.size(); ++v) {
      json learning = PickLearning(spec, "target", {"preset", "config"});
      learning["variant"] = variants[v];
      learning["seed"] = seed;
      json normalized;
      try {
        normalized = NormalizeLearning(learning, runner, limits, "");
      } catch (const SpecFault& fault) {
        Fault(fault.field == "variant" ? "variants." + std::to_string(v) : fault.field,
              fault.message);
      }
      std::string name = out.root.name + "/" + variants[v] + "/seed" + std::to_string(seed);
      NewJob child = Common(json::object(), "target", limits);
      child.name = name;
      child.spec["name"] = name;
      child.priority = out.root.priority;
      child.max_attempts = out.root.max_attempts;
      child.depends_on = target_template.depends_on;
      child.spec.update(normalized);
      child.spec["priority"] = child.priority;
      child.spec["max_attempts"] = child.max_attempts;
      child.spec["depends_on"] = child.depends_on;
      child.spec["prior"] = prior.contains("train") ? json{{"job", nullptr}} : prior;
      if (prior.contains("train")) {
        child.sibling_deps = {0};
        child.prior_sibling = 0;
      }
      if (out.root.spec.find("preset") == out.root.spec.end()) {
        out.root.spec["preset"] = normalized.value("preset", json());
        out.root.spec["config"] = normalized.value("config", json::object());
      }
      out.children.push_back(std::move(child));
    }
  }
  out.root.spec["variants"] = variants;
  out.root.spec["seeds"] = seeds;
  out.root.spec["prior"] = prior;
  return out;
}

}  // namespace

std::variant<ValidatedSpec, SpecError> ValidateSpec(const json& spec, const JobRunner& runner,
                                                    const SpecContext& context,
                                                    const SpecLimits& limits) {
  try {
    if (!spec.is_object()) Fault("", "a job spec must be a JSON object, got " + Brief(spec));
    if (!spec.contains("kind") || !spec["kind"].is_string()) {
      Fault("kind", "is required: one of prior, target, ablation, eval");
    }
    std::string kind = spec["kind"];
    if (kind == "prior") return Prior(spec, runner, limits);
    if (kind == "target") return Target(spec, runner, context, limits);
    if (kind == "eval") return Eval(spec, runner, context, limits);
    if (kind == "ablation") return Ablation(spec, runner, context, limits);
    Fault("kind", "must be one of prior, target, ablation, eval, got \"" + kind + "\"");
  } catch (const SpecFault& fault) {
    return SpecError{fault.field, fault.message};
  }
}

json LearningPart(const json& normalized) {
  json out = json::object();
  for (const char* key : {"stage", "preset", "seed", "variant", "task", "config"}) {
    if (normalized.contains(key)) out[key] = normalized[key];
  }
  return out;
}

}  // namespace needlerl::server
