#include "learner/kernels.h"

#include <xmmintrin.h>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Core>

#include "learner/kernels_avx2.h"
#include "learner/kernels_avx512.h"
#include "learner/rng.h"

namespace needlerl::learner::kernels {
namespace {

using MatrixF = Eigen::MatrixXf;
using MatrixD = Eigen::MatrixXd;

MatrixF Random(int rows, int cols, Rng& rng) {
  MatrixF m(rows, cols);
  for (float& v : m.reshaped()) v = static_cast<float>(rng.Uniform(-1, 1));
  return m;
}

// bf16 of x (round to nearest even, denormals to zero) as a double.
double Bf16(float x) {
  uint32_t u;
  std::memcpy(&u, &x, sizeof(u));
  if ((u & 0x7f800000u) == 0) return 0.0;
  u = (u + 0x7fffu + ((u >> 16) & 1u)) & 0xffff0000u;
  float r;
  std::memcpy(&r, &u, sizeof(r));
  return r;
}

MatrixD Rounded(const MatrixF& m, bool bf16) {
  MatrixD d = m.cast<double>();
  if (bf16) {
    for (Eigen::Index i = 0; i < m.size(); ++i) d.data()[i] = Bf16(m.data()[i]);
  }
  return d;
}

// (m, n, k, op_a, op_b): the shapes of an MLP's forward, weight-gradient and input-gradient
// products (first layers of 20 and 25 inputs, outputs of 5 and 1), and odd sizes around the
// 16 / 32 tile edges.
using Case = std::tuple<int, int, int, Op, Op>;
const Case kCases[] = {
    {256, 256, 256, Op::kN, Op::kN}, {256, 128, 20, Op::kN, Op::kN}, {5, 256, 256, Op::kN, Op::kN},
    {1, 77, 256, Op::kN, Op::kN},    {256, 25, 256, Op::kN, Op::kT}, {5, 256, 256, Op::kN, Op::kT},
    {25, 256, 256, Op::kT, Op::kN},  {256, 256, 1, Op::kT, Op::kN},  {17, 33, 47, Op::kT, Op::kT},
    {48, 31, 63, Op::kN, Op::kT},    {33, 65, 17, Op::kT, Op::kN},
};

class GemmTest : public ::testing::TestWithParam<Precision> {};

// Every case, with every epilogue, against the product of the (rounded) operands in double.
TEST_P(GemmTest, MatchesTheProductOfTheRoundedOperandsInDouble) {
  const Precision precision = GetParam();
  const bool bf16 = precision == Precision::kBf16;
  Rng rng(7);
  for (const auto& [m, n, k, op_a, op_b] : kCases) {
    SCOPED_TRACE(testing::Message() << m << "x" << n << "x" << k << " ta " << (op_a == Op::kT)
                                    << " tb " << (op_b == Op::kT));
    const MatrixF a = op_a == Op::kN ? Random(m, k, rng) : Random(k, m, rng);
    const MatrixF b = op_b == Op::kN ? Random(k, n, rng) : Random(n, k, rng);
    const MatrixF bias = Random(m, 1, rng);
    const MatrixF mask = Random(m, n, rng);
    const MatrixF start = Random(m, n, rng);
    MatrixD ad = Rounded(a, bf16), bd = Rounded(b, bf16);
    if (op_a == Op::kT) ad.transposeInPlace();
    if (op_b == Op::kT) bd.transposeInPlace();
    const MatrixD product = ad * bd;
    const double tolerance = 1e-5 * std::sqrt(static_cast<double>(k)) + 1e-6;

    for (int variant = 0; variant < 4; ++variant) {
      Epilogue e;
      MatrixD want = product;
      MatrixF c = start;
      if (variant == 1) {  // bias + ReLU (a hidden layer's forward pass)
        e.bias = bias.data();
        e.relu = true;
        want = (product.colwise() + bias.cast<double>().col(0)).cwiseMax(0.0);
      } else if (variant == 2) {  // ReLU mask (its backward pass)
        e.mask = mask.data();
        want = (mask.array() > 0).select(product, 0.0);
      } else if (variant == 3) {  // accumulate
        e.accumulate = true;
        want = product + start.cast<double>();
      }
      Gemm(precision, op_a, op_b, m, n, k, a.data(), a.rows(), b.data(), b.rows(), c.data(), m, e);
      const double error = (c.cast<double>() - want).cwiseAbs().maxCoeff();
      EXPECT_LT(error, tolerance) << "epilogue variant " << variant;
    }
  }
}

// The chain every element of our kernels is (kernels_simd.inc): float32 FMAs over kk = 0, 1, …
// from +0; for bf16 over the rounded operands in VDPBF16PS's order, 1, 0, 3, 2, …, a +0 first for
// the pad of odd k; then the epilogue; denormals flushed to zero as Gemm has them.
MatrixF ReferenceChain(Precision precision, Op op_a, Op op_b, int m, int n, int k, const MatrixF& a,
                       const MatrixF& b, const MatrixF& start, const Epilogue& e) {
  const unsigned int mxcsr = _mm_getcsr();
  _mm_setcsr(mxcsr | 0x8040u);
  const bool bf16 = precision == Precision::kBf16;
  auto at = [&](const MatrixF& x, Op op, int r, int c) {
    const float v = op == Op::kN ? x(r, c) : x(c, r);
    return bf16 ? static_cast<float>(Bf16(v)) : v;
  };
  MatrixF c = start;
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < m; ++i) {
      volatile float acc = 0.0f;  // volatile: one rounding per step, as the kernels do
      auto step = [&](int kk) { acc = std::fma(at(a, op_a, i, kk), at(b, op_b, kk, j), acc); };
      if (!bf16) {
        for (int kk = 0; kk < k; ++kk) step(kk);
      } else {
        int kk = 0;
        for (; kk + 1 < k; kk += 2) {
          step(kk + 1);
          step(kk);
        }
        if (kk < k) {
          acc = acc + 0.0f;
          step(kk);
        }
      }
      float v = acc;
      if (e.accumulate) v = start(i, j) + v;
      if (e.bias) v += e.bias[i];
      if (e.relu && v < 0.0f) v = 0.0f;
      if (e.mask && !(e.mask[i + static_cast<int64_t>(j) * m] > 0.0f)) v = 0.0f;
      c(i, j) = v;
    }
  }
  _mm_setcsr(mxcsr);
  return c;
}

// On our kernels (every path but AMX and the BLAS) each element is exactly that chain, whatever
// the shape, the block it falls in, the chunk of K (k = 600 takes three) or the vector width: so
// fp32 and bf16 give the same bits on avx2, avx512 and avx512-bf16. Run under each NEEDLERL_ISA.
TEST_P(GemmTest, EveryElementIsOneChainOfFmas) {
  if (Isa() == "generic" || (AmxActive() && GetParam() == Precision::kBf16)) {
    GTEST_SKIP() << "products on " << Isa() << " are not our chain";
  }
  const Precision precision = GetParam();
  Rng rng(13);
  std::vector<Case> cases(std::begin(kCases), std::end(kCases));
  cases.push_back({40, 19, 600, Op::kN, Op::kT});  // three chunks of K
  cases.push_back({33, 9, 601, Op::kT, Op::kN});
  for (const auto& [m, n, k, op_a, op_b] : cases) {
    SCOPED_TRACE(testing::Message() << m << "x" << n << "x" << k << " ta " << (op_a == Op::kT)
                                    << " tb " << (op_b == Op::kT));
    const MatrixF a = op_a == Op::kN ? Random(m, k, rng) : Random(k, m, rng);
    const MatrixF b = op_b == Op::kN ? Random(k, n, rng) : Random(n, k, rng);
    const MatrixF bias = Random(m, 1, rng), mask = Random(m, n, rng), start = Random(m, n, rng);
    const Epilogue epilogues[] = {
        {}, {.bias = bias.data(), .relu = true}, {.mask = mask.data()}, {.accumulate = true}};
    for (const Epilogue& e : epilogues) {
      MatrixF c = start;
      Gemm(precision, op_a, op_b, m, n, k, a.data(), a.rows(), b.data(), b.rows(), c.data(), m, e);
      const MatrixF want = ReferenceChain(precision, op_a, op_b, m, n, k, a, b, start, e);
      EXPECT_EQ(std::memcmp(c.data(), want.data(), sizeof(float) * c.size()), 0)
          << "max difference " << (c - want).cwiseAbs().maxCoeff();
    }
  }
}

// The three kernels of this file's CPU called side by side: bf16 on VDPBF16PS and emulated on
// AVX-512 and AVX2 FMAs give the same bits, and so does fp32 on AVX-512 and AVX2.
TEST(GemmPathsTest, TheCpuPathsGiveTheSameBits) {
  const std::string features = " " + CpuFeatures() + " ";
  if (features.find(" avx512bw/vl/dq ") == std::string::npos) {
    GTEST_SKIP() << "no AVX-512 here: " << features;
  }
  const bool native = features.find(" avx512bf16 ") != std::string::npos;
  Rng rng(17);
  const unsigned int mxcsr = _mm_getcsr();
  _mm_setcsr(mxcsr | 0x8040u);  // as Gemm sets it
  for (const auto& [m, n, k, op_a, op_b] : kCases) {
    SCOPED_TRACE(testing::Message() << m << "x" << n << "x" << k);
    const MatrixF a = op_a == Op::kN ? Random(m, k, rng) : Random(k, m, rng);
    const MatrixF b = op_b == Op::kN ? Random(k, n, rng) : Random(n, k, rng);
    const MatrixF bias = Random(m, 1, rng);
    const Epilogue e{.bias = bias.data(), .relu = true};
    for (const Precision precision : {Precision::kFp32, Precision::kBf16}) {
      MatrixF on_avx2(m, n), on_avx512(m, n), on_native(m, n);
      avx2::Gemm(precision, op_a, op_b, m, n, k, a.data(), a.rows(), b.data(), b.rows(),
                 on_avx2.data(), m, e);
      avx512::Gemm(precision, false, op_a, op_b, m, n, k, a.data(), a.rows(), b.data(), b.rows(),
                   on_avx512.data(), m, e);
      EXPECT_EQ(std::memcmp(on_avx2.data(), on_avx512.data(), sizeof(float) * m * n), 0)
          << PrecisionName(precision);
      if (precision == Precision::kBf16 && native) {
        avx512::Gemm(precision, true, op_a, op_b, m, n, k, a.data(), a.rows(), b.data(), b.rows(),
                     on_native.data(), m, e);
        EXPECT_EQ(std::memcmp(on_native.data(), on_avx512.data(), sizeof(float) * m * n), 0)
            << "VDPBF16PS against its emulation, max difference "
            << (on_native - on_avx512).cwiseAbs().maxCoeff();
      }
    }
  }
  _mm_setcsr(mxcsr);
}

// bf16 really rounds: its products differ from float32's by about 2⁻⁹ relative, not 2⁻²⁴.
TEST(GemmPrecisionTest, Bf16RoundsTheOperandsAndFp32DoesNot) {
  Rng rng(3);
  const MatrixF a = Random(64, 64, rng), b = Random(64, 64, rng);
  MatrixF c32(64, 64), c16(64, 64);
  Gemm(Precision::kFp32, Op::kN, Op::kN, 64, 64, 64, a.data(), 64, b.data(), 64, c32.data(), 64);
  Gemm(Precision::kBf16, Op::kN, Op::kN, 64, 64, 64, a.data(), 64, b.data(), 64, c16.data(), 64);
  const MatrixD exact = a.cast<double>() * b.cast<double>();
  EXPECT_LT((c32.cast<double>() - exact).cwiseAbs().maxCoeff(), 1e-4);
  EXPECT_GT((c16.cast<double>() - exact).cwiseAbs().maxCoeff(), 1e-3);
}

// A NaN operand comes out as NaN through bias and ReLU, so a diverged network is seen as one.
TEST_P(GemmTest, NanSurvivesTheReluEpilogue) {
  Rng rng(9);
  MatrixF w = Random(64, 8, rng);
  const MatrixF x = Random(8, 32, rng), bias = Random(64, 1, rng);
  w(3, 0) = std::numeric_limits<float>::quiet_NaN();
  MatrixF c(64, 32);
  Gemm(GetParam(), Op::kN, Op::kN, 64, 32, 8, w.data(), 64, x.data(), 8, c.data(), 64,
       {.bias = bias.data(), .relu = true});
  for (int j = 0; j < 32; ++j) EXPECT_TRUE(std::isnan(c(3, j))) << j;
  EXPECT_FALSE(std::isnan(c(4, 0)));
}

// Splitting C's columns over threads computes every column as one thread would.
TEST_P(GemmTest, TwoThreadsGiveTheBitsOfOne) {
  const Precision precision = GetParam();
  Rng rng(11);
  for (const int n : {256, 2048, 40}) {
    const MatrixF w = Random(256, 256, rng), x = Random(256, n, rng), bias = Random(256, 1, rng);
    MatrixF one(256, n), two(256, n);
    const Epilogue e{.bias = bias.data(), .relu = true};
    Gemm(precision, Op::kN, Op::kN, 256, n, 256, w.data(), 256, x.data(), 256, one.data(), 256, e,
         1);
    Gemm(precision, Op::kN, Op::kN, 256, n, 256, w.data(), 256, x.data(), 256, two.data(), 256, e,
         2);
    EXPECT_EQ(std::memcmp(one.data(), two.data(), sizeof(float) * one.size()), 0) << "n " << n;
  }
}

// The same inputs give the same bits on every call.
TEST_P(GemmTest, IsDeterministic) {
  Rng rng(5);
  const MatrixF a = Random(256, 256, rng), b = Random(256, 300, rng);
  MatrixF first(256, 300), again(256, 300);
  Gemm(GetParam(), Op::kT, Op::kN, 256, 300, 256, a.data(), 256, b.data(), 256, first.data(), 256);
  Gemm(GetParam(), Op::kT, Op::kN, 256, 300, 256, a.data(), 256, b.data(), 256, again.data(), 256);
  EXPECT_EQ(std::memcmp(first.data(), again.data(), sizeof(float) * first.size()), 0);
}

INSTANTIATE_TEST_SUITE_P(Precisions, GemmTest,
                         ::testing::Values(Precision::kFp32, Precision::kBf16),
                         [](const auto& info) { return std::string(PrecisionName(info.param)); });

// NEEDLERL_ISA forces a lesser path (the package's portable kernels, issue 17): "avx2" keeps
// every product off AVX-512 and AMX, "avx512" off VDPBF16PS and AMX; the native precision
// follows the path.
TEST(KernelsTest, TheIsaFollowsNeedlerlIsa) {
  const char* forced = std::getenv("NEEDLERL_ISA");
  if (forced == nullptr || *forced == '\0') GTEST_SKIP() << "NEEDLERL_ISA is not set";
  const std::string want = forced;
  if (want != "avx2" && want != "avx512") GTEST_SKIP() << "NEEDLERL_ISA=" << want;
  EXPECT_EQ(Isa(), want);
  EXPECT_FALSE(AmxActive());
  EXPECT_EQ(NativePrecision(), Precision::kFp32);
  // `needlerl version` says what was chosen, from what, and why.
  EXPECT_EQ(IsaReport().rfind(want + " (cpu: " + CpuFeatures(), 0), 0u) << IsaReport();
  EXPECT_NE(IsaReport().find("; NEEDLERL_ISA=" + want + ")"), std::string::npos) << IsaReport();
  // OpenBLAS follows: AVX2 kernels for avx2 (unless the user named a core).
  if (want == "avx2" && std::getenv("OPENBLAS_CORETYPE") == nullptr) {
    EXPECT_NE(BlasName().find("core Haswell"), std::string::npos) << BlasName();
  }
}

// The native precision is bf16 exactly where a path has it in hardware.
TEST(KernelsTest, NativePrecisionIsBf16OnlyWithBf16Hardware) {
  const bool bf16_hardware = Isa() == "avx512-bf16" || AmxActive();
  EXPECT_EQ(NativePrecision(), bf16_hardware ? Precision::kBf16 : Precision::kFp32) << Isa();
}

// The features are the CPU's, whatever was forced: the CPU's own answer agrees.
TEST(KernelsTest, CpuFeaturesAreTheCpus) {
  std::string features = " ";
  features += CpuFeatures();
  features += ' ';
  EXPECT_EQ(features.find(" avx2 ") != std::string::npos, __builtin_cpu_supports("avx2") != 0);
  EXPECT_EQ(features.find(" avx512f ") != std::string::npos,
            __builtin_cpu_supports("avx512f") != 0);
  EXPECT_EQ(IsaReport().rfind(Isa() + " (cpu: ", 0), 0u) << IsaReport();
  // AMX is chosen only where the CPU has it and the tile state was granted.
  if (AmxActive()) {
    EXPECT_NE(features.find(" amx-bf16 "), std::string::npos) << features;
  }
}

TEST(KernelsTest, NamesTheIsaAndTheBlas) {
  EXPECT_FALSE(Isa().empty());
  EXPECT_NE(BlasName().find("OpenBLAS"), std::string::npos) << BlasName();
  EXPECT_EQ(ParsePrecision("bf16"), Precision::kBf16);
  EXPECT_EQ(ParsePrecision("fp32"), Precision::kFp32);
  EXPECT_EQ(ParsePrecision("fp16"), std::nullopt);
}

}  // namespace
}  // namespace needlerl::learner::kernels
