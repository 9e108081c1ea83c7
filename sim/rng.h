// A small seeded random generator owned by each Env (no global RNG), with uniform and normal
// draws defined here rather than by the standard library, so that episodes are bit-identical
// across standard library implementations. Not thread-safe; one per Env.
#ifndef NEEDLERL_SIM_RNG_H_
#define NEEDLERL_SIM_RNG_H_

#include <cmath>
#include <cstdint>

namespace needlerl::sim {

class Rng {
 public:
  // Seeds the xoshiro256** state from `seed` through SplitMix64.
  explicit Rng(uint64_t seed) {
    for (uint64_t& word : s_) {
      seed += 0x9E3779B97F4A7C15ULL;
      uint64_t z = seed;
      z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
      z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
      word = z ^ (z >> 31);
    }
  }
  uint64_t Next() {
    const uint64_t result = Rotl(s_[1] * 5, 7) * 9;
    const uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = Rotl(s_[3], 45);
    return result;
  }
  // Uniform in [0, 1).
  double Uniform01() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform01(); }
  // Standard normal by Box-Muller (one value per call).
  double Normal() {
    const double u1 = 1.0 - Uniform01();  // in (0, 1]
    const double u2 = Uniform01();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * 3.14159265358979323846 * u2);
  }

 private:
  static uint64_t Rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  uint64_t s_[4];
};

}  // namespace needlerl::sim

#endif  // NEEDLERL_SIM_RNG_H_
