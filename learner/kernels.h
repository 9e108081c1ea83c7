// The learner's dense kernel: a column-major single-precision matrix product with a fused
// epilogue (bias, ReLU, ReLU mask, accumulate), in one of two precisions:
//
//   kFp32  products in float32.
//   kBf16  operands rounded to bfloat16 (round to nearest even, denormals to zero), products
//          accumulated in float32: on AMX tiles (TDPBF16PS) or AVX512_BF16 (VDPBF16PS) where the
//          CPU has them, emulated on float32 FMAs elsewhere.
//
// The hardware path is chosen once per process (Isa()) by asking the CPU at run time; each is
// compiled apart with its own flags (kernels_amx.h, kernels_avx512.h, kernels_avx2.h), the rest
// of a portable build targets its baseline:
//   "amx-bf16+avx512"  bf16 on the tiles, fp32 on AVX-512 (Intel Sapphire Rapids and later)
//   "avx512-bf16"      bf16 on VDPBF16PS, fp32 on AVX-512 (AMD Zen 4 and 5, Intel Cooper Lake)
//   "avx512"           both on AVX-512 FMAs (Intel Skylake-SP to Ice Lake)
//   "avx2"             both on AVX2 FMAs (Haswell and later, AMD Zen 1-3)
//   "generic"          the BLAS's sgemm (bf16 emulated on it), only where none of the above runs
// NEEDLERL_ISA names a lesser path to force it ("amx" for the first). OpenBLAS (the generic path,
// and the benchmarks' yardstick) is set to its kernels for the path: where its own detection
// falls back (Debian's 0.3.21 takes its Haswell kernels on Zen 4 and 5), needlerl chooses for it
// from cpuid; an OPENBLAS_CORETYPE set by the user stands.
//
// Rounding: on every path but AMX and generic, each element of C is one chain of FMAs over k in
// a fixed order (kernels_simd.inc), so fp32 gives the same bits on avx2, avx512 and avx512-bf16,
// and so does bf16 (whose emulation follows VDPBF16PS's order); the AMX kernel computes a column
// alike in any call, too. With one path, the same inputs give the same bits on every call and at
// any thread count. Products run with denormals flushed to zero (FTZ, DAZ).
//
// Threads: Gemm may run on `threads` threads of a process-wide pool, and the result does not
// depend on the thread count: columns of C are split into ranges of whole 32-column blocks on our
// kernels, and into fixed 256-column chunks, one BLAS call each, on the BLAS (whose bits may
// depend on the call's shape: OpenBLAS's Haswell kernels' do); it splits only products of at
// least kSplitMacs multiply-adds, below which waking a thread costs more than it saves.
// RunParallel runs independent jobs on the same pool. Both are safe to call from several threads
// at once (calls take turns on the pool); a job running on the pool must not itself ask for more
// than one thread.
#ifndef NEEDLERL_LEARNER_KERNELS_H_
#define NEEDLERL_LEARNER_KERNELS_H_

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace needlerl::learner::kernels {

enum class Precision { kFp32, kBf16 };
enum class Op { kN, kT };  // use a matrix as stored, or its transpose

// "fp32" / "bf16", and back: "auto" is NativePrecision() (std::nullopt for another name).
const char* PrecisionName(Precision precision);
std::optional<Precision> ParsePrecision(std::string_view name);

// What Gemm does to C after the product P = op(A) · op(B), per element (i, j):
//   C = (accumulate ? C + P : P) + bias[i]; if relu, C = max(C, 0); if mask, C = 0 where
//   mask(i, j) <= 0 (mask is m × n with C's leading dimension: ReLU's backward pass).
struct Epilogue {
  const float* bias = nullptr;  // m values, or none
  bool relu = false;
  const float* mask = nullptr;
  bool accumulate = false;
};

// C (m × n, column-major, leading dimension ldc) = op(A) · op(B), then the epilogue. op(A) is
// m × k: A is stored m × k (kN) or k × m (kT), column-major with leading dimension lda; op(B) is
// k × n likewise. C may not alias A, B or the mask. threads >= 1.
void Gemm(Precision precision, Op op_a, Op op_b, int m, int n, int k, const float* a, int lda,
          const float* b, int ldb, float* c, int ldc, const Epilogue& epilogue = {},
          int threads = 1);

// Products of fewer multiply-adds than this run on one thread whatever `threads` says.
inline constexpr int64_t kSplitMacs = int64_t{1} << 25;

// Runs job(0), ..., job(count − 1) at once, job 0 on the calling thread and the rest on the
// pool's, and returns when all have. F is called as job(int); count >= 1.
void RunParallelJobs(int count, void (*run)(const void* job, int index), const void* job);
template <typename F>
void RunParallel(int count, const F& job) {
  RunParallelJobs(
      count, [](const void* f, int index) { (*static_cast<const F*>(f))(index); }, &job);
}

// Floating-point operations of one Gemm: 2·m·n·k.
inline double GemmFlops(int m, int n, int k) { return 2.0 * m * n * k; }

// The hardware path ("amx-bf16+avx512", "avx512-bf16", "avx512", "avx2" or "generic"), after
// NEEDLERL_ISA. The first call also chooses the BLAS's kernels for the path, sets it to one
// thread and ends the thread pool it started at load time; a program that blocks signals for
// sigwait calls it first, before any thread of its own exists (choosing the BLAS's kernels sets
// and unsets OPENBLAS_CORETYPE in the environment for a moment).
const std::string& Isa();
// What Isa() is in a process of this CPU whose NEEDLERL_ISA is `forced` ("" when unset), for
// a test that compares the paths its processes run on.
const char* IsaUnder(std::string_view forced);
// True when bf16 products run on AMX tiles in this process.
bool AmxActive();
// The fastest precision this path runs natively: kBf16 on AMX and AVX512_BF16, else kFp32.
Precision NativePrecision();
// The features of this CPU that Isa() chooses between, as cpuid reports them (and the OS
// enables them), e.g. "avx2 fma avx512f avx512bw/vl/dq avx512bf16 amx-bf16"; "amx-bf16(denied)"
// when Linux refused this process the tile state.
std::string CpuFeatures();
// Isa() with what it was chosen from, for `needlerl version`:
// "amx-bf16+avx512 (cpu: avx2 fma avx512f avx512bf16 amx-bf16)", or with
// "; NEEDLERL_ISA=avx2" before the parenthesis closes when the variable is set.
std::string IsaReport();
// The BLAS library, its configuration and kernels, and who chose them, e.g. "OpenBLAS 0.3.21
// DYNAMIC_ARCH ... (core Cooperlake, chosen by needlerl for avx512-bf16; OpenBLAS chose Haswell)".
std::string BlasName();

// Plain sgemm through the BLAS (C = A · B, all column-major, no transposes), for benchmarks'
// yardsticks.
void BlasSgemm(int m, int n, int k, const float* a, const float* b, float* c);

// OpenBLAS's kernels ("cores") this CPU can run, least to best: "Haswell" (AVX2), "SkylakeX"
// (AVX-512), "Cooperlake" (AVX-512 with BF16); empty where the library cannot switch (no
// DYNAMIC_ARCH table). For a benchmark to find the machine's fastest sgemm.
std::vector<std::string> BlasCores();
// OpenBLAS's current core, and a switch to another of BlasCores() (false if it cannot). Not
// thread-safe: call only while no product runs.
std::string BlasCore();
bool UseBlasCore(const std::string& core);

}  // namespace needlerl::learner::kernels

#endif  // NEEDLERL_LEARNER_KERNELS_H_
