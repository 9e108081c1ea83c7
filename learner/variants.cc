#include "learner/variants.h"

#include <array>

namespace needlerl::learner {
namespace {

constexpr std::array<std::string_view, 3> kSourceNames = {"random", "prior", "planner"};

// learner.md's table; the paper's numbers are from its Fig. 4 and text.
constexpr Variant kVariants[] = {
    {.name = "ours",
     .preload = PreloadSource::kPrior,
     .bc = false,
     .guidance = true,
     .figures = kFigComparison | kFigAblation,
     .color = "#d62728",
     .paper_peak = 0.911,
     .paper_note = "",
     .doc = "the method: the prior's episodes preload the buffer, its critic guides the actor"},
    {.name = "her",
     .preload = PreloadSource::kRandom,
     .bc = false,
     .guidance = false,
     .figures = kFigComparison | kFigAblation,
     .color = "#1f77b4",
     .paper_peak = 0.0,
     .paper_note = "",
     .doc = "TD3 + HER from random preload episodes"},
    {.name = "her_bc",
     .preload = PreloadSource::kRandom,
     .bc = true,
     .guidance = false,
     .figures = kFigComparison,
     .color = "#17becf",
     .paper_peak = 0.0,
     .paper_note = "",
     .doc = "TD3 + HER with a BC loss on random preload episodes"},
    {.name = "her_demo",
     .preload = PreloadSource::kPlanner,
     .bc = false,
     .guidance = false,
     .figures = kFigComparison,
     .color = "#2ca02c",
     .paper_peak = 0.874,
     .paper_note = "",
     .doc = "TD3 + HER preloaded with the scripted planner's demonstrations"},
    {.name = "her_demo_bc",
     .preload = PreloadSource::kPlanner,
     .bc = true,
     .guidance = false,
     .figures = kFigComparison,
     .color = "#9467bd",
     .paper_peak = 0.882,
     .paper_note = "",
     .doc = "TD3 + HER with demonstrations and a BC loss on them"},
    {.name = "preload_only",
     .preload = PreloadSource::kPrior,
     .bc = false,
     .guidance = false,
     .figures = kFigAblation,
     .color = "#ff7f0e",
     .paper_peak = 0.42,
     .paper_note = "then falls",
     .doc = "ours without the prior critic's guidance"},
    {.name = "guidance_only",
     .preload = PreloadSource::kRandom,
     .bc = false,
     .guidance = true,
     .figures = kFigAblation,
     .color = "#8c564b",
     .paper_peak = 0.0,
     .paper_note = "",
     .doc = "ours without the prior's preload episodes"},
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
