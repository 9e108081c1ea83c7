// Every hyperparameter of a learning run in one struct, the presets `paper`, `fast` and `smoke`
// (per stage), the stage-2 variants as presets over the same struct, and their JSON form (every
// field filled in; unknown, mistyped or out-of-range fields are errors naming the field and the
// allowed range or values).
//
// Thread safety: plain values and pure functions.
#ifndef NEEDLERL_LEARNER_CONFIG_H_
#define NEEDLERL_LEARNER_CONFIG_H_

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "base/status.h"

namespace needlerl::learner {

// The fields' defaults are the "fast" preset of stage 1; what each one means and its allowed
// range or values are declared once, in the field table in config.cc, which the JSON parser,
// /info (ConfigFieldsJson) and the error messages read.
struct Config {
  // Data collection.
  int64_t total_steps = 200000;
  int64_t preload_steps = 10000;
  int64_t buffer_capacity = 1000000;
  double random_eps = 0.3;
  double exploration_noise = 0.1;
  // Updates.
  int64_t batch_size = 256;
  double updates_per_step = 0.5;
  int64_t her_k = 4;
  int64_t hidden_layers = 3;
  int64_t hidden_units = 256;
  double actor_lr = 1e-3;
  double critic_lr = 1e-3;
  double gamma = 0.98;
  double tau = 0.05;
  int64_t policy_delay = 2;
  double target_noise = 0.2;
  double target_noise_clip = 0.5;
  double action_l2 = 1.0;
  std::string precision = "auto";  // NormalizeSpec resolves "auto" to the CPU's native one
  // Evaluation and checkpoints.
  int64_t eval_every = 10000;
  int64_t eval_episodes = 50;
  int64_t val_episodes = 50;
  int64_t checkpoint_every = 20000;
  // Task.
  double success_threshold_m = 0.0008;
  int64_t max_steps = 0;
  std::string grasp = "assisted_rechecked";
  bool terminate_on_success = true;
  // Preload and stage 2 (transfer). A variant (ApplyVariant) sets the first three.
  std::string preload_source = "random";
  bool prior_guidance = false;
  bool bc = false;
  bool q_filter = false;
  int64_t epsilon_decay_steps = 0;
  double bc_lambda = 1.0;
  double planner_noise = 0.05;
};

// A Config with every default (what Td3Params and others default to).
inline const Config& DefaultConfig() {
  static const Config config;
  return config;
}

// The named presets: "paper" (the paper's settings), "fast" (sized for a 2-core CPU), "smoke"
// (tests: small networks, a loosened threshold), for a stage ("prior" and "eval": NeedleReach;
// "target": NeedlePickAndPlace, with its success threshold and longer runs). std::nullopt for an
// unknown name.
std::optional<Config> Preset(std::string_view name, std::string_view stage = "prior");
// The presets' names: "paper", "fast", "smoke" (Preset knows each; /info lists them).
std::span<const std::string_view> PresetNames();

// Sets preload_source, prior_guidance and bc for the named variant (learner/variants.h); false
// for an unknown name.
bool ApplyVariant(std::string_view variant, Config& config);

// Every field of Config, in declaration order: [{"name", "type" ("integer", "number",
// "boolean", "string"), "minimum" and "maximum" (numbers) or "enum" (strings), "default" (its
// value in `defaults`), "doc"}, ...], for /info.
nlohmann::json ConfigFieldsJson(const Config& defaults);

// Applies the overrides in `json` (an object of field: value) to `config`. On error an
// invalid_spec Status whose field is the config field's name ("config" when `json` is not an
// object) and whose message is the allowed range or type.
Status ApplyConfigJson(const nlohmann::json& json, Config& config);
// Every field of `config` as a JSON object.
nlohmann::json ConfigToJson(const Config& config);

// Whether the field `name` of `config` holds one of its values or lies in its range (a Config set
// in code is held to what ApplyConfigJson allows): OK, or an invalid_spec error whose field is
// `name` and whose message is the allowed range or values and the value held.
Status CheckConfigField(const Config& config, std::string_view name);
// CheckConfigField for every field, in declaration order: the first error, or OK.
Status CheckConfig(const Config& config);

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_CONFIG_H_
