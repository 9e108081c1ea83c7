#include "learner/kernels_avx512.h"

#include <immintrin.h>

#include <cstdint>
#include <cstdlib>
#include <new>

namespace needlerl::learner::kernels::avx512 {
namespace {

// 16 floats in a zmm register, and what kernels_simd.inc does with them.
struct V {
  using F = __m512;
  static constexpr int kLanes = 16;
  // Columns of a block: 2 × 8 accumulators, the two rows of the panel and a broadcast are 19 of
  // the 32 registers, and the 8 column pointers fit the general registers beside the loop's own.
  static constexpr int kNr = 8;

  static __mmask16 First(int valid) {
    return valid >= 16  ? __mmask16(0xffff)
           : valid <= 0 ? __mmask16(0)
                        : __mmask16((1u << valid) - 1);
  }
  static F Zero() { return _mm512_setzero_ps(); }
  static F Load(const float* p) { return _mm512_loadu_ps(p); }
  static F LoadFirst(const float* p, int valid) { return _mm512_maskz_loadu_ps(First(valid), p); }
  static void Store(float* p, F x) { _mm512_storeu_ps(p, x); }
  static void StoreFirst(float* p, F x, int valid) { _mm512_mask_storeu_ps(p, First(valid), x); }
  static F Broadcast(const float* p) { return _mm512_set1_ps(*p); }
  static F Fma(F a, F b, F c) { return _mm512_fmadd_ps(a, b, c); }
  // Neighbours swapped: lanes 2i and 2i + 1 trade places.
  static F SwapPairs(F x) { return _mm512_permute_ps(x, _MM_SHUFFLE(2, 3, 0, 1)); }
  static F Add(F a, F b) { return _mm512_add_ps(a, b); }
  // max(a, b); where either is NaN, b.
  static F Max(F a, F b) { return _mm512_max_ps(a, b); }
  // v where m > 0, else 0 (also where m is NaN).
  static F ZeroUnlessPositive(F v, F m) {
    return _mm512_maskz_mov_ps(_mm512_cmp_ps_mask(m, _mm512_setzero_ps(), _CMP_GT_OQ), v);
  }
  // Each float rounded to bf16 (to nearest even) and back: denormals to ±0, NaN unchanged.
  static F RoundBf16(F x) {
    const __m512i u = _mm512_castps_si512(x);
    const __m512i exp = _mm512_and_si512(u, _mm512_set1_epi32(0x7f800000));
    const __m512i lsb = _mm512_and_si512(_mm512_srli_epi32(u, 16), _mm512_set1_epi32(1));
    __m512i r =
        _mm512_and_si512(_mm512_add_epi32(u, _mm512_add_epi32(lsb, _mm512_set1_epi32(0x7fff))),
                         _mm512_set1_epi32(static_cast<int>(0xffff0000u)));
    const __mmask16 zero_exp = _mm512_cmpeq_epi32_mask(exp, _mm512_setzero_si512());
    r = _mm512_mask_mov_epi32(
        r, zero_exp, _mm512_and_si512(u, _mm512_set1_epi32(static_cast<int>(0x80000000u))));
    const __mmask16 nan = _mm512_cmpeq_epi32_mask(exp, _mm512_set1_epi32(0x7f800000)) &
                          _mm512_test_epi32_mask(u, _mm512_set1_epi32(0x007fffff));
    return _mm512_castsi512_ps(_mm512_mask_mov_epi32(r, nan, u));
  }
  // r[i] (row i of a 16 × 16 block) becomes column i: pairs unpacked, then quads shuffled within
  // 128-bit lanes, then the lanes across groups of four rows.
  static void Transpose(F (&r)[16]) {
    F t[16], u[16];
    for (int i = 0; i < 16; i += 2) {
      t[i] = _mm512_unpacklo_ps(r[i], r[i + 1]);
      t[i + 1] = _mm512_unpackhi_ps(r[i], r[i + 1]);
    }
    for (int g = 0; g < 16; g += 4) {
      u[g] = _mm512_shuffle_ps(t[g], t[g + 2], _MM_SHUFFLE(1, 0, 1, 0));
      u[g + 1] = _mm512_shuffle_ps(t[g], t[g + 2], _MM_SHUFFLE(3, 2, 3, 2));
      u[g + 2] = _mm512_shuffle_ps(t[g + 1], t[g + 3], _MM_SHUFFLE(1, 0, 1, 0));
      u[g + 3] = _mm512_shuffle_ps(t[g + 1], t[g + 3], _MM_SHUFFLE(3, 2, 3, 2));
    }
    for (int c = 0; c < 4; ++c) {
      const F x0 = _mm512_shuffle_f32x4(u[c], u[4 + c], _MM_SHUFFLE(2, 0, 2, 0));
      const F x1 = _mm512_shuffle_f32x4(u[c], u[4 + c], _MM_SHUFFLE(3, 1, 3, 1));
      const F y0 = _mm512_shuffle_f32x4(u[8 + c], u[12 + c], _MM_SHUFFLE(2, 0, 2, 0));
      const F y1 = _mm512_shuffle_f32x4(u[8 + c], u[12 + c], _MM_SHUFFLE(3, 1, 3, 1));
      r[c] = _mm512_shuffle_f32x4(x0, y0, _MM_SHUFFLE(2, 0, 2, 0));
      r[8 + c] = _mm512_shuffle_f32x4(x0, y0, _MM_SHUFFLE(3, 1, 3, 1));
      r[4 + c] = _mm512_shuffle_f32x4(x1, y1, _MM_SHUFFLE(2, 0, 2, 0));
      r[12 + c] = _mm512_shuffle_f32x4(x1, y1, _MM_SHUFFLE(3, 1, 3, 1));
    }
  }
};

// 64-byte aligned scratch, grown on first use and kept. Not std::vector: its member templates
// instantiated here, with this file's flags, could be the copy the linker keeps for the whole
// program (see the header).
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
  uint32_t* Words(size_t count) { return reinterpret_cast<uint32_t*>(Reserve(count)); }

 private:
  float* data_ = nullptr;
  size_t capacity_ = 0;
};

#include "learner/kernels_simd.inc"

// ---- bf16 on VDPBF16PS. A pair is two bf16 in one 32-bit word: element 2q in its low half,
// 2q + 1 in its high half, as the instruction reads them; K padded to even with zeros.

// Two vectors of 16 floats (x: elements 2q, y: 2q + 1, for 16 rows) as 16 pairs.
inline __m512i Pairs(__m512 x, __m512 y) {
  static const __m512i kInterleave =
      _mm512_set_epi16(31, 15, 30, 14, 29, 13, 28, 12, 27, 11, 26, 10, 25, 9, 24, 8, 23, 7, 22, 6,
                       21, 5, 20, 4, 19, 3, 18, 2, 17, 1, 16, 0);
  return _mm512_permutexvar_epi16(kInterleave, (__m512i)_mm512_cvtne2ps_pbh(y, x));
}

// op(A) in panels of kMr rows, pair by pair (kq pairs of kMr words each); zero past m and k.
void PackPairsA(Op op_a, int m, int k, const float* a, int lda, int kq, uint32_t* out) {
  const int panels = RoundUp(m, kMr) / kMr;
  for (int p = 0; p < panels; ++p) {
    uint32_t* dst = out + static_cast<int64_t>(p) * kMr * kq;
    for (int v = 0; v < kMr; v += 16) {
      const int i0 = p * kMr + v;
      if (op_a == Op::kN) {
        // Columns 2q and 2q + 1 of A, 16 rows at a time.
        for (int q = 0; q < kq; ++q) {
          const float* x = a + static_cast<int64_t>(2 * q) * lda + i0;
          const __m512 vx = V::LoadFirst(x, m - i0);
          const __m512 vy = 2 * q + 1 < k ? V::LoadFirst(x + lda, m - i0) : V::Zero();
          _mm512_storeu_si512(dst + static_cast<int64_t>(q) * kMr + v, Pairs(vx, vy));
        }
        continue;
      }
      // op(A)(i, kk) = A(kk, i): column i of A holds pair after pair. 16 rows × 16 pairs at a
      // time: each row's 32 values become 16 pairs, then the 16 × 16 words are transposed.
      for (int q0 = 0; q0 < kq; q0 += 16) {
        __m512 w[16];
        for (int r = 0; r < 16; ++r) {
          if (i0 + r >= m) {
            w[r] = V::Zero();
            continue;
          }
          const float* col = a + static_cast<int64_t>(i0 + r) * lda + 2 * q0;
          const __m512 lo = V::LoadFirst(col, k - 2 * q0);
          const __m512 hi = V::LoadFirst(col + 16, k - 2 * q0 - 16);
          w[r] = (__m512)_mm512_cvtne2ps_pbh(hi, lo);
        }
        V::Transpose(w);
        for (int q = 0; q < 16 && q0 + q < kq; ++q) {
          _mm512_storeu_ps(reinterpret_cast<float*>(dst) + static_cast<int64_t>(q0 + q) * kMr + v,
                           w[q]);
        }
      }
    }
  }
}

// op(B) as pairs; column j's pair q is out[j · cs + q · ks] (the two strides returned).
void PackPairsB(Op op_b, int n, int k, const float* b, int ldb, int kq, uint32_t* out, int64_t& cs,
                int64_t& ks) {
  if (op_b == Op::kN) {
    // Column j of B, contiguous: 32 values become 16 pairs.
    cs = kq;
    ks = 1;
    for (int j = 0; j < n; ++j) {
      const float* src = b + static_cast<int64_t>(j) * ldb;
      uint32_t* dst = out + static_cast<int64_t>(j) * kq;
      for (int q = 0; q < kq; q += 16) {
        const __m512 lo = V::LoadFirst(src + 2 * q, k - 2 * q);
        const __m512 hi = V::LoadFirst(src + 2 * q + 16, k - 2 * q - 16);
        _mm512_mask_storeu_epi32(dst + q, V::First(kq - q), (__m512i)_mm512_cvtne2ps_pbh(hi, lo));
      }
    }
    return;
  }
  // op(B)(kk, j) = B(j, kk): rows 2q and 2q + 1 of op(B) are columns of B, contiguous in j.
  cs = 1;
  ks = n;
  for (int q = 0; q < kq; ++q) {
    const float* x = b + static_cast<int64_t>(2 * q) * ldb;
    uint32_t* dst = out + static_cast<int64_t>(q) * n;
    for (int j = 0; j < n; j += 16) {
      const __m512 vx = V::LoadFirst(x + j, n - j);
      const __m512 vy = 2 * q + 1 < k ? V::LoadFirst(x + ldb + j, n - j) : V::Zero();
      _mm512_mask_storeu_epi32(dst + j, V::First(n - j), Pairs(vx, vy));
    }
  }
}

// The chain on VDPBF16PS: one instruction per pair of K.
struct Bf16Native {
  using T = uint32_t;
  template <int R, int NC>
  static inline void Run(const uint32_t* panel, int64_t ps, int kq, const uint32_t* const* col,
                         int64_t ks, __m512 (&acc)[R][NC]) {
    for (int q = 0; q < kq; ++q) {
      __m512bh x[R];
      for (int r = 0; r < R; ++r) {
        x[r] = (__m512bh)_mm512_loadu_si512(panel + q * ps + r * 16);
      }
      for (int c = 0; c < NC; ++c) {
        const __m512bh y = (__m512bh)_mm512_set1_epi32(static_cast<int>(col[c][q * ks]));
        for (int r = 0; r < R; ++r) acc[r][c] = _mm512_dpbf16_ps(acc[r][c], x[r], y);
      }
    }
  }
};

void GemmNativeBf16(Op op_a, Op op_b, int m, int n, int k, const float* a, int lda, const float* b,
                    int ldb, float* c, int ldc, const Epilogue& e) {
  if (m <= 0 || n <= 0) return;
  const int kq = (k + 1) / 2;
  Scratch& s = ThreadScratch();
  uint32_t* pa = s.a.Words(static_cast<size_t>(RoundUp(m, kMr)) * (kq > 0 ? kq : 1));
  uint32_t* pb = s.b.Words(static_cast<size_t>(RoundUp(n, 16)) * (kq > 0 ? RoundUp(kq, 16) : 1));
  PackPairsA(op_a, m, k, a, lda, kq, pa);
  int64_t cs = 0, ks = 0;
  PackPairsB(op_b, n, k, b, ldb, kq, pb, cs, ks);
  const Panels<uint32_t> panels{.packed = pa};
  MultiplyColumns<Bf16Native>(m, kq, panels, pb, cs, ks, n, c, ldc, e, PartialFor(s, m, n, kq));
}

}  // namespace

void Gemm(Precision precision, bool native_bf16, Op op_a, Op op_b, int m, int n, int k,
          const float* a, int lda, const float* b, int ldb, float* c, int ldc, const Epilogue& e) {
  if (precision == Precision::kFp32) {
    GemmColumns<false>(op_a, op_b, m, n, k, a, lda, b, ldb, c, ldc, e);
  } else if (native_bf16) {
    GemmNativeBf16(op_a, op_b, m, n, k, a, lda, b, ldb, c, ldc, e);
  } else {
    GemmColumns<true>(op_a, op_b, m, n, k, a, lda, b, ldb, c, ldc, e);
  }
}

}  // namespace needlerl::learner::kernels::avx512
