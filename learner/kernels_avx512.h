// The AVX-512 path of kernels::Gemm: float32 products with AVX-512F FMAs, and bf16 products on
// VDPBF16PS where the CPU has AVX512_BF16 (AMD Zen 4 and later, Intel Cooper Lake and Sapphire
// Rapids) or emulated on the FMAs where it has not, with the same bits either way (the method and
// the rounding are in kernels_simd.inc). Compiled alone with the AVX-512 flags and called only
// after kernels_cpu.cc found the features on the CPU, so the rest of a portable build (x86-64-v3)
// runs on any AVX2 CPU.
//
// Rules for this file, as for kernels_amx.cc, so that no AVX-512 instruction escapes into code
// every CPU runs (checked on the linked binary by tests/isa_dispatch_test.sh: an AVX-512
// instruction is allowed only in a function of namespace kernels::amx or kernels::avx512):
//   - everything it defines is in namespace kernels::avx512 (helpers in its anonymous namespace);
//   - no inline function or template of another namespace is instantiated here (no std::vector,
//     no std::min, no Eigen): the linker keeps one copy of each such function for the whole
//     program, and it could be the one compiled with AVX-512;
//   - nothing runs at load time (no global with a dynamic initializer).
//
// Thread safety: packed operands live in thread-local buffers; calls from several threads at once
// are safe.
#ifndef NEEDLERL_LEARNER_KERNELS_AVX512_H_
#define NEEDLERL_LEARNER_KERNELS_AVX512_H_

#include "learner/kernels.h"

namespace needlerl::learner::kernels::avx512 {

// kernels::Gemm on one thread: float32 FMAs (kFp32), or bf16 operands (kBf16) on VDPBF16PS when
// `native_bf16` (the CPU must have AVX512_BF16) and on the FMAs otherwise. Denormals must be
// flushed to zero (MXCSR FTZ and DAZ) for the two bf16 forms to agree.
void Gemm(Precision precision, bool native_bf16, Op op_a, Op op_b, int m, int n, int k,
          const float* a, int lda, const float* b, int ldb, float* c, int ldc, const Epilogue& e);

}  // namespace needlerl::learner::kernels::avx512

#endif  // NEEDLERL_LEARNER_KERNELS_AVX512_H_
