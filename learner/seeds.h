// The seed protocol (learner.md, "Evaluation and metrics"): every episode seed belongs to one of
// three ranges, disjoint by construction because the top two bits of the 64-bit seed name the
// range. Training episodes draw their seeds from the run's generator (the top bits cleared);
// validation and test episodes are fixed lists, the i-th of each range at base + i.
//
//   training    00…  the episodes the agent learns from
//   test        01…  0x5eed000000000000 + i: every reported number (eval/*, eval jobs)
//   validation  10…  0xa11d000000000000 + i: only to choose something (a prior's best checkpoint)
//
// The test range keeps the held-out seeds that evaluation has always used, so curves measured
// before the protocol stay comparable.
//
// Thread safety: constants and pure functions.
#ifndef NEEDLERL_LEARNER_SEEDS_H_
#define NEEDLERL_LEARNER_SEEDS_H_

#include <cstdint>

namespace needlerl::learner {

enum class SeedRange { kTraining = 0, kTest = 1, kValidation = 2 };

inline constexpr int kSeedRangeShift = 62;
inline constexpr uint64_t kSeedIndexMask = (uint64_t{1} << kSeedRangeShift) - 1;
inline constexpr uint64_t kTestSeedBase = 0x5eed000000000000ULL;
inline constexpr uint64_t kValidationSeedBase = 0xa11d000000000000ULL;

// The range a seed belongs to (the fourth pattern, 11…, is unused and reads as training).
constexpr SeedRange RangeOfSeed(uint64_t seed) {
  const uint64_t tag = seed >> kSeedRangeShift;
  return tag == 1 ? SeedRange::kTest : tag == 2 ? SeedRange::kValidation : SeedRange::kTraining;
}

// A training episode's seed from a raw 64-bit draw of the run's generator.
constexpr uint64_t TrainingSeed(uint64_t draw) { return draw & kSeedIndexMask; }

// The i-th evaluation episode's seed of the test or validation range (i < 2^48).
constexpr uint64_t EvaluationSeed(SeedRange range, uint64_t i) {
  return (range == SeedRange::kValidation ? kValidationSeedBase : kTestSeedBase) + i;
}

static_assert(RangeOfSeed(kTestSeedBase) == SeedRange::kTest);
static_assert(RangeOfSeed(kValidationSeedBase) == SeedRange::kValidation);
static_assert(RangeOfSeed(TrainingSeed(~uint64_t{0})) == SeedRange::kTraining);

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_SEEDS_H_
