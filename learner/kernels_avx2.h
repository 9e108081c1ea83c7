// The AVX2 path of kernels::Gemm: float32 products with AVX2 FMAs, and bf16 products (operands
// rounded to bfloat16) on the same FMAs in the order of VDPBF16PS, so that both precisions give
// the bits the AVX-512 path gives (the method and the rounding are in kernels_simd.inc).
// Compiled alone with -mavx2 -mfma (a portable build's baseline may be below x86-64-v3) and
// called only after kernels_cpu.cc found both on the CPU; the rules of kernels_avx512.h hold here
// too, for namespace kernels::avx2.
//
// Thread safety: packed operands live in thread-local buffers; calls from several threads at once
// are safe.
#ifndef NEEDLERL_LEARNER_KERNELS_AVX2_H_
#define NEEDLERL_LEARNER_KERNELS_AVX2_H_

#include "learner/kernels.h"

namespace needlerl::learner::kernels::avx2 {

// kernels::Gemm on one thread, in float32 or on bf16-rounded operands. Denormals must be flushed
// to zero (MXCSR FTZ and DAZ) for bf16 to give the AVX-512 path's bits.
void Gemm(Precision precision, Op op_a, Op op_b, int m, int n, int k, const float* a, int lda,
          const float* b, int ldb, float* c, int ldc, const Epilogue& e);

}  // namespace needlerl::learner::kernels::avx2

#endif  // NEEDLERL_LEARNER_KERNELS_AVX2_H_
