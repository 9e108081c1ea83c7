// The paper's reported results, in one table: what a study of ours is read against (the study
// report's table puts each variant's measured numbers beside these; the dashboard may serve them).
// Values are the paper's "peak average success rate" (the peak of the across-seed mean success
// curve) of NeedlePickAndPlace, as shares in [0, 1].
//
// Thread safety: constant data.
#ifndef NEEDLERL_LEARNER_PAPER_H_
#define NEEDLERL_LEARNER_PAPER_H_

#include <optional>
#include <span>
#include <string_view>

#include <nlohmann/json.hpp>

namespace needlerl::learner {

// Seeds per variant in the paper's comparison.
inline constexpr int kPaperSeeds = 5;

struct PaperResult {
  const char* variant;
  double peak_average_success;  // share in [0, 1]
  const char* note;             // what the number alone does not say; "" when nothing
};

// Every variant of VariantNames(), in its order.
std::span<const PaperResult> PaperResults();
// The row of `variant`, or std::nullopt when the paper has none.
std::optional<PaperResult> PaperResultOf(std::string_view variant);
// [{"variant", "peak_average_success", "note"}, ...].
nlohmann::json PaperResultsJson();

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_PAPER_H_
