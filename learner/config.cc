#include "learner/config.h"

#include <cmath>
#include <sstream>
#include <vector>

#include "learner/variants.h"
#include "sim/env.h"

namespace needlerl::learner {
namespace {

// One field: its name, where it lives (exactly one member pointer is set), its allowed closed
// range (numbers) or values (strings), and what it means. The one declaration of each field's
// meaning and range: the JSON parser, /info (ConfigFieldsJson) and the errors read it.
struct Field {
  const char* name;
  int64_t Config::*integer = nullptr;
  double Config::*real = nullptr;
  double lo = 0;
  double hi = 0;
  bool Config::*flag = nullptr;
  std::string Config::*text = nullptr;
  std::vector<std::string> choices = {};
  const char* doc = "";
};

// The table (namespace scope: a table, not a function's body; built before main from
// constant data only).
const std::vector<Field> kFields = {
    {.name = "total_steps",
     .integer = &Config::total_steps,
     .lo = 1,
     .hi = 1e9,
     .doc = "environment steps in all, preload included"},
    {.name = "preload_steps",
     .integer = &Config::preload_steps,
     .lo = 0,
     .hi = 1e8,
     .doc = "random-action steps stored before learning starts"},
    {.name = "buffer_capacity",
     .integer = &Config::buffer_capacity,
     .lo = 1000,
     .hi = 1e8,
     .doc = "replay capacity in steps (oldest episodes dropped whole)"},
    {.name = "random_eps",
     .real = &Config::random_eps,
     .lo = 0,
     .hi = 1,
     .doc = "probability of a uniform random action when exploring"},
    {.name = "exploration_noise",
     .real = &Config::exploration_noise,
     .lo = 0,
     .hi = 10,
     .doc = "σ of the Gaussian action noise, in action bounds"},
    {.name = "batch_size",
     .integer = &Config::batch_size,
     .lo = 1,
     .hi = 65536,
     .doc = "samples per TD3 update"},
    {.name = "updates_per_step",
     .real = &Config::updates_per_step,
     .lo = 0,
     .hi = 64,
     .doc = "update-to-data ratio: TD3 updates per environment step"},
    {.name = "her_k",
     .integer = &Config::her_k,
     .lo = 0,
     .hi = 64,
     .doc = "HER ratio k: future_p = 1 − 1/(1 + k)"},
    {.name = "hidden_layers",
     .integer = &Config::hidden_layers,
     .lo = 1,
     .hi = 8,
     .doc = "hidden layers of actor and critics"},
    {.name = "hidden_units",
     .integer = &Config::hidden_units,
     .lo = 1,
     .hi = 4096,
     .doc = "units per hidden layer"},
    {.name = "actor_lr",
     .real = &Config::actor_lr,
     .lo = 1e-8,
     .hi = 1,
     .doc = "Adam learning rate of the actor"},
    {.name = "critic_lr",
     .real = &Config::critic_lr,
     .lo = 1e-8,
     .hi = 1,
     .doc = "Adam learning rate of the critics"},
    {.name = "gamma", .real = &Config::gamma, .lo = 0, .hi = 0.9999, .doc = "discount"},
    {.name = "tau",
     .real = &Config::tau,
     .lo = 0,
     .hi = 1,
     .doc = "Polyak rate: target ← (1 − τ) target + τ online"},
    {.name = "policy_delay",
     .integer = &Config::policy_delay,
     .lo = 1,
     .hi = 100,
     .doc = "critic updates per actor and target update"},
    {.name = "target_noise",
     .real = &Config::target_noise,
     .lo = 0,
     .hi = 10,
     .doc = "σ of target policy smoothing, in action bounds"},
    {.name = "target_noise_clip",
     .real = &Config::target_noise_clip,
     .lo = 0,
     .hi = 10,
     .doc = "clip of the smoothing noise, in action bounds"},
    {.name = "action_l2",
     .real = &Config::action_l2,
     .lo = 0,
     .hi = 100,
     .doc = "weight of the mean squared (action / bound) in the actor loss"},
    {.name = "precision",
     .text = &Config::precision,
     .choices = {"auto", "fp32", "bf16"},
     .doc = "of the networks' products: \"bf16\" (operands rounded to bfloat16, float32 sums: "
            "on AMX or AVX512_BF16 where the CPU has them, emulated on FMAs elsewhere, same bits "
            "but on AMX), \"fp32\", or \"auto\": the fastest the CPU runs natively (bf16 with "
            "AMX or AVX512_BF16, else fp32), written into the normalised spec; weights, "
            "gradients and Adam stay float32 (learner/kernels.h)"},
    {.name = "eval_every",
     .integer = &Config::eval_every,
     .lo = 1,
     .hi = 1e9,
     .doc = "environment steps between evaluations"},
    {.name = "eval_episodes",
     .integer = &Config::eval_episodes,
     .lo = 1,
     .hi = 10000,
     .doc = "deterministic episodes per evaluation, on test seeds"},
    {.name = "val_episodes",
     .integer = &Config::val_episodes,
     .lo = 0,
     .hi = 10000,
     .doc = "deterministic episodes per evaluation on validation seeds (val/success_rate; 0 = "
            "none)"},
    {.name = "checkpoint_every",
     .integer = &Config::checkpoint_every,
     .lo = 1,
     .hi = 1e9,
     .doc = "environment steps between \"latest\" checkpoints"},
    {.name = "success_threshold_m",
     .real = &Config::success_threshold_m,
     .lo = 1e-6,
     .hi = 1,
     .doc = "success distance of the learned goal (task's norm), m"},
    {.name = "max_steps",
     .integer = &Config::max_steps,
     .lo = 0,
     .hi = 10000,
     .doc = "episode step limit; 0 = the task's default"},
    {.name = "grasp",
     .text = &Config::grasp,
     .choices =
         std::vector<std::string>(sim::GraspModeNames().begin(), sim::GraspModeNames().end()),
     .doc = "NeedlePickAndPlace's grasp mode (sim::GraspModeNames)"},
    {.name = "terminate_on_success",
     .flag = &Config::terminate_on_success,
     .doc = "success ends the episode (and is terminal for the critic); false: every episode runs "
            "to max_steps and success is judged at its last step, as the reference's"},
    {.name = "preload_source",
     .text = &Config::preload_source,
     .choices = std::vector<std::string>(PreloadSourceNames().begin(), PreloadSourceNames().end()),
     .doc = "who acts the preload episodes: \"random\" (uniform actions), \"prior\" (the prior's "
            "actor on (obs, g1), with the exploration noise), \"planner\" (the scripted planner "
            "plus planner_noise)"},
    {.name = "prior_guidance",
     .flag = &Config::prior_guidance,
     .doc = "actor loss also climbs the prior critic, weight ε"},
    {.name = "bc", .flag = &Config::bc, .doc = "behaviour-cloning loss on the preloaded episodes"},
    {.name = "q_filter",
     .flag = &Config::q_filter,
     .doc = "BC only where Q(s*, a*) > Q(s*, A(s*)) (Nair et al.)"},
    {.name = "epsilon_decay_steps",
     .integer = &Config::epsilon_decay_steps,
     .lo = 0,
     .hi = 1e9,
     .doc = "env steps after the preload over which ε decays linearly 1 → 0; 0 = the whole "
            "stage, i.e. total_steps − preload_steps"},
    {.name = "bc_lambda",
     .real = &Config::bc_lambda,
     .lo = 0,
     .hi = 1000,
     .doc = "weight λ of the BC loss λ · mean ‖a* − A(s*)‖₂"},
    {.name = "planner_noise",
     .real = &Config::planner_noise,
     .lo = 0,
     .hi = 10,
     .doc = "σ of Gaussian noise on planner actions, in bounds"},
};

const std::vector<Field>& Fields() { return kFields; }

std::string Range(const Field& f) {
  std::ostringstream s;
  if (f.flag) return "a boolean";
  if (f.text) {
    s << "one of";
    for (size_t i = 0; i < f.choices.size(); ++i) s << (i ? ", \"" : " \"") << f.choices[i] << '"';
    return s.str();
  }
  s << (f.integer ? "an integer" : "a number") << " in [" << f.lo << ", " << f.hi << "]";
  return s.str();
}

// Sets `field` of `config` from `value`, or returns why it cannot.
Status SetField(const Field& field, const nlohmann::json& value, Config& config) {
  const Status expected =
      InvalidSpecError(field.name, "must be " + Range(field) + ", got " + value.dump());
  if (field.flag) {
    if (!value.is_boolean()) return expected;
    config.*(field.flag) = value.get<bool>();
    return Status::Ok();
  }
  if (field.text) {
    if (!value.is_string()) return expected;
    for (const std::string& choice : field.choices) {
      if (value.get<std::string>() == choice) {
        config.*(field.text) = choice;
        return Status::Ok();
      }
    }
    return expected;
  }
  const bool is_integer =
      value.is_number_integer() ||
      (value.is_number_float() && std::floor(value.get<double>()) == value.get<double>());
  const bool ok_type = field.integer ? is_integer : value.is_number();
  const double v = value.is_number() ? value.get<double>() : 0;
  if (!ok_type || !(v >= field.lo && v <= field.hi)) return expected;
  if (field.integer) {
    config.*(field.integer) = static_cast<int64_t>(v);
  } else {
    config.*(field.real) = v;
  }
  return Status::Ok();
}

// The stage-1 presets (also the base of the stage-2 ones).
std::optional<Config> StagePreset(std::string_view name) {
  Config c;
  if (name == "fast") return c;  // the struct's defaults
  if (name == "paper") {
    c.total_steps = 500000;
    c.batch_size = 2048;
    c.updates_per_step = 1.0;
    c.actor_lr = 1e-4;
    c.critic_lr = 1e-4;
    c.eval_every = 100000;
    c.eval_episodes = 100;
    c.val_episodes = 100;
    c.checkpoint_every = 100000;
    return c;
  }
  if (name == "smoke") {
    c.total_steps = 30000;
    c.preload_steps = 2000;
    c.buffer_capacity = 100000;
    c.batch_size = 128;
    c.updates_per_step = 1.0;
    c.hidden_layers = 2;
    c.hidden_units = 64;
    c.eval_every = 5000;
    c.eval_episodes = 20;
    c.val_episodes = 20;
    c.checkpoint_every = 5000;
    c.success_threshold_m = 0.005;
    return c;
  }
  return std::nullopt;
}

// The stage-2 presets: NeedlePickAndPlace's success threshold, the paper's 2M steps and 50k
// preload, and proportionally sized fast and smoke runs.
void TargetPreset(std::string_view name, Config& c) {
  c.success_threshold_m = 0.005;
  if (name == "paper") {
    c.total_steps = 2000000;
    c.preload_steps = 50000;
  } else if (name == "fast") {
    c.total_steps = 300000;
    c.preload_steps = 20000;
    c.eval_every = 20000;
  } else {
    c.total_steps = 30000;
    c.preload_steps = 5000;
  }
  ApplyVariant("ours", c);
}

}  // namespace

std::span<const std::string_view> PresetNames() {
  static constexpr std::string_view kNames[] = {"paper", "fast", "smoke"};
  return kNames;
}

std::optional<Config> Preset(std::string_view name, std::string_view stage) {
  std::optional<Config> c = StagePreset(name);
  if (c && stage == "target") TargetPreset(name, *c);
  if (c && stage == "prior") {
    // Deviation from learner.md's TD3 smoothing (σ 0.2, clip 0.5, kept for stage 2): NeedleReach
    // succeeds within 0.8 mm, and σ 0.2 of the bound jitters the smoothed target action by 2 mm
    // a step, so the target almost never succeeds and the critic's values sink as it sharpens. A
    // fast prior's Q at the start pose fell from -23 to -41 over 200k steps while its actor
    // reached in ~8 steps (true value about -7.5), and a critic that flat far from the needle
    // does not guide stage 2's actor there. With σ 0.05, clip 0.1, a smoke prior's start Q stays
    // at -6.5 to -7.9 over 100k steps (σ 0.2: -15 to -35) and its success rises to 1.0.
    c->target_noise = 0.05;
    c->target_noise_clip = 0.1;
  }
  return c;
}

bool ApplyVariant(std::string_view variant, Config& config) {
  const Variant* v = FindVariant(variant);
  if (!v) return false;
  config.preload_source = PreloadSourceName(v->preload);
  config.bc = v->bc;
  config.prior_guidance = v->guidance;
  return true;
}

Status ApplyConfigJson(const nlohmann::json& json, Config& config) {
  if (!json.is_object()) return InvalidSpecError("config", "must be an object");
  for (const auto& [key, value] : json.items()) {
    const Field* field = nullptr;
    for (const Field& f : Fields()) {
      if (key == f.name) field = &f;
    }
    if (!field) return InvalidSpecError(key, "is not a known config field");
    if (Status s = SetField(*field, value, config); !s.ok()) return s;
  }
  return Status::Ok();
}

nlohmann::json ConfigFieldsJson(const Config& defaults) {
  const nlohmann::json values = ConfigToJson(defaults);
  nlohmann::json rows = nlohmann::json::array();
  for (const Field& f : Fields()) {
    nlohmann::json row = {{"name", f.name}};
    if (f.flag) {
      row["type"] = "boolean";
    } else if (f.text) {
      row["type"] = "string";
      row["enum"] = f.choices;
    } else {
      row["type"] = f.integer ? "integer" : "number";
      row["minimum"] = f.lo;
      row["maximum"] = f.hi;
    }
    row["default"] = values[f.name];
    row["doc"] = f.doc;
    rows.push_back(std::move(row));
  }
  return rows;
}

Status CheckConfigField(const Config& config, std::string_view name) {
  for (const Field& f : Fields()) {
    if (name != f.name) continue;
    Config copy;
    return SetField(f, ConfigToJson(config)[f.name], copy);
  }
  return InvalidSpecError(std::string(name), "is not a known config field");
}

Status CheckConfig(const Config& config) {
  const nlohmann::json values = ConfigToJson(config);
  Config copy;
  for (const Field& f : Fields()) {
    if (Status s = SetField(f, values[f.name], copy); !s.ok()) return s;
  }
  return Status::Ok();
}

nlohmann::json ConfigToJson(const Config& config) {
  nlohmann::json j = nlohmann::json::object();
  for (const Field& f : Fields()) {
    if (f.integer) {
      j[f.name] = config.*(f.integer);
    } else if (f.real) {
      j[f.name] = config.*(f.real);
    } else if (f.flag) {
      j[f.name] = config.*(f.flag);
    } else {
      j[f.name] = config.*(f.text);
    }
  }
  return j;
}

}  // namespace needlerl::learner
