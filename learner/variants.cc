#include "learner/variants.h"

#include <array>

namespace needlerl::learner {
namespace {

constexpr std::array<std::string_view, 3> kSourceNames = {"random", "prior", "planner"};

// learner.md's table; the paper's numbers are from its Fig. 4 and text.
constexpr Variant kVariants[] = {
    {"ours", PreloadSource::kPrior, false, true, kFigComparison | kFigAblation, "#d62728", 0.911,
     "", "the method: the prior's episodes preload the buffer, its critic guides the actor"},
    {"her", PreloadSource::kRandom, false, false, kFigComparison | kFigAblation, "#1f77b4", 0.0, "",
     "TD3 + HER from random preload episodes"},
    {"her_bc", PreloadSource::kRandom, true, false, kFigComparison, "#17becf", 0.0, "",
     "TD3 + HER with a BC loss on random preload episodes"},
    {"her_demo", PreloadSource::kPlanner, false, false, kFigComparison, "#2ca02c", 0.874, "",
     "TD3 + HER preloaded with the scripted planner's demonstrations"},
    {"her_demo_bc", PreloadSource::kPlanner, true, false, kFigComparison, "#9467bd", 0.882, "",
     "TD3 + HER with demonstrations and a BC loss on them"},
    {"preload_only", PreloadSource::kPrior, false, false, kFigAblation, "#ff7f0e", 0.42,
     "then falls", "ours without the prior critic's guidance"},
    {"guidance_only", PreloadSource::kRandom, false, true, kFigAblation, "#8c564b", 0.0, "",
     "ours without the prior's preload episodes"},
};

}  // namespace

std::span<const std::string_view> PreloadSourceNames() { return kSourceNames; }

std::string_view PreloadSourceName(PreloadSource source) {
  return kSourceNames[static_cast<size_t>(source)];
}

std::optional<PreloadSource> ParsePreloadSource(std::string_view name) {
  for (size_t i = 0; i < kSourceNames.size(); ++i) {
    if (name == kSourceNames[i]) return static_cast<PreloadSource>(i);
  }
  return std::nullopt;
}

std::span<const Variant> Variants() { return kVariants; }

const Variant* FindVariant(std::string_view name) {
  for (const Variant& v : kVariants) {
    if (v.name == name) return &v;
  }
  return nullptr;
}

std::string VariantNameList() {
  std::string list;
  for (const Variant& v : kVariants) {
    if (!list.empty()) list += ", ";
    list += v.name;
  }
  return list;
}

nlohmann::json PaperResultsJson() {
  nlohmann::json rows = nlohmann::json::array();
  for (const Variant& v : kVariants) {
    if (!v.paper_peak) continue;
    rows.push_back(
        {{"variant", v.name}, {"peak_average_success", *v.paper_peak}, {"note", v.paper_note}});
  }
  return rows;
}

nlohmann::json VariantsJson() {
  nlohmann::json rows = nlohmann::json::array();
  for (const Variant& v : kVariants) {
    nlohmann::json figures = nlohmann::json::array();
    if (v.figures & kFigComparison) figures.push_back("comparison");
    if (v.figures & kFigAblation) figures.push_back("ablation");
    rows.push_back({{"name", v.name},
                    {"preload_source", PreloadSourceName(v.preload)},
                    {"bc", v.bc},
                    {"prior_guidance", v.guidance},
                    {"figures", figures},
                    {"color", v.color},
                    {"doc", v.doc}});
  }
  return rows;
}

}  // namespace needlerl::learner
