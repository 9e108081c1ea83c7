#include "learner/kernels_avx2.h"

#include <immintrin.h>

#include <cstdint>
#include <cstdlib>
#include <new>

namespace needlerl::learner::kernels::avx2 {
namespace {

// 8 floats in a ymm register, and what kernels_simd.inc does with them.
struct V {
  using F = __m256;
  static constexpr int kLanes = 8;
  // Columns of a block: 2 × 6 accumulators, the two rows of the panel and a broadcast are 15 of
  // the 16 registers.
  static constexpr int kNr = 6;

  // Lanes [0, valid) set.
  static __m256i First(int valid) {
    return _mm256_cmpgt_epi32(_mm256_set1_epi32(valid), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
  }
  static F Zero() { return _mm256_setzero_ps(); }
  static F Load(const float* p) { return _mm256_loadu_ps(p); }
  static F LoadFirst(const float* p, int valid) {
    return valid >= 8 ? _mm256_loadu_ps(p) : _mm256_maskload_ps(p, First(valid));
  }
  static void Store(float* p, F x) { _mm256_storeu_ps(p, x); }
  static void StoreFirst(float* p, F x, int valid) {
    if (valid >= 8) {
      _mm256_storeu_ps(p, x);
    } else {
      _mm256_maskstore_ps(p, First(valid), x);
    }
  }
  static F Broadcast(const float* p) { return _mm256_broadcast_ss(p); }
  static F Fma(F a, F b, F c) { return _mm256_fmadd_ps(a, b, c); }
  // Neighbours swapped: lanes 2i and 2i + 1 trade places.
  static F SwapPairs(F x) { return _mm256_permute_ps(x, _MM_SHUFFLE(2, 3, 0, 1)); }
  static F Add(F a, F b) { return _mm256_add_ps(a, b); }
  // max(a, b); where either is NaN, b.
  static F Max(F a, F b) { return _mm256_max_ps(a, b); }
  // v where m > 0, else 0 (also where m is NaN).
  static F ZeroUnlessPositive(F v, F m) {
    return _mm256_and_ps(_mm256_cmp_ps(m, _mm256_setzero_ps(), _CMP_GT_OQ), v);
  }
  // Each float rounded to bf16 (to nearest even) and back: denormals to ±0, NaN unchanged.
  static F RoundBf16(F x) {
    const __m256i u = _mm256_castps_si256(x);
    const __m256i exp = _mm256_and_si256(u, _mm256_set1_epi32(0x7f800000));
    const __m256i lsb = _mm256_and_si256(_mm256_srli_epi32(u, 16), _mm256_set1_epi32(1));
    __m256i r =
        _mm256_and_si256(_mm256_add_epi32(u, _mm256_add_epi32(lsb, _mm256_set1_epi32(0x7fff))),
                         _mm256_set1_epi32(static_cast<int>(0xffff0000u)));
    const __m256i zero_exp = _mm256_cmpeq_epi32(exp, _mm256_setzero_si256());
    r = _mm256_blendv_epi8(r, _mm256_and_si256(u, _mm256_set1_epi32(static_cast<int>(0x80000000u))),
                           zero_exp);
    const __m256i all_ones = _mm256_cmpeq_epi32(exp, _mm256_set1_epi32(0x7f800000));
    const __m256i mantissa = _mm256_and_si256(u, _mm256_set1_epi32(0x007fffff));
    const __m256i nan =
        _mm256_andnot_si256(_mm256_cmpeq_epi32(mantissa, _mm256_setzero_si256()), all_ones);
    return _mm256_castsi256_ps(_mm256_blendv_epi8(r, u, nan));
  }
  // r[i] (row i of an 8 × 8 block) becomes column i.
  static void Transpose(F (&r)[8]) {
    F t[8], u[8];
    for (int i = 0; i < 8; i += 2) {
      t[i] = _mm256_unpacklo_ps(r[i], r[i + 1]);
      t[i + 1] = _mm256_unpackhi_ps(r[i], r[i + 1]);
    }
    for (int g = 0; g < 8; g += 4) {
      u[g] = _mm256_shuffle_ps(t[g], t[g + 2], _MM_SHUFFLE(1, 0, 1, 0));
      u[g + 1] = _mm256_shuffle_ps(t[g], t[g + 2], _MM_SHUFFLE(3, 2, 3, 2));
      u[g + 2] = _mm256_shuffle_ps(t[g + 1], t[g + 3], _MM_SHUFFLE(1, 0, 1, 0));
      u[g + 3] = _mm256_shuffle_ps(t[g + 1], t[g + 3], _MM_SHUFFLE(3, 2, 3, 2));
    }
    for (int c = 0; c < 4; ++c) {
      r[c] = _mm256_permute2f128_ps(u[c], u[4 + c], 0x20);
      r[4 + c] = _mm256_permute2f128_ps(u[c], u[4 + c], 0x31);
    }
  }
};

// 64-byte aligned scratch, grown on first use and kept (not std::vector: see kernels_avx512.h).
class Buffer {
 public:
  Buffer() = default;
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;
  ~Buffer() { std::free(data_); }

  float* Reserve(size_t count) {
    if (count > capacity_) {
      std::free(data_);
      data_ = static_cast<float*>(std::aligned_alloc(64, (count * 4 + 63) / 64 * 64));
      if (data_ == nullptr) throw std::bad_alloc();
      capacity_ = count;
    }
    return data_;
  }

 private:
  float* data_ = nullptr;
  size_t capacity_ = 0;
};

#include "learner/kernels_simd.inc"

}  // namespace

void Gemm(Precision precision, Op op_a, Op op_b, int m, int n, int k, const float* a, int lda,
          const float* b, int ldb, float* c, int ldc, const Epilogue& e) {
  if (precision == Precision::kFp32) {
    GemmColumns<false>(op_a, op_b, m, n, k, a, lda, b, ldb, c, ldc, e);
  } else {
    GemmColumns<true>(op_a, op_b, m, n, k, a, lda, b, ldb, c, ldc, e);
  }
}

}  // namespace needlerl::learner::kernels::avx2
