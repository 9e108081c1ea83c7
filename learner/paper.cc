#include "learner/paper.h"

namespace needlerl::learner {
namespace {

constexpr PaperResult kPaper[] = {
    {"ours", 0.911, ""},        {"her", 0.0, ""},           {"her_bc", 0.0, ""},
    {"her_demo", 0.874, ""},    {"her_demo_bc", 0.882, ""}, {"preload_only", 0.42, "then falls"},
    {"guidance_only", 0.0, ""},
};

}  // namespace

std::span<const PaperResult> PaperResults() { return kPaper; }

std::optional<PaperResult> PaperResultOf(std::string_view variant) {
  for (const PaperResult& row : kPaper) {
    if (variant == row.variant) return row;
  }
  return std::nullopt;
}

nlohmann::json PaperResultsJson() {
  nlohmann::json rows = nlohmann::json::array();
  for (const PaperResult& row : kPaper) {
    rows.push_back({{"variant", row.variant},
                    {"peak_average_success", row.peak_average_success},
                    {"note", row.note}});
  }
  return rows;
}

}  // namespace needlerl::learner
