// The packed-panel GEMM of kernels::Gemm's CPU paths, written once over a vector type and
// included by each path's file (kernels_avx2.cc, kernels_avx512.cc) inside its own namespace, so
// that every function here is compiled apart for each instruction set and none is shared between
// them (see kernels_avx512.h for why that matters). The including file first includes
// <immintrin.h> and <cstdint> and defines, in that namespace, `V`: the vector type F and its
// operations (kLanes floats per vector, kNr columns per block, loads and stores of the first
// `valid` lanes, Fma, Add, Max, ZeroUnlessPositive, RoundBf16, SwapPairs, Transpose of kLanes
// vectors) and `Buffer` (64-byte aligned float scratch, grown by Reserve and kept).
//
// Method. C (m × n, column-major) = op(A) · op(B), then the epilogue, in blocks of kMr rows
// (two vectors) by up to kNr columns: op(A) is packed once per call into panels of kMr rows,
// each stored step by step (zero rows past m); op(B) is read in place, one pointer per column of
// the block (step s of column j at col_j[s · ks]). A block's products stay in registers for a
// chunk of kKc steps; a longer K (a weight gradient's, over the batch) goes chunk by chunk through
// a scratch copy of C, so that a chunk of op(A) stays in L2 and of op(B) in L1. C gets each
// product once, through the epilogue.
//
// Rounding, the property the tests check: every element of C is one chain of fused multiply-adds
// over kk = 0, 1, …, k − 1 from +0, whatever m, n, the block or chunk it falls in, the thread
// that runs it or the vector width, so fp32 gives the same bits on every path that uses this
// file. bf16 (operands rounded to bfloat16 as they are packed or copied) runs the chain in the
// order of VDPBF16PS, which AMD's and Intel's CPUs implement as two roundings per pair, the odd
// element then the even one, operand pairs padded with zeros: the rounded operands are stored
// with the two elements of every pair swapped (step s holds kk = s xor 1, and a zero where that
// is k), so the same chain over those steps gives the bits of the native bf16 kernel in
// kernels_avx512.cc. Both need denormals flushed to zero (FTZ and DAZ), which Gemm sets.

// Rows of a block: two vectors; columns: at most V::kNr.
constexpr int kMr = 2 * V::kLanes;
constexpr int kNr = V::kNr;

// Steps of K per chunk (kernels_simd.inc's header): 256 × kMr floats of a panel, 128 KiB per
// 256 rows of op(A), and kNr × 256 of op(B).
constexpr int kKc = 256;

inline int RoundUp(int x, int to) { return (x + to - 1) / to * to; }

// The steps of op(A) or op(B) for a K of k: k in float32; with the pairs of bf16, k rounded up
// to even.
template <bool kPairs>
inline int Steps(int k) {
  return kPairs ? RoundUp(k, 2) : k;
}

// The value of K a step holds: kk itself, or (kPairs) the other element of its pair; ≥ k for the
// pad of odd k.
template <bool kPairs>
inline int SourceOf(int step) {
  return kPairs ? step ^ 1 : step;
}

// op(A) packed: panel p holds rows p·kMr … p·kMr + kMr − 1, step by step, kMr values a step
// (zero past m and past k). With kPairs, rounded to bf16 and pairs swapped (SourceOf).
template <bool kPairs>
void PackA(Op op_a, int m, int k, const float* a, int lda, float* out) {
  const int panels = RoundUp(m, kMr) / kMr, steps = Steps<kPairs>(k);
  constexpr int L = V::kLanes;
  for (int p = 0; p < panels; ++p) {
    float* dst = out + static_cast<int64_t>(p) * kMr * steps;
    if (op_a == Op::kN) {
      // Column kk of A holds rows 0 … m − 1 contiguously: vector copies.
      for (int s = 0; s < steps; ++s) {
        const int kk = SourceOf<kPairs>(s);
        const float* src = a + static_cast<int64_t>(kk) * lda + p * kMr;
        for (int v = 0; v < kMr; v += L) {
          typename V::F x = kk < k ? V::LoadFirst(src + v, m - p * kMr - v) : V::Zero();
          if constexpr (kPairs) x = V::RoundBf16(x);
          V::Store(dst + static_cast<int64_t>(s) * kMr + v, x);
        }
      }
      continue;
    }
    // op(A)(i, kk) = A(kk, i): row i of op(A) is column i of A. Square blocks of L rows by L
    // values of kk, transposed in registers.
    for (int v = 0; v < kMr; v += L) {
      const int i0 = p * kMr + v;
      for (int k0 = 0; k0 < steps; k0 += L) {
        typename V::F t[L];
        for (int r = 0; r < L; ++r) {
          t[r] = i0 + r < m ? V::LoadFirst(a + static_cast<int64_t>(i0 + r) * lda + k0, k - k0)
                            : V::Zero();
        }
        V::Transpose(t);  // t[c]: rows i0 … i0 + L − 1 at kk = k0 + c (zero past k)
        for (int c = 0; c < L && k0 + c < steps; ++c) {
          typename V::F x = t[c];
          if constexpr (kPairs) x = V::RoundBf16(x);
          V::Store(dst + static_cast<int64_t>(SourceOf<kPairs>(k0 + c)) * kMr + v, x);
        }
      }
    }
  }
}

// op(B) for bf16: B's k × n (kN) or n × k (kT) values rounded, pairs of K swapped and the pad
// of odd k zero, into `out`; returns the new leading dimension.
int RoundedSwappedCopy(Op op_b, int n, int k, const float* b, int ldb, float* out) {
  const int steps = Steps<true>(k);
  if (op_b == Op::kN) {
    // Column j is contiguous in K: swap neighbours within each vector (L is even).
    for (int j = 0; j < n; ++j) {
      const float* src = b + static_cast<int64_t>(j) * ldb;
      float* dst = out + static_cast<int64_t>(j) * steps;
      for (int s = 0; s < steps; s += V::kLanes) {
        V::StoreFirst(dst + s, V::SwapPairs(V::RoundBf16(V::LoadFirst(src + s, k - s))),
                      steps - s);
      }
    }
    return steps;
  }
  // Row kk of op(B) is column kk of B, contiguous in j: whole rows move.
  for (int s = 0; s < steps; ++s) {
    const int kk = SourceOf<true>(s);
    const float* src = b + static_cast<int64_t>(kk) * ldb;
    float* dst = out + static_cast<int64_t>(s) * n;
    for (int j = 0; j < n; j += V::kLanes) {
      const typename V::F x = kk < k ? V::RoundBf16(V::LoadFirst(src + j, n - j)) : V::Zero();
      V::StoreFirst(dst + j, x, n - j);
    }
  }
  return n;
}

// The chains of a block, as policies of Block: Run<R, NC>(panel, ps, steps, col, ks, acc) adds
// to acc[r][c] the products of the panel's rows r·kLanes … (step s at panel + s · ps) and column
// c (step s at col[c][s · ks]) over `steps` steps.
//
// Fp32Chain: one step per kk, in order.
struct Fp32Chain {
  using T = float;
  template <int R, int NC>
  static inline void Run(const float* panel, int64_t ps, int k, const float* const* col,
                         int64_t ks, typename V::F (&acc)[R][NC]) {
    for (int kk = 0; kk < k; ++kk) Step<R, NC>(panel, ps, kk, col, ks, acc);
  }
  template <int R, int NC>
  static inline void Step(const float* panel, int64_t ps, int kk, const float* const* col,
                          int64_t ks, typename V::F (&acc)[R][NC]) {
    typename V::F x[R];
    #pragma GCC unroll 16
    for (int r = 0; r < R; ++r) {
      x[r] = V::Load(panel + kk * ps + r * V::kLanes);
    }
    #pragma GCC unroll 16
    for (int c = 0; c < NC; ++c) {
      const typename V::F y = V::Broadcast(col[c] + kk * ks);
      #pragma GCC unroll 16
      for (int r = 0; r < R; ++r) acc[r][c] = V::Fma(x[r], y, acc[r][c]);

    }
  }
};

// The block's products into C's rows i0 … i0 + rows − 1, columns j0 … j0 + NC − 1, through the
// epilogue: C = (accumulate ? C + P : P) + bias; relu; zero where mask ≤ 0.
template <int R, int NC>
inline void StoreBlock(typename V::F (&acc)[R][NC], int i0, int rows, int j0, float* c, int ldc,
                       const Epilogue& e) {
  const typename V::F zero = V::Zero();
  #pragma GCC unroll 16
  for (int r = 0; r < R; ++r) {
    const int valid = rows - r * V::kLanes;
    if (valid <= 0) break;
    const int i = i0 + r * V::kLanes;
    const typename V::F bias = e.bias ? V::LoadFirst(e.bias + i, valid) : zero;
    #pragma GCC unroll 16
    for (int cc = 0; cc < NC; ++cc) {
      const int64_t at = static_cast<int64_t>(j0 + cc) * ldc + i;
      typename V::F v = acc[r][cc];
      if (e.accumulate) v = V::Add(V::LoadFirst(c + at, valid), v);
      if (e.bias) v = V::Add(v, bias);
      if (e.relu) v = V::Max(zero, v);  // max(0, NaN) is NaN: a diverged value shows
      if (e.mask) v = V::ZeroUnlessPositive(v, V::LoadFirst(e.mask + at, valid));
      V::StoreFirst(c + at, v, valid);
    }
  }
}

// Where a block's chain starts and where its products go: from +0 or from `partial` (the chain
// so far, m × n with leading dimension m), into `partial` again or into C through the epilogue.
struct Chunk {
  const float* from = nullptr;  // the chain so far, or nullptr for +0
  float* to = nullptr;          // the chain so far, or nullptr for C
  int ldp = 0;                  // leading dimension of both
};

template <class Chain, int R, int NC>
void Block(const typename Chain::T* panel, int64_t ps, int steps,
           const typename Chain::T* const* col, int64_t ks, int i0, int rows, int j0, float* c,
           int ldc, const Epilogue& e, const Chunk& chunk) {
  typename V::F acc[R][NC];
  #pragma GCC unroll 16
  for (int r = 0; r < R; ++r) {
    #pragma GCC unroll 16
    for (int cc = 0; cc < NC; ++cc) {
      acc[r][cc] = chunk.from ? V::LoadFirst(chunk.from + static_cast<int64_t>(j0 + cc) * chunk.ldp +
                                                 i0 + r * V::kLanes,
                                             rows - r * V::kLanes)
                              : V::Zero();
    }
  }
  Chain::template Run<R, NC>(panel, ps, steps, col, ks, acc);
  if (chunk.to == nullptr) {
    StoreBlock<R, NC>(acc, i0, rows, j0, c, ldc, e);
    return;
  }
  #pragma GCC unroll 16
  for (int r = 0; r < R; ++r) {
    #pragma GCC unroll 16
    for (int cc = 0; cc < NC; ++cc) {
      V::StoreFirst(chunk.to + static_cast<int64_t>(j0 + cc) * chunk.ldp + i0 + r * V::kLanes,
                    acc[r][cc], rows - r * V::kLanes);
    }
  }
}

// One block of `nc` (1 … kNr) columns and `rows` (1 … kMr) rows, at compile-time sizes.
template <class Chain, int NC = kNr>
void BlockOf(int nc, const typename Chain::T* panel, int64_t ps, int steps,
             const typename Chain::T* const* col, int64_t ks, int i0, int rows, int j0, float* c,
             int ldc, const Epilogue& e, const Chunk& chunk) {
  if constexpr (NC > 1) {
    if (nc < NC) {
      BlockOf<Chain, NC - 1>(nc, panel, ps, steps, col, ks, i0, rows, j0, c, ldc, e, chunk);
      return;
    }
  }
  if (rows > V::kLanes) {
    Block<Chain, 2, NC>(panel, ps, steps, col, ks, i0, rows, j0, c, ldc, e, chunk);
  } else {
    Block<Chain, 1, NC>(panel, ps, steps, col, ks, i0, rows, j0, c, ldc, e, chunk);
  }
}

// Where op(A)'s panels are: rows [0, in_place) read from A itself (op(A) = A, one column a step:
// panel i0 at a + i0, steps lda apart), the rest packed (PackA's layout from row in_place on).
template <class T>
struct Panels {
  const T* packed = nullptr;
  const T* a = nullptr;
  int64_t lda = 0;
  int in_place = 0;

  // Panel i0 at step s0, and the distance between its steps.
  const T* At(int i0, int s0, int steps, int64_t& ps) const {
    if (i0 < in_place) {
      ps = lda;
      return a + i0 + s0 * lda;
    }
    ps = kMr;
    return packed + static_cast<int64_t>(i0 - in_place) * steps + static_cast<int64_t>(s0) * kMr;
  }
};

// C's n columns from op(A)'s panels of `steps` steps and op(B) read in place (column j's step s
// at b[j · cs + s · ks]), chunk by chunk of K through `partial` (m × n floats) when there is more
// than one.
template <class Chain>
void MultiplyColumns(int m, int steps, const Panels<typename Chain::T>& panels,
                     const typename Chain::T* b, int64_t cs, int64_t ks, int n, float* c, int ldc,
                     const Epilogue& e, float* partial) {
  using T = typename Chain::T;
  for (int s0 = 0; s0 < steps || s0 == 0; s0 += kKc) {
    const int chunk_steps = steps - s0 < kKc ? steps - s0 : kKc;
    const Chunk chunk{.from = s0 > 0 ? partial : nullptr,
                      .to = s0 + kKc < steps ? partial : nullptr,
                      .ldp = m};
    for (int j0 = 0; j0 < n; j0 += kNr) {
      const int nc = n - j0 < kNr ? n - j0 : kNr;
      const T* col[kNr];
      #pragma GCC unroll 16
      for (int cc = 0; cc < kNr; ++cc) col[cc] = b + (j0 + (cc < nc ? cc : 0)) * cs + s0 * ks;
      for (int i0 = 0; i0 < m; i0 += kMr) {
        int64_t ps = 0;
        const T* panel = panels.At(i0, s0, steps, ps);
        const int rows = m - i0 < kMr ? m - i0 : kMr;
        BlockOf<Chain>(nc, panel, ps, chunk_steps, col, ks, i0, rows, j0, c, ldc, e, chunk);
      }
    }
  }
}

// Scratch of one thread: the packed op(A), op(B)'s rounded copy for bf16, and the chains
// between chunks of K.
struct Scratch {
  Buffer a, b, partial;
};

inline Scratch& ThreadScratch() {
  thread_local Scratch scratch;
  return scratch;
}

// The chains' scratch for an m × n product of `steps` steps: none for one chunk.
inline float* PartialFor(Scratch& s, int m, int n, int steps) {
  return steps > kKc ? s.partial.Reserve(static_cast<size_t>(m) * n) : nullptr;
}

// C = op(A) · op(B) and the epilogue, products in float32 (kPairs false) or on operands rounded
// to bf16 in VDPBF16PS's order (true). A caller splitting C's columns between threads passes each
// its part of op(B) and C: the bits do not depend on the split.
template <bool kPairs>
void GemmColumns(Op op_a, Op op_b, int m, int n, int k, const float* a, int lda, const float* b,
                 int ldb, float* c, int ldc, const Epilogue& e) {
  if (m <= 0 || n <= 0) return;
  const int steps = Steps<kPairs>(k);
  Scratch& s = ThreadScratch();
  // In float32, when K takes more than one chunk (a weight gradient over a large batch), the
  // whole panels of op(A) = A are read in place (its columns are the panels' steps) rather than
  // copied: m · k values, megabytes at a batch of 2048. Only the rows past them are packed.
  Panels<float> panels;
  if (!kPairs && op_a == Op::kN && steps > kKc) {
    panels = {.a = a, .lda = lda, .in_place = m / kMr * kMr};
  }
  const int packed_rows = m - panels.in_place;
  float* packed = s.a.Reserve(static_cast<size_t>(RoundUp(packed_rows, kMr)) * (steps > 0 ? steps : 1));
  if (packed_rows > 0) {
    PackA<kPairs>(op_a, packed_rows, k,
                  a + (op_a == Op::kN ? panels.in_place : static_cast<int64_t>(panels.in_place) * lda),
                  lda, packed);
  }
  panels.packed = packed;
  if constexpr (kPairs) {
    float* copy = s.b.Reserve(static_cast<size_t>(RoundUp(n, V::kLanes)) * (steps > 0 ? steps : 1));
    ldb = RoundedSwappedCopy(op_b, n, k, b, ldb, copy);
    b = copy;
  }
  const int64_t cs = op_b == Op::kN ? ldb : 1, ks = op_b == Op::kN ? 1 : ldb;
  MultiplyColumns<Fp32Chain>(m, steps, panels, b, cs, ks, n, c, ldc, e,
                             PartialFor(s, m, n, steps));
}
