#include "learner/kernels_amx.h"

#include <immintrin.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <new>

namespace needlerl::learner::kernels::amx {
namespace {

struct alignas(64) TileConfig {
  uint8_t palette = 0;
  uint8_t start_row = 0;
  uint8_t reserved[14] = {};
  uint16_t colsb[16] = {};
  uint8_t rows[16] = {};
};

// Every tile 16 rows of 64 bytes: A tiles 16 × 32 bf16, B tiles 16 pairs × 16 columns, C tiles
// 16 × 16 float32.
void ConfigureTiles() {
  thread_local bool configured = false;
  if (configured) return;
  TileConfig config;
  config.palette = 1;
  for (int t = 0; t < 8; ++t) {
    config.rows[t] = 16;
    config.colsb[t] = 64;
  }
  _tile_loadconfig(&config);
  configured = true;
}

inline int RoundUp(int x, int to) { return (x + to - 1) / to * to; }

// One float to bf16 as VCVTNE2PS2BF16 does it: round to nearest even, denormals to zero.
inline uint16_t ToBf16(float x) {
  uint32_t u;
  std::memcpy(&u, &x, sizeof(u));
  if ((u & 0x7f800000u) == 0) return static_cast<uint16_t>((u >> 16) & 0x8000u);  // ±0
  if ((u & 0x7f800000u) == 0x7f800000u && (u & 0x007fffffu)) {
    return static_cast<uint16_t>((u >> 16) | 0x40u);  // quiet NaN
  }
  return static_cast<uint16_t>((u + 0x7fffu + ((u >> 16) & 1u)) >> 16);
}

inline __mmask16 Mask16(int valid) {
  return valid >= 16 ? __mmask16(0xffff) : __mmask16((1u << std::max(valid, 0)) - 1u);
}

// r[i] (row i of a 16 × 16 block of 32-bit values) becomes column i: unpack pairs, shuffle
// quads within 128-bit lanes, then the lanes across the four groups of rows.
inline void Transpose16x16(__m512 r[16]) {
  __m512 t[16], u[16];
  for (int i = 0; i < 16; i += 2) {
    t[i] = _mm512_unpacklo_ps(r[i], r[i + 1]);
    t[i + 1] = _mm512_unpackhi_ps(r[i], r[i + 1]);
  }
  for (int g = 0; g < 16; g += 4) {  // u[g + c], lane l: column 4l + c of rows g..g + 3
    u[g] = _mm512_shuffle_ps(t[g], t[g + 2], _MM_SHUFFLE(1, 0, 1, 0));
    u[g + 1] = _mm512_shuffle_ps(t[g], t[g + 2], _MM_SHUFFLE(3, 2, 3, 2));
    u[g + 2] = _mm512_shuffle_ps(t[g + 1], t[g + 3], _MM_SHUFFLE(1, 0, 1, 0));
    u[g + 3] = _mm512_shuffle_ps(t[g + 1], t[g + 3], _MM_SHUFFLE(3, 2, 3, 2));
  }
  for (int c = 0; c < 4; ++c) {
    const __m512 x0 = _mm512_shuffle_f32x4(u[c], u[4 + c], _MM_SHUFFLE(2, 0, 2, 0));
    const __m512 x1 = _mm512_shuffle_f32x4(u[c], u[4 + c], _MM_SHUFFLE(3, 1, 3, 1));
    const __m512 y0 = _mm512_shuffle_f32x4(u[8 + c], u[12 + c], _MM_SHUFFLE(2, 0, 2, 0));
    const __m512 y1 = _mm512_shuffle_f32x4(u[8 + c], u[12 + c], _MM_SHUFFLE(3, 1, 3, 1));
    r[c] = _mm512_shuffle_f32x4(x0, y0, _MM_SHUFFLE(2, 0, 2, 0));
    r[8 + c] = _mm512_shuffle_f32x4(x0, y0, _MM_SHUFFLE(3, 1, 3, 1));
    r[4 + c] = _mm512_shuffle_f32x4(x1, y1, _MM_SHUFFLE(2, 0, 2, 0));
    r[12 + c] = _mm512_shuffle_f32x4(x1, y1, _MM_SHUFFLE(3, 1, 3, 1));
  }
}

// Tiles' A operand: rows × kp bf16, row-major, zero-padded; element (j, p) = op(B)(p, j).
__attribute__((noinline)) void PackRows(Op op_b, int n, int k, const float* b, int ldb, int rows,
                                        int kp, uint16_t* out) {
  if (op_b == Op::kN) {
    // Row j is column j of B, contiguous: 32 floats → 32 bf16 at a time.
    for (int j = 0; j < n; ++j) {
      const float* src = b + static_cast<int64_t>(j) * ldb;
      uint16_t* dst = out + static_cast<int64_t>(j) * kp;
      for (int p = 0; p < kp; p += 32) {
        const __m512 lo = _mm512_maskz_loadu_ps(Mask16(k - p), src + p);
        const __m512 hi = _mm512_maskz_loadu_ps(Mask16(k - p - 16), src + p + 16);
        _mm512_storeu_si512(dst + p, (__m512i)_mm512_cvtne2ps_pbh(hi, lo));
      }
    }
  } else {
    // Row j is row j of B (stride ldb): 16 × 16 blocks, transposed in registers, 32 → 32 bf16.
    for (int j0 = 0; j0 < n; j0 += 16) {
      const __mmask16 rows_in = Mask16(n - j0);
      for (int p0 = 0; p0 < kp; p0 += 32) {
        __m512 lo[16], hi[16];
        for (int i = 0; i < 16; ++i) {
          const float* col = b + j0 + static_cast<int64_t>(p0 + i) * ldb;
          lo[i] = p0 + i < k ? _mm512_maskz_loadu_ps(rows_in, col) : _mm512_setzero_ps();
          hi[i] = p0 + 16 + i < k ? _mm512_maskz_loadu_ps(rows_in, col + 16 * int64_t{ldb})
                                  : _mm512_setzero_ps();
        }
        Transpose16x16(lo);
        Transpose16x16(hi);
        for (int jj = 0; jj < 16 && j0 + jj < n; ++jj) {
          _mm512_storeu_si512(out + static_cast<int64_t>(j0 + jj) * kp + p0,
                              (__m512i)_mm512_cvtne2ps_pbh(hi[jj], lo[jj]));
        }
      }
    }
  }
  std::memset(out + static_cast<int64_t>(n) * kp, 0, sizeof(uint16_t) * (rows - n) * kp);
}

// Tiles' B operand in VNNI pairs: kp / 2 rows of mp pairs; pair (q, i) holds op(A)(i, 2q) and
// op(A)(i, 2q + 1).
__attribute__((noinline)) void PackPairs(Op op_a, int m, int k, const float* a, int lda, int mp,
                                         int kp, uint16_t* out) {
  if (op_a == Op::kN) {
    // op(A)(i, p) = A(i, p): columns 2q and 2q + 1 of A interleaved, 16 rows at a time.
    static const __m512i kInterleave =
        _mm512_set_epi16(31, 15, 30, 14, 29, 13, 28, 12, 27, 11, 26, 10, 25, 9, 24, 8, 23, 7, 22, 6,
                         21, 5, 20, 4, 19, 3, 18, 2, 17, 1, 16, 0);
    for (int q = 0; q < kp / 2; ++q) {
      const float* x = a + static_cast<int64_t>(2 * q) * lda;
      const float* y = x + lda;
      const bool has_x = 2 * q < k, has_y = 2 * q + 1 < k;
      uint16_t* dst = out + static_cast<int64_t>(q) * mp * 2;
      for (int i = 0; i < mp; i += 16) {
        const __mmask16 mask = Mask16(m - i);
        const __m512 vx = has_x ? _mm512_maskz_loadu_ps(mask, x + i) : _mm512_setzero_ps();
        const __m512 vy = has_y ? _mm512_maskz_loadu_ps(mask, y + i) : _mm512_setzero_ps();
        const __m512i both = (__m512i)_mm512_cvtne2ps_pbh(vy, vx);  // x in the low half
        _mm512_storeu_si512(dst + 2 * i, _mm512_permutexvar_epi16(kInterleave, both));
      }
    }
  } else {
    // op(A)(i, p) = A(p, i): column i of A holds pair after pair. 16 columns × 16 pairs at a
    // time: each column's 32 values become 16 pairs (32-bit units), and the 16 × 16 units are
    // transposed so that row q holds pair q of the 16 columns.
    for (int i0 = 0; i0 < mp; i0 += 16) {
      for (int p0 = 0; p0 < kp; p0 += 32) {
        __m512 units[16];
        for (int c = 0; c < 16; ++c) {
          if (i0 + c >= m) {
            units[c] = _mm512_setzero_ps();
            continue;
          }
          const float* col = a + static_cast<int64_t>(i0 + c) * lda + p0;
          const __m512 lo = _mm512_maskz_loadu_ps(Mask16(k - p0), col);
          const __m512 hi = _mm512_maskz_loadu_ps(Mask16(k - p0 - 16), col + 16);
          units[c] = (__m512)_mm512_cvtne2ps_pbh(hi, lo);  // pairs p0/2 .. p0/2 + 15
        }
        Transpose16x16(units);
        for (int q = 0; q < 16; ++q) {
          _mm512_storeu_ps(
              reinterpret_cast<float*>(out) + (static_cast<int64_t>(p0 / 2 + q) * mp + i0),
              units[q]);
        }
      }
    }
  }
}

// Writes the 16 × 16 tile buffer (rows j0.., columns i0.. of Cᵀ) into C through the epilogue.
void StoreTile(const float* tile, int j0, int i0, int m, int n, float* c, int ldc,
               const Epilogue& e) {
  const __mmask16 mask = Mask16(m - i0);
  if (!mask) return;
  const __m512 zero = _mm512_setzero_ps();
  const __m512 bias = e.bias ? _mm512_maskz_loadu_ps(mask, e.bias + i0) : zero;
  for (int r = 0; r < 16 && j0 + r < n; ++r) {
    const int64_t at = static_cast<int64_t>(j0 + r) * ldc + i0;
    __m512 v = _mm512_loadu_ps(tile + 16 * r);
    if (e.accumulate) v = _mm512_add_ps(v, _mm512_maskz_loadu_ps(mask, c + at));
    v = _mm512_add_ps(v, bias);
    if (e.relu) v = _mm512_max_ps(zero, v);  // max(0, NaN) is NaN: a diverged value shows
    if (e.mask) {
      const __mmask16 on =
          _mm512_cmp_ps_mask(_mm512_maskz_loadu_ps(mask, e.mask + at), zero, _CMP_GT_OQ);
      v = _mm512_maskz_mov_ps(on, v);
    }
    _mm512_mask_storeu_ps(c + at, mask, v);
  }
}

// A block of bf16 values, 64-byte aligned, grown on first use and kept. Not std::vector: its
// member templates instantiated here, with this file's AVX-512 flags, could be the copy the
// linker keeps for the whole program (see the header).
class Buffer {
 public:
  Buffer() = default;
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;
  ~Buffer() { std::free(data_); }

  uint16_t* Reserve(size_t count) {
    if (count > capacity_) {
      std::free(data_);
      data_ = static_cast<uint16_t*>(std::aligned_alloc(64, RoundUp(count * 2, 64)));
      if (data_ == nullptr) throw std::bad_alloc();
      capacity_ = count;
    }
    return data_;
  }

 private:
  static size_t RoundUp(size_t x, size_t to) { return (x + to - 1) / to * to; }
  uint16_t* data_ = nullptr;
  size_t capacity_ = 0;
};

struct Packed {
  Buffer rows, pairs;
};

Packed& Buffers() {
  thread_local Packed packed;
  return packed;
}

// Accumulator tile `t` (0-3) to `dst`, rows `stride` bytes apart. A switch: the tile
// instructions name their tile register in the instruction itself.
void StoreAccumulator(int t, void* dst, int stride) {
  switch (t) {
    case 0:
      _tile_stored(0, dst, stride);
      break;
    case 1:
      _tile_stored(1, dst, stride);
      break;
    case 2:
      _tile_stored(2, dst, stride);
      break;
    default:
      _tile_stored(3, dst, stride);
      break;
  }
}

// Accumulates the 32 × 32 block of Cᵀ at rows j0.., columns i0.. over the whole K: tiles 0 and 1
// its upper left and right 16 × 16 quarters, tiles 2 and 3 the lower ones (those outside the
// padded Cᵀ, where !two_rows or !two_cols, are left at zero).
void MultiplyBlock(const uint16_t* rows, const uint16_t* pairs, int kp, int mp, int j0, int i0,
                   bool two_rows, bool two_cols) {
  const int row_stride = kp * 2, pair_stride = mp * 4;  // bytes
  _tile_zero(0);
  _tile_zero(1);
  _tile_zero(2);
  _tile_zero(3);
  for (int p = 0; p < kp; p += 32) {
    const uint16_t* a0 = rows + static_cast<int64_t>(j0) * kp + p;
    const uint16_t* b0 = pairs + static_cast<int64_t>(p / 2) * mp * 2 + i0 * 2;
    _tile_loadd(4, a0, row_stride);
    _tile_loadd(6, b0, pair_stride);
    _tile_dpbf16ps(0, 4, 6);
    if (two_cols) {
      _tile_loadd(7, b0 + 32, pair_stride);
      _tile_dpbf16ps(1, 4, 7);
    }
    if (two_rows) {
      _tile_loadd(5, a0 + 16 * kp, row_stride);
      _tile_dpbf16ps(2, 5, 6);
      if (two_cols) _tile_dpbf16ps(3, 5, 7);
    }
  }
}

// Accumulator tile `t`, rows `row`.. and columns `col`.. of Cᵀ, into C. A whole tile without an
// epilogue goes straight into C; the rest through the 16 × 16 buffer `tile`.
void StoreBlockTile(int t, int row, int col, int m, int n, float* c, int ldc, const Epilogue& e,
                    float* tile) {
  const bool plain = !e.bias && !e.relu && !e.mask && !e.accumulate;
  if (plain && row + 16 <= n && col + 16 <= m) {
    StoreAccumulator(t, c + static_cast<int64_t>(row) * ldc + col, ldc * 4);
    return;
  }
  StoreAccumulator(t, tile, 64);
  StoreTile(tile, row, col, m, n, c, ldc, e);
}

}  // namespace

void Gemm(Op op_a, Op op_b, int m, int n, int k, const float* a, int lda, const float* b, int ldb,
          float* c, int ldc, const Epilogue& e) {
  if (m <= 0 || n <= 0) return;
  ConfigureTiles();
  const int kp = RoundUp(std::max(k, 1), 32);  // K, padded to one tile's depth
  const int np = RoundUp(n, 16);               // rows of Cᵀ (C's columns)
  const int mp = RoundUp(m, 16);               // columns of Cᵀ (C's rows)
  Packed& buf = Buffers();
  uint16_t* rows = buf.rows.Reserve(static_cast<size_t>(np) * kp);
  uint16_t* pairs = buf.pairs.Reserve(static_cast<size_t>(mp) * kp);
  PackRows(op_b, n, k, b, ldb, np, kp, rows);
  PackPairs(op_a, m, k, a, lda, mp, kp, pairs);

  // Cᵀ in 32 × 32 blocks, each four accumulator tiles (fewer at the padded edges).
  alignas(64) float tile[256];
  for (int j0 = 0; j0 < np; j0 += 32) {
    const bool two_rows = j0 + 16 < np;
    for (int i0 = 0; i0 < mp; i0 += 32) {
      const bool two_cols = i0 + 16 < mp;
      MultiplyBlock(rows, pairs, kp, mp, j0, i0, two_rows, two_cols);
      StoreBlockTile(0, j0, i0, m, n, c, ldc, e, tile);
      if (two_cols) StoreBlockTile(1, j0, i0 + 16, m, n, c, ldc, e, tile);
      if (two_rows) StoreBlockTile(2, j0 + 16, i0, m, n, c, ldc, e, tile);
      if (two_rows && two_cols) StoreBlockTile(3, j0 + 16, i0 + 16, m, n, c, ldc, e, tile);
    }
  }
}

}  // namespace needlerl::learner::kernels::amx
