// The stage-2 variants of the paper's comparison and ablation (learner.md), in one table: what
// each one changes (who acts the preload episodes, the BC loss, the prior critic's guidance),
// where it is drawn in the paper's Fig. 4, its colour in every plot, and the paper's result for
// it. Everything that lists, validates, applies or draws variants reads this table (config,
// spec normalization, /info, the JSON Schema check, the study report), so adding a variant is
// one row here.
//
// Thread safety: constant data and pure functions.
#ifndef NEEDLERL_LEARNER_VARIANTS_H_
#define NEEDLERL_LEARNER_VARIANTS_H_

#include <optional>
#include <span>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace needlerl::learner {

// Who acts the preload episodes: uniform random actions, the prior's actor on (obs, g1) with
// the exploration noise, or the scripted planner with planner_noise.
enum class PreloadSource { kRandom, kPrior, kPlanner };

// "random", "prior", "planner", in enum order.
std::span<const std::string_view> PreloadSourceNames();
std::string_view PreloadSourceName(PreloadSource source);
std::optional<PreloadSource> ParsePreloadSource(std::string_view name);

// The figures of the paper a variant is drawn in (bits of Variant::figures).
inline constexpr unsigned kFigComparison = 1;  // Fig. 4a/b: against the baselines
inline constexpr unsigned kFigAblation = 2;    // Fig. 4c: which half of the method does what

struct Variant {
  std::string_view name;
  PreloadSource preload;
  bool bc;        // behaviour-cloning loss on the preloaded episodes
  bool guidance;  // actor loss also climbs the prior critic, weight ε
  unsigned figures;
  std::string_view color;  // in every plot of a study
  // The paper's "peak average success rate" (the peak of the across-seed mean success curve)
  // of NeedlePickAndPlace, as a share in [0, 1] (none for a variant the paper did not run),
  // and what the number alone does not say.
  std::optional<double> paper_peak;
  std::string_view paper_note;
  std::string_view doc;  // one line: what the variant is
};

// Every variant, in the paper's table order: the method and its plain baseline first (the
// dashboard's form ticks the first two for a new study).
std::span<const Variant> Variants();
// The row of `name`, or nullptr.
const Variant* FindVariant(std::string_view name);
// The names, for messages: "ours, her, ...".
std::string VariantNameList();
// Seeds per variant in the paper's comparison.
inline constexpr int kPaperSeeds = 5;
// The paper's results: [{"variant", "peak_average_success", "note"}, ...] over the variants it
// ran, in table order.
nlohmann::json PaperResultsJson();
// [{"name", "preload_source", "bc", "prior_guidance", "figures": ["comparison", ...], "color",
//   "doc"}, ...] for /info.
nlohmann::json VariantsJson();

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_VARIANTS_H_
