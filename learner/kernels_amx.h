// The AMX path of kernels::Gemm (bf16 operands, float32 accumulation on the tiles of Intel's
// Advanced Matrix Extensions). Compiled alone with the AMX and AVX-512 flags; called only after
// kernels_cpu.cc found AMX-BF16 and AVX512-BF16 on the CPU and the tile state granted, so the rest
// of the build needs neither and runs on any CPU of the baseline (x86-64-v3).
//
// Rules for this file, so that no AVX-512 instruction escapes into code every CPU runs (checked
// on the linked binary by tests/isa_dispatch_test.sh: an AVX-512 or AMX instruction is allowed
// only in a function of namespace kernels::amx):
//   - everything it defines is in namespace kernels::amx (helpers in its anonymous namespace);
//   - no inline function or template of another namespace is instantiated here (no std::vector,
//     no Eigen, no <iostream>): the linker keeps one copy of each such function for the whole
//     program, and it could be the one compiled with AVX-512;
//   - nothing runs at load time (no global with a dynamic initializer).
//
// Method: C (m × n) is computed as its transpose Cᵀ (n × m, row-major = C column-major): the
// tiles' A operand is op(B)ᵀ (n × k) packed row-major in bf16, their B operand op(A)ᵀ (k × m)
// packed in the VNNI pair layout; K is padded with zeros to 32, rows and columns to 16. Each
// 32 × 32 block of Cᵀ is four accumulator tiles over the whole K, stored through a 16 × 16
// buffer that applies the epilogue. Every element's sum runs over K in the same order
// whatever m, n or the column range, so splitting C's columns does not change any bit.
//
// Thread safety: each thread configures its own tiles on first use; packed operands live in
// thread-local buffers.
#ifndef NEEDLERL_LEARNER_KERNELS_AMX_H_
#define NEEDLERL_LEARNER_KERNELS_AMX_H_

#include "learner/kernels.h"

namespace needlerl::learner::kernels::amx {

// kernels::Gemm in bf16 on the tiles (see the header comment).
void Gemm(Op op_a, Op op_b, int m, int n, int k, const float* a, int lda, const float* b, int ldb,
          float* c, int ldc, const Epilogue& e);

}  // namespace needlerl::learner::kernels::amx

#endif  // NEEDLERL_LEARNER_KERNELS_AMX_H_
