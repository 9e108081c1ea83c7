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

namespace needlerl::learner {

struct Config {
  // Data collection.
  int64_t total_steps = 200000;       // environment steps in all, preload included
  int64_t preload_steps = 10000;      // random-action steps stored before learning starts
  int64_t buffer_capacity = 1000000;  // replay capacity in steps (oldest episodes dropped whole)
  double random_eps = 0.3;            // probability of a uniform random action when exploring
  double exploration_noise = 0.1;     // σ of the Gaussian action noise, in action bounds
  // Updates.
  int64_t batch_size = 256;        // samples per TD3 update
  double updates_per_step = 0.5;   // update-to-data ratio: TD3 updates per environment step
  int64_t her_k = 4;               // HER ratio k: future_p = 1 − 1/(1 + k)
  int64_t hidden_layers = 3;       // hidden layers of actor and critics
  int64_t hidden_units = 256;      // units per hidden layer
  double actor_lr = 1e-3;          // Adam learning rate of the actor
  double critic_lr = 1e-3;         // Adam learning rate of the critics
  double gamma = 0.98;             // discount
  double tau = 0.05;               // Polyak rate: target ← (1 − τ) target + τ online
  int64_t policy_delay = 2;        // critic updates per actor and target update
  double target_noise = 0.2;       // σ of target policy smoothing, in action bounds
  double target_noise_clip = 0.5;  // clip of the smoothing noise, in action bounds
  double action_l2 = 1.0;          // weight of the mean squared (action / bound) in the actor loss
  std::string precision = "bf16";  // of the networks' products: "bf16" (operands rounded to
                                   // bfloat16, float32 sums: AMX tiles where the CPU has them,
                                   // emulated on sgemm elsewhere) or "fp32" (sgemm); weights,
                                   // gradients and Adam stay float32 (learner/kernels.h)
  // Evaluation and checkpoints.
  int64_t eval_every = 10000;        // environment steps between evaluations
  int64_t eval_episodes = 50;        // deterministic episodes per evaluation, on test seeds
  int64_t val_episodes = 50;         // ... and on validation seeds (val/success_rate; 0 = none)
  int64_t checkpoint_every = 20000;  // environment steps between "latest" checkpoints
  // Task.
  double success_threshold_m = 0.0008;  // success distance of the learned goal (task's norm), m
  int64_t max_steps = 0;                // episode step limit; 0 = the task's default
  std::string grasp = "assisted";       // NeedlePickAndPlace's grasp mode (sim::GraspModeNames)
  // Preload and stage 2 (transfer). A variant (ApplyVariant) sets the first four.
  std::string preload_source = "random";  // who acts the preload episodes: "random" (uniform
                                          // actions), "prior" (the prior's actor on (obs, g1),
                                          // with the exploration noise), "planner" (the scripted
                                          // planner plus planner_noise)
  bool prior_guidance = false;            // actor loss also climbs the prior critic, weight ε
  bool bc = false;                        // behaviour-cloning loss on the preloaded episodes
  bool q_filter = false;                  // BC only where Q(s*, a*) > Q(s*, A(s*)) (Nair et al.)
  int64_t epsilon_decay_steps = 0;        // env steps after the preload over which ε decays
                                          // linearly 1 → 0; 0 = the whole stage, i.e.
                                          // total_steps − preload_steps
  double bc_lambda = 1.0;       // weight λ of the BC loss λ · mean ‖a* − A(s*)‖₂
  double planner_noise = 0.05;  // σ of Gaussian noise on planner actions, in bounds
};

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

// Applies the overrides in `json` (an object of field: value) to `config`. On error returns
// {field, message} with the field name and the allowed range or type.
std::optional<std::pair<std::string, std::string>> ApplyConfigJson(const nlohmann::json& json,
                                                                   Config& config);
// Every field of `config` as a JSON object.
nlohmann::json ConfigToJson(const Config& config);

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_CONFIG_H_
