// The one random generator of sim and learner (each Env and each learner stream owns one; there
// is no global RNG): xoshiro256**, explicitly seeded, whose whole state is four integers, so a
// run can save and restore it exactly in a checkpoint. The draws are written here (not via
// <random> distributions) so they are identical on every standard library and carry no hidden
// cached state.
//
// Thread safety: an Rng is a plain value; use one per thread.
#ifndef NEEDLERL_SIM_RNG_H_
#define NEEDLERL_SIM_RNG_H_

#include <array>
#include <cmath>
#include <cstdint>
#include <numbers>

namespace needlerl::sim {

class Rng {
 public:
  // Seeds the four state words from `seed` with splitmix64, as the xoshiro authors recommend.
  explicit Rng(uint64_t seed = 0) {
    for (uint64_t& word : state_) {
      seed += 0x9e3779b97f4a7c15ULL;
      uint64_t z = seed;
      z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
      z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
      word = z ^ (z >> 31);
    }
  }

  // The next 64 random bits.
  uint64_t Next() {
    const uint64_t result = Rotl(state_[1] * 5, 7) * 9;
    const uint64_t t = state_[1] << 17;
    state_[2] ^= state_[0];
    state_[3] ^= state_[1];
    state_[1] ^= state_[2];
    state_[0] ^= state_[3];
    state_[2] ^= t;
    state_[3] = Rotl(state_[3], 45);
    return result;
  }

  // Uniform in [0, 1) with 53 random bits.
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }
  // Uniform in [lo, hi).
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  // Uniform integer in [0, n); n > 0. (Multiply-shift; the bias is below 2^-32 for n < 2^32.)
  uint64_t Below(uint64_t n) {
    return static_cast<uint64_t>((static_cast<unsigned __int128>(Next()) * n) >> 64);
  }
  // Standard normal by Box-Muller, one value per call (no cached second value).
  double Normal() {
    const double u1 = 1.0 - Uniform();  // in (0, 1]
    const double u2 = Uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  }

  const std::array<uint64_t, 4>& state() const { return state_; }
  void set_state(const std::array<uint64_t, 4>& state) { state_ = state; }

 private:
  static uint64_t Rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::array<uint64_t, 4> state_{};
};

}  // namespace needlerl::sim

#endif  // NEEDLERL_SIM_RNG_H_
