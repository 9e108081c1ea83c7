// The kernel path and precision a learning test runs on. tests/learner/CMakeLists.txt registers
// every learning test once per path (the CPU's default, NEEDLERL_ISA=avx512, NEEDLERL_ISA=avx2)
// and per precision (fp32, bf16), as TEST.PATH.PRECISION, and tells each which through:
//   NEEDLERL_TEST_PATH       "default", "avx512" or "avx2": the path the variant stands for
//                            (ctest sets NEEDLERL_ISA to the forced ones itself)
//   NEEDLERL_TEST_PRECISION  "fp32" or "bf16": the precision every run of the test trains in
// With neither set (the binary run by hand), a test runs on the CPU's default path in the
// config's default precision.
//
// A variant whose products another variant already computes on this CPU skips (ctest lists it
// as skipped, saying why): a forced path the CPU does not have (NEEDLERL_ISA names a ceiling,
// so avx512 on a CPU without AVX-512 runs the avx2 variant's path), and the default path when
// it is one of the forced ones (on every CPU without AMX). Same path, precision, spec and seed
// give the same bits, so the skipped run could only repeat the other's result.
#ifndef NEEDLERL_TESTS_LEARNER_LEARNING_VARIANT_H_
#define NEEDLERL_TESTS_LEARNER_LEARNING_VARIANT_H_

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
  if (!precision.empty() && !kernels::ParsePrecision(precision)) {
    std::fprintf(stderr, "NEEDLERL_TEST_PRECISION must be fp32 or bf16, got '%s'\n",
                 precision.c_str());
    std::exit(2);
  }
  return precision;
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

// Why this variant's products repeat another variant's on this CPU, or "" when they do not.
inline std::string RepeatedVariant() {
  const std::string path = TestEnv("NEEDLERL_TEST_PATH");
  const std::string& isa = kernels::Isa();
  if (path.empty()) return "";
  if (path == "default") {
    if (isa == "avx512" || isa == "avx2") {
      return "the default path here is " + isa + ", which the " + isa + " variant runs";
    }
    return "";
  }
  if (isa.rfind(path, 0) != 0) {
    return "this CPU has no " + path + " path: NEEDLERL_ISA=" + path + " runs " + isa +
           ", which that variant runs";
  }
  return "";
}

// The fixture of a learning test: skips a repeated variant, and prints the path and precision
// the test runs on.
class LearningVariant : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string path = TestEnv("NEEDLERL_TEST_PATH");
    if (path == "avx512" || path == "avx2") {
      ASSERT_EQ(TestEnv("NEEDLERL_ISA"), path) << "NEEDLERL_TEST_PATH and NEEDLERL_ISA disagree";
    }
    if (const std::string why = RepeatedVariant(); !why.empty()) GTEST_SKIP() << why;
    std::printf("kernel path %s, precision %s; BLAS %s\n", kernels::IsaReport().c_str(),
                InTestPrecision(Config{}).precision.c_str(), kernels::BlasName().c_str());
  }
};

}  // namespace needlerl::learner

#endif  // NEEDLERL_TESTS_LEARNER_LEARNING_VARIANT_H_
