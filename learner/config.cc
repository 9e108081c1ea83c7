#include "learner/config.h"

#include <cmath>
#include <sstream>
#include <vector>

#include "learner/variants.h"
#include "sim/env.h"

namespace needlerl::learner {
namespace {

// One field: its name, where it lives (exactly one member pointer is set), and its allowed
// closed range (numbers) or values (strings).
struct Field {
  const char* name;
  int64_t Config::*integer = nullptr;
  double Config::*real = nullptr;
  double lo = 0;
  double hi = 0;
  bool Config::*flag = nullptr;
  std::string Config::*text = nullptr;
  std::vector<std::string> choices = {};
};

const std::vector<Field>& Fields() {
  static const std::vector<Field> fields = {
      {"total_steps", &Config::total_steps, nullptr, 1, 1e9},
      {"preload_steps", &Config::preload_steps, nullptr, 0, 1e8},
      {"buffer_capacity", &Config::buffer_capacity, nullptr, 1000, 1e8},
      {"random_eps", nullptr, &Config::random_eps, 0, 1},
      {"exploration_noise", nullptr, &Config::exploration_noise, 0, 10},
      {"batch_size", &Config::batch_size, nullptr, 1, 65536},
      {"updates_per_step", nullptr, &Config::updates_per_step, 0, 64},
      {"her_k", &Config::her_k, nullptr, 0, 64},
      {"hidden_layers", &Config::hidden_layers, nullptr, 1, 8},
      {"hidden_units", &Config::hidden_units, nullptr, 1, 4096},
      {"actor_lr", nullptr, &Config::actor_lr, 1e-8, 1},
      {"critic_lr", nullptr, &Config::critic_lr, 1e-8, 1},
      {"gamma", nullptr, &Config::gamma, 0, 0.9999},
      {"tau", nullptr, &Config::tau, 0, 1},
      {"policy_delay", &Config::policy_delay, nullptr, 1, 100},
      {"target_noise", nullptr, &Config::target_noise, 0, 10},
      {"target_noise_clip", nullptr, &Config::target_noise_clip, 0, 10},
      {"action_l2", nullptr, &Config::action_l2, 0, 100},
      {"precision", nullptr, nullptr, 0, 0, nullptr, &Config::precision, {"fp32", "bf16"}},
      {"eval_every", &Config::eval_every, nullptr, 1, 1e9},
      {"eval_episodes", &Config::eval_episodes, nullptr, 1, 10000},
      {"val_episodes", &Config::val_episodes, nullptr, 0, 10000},
      {"checkpoint_every", &Config::checkpoint_every, nullptr, 1, 1e9},
      {"success_threshold_m", nullptr, &Config::success_threshold_m, 1e-6, 1},
      {"max_steps", &Config::max_steps, nullptr, 0, 10000},
      {"grasp", nullptr, nullptr, 0, 0, nullptr, &Config::grasp,
       std::vector<std::string>(sim::GraspModeNames().begin(), sim::GraspModeNames().end())},
      {"preload_source", nullptr, nullptr, 0, 0, nullptr, &Config::preload_source,
       std::vector<std::string>(PreloadSourceNames().begin(), PreloadSourceNames().end())},
      {"prior_guidance", nullptr, nullptr, 0, 0, &Config::prior_guidance},
      {"bc", nullptr, nullptr, 0, 0, &Config::bc},
      {"q_filter", nullptr, nullptr, 0, 0, &Config::q_filter},
      {"epsilon_decay_steps", &Config::epsilon_decay_steps, nullptr, 0, 1e9},
      {"bc_lambda", nullptr, &Config::bc_lambda, 0, 1000},
      {"planner_noise", nullptr, &Config::planner_noise, 0, 10},
  };
  return fields;
}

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
std::optional<std::string> SetField(const Field& field, const nlohmann::json& value,
                                    Config& config) {
  const std::string expected = "must be " + Range(field) + ", got " + value.dump();
  if (field.flag) {
    if (!value.is_boolean()) return expected;
    config.*(field.flag) = value.get<bool>();
    return std::nullopt;
  }
  if (field.text) {
    if (!value.is_string()) return expected;
    for (const std::string& choice : field.choices) {
      if (value.get<std::string>() == choice) {
        config.*(field.text) = choice;
        return std::nullopt;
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
  return std::nullopt;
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

std::optional<std::pair<std::string, std::string>> ApplyConfigJson(const nlohmann::json& json,
                                                                   Config& config) {
  if (!json.is_object()) return std::pair<std::string, std::string>{"config", "must be an object"};
  for (const auto& [key, value] : json.items()) {
    const Field* field = nullptr;
    for (const Field& f : Fields()) {
      if (key == f.name) field = &f;
    }
    if (!field) return std::pair<std::string, std::string>{key, "is not a known config field"};
    if (auto error = SetField(*field, value, config)) {
      return std::pair<std::string, std::string>{key, *error};
    }
  }
  return std::nullopt;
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
