// The kernel path and precision a learning test runs on. tests/path_variants.cmake registers
// every learning test once per path and per precision, as TEST.PATH.PRECISION, and tells each
// which through:
//   NEEDLERL_TEST_PATH         "default", "avx512", "avx2" or "generic": the path the variant
//                              stands for (ctest sets NEEDLERL_ISA to the forced ones itself)
//   NEEDLERL_TEST_PRECISION    "fp32" or "bf16": the precision every run of the test trains in
//   NEEDLERL_TEST_RUN_REPEATS  "1": run a variant even when it repeats another (below)
//   NEEDLERL_TEST_SEED_SHIFT   an integer added to every seed the test uses (default 0), to
//                              measure a statistic's spread over other seeds than the test's
// With none set (the binary run by hand), a test runs on the CPU's default path in the config's
// default precision, with its own seeds.
//
// A variant that computes the same products as an earlier one on this CPU (in the order default,
// avx512, avx2, generic) skips, saying which, unless NEEDLERL_TEST_RUN_REPEATS=1: same products,
// precision, spec and seed give the same bits, so it could only repeat that variant's result.
// The products of a path are those of one of three kinds:
//   our FMA chains   avx2, avx512 and avx512-bf16 in both precisions, and AMX's fp32: one chain
//                    of FMAs per element in a fixed order, the same bits on each
//                    (GemmPathsTest.TheCpuPathsGiveTheSameBits, and whole runs:
//                    RunJob.AResumeOnAnotherPathIsRecordedAndChangesNoBit)
//   AMX tiles        bf16 on amx-bf16+avx512
//   the BLAS         generic: OpenBLAS's sgemm, at the core it chose for this CPU
// So on an AVX-512 or AVX2 CPU the avx512 and avx2 variants repeat the default one, and the
// default and generic variants are the two roundings of each precision; on AMX the avx512
// variant's bf16 is a third.
#ifndef NEEDLERL_TESTS_LEARNER_LEARNING_VARIANT_H_
#define NEEDLERL_TESTS_LEARNER_LEARNING_VARIANT_H_

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "learner/config.h"
#include "learner/kernels.h"

namespace needlerl::learner {

// The value of environment variable `name`, or "" when it is unset.
inline std::string TestEnv(const char* name) {
  const char* value = std::getenv(name);
  return value == nullptr ? "" : value;
}

// NEEDLERL_TEST_PRECISION ("" when unset). A value that is not a precision fails the test
// process at once, naming the variable and the precisions.
inline std::string TestPrecision() {
  const std::string precision = TestEnv("NEEDLERL_TEST_PRECISION");
  if (!precision.empty() && precision != "fp32" && precision != "bf16") {
    std::fprintf(stderr, "NEEDLERL_TEST_PRECISION must be fp32 or bf16, got '%s'\n",
                 precision.c_str());
    std::exit(2);
  }
  return precision;
}

// `seed` plus NEEDLERL_TEST_SEED_SHIFT. A value that is not a whole number of at most 10^6
// fails the test process at once, naming the variable.
inline uint64_t TestSeed(uint64_t seed) {
  const std::string shift = TestEnv("NEEDLERL_TEST_SEED_SHIFT");
  if (shift.empty()) return seed;
  char* end = nullptr;
  const long value = std::strtol(shift.c_str(), &end, 10);
  if (*end != '\0' || value < 0 || value > 1000000) {
    std::fprintf(stderr, "NEEDLERL_TEST_SEED_SHIFT must be a whole number 0-1000000, got '%s'\n",
                 shift.c_str());
    std::exit(2);
  }
  return seed + static_cast<uint64_t>(value);
}

// `config` in the variant's precision (unchanged when NEEDLERL_TEST_PRECISION is unset).
inline Config InTestPrecision(Config config) {
  if (const std::string precision = TestPrecision(); !precision.empty()) {
    config.precision = precision;
  }
  return config;
}

// A job spec's "config" object with the variant's precision added (when it is set).
inline nlohmann::json InTestPrecision(nlohmann::json config) {
  if (const std::string precision = TestPrecision(); !precision.empty()) {
    config["precision"] = precision;
  }
  return config;
}

// The kind of products `isa` computes in `precision` (the header comment's three).
inline std::string ProductsOf(const std::string& isa, const std::string& precision) {
  if (isa == "generic") return "the BLAS";
  if (isa == "amx-bf16+avx512" && precision == "bf16") return "AMX tiles";
  return "our FMA chains";
}

// Which earlier variant this one repeats on this CPU, and why, or "" when it repeats none.
inline std::string RepeatedVariant() {
  static const char* const kPaths[] = {"default", "avx512", "avx2", "generic"};
  const std::string path = TestEnv("NEEDLERL_TEST_PATH");
  const std::string precision = InTestPrecision(Config{}).precision;
  const auto isa_of = [](const std::string& p) -> std::string {
    return kernels::IsaUnder(p == "default" ? "" : p);
  };
  const std::string mine = ProductsOf(kernels::Isa(), precision);
  for (const char* earlier : kPaths) {
    if (path == earlier) break;
    const std::string isa = isa_of(earlier);
    if (ProductsOf(isa, precision) == mine) {
      return "the " + std::string(earlier) + " variant (" + isa + ") computes the same products (" +
             mine + ") on this CPU as this one (" + kernels::Isa() + ")";
    }
  }
  return "";
}

// The fixture of a learning test: checks the variant's environment, skips a repeated variant,
// and prints the path, precision and BLAS the test runs on.
class LearningVariant : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string path = TestEnv("NEEDLERL_TEST_PATH");
    if (!path.empty() && path != "default") {
      ASSERT_EQ(TestEnv("NEEDLERL_ISA"), path) << "NEEDLERL_TEST_PATH and NEEDLERL_ISA disagree";
    }
    if (const std::string why = RepeatedVariant();
        !why.empty() && TestEnv("NEEDLERL_TEST_RUN_REPEATS") != "1") {
      GTEST_SKIP() << why << " (NEEDLERL_TEST_RUN_REPEATS=1 runs it anyway)";
    }
    std::printf("kernel path %s, precision %s, seed shift %d; BLAS %s\n",
                kernels::IsaReport().c_str(), InTestPrecision(Config{}).precision.c_str(),
                static_cast<int>(TestSeed(0)), kernels::BlasName().c_str());
  }
};

}  // namespace needlerl::learner

#endif  // NEEDLERL_TESTS_LEARNER_LEARNING_VARIANT_H_
