// The AMX path of kernels::Gemm (bf16 operands, float32 accumulation on the tiles of Intel's
// Advanced Matrix Extensions). Compiled alone with the AMX and AVX-512 flags; called only
// after Available() said yes, so the rest of the build needs neither.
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

// True when the CPU has AMX-BF16 and the kernel granted this process the tile data state.
bool Available();

// kernels::Gemm in bf16 on the tiles (see the header comment).
void Gemm(Op op_a, Op op_b, int m, int n, int k, const float* a, int lda, const float* b, int ldb,
          float* c, int ldc, const Epilogue& e);

}  // namespace needlerl::learner::kernels::amx

#endif  // NEEDLERL_LEARNER_KERNELS_AMX_H_
