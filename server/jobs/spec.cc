#include "server/jobs/spec.h"

#include <algorithm>
#include <cstdint>
#include <string>
#include <utility>

#include "server/common/json_text.h"
#include "server/jobs/json_schema.h"
#include "server/store/job_vocab.h"

namespace needlerl::server {

using nlohmann::json;

namespace {

// Thrown inside this file only (the checks run deep in the spec's parts); ValidateSpec returns
// its error.
struct SpecFault {
  Status error;
};

[[noreturn]] void Fault(const std::string& field, const std::string& message) {
  throw SpecFault{InvalidSpecError(field, message)};
}

// The server fields every kind shares, into `job` and its normalized spec (the schema has
// checked their types and ranges; the defaults are the schema's).
NewJob Common(const json& spec, const std::string& kind) {
  NewJob job;
  job.kind = kind;
  job.name = spec.value("name", "");
  job.priority = spec.value("priority", 0);
  job.max_attempts = spec.value("max_attempts", 3);
  job.depends_on = spec.value("depends_on", std::vector<int64_t>{});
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
  Result<json> normalized = runner.Normalize(learning);
  if (!normalized.ok()) throw SpecFault{normalized.status().WithFieldPrefix(field_prefix)};
  json out = std::move(normalized).value();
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

// A reference to a prior: {"job": id} (which the job then depends on) or {"checkpoint": id};
// null for {"train": {...}}, which the caller expands. The schema has checked its shape.
json PriorReference(const json& ref, const SpecContext& context, NewJob* job) {
  if (ref.contains("job")) {
    const int64_t id = ref["job"];
    auto kind = context.job_kind(id);
    if (!kind) Fault("prior.job", "job " + std::to_string(id) + " does not exist");
    if (*kind != job_kind::kPrior) {
      Fault("prior.job", "job " + std::to_string(id) + " is a " + *kind + " job, expected a prior");
    }
    if (std::find(job->depends_on.begin(), job->depends_on.end(), id) == job->depends_on.end()) {
      job->depends_on.push_back(id);
    }
    return {{"job", id}};
  }
  if (ref.contains("checkpoint")) {
    // A target starts from a prior's checkpoint only: a target's would fail when it runs.
    const int64_t id = ref["checkpoint"];
    const std::optional<std::string> kind = context.checkpoint_job_kind(id);
    if (!kind) Fault("prior.checkpoint", "checkpoint " + std::to_string(id) + " does not exist");
    if (*kind != job_kind::kPrior) {
      Fault("prior.checkpoint", "checkpoint " + std::to_string(id) + " is a " + *kind +
                                    " job's, expected a prior's checkpoint");
    }
    return {{"checkpoint", id}};
  }
  return nullptr;
}

// The learning part's keys a kind's spec may carry ("stage" and "task" as a normalized spec
// read back has them).
const std::vector<std::string> kLearningKeys = {"stage",   "preset", "seed",
                                                "variant", "task",   "config"};

// A job that runs (every kind but an ablation): its inputs' references checked and normalized as
// its row says, then its learning part for its row's stage.
ValidatedSpec Run(const json& spec, const JobKind& kind, const JobRunner& runner,
                  const SpecContext& context, const SpecLimits& limits) {
  ValidatedSpec out{Common(spec, std::string(kind.name)), {}};
  if (kind.inputs == KindInputs::kPrior) {
    json prior = PriorReference(spec["prior"], context, &out.root);
    out.root.spec["depends_on"] = out.root.depends_on;
    out.root.spec["prior"] = prior;
  }
  if (kind.inputs == KindInputs::kCheckpoint) {
    const int64_t checkpoint = spec["checkpoint"];
    if (!context.checkpoint_job_kind(checkpoint)) {
      Fault("checkpoint", "checkpoint " + std::to_string(checkpoint) + " does not exist");
    }
    out.root.spec["checkpoint"] = checkpoint;
    out.root.spec["episodes"] = spec.value("episodes", kDefaultEvalEpisodes);
    out.root.spec["record_episodes"] = spec.value("record_episodes", kDefaultRecordEpisodes);
  }
  const json learning = NormalizeLearning(
      PickLearning(spec, std::string(kind.stage), kLearningKeys), runner, limits, "");
  if (kind.counts_steps) out.root.steps_total = runner.TotalSteps(learning);
  out.root.spec.update(learning);
  return out;
}

// An ablation's seeds: a count n (seeds 0..n-1, default 3) or the list.
std::vector<int64_t> Seeds(const json& spec) {
  const json seeds = spec.value("seeds", json(3));
  if (seeds.is_array()) return seeds.get<std::vector<int64_t>>();
  std::vector<int64_t> out(seeds.get<size_t>());
  for (size_t i = 0; i < out.size(); ++i) out[i] = static_cast<int64_t>(i);
  return out;
}

// A job an ablation queues: it shares the ablation's priority and attempts, and counts the
// runner's TotalSteps of its normalized spec when its kind counts steps.
NewJob Child(const NewJob& root, const std::string& kind, const std::string& name,
             const json& normalized, std::vector<int64_t> depends_on, const JobRunner& runner) {
  NewJob child = Common(json::object(), kind);
  if (FindJobKind(kind)->counts_steps) child.steps_total = runner.TotalSteps(normalized);
  child.name = name;
  child.priority = root.priority;
  child.max_attempts = root.max_attempts;
  child.depends_on = std::move(depends_on);
  child.spec.update(normalized);
  child.spec["name"] = child.name;
  child.spec["priority"] = child.priority;
  child.spec["max_attempts"] = child.max_attempts;
  child.spec["depends_on"] = child.depends_on;
  return child;
}

// The prior an ablation trains itself ({"prior": {"train": {...}}}), as its first child.
json TrainedPrior(const json& train, const JobRunner& runner, const SpecLimits& limits,
                  ValidatedSpec* out) {
  json normalized =
      NormalizeLearning(PickLearning(train, "prior", {"stage", "preset", "seed", "task", "config"}),
                        runner, limits, "prior.train.");
  out->children.push_back(Child(out->root, std::string(job_kind::kPrior), out->root.name + "/prior",
                                normalized, out->root.depends_on, runner));
  return {{"train", LearningPart(normalized)}};
}

// An ablation: an optional prior of its own, then one target per variant × seed depending on it.
ValidatedSpec Ablation(const json& spec, const JobRunner& runner, const SpecContext& context,
                       const SpecLimits& limits) {
  ValidatedSpec out{Common(spec, std::string(job_kind::kAblation)), {}};
  const auto variants = spec["variants"].get<std::vector<std::string>>();
  const std::vector<int64_t> seeds = Seeds(spec);
  if (variants.size() * seeds.size() > static_cast<size_t>(limits.max_runs)) {
    Fault("variants", "variants × seeds must be at most " + std::to_string(limits.max_runs) +
                          ", got " + std::to_string(variants.size() * seeds.size()));
  }
  const json prior_spec = spec.value("prior", json{{"train", json::object()}});
  NewJob target_template;  // carries the dependency a {"job": id} prior adds
  json prior = PriorReference(prior_spec, context, &target_template);
  target_template.depends_on.insert(target_template.depends_on.end(), out.root.depends_on.begin(),
                                    out.root.depends_on.end());
  if (prior.is_null()) prior = TrainedPrior(prior_spec["train"], runner, limits, &out);
  const bool sibling_prior = prior.contains("train");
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
        if (fault.error.field() != "variant") throw;
        Fault("variants." + std::to_string(v), fault.error.message());
      }
      const std::string name = out.root.name + "/" + variants[v] + "/seed" + std::to_string(seed);
      NewJob child = Child(out.root, std::string(job_kind::kTarget), name, normalized,
                           target_template.depends_on, runner);
      child.spec["prior"] = sibling_prior ? json{{"job", nullptr}} : prior;
      if (sibling_prior) {
        child.sibling_deps = {0};
        child.sibling_refs = {{"/prior", 0}};  // its own prior: the first child
      }
      if (!out.root.spec.contains("preset")) out.root.spec["preset"] = normalized["preset"];
      out.children.push_back(std::move(child));
    }
  }
  // The overrides every run applies over its variant (each run's spec holds its whole config):
  // the normalized config of one variant would, posted back, force it on all of them.
  out.root.spec["config"] = spec.value("config", json::object());
  out.root.spec["variants"] = variants;
  out.root.spec["seeds"] = seeds;
  out.root.spec["prior"] = prior;
  return out;
}

}  // namespace

Result<ValidatedSpec> ValidateSpec(const json& spec, const JobRunner& runner,
                                   const SpecContext& context, const SpecLimits& limits) {
  try {
    if (!spec.is_object()) Fault("", "a job spec must be a JSON object, got " + Brief(spec));
    if (!spec.contains("kind") || !spec["kind"].is_string()) {
      Fault("kind", "is required: one of " + Listed(kJobKindNames));
    }
    const std::string name = spec["kind"];
    const JobKind* kind = FindJobKind(name);
    if (!kind) Fault("kind", "must be one of " + Listed(kJobKindNames) + ", got \"" + name + "\"");
    if (Status error = CheckSpecSchema(spec); !error.ok()) return error;
    if (!kind->runs()) return Ablation(spec, runner, context, limits);
    return Run(spec, *kind, runner, context, limits);
  } catch (const SpecFault& fault) {
    return fault.error;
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
