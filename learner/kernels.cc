#include "learner/kernels.h"

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstring>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

#include <cblas.h>
#include <xmmintrin.h>
#include <Eigen/Core>

#include "learner/kernels_amx.h"
#include "learner/kernels_avx2.h"
#include "learner/kernels_avx512.h"
#include "learner/kernels_cpu.h"

namespace needlerl::learner::kernels {
namespace {

// bf16 rounding of a float as a float: round to nearest even, denormals to zero, NaN kept.
inline float RoundToBf16(float x) {
  uint32_t u;
  std::memcpy(&u, &x, sizeof(u));
  if ((u & 0x7f800000u) == 0) {
    u &= 0x80000000u;  // denormals to ±0, as the AMX path's conversion does
  } else if ((u & 0x7f800000u) != 0x7f800000u || !(u & 0x007fffffu)) {
    u = (u + 0x7fffu + ((u >> 16) & 1u)) & 0xffff0000u;  // NaN stays as it is
  }
  std::memcpy(&x, &u, sizeof(u));
  return x;
}

// The epilogue over a finished product P (m × n, leading dimension m) into C.
void ApplyEpilogue(int m, int n, const float* p, float* c, int ldc, const Epilogue& e) {
  for (int j = 0; j < n; ++j) {
    const float* pj = p + static_cast<int64_t>(j) * m;
    float* cj = c + static_cast<int64_t>(j) * ldc;
    const float* mj = e.mask ? e.mask + static_cast<int64_t>(j) * ldc : nullptr;
    for (int i = 0; i < m; ++i) {
      float v = e.accumulate ? cj[i] + pj[i] : pj[i];
      if (e.bias) v += e.bias[i];
      if (e.relu) v = std::max(v, 0.0f);
      if (mj && !(mj[i] > 0.0f)) v = 0.0f;
      cj[i] = v;
    }
  }
}

// Products of fewer multiply-adds than this take Eigen instead of the BLAS.
constexpr int64_t kSmallProduct = 64 * 64 * 64;

// Work space of one thread's BLAS path, grown on first use and kept (so a training step
// allocates nothing after its first call at a given shape).
struct BlasScratch {
  std::vector<float> product, a, b;
};

BlasScratch& Scratch() {
  thread_local BlasScratch scratch;
  return scratch;
}

// A rounded-to-bf16 copy of the r × c column-major matrix x (leading dimension ld) into `out`.
const float* RoundedCopy(const float* x, int rows, int cols, int ld, std::vector<float>& out) {
  if (out.size() < static_cast<size_t>(rows) * cols) out.resize(static_cast<size_t>(rows) * cols);
  for (int j = 0; j < cols; ++j) {
    for (int i = 0; i < rows; ++i) {
      out[static_cast<size_t>(j) * rows + i] = RoundToBf16(x[static_cast<int64_t>(j) * ld + i]);
    }
  }
  return out.data();
}

// The BLAS path: sgemm into a scratch product, then the epilogue. For kBf16 the operands are
// rounded first.
void BlasGemm(Precision precision, Op op_a, Op op_b, int m, int n, int k, const float* a, int lda,
              const float* b, int ldb, float* c, int ldc, const Epilogue& e) {
  BlasScratch& s = Scratch();
  if (precision == Precision::kBf16) {
    const int a_rows = op_a == Op::kN ? m : k, a_cols = op_a == Op::kN ? k : m;
    const int b_rows = op_b == Op::kN ? k : n, b_cols = op_b == Op::kN ? n : k;
    a = RoundedCopy(a, a_rows, a_cols, lda, s.a);
    b = RoundedCopy(b, b_rows, b_cols, ldb, s.b);
    lda = a_rows;
    ldb = b_rows;
  }
  const bool plain = !e.bias && !e.relu && !e.mask;
  if (static_cast<int64_t>(m) * n * k < kSmallProduct) {
    // Eigen for the small products (first and last layers, tiny nets): OpenBLAS's small-matrix
    // kernels allocate on every call, and these are a sliver of the flops.
    using Map = Eigen::Map<const Eigen::MatrixXf, 0, Eigen::OuterStride<>>;
    const Map am(a, op_a == Op::kN ? m : k, op_a == Op::kN ? k : m, Eigen::OuterStride<>(lda));
    const Map bm(b, op_b == Op::kN ? k : n, op_b == Op::kN ? n : k, Eigen::OuterStride<>(ldb));
    if (s.product.size() < static_cast<size_t>(m) * n) s.product.resize(static_cast<size_t>(m) * n);
    Eigen::Map<Eigen::MatrixXf> p(s.product.data(), m, n);
    if (op_a == Op::kN && op_b == Op::kN) p.noalias() = am * bm;
    if (op_a == Op::kN && op_b == Op::kT) p.noalias() = am * bm.transpose();
    if (op_a == Op::kT && op_b == Op::kN) p.noalias() = am.transpose() * bm;
    if (op_a == Op::kT && op_b == Op::kT) p.noalias() = am.transpose() * bm.transpose();
    ApplyEpilogue(m, n, s.product.data(), c, ldc, e);
    return;
  }
  const CBLAS_TRANSPOSE ta = op_a == Op::kN ? CblasNoTrans : CblasTrans;
  const CBLAS_TRANSPOSE tb = op_b == Op::kN ? CblasNoTrans : CblasTrans;
  if (plain) {
    // sgemm applies `accumulate` itself (beta = 1) and writes C directly.
    cblas_sgemm(CblasColMajor, ta, tb, m, n, k, 1.0f, a, lda, b, ldb, e.accumulate ? 1.0f : 0.0f, c,
                ldc);
    return;
  }
  if (s.product.size() < static_cast<size_t>(m) * n) s.product.resize(static_cast<size_t>(m) * n);
  cblas_sgemm(CblasColMajor, ta, tb, m, n, k, 1.0f, a, lda, b, ldb, 0.0f, s.product.data(), m);
  ApplyEpilogue(m, n, s.product.data(), c, ldc, e);
}

// A small pool of worker threads for Gemm's column split: job i of `count` runs on worker i - 1
// (job 0 on the caller). One Run at a time (callers serialise on a mutex).
class Pool {
 public:
  static Pool& Get() {
    static Pool pool;
    return pool;
  }

  void Run(int count, void (*run)(const void*, int), const void* job) {
    std::lock_guard<std::mutex> run_lock(run_mutex_);
    Grow(count - 1);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      job_ = run;
      job_arg_ = job;
      count_ = count;
      pending_ = count - 1;
      ++generation_;
    }
    wake_.notify_all();
    run(job, 0);
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [&] { return pending_ == 0; });
  }

 private:
  Pool() = default;
  ~Pool() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_.notify_all();
    for (std::thread& t : workers_) t.join();
  }

  void Grow(int workers) {
    while (static_cast<int>(workers_.size()) < workers) {
      const int index = static_cast<int>(workers_.size()) + 1;
      workers_.emplace_back([this, index] { Work(index); });
    }
  }

  void Work(int index) {
    // The pool's threads run only the learner's products and critic steps: denormals flushed
    // to zero there, as in the calling thread during an update (Td3::Update).
    _mm_setcsr(_mm_getcsr() | 0x8040u);
    int64_t seen = 0;
    for (;;) {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [&] { return stop_ || generation_ != seen; });
      if (stop_) return;
      seen = generation_;
      if (index >= count_) continue;
      const auto job = job_;
      const void* arg = job_arg_;
      lock.unlock();
      job(arg, index);
      lock.lock();
      if (--pending_ == 0) done_.notify_all();
    }
  }

  std::mutex run_mutex_;
  std::mutex mutex_;
  std::condition_variable wake_, done_;
  std::vector<std::thread> workers_;
  void (*job_)(const void*, int) = nullptr;
  const void* job_arg_ = nullptr;
  int count_ = 0, pending_ = 0;
  int64_t generation_ = 0;
  bool stop_ = false;
};

void GemmOneThread(Precision precision, Op op_a, Op op_b, int m, int n, int k, const float* a,
                   int lda, const float* b, int ldb, float* c, int ldc, const Epilogue& e) {
  switch (ThePath()) {
    case Path::kAmx:
      if (precision == Precision::kBf16) {
        amx::Gemm(op_a, op_b, m, n, k, a, lda, b, ldb, c, ldc, e);
        return;
      }
      avx512::Gemm(precision, true, op_a, op_b, m, n, k, a, lda, b, ldb, c, ldc, e);
      return;
    case Path::kAvx512Bf16:
    case Path::kAvx512:
      avx512::Gemm(precision, ThePath() == Path::kAvx512Bf16, op_a, op_b, m, n, k, a, lda, b, ldb,
                   c, ldc, e);
      return;
    case Path::kAvx2:
      avx2::Gemm(precision, op_a, op_b, m, n, k, a, lda, b, ldb, c, ldc, e);
      return;
    case Path::kGeneric:
      BlasGemm(precision, op_a, op_b, m, n, k, a, lda, b, ldb, c, ldc, e);
      return;
  }
}

}  // namespace

const char* PrecisionName(Precision precision) {
  return precision == Precision::kFp32 ? "fp32" : "bf16";
}

std::optional<Precision> ParsePrecision(std::string_view name) {
  if (name == "fp32") return Precision::kFp32;
  if (name == "bf16") return Precision::kBf16;
  if (name == "auto") return NativePrecision();
  return std::nullopt;
}

namespace {

// The BLAS's bits for a column of C can depend on the shape of the call that computes it
// (OpenBLAS's Haswell kernels' do), so on the BLAS path (generic) a split product is always
// computed in the same chunks of columns, one call each, whatever the thread count; a thread
// takes whole chunks. Our kernels compute each element alike in any call (kernels_simd.inc, and
// the AMX kernel by 32-column blocks), so there a thread takes any range of whole blocks.
constexpr int kBlasChunkColumns = 256;
constexpr int kOwnUnitColumns = 32;

// Flushes denormals to zero (FTZ, DAZ) in this thread while it lives, as VDPBF16PS and the AMX
// tiles always do, so that every path and precision rounds alike; gives the thread its mode back.
class FlushDenormals {
 public:
  FlushDenormals() : saved_(_mm_getcsr()) { _mm_setcsr(saved_ | 0x8040u); }
  ~FlushDenormals() { _mm_setcsr(saved_); }
  FlushDenormals(const FlushDenormals&) = delete;
  FlushDenormals& operator=(const FlushDenormals&) = delete;

 private:
  unsigned int saved_;
};

}  // namespace

void Gemm(Precision precision, Op op_a, Op op_b, int m, int n, int k, const float* a, int lda,
          const float* b, int ldb, float* c, int ldc, const Epilogue& e, int threads) {
  (void)ThePath();  // fixes the path, the BLAS's core and its threads before the first product
  const FlushDenormals flush;
  if (static_cast<int64_t>(m) * n * k < kSplitMacs) {
    GemmOneThread(precision, op_a, op_b, m, n, k, a, lda, b, ldb, c, ldc, e);
    return;
  }
  // C's columns [first, last) in one call. Column j of op(B) is column j (kN) or row j (kT) of
  // B; likewise of C, the mask.
  auto columns = [&](int first, int last) {
    if (first >= last) return;
    const float* b_part = op_b == Op::kN ? b + static_cast<int64_t>(first) * ldb : b + first;
    Epilogue ep = e;
    if (ep.mask) ep.mask += static_cast<int64_t>(first) * ldc;
    GemmOneThread(precision, op_a, op_b, m, last - first, k, a, lda, b_part, ldb,
                  c + static_cast<int64_t>(first) * ldc, ldc, ep);
  };
  const bool blas = ThePath() == Path::kGeneric;
  // Units of columns a thread takes whole: any block of ours, fixed chunks on the BLAS.
  const int unit = blas ? kBlasChunkColumns : kOwnUnitColumns;
  const int units = (n + unit - 1) / unit;
  threads = std::clamp(threads, 1, std::max(units, 1));
  if (!blas && threads == 1) {
    columns(0, n);
    return;
  }
  RunParallel(threads, [&](int part) {
    const int first = units * part / threads, last = units * (part + 1) / threads;
    if (!blas) {
      columns(first * unit, std::min(n, last * unit));
      return;
    }
    for (int u = first; u < last; ++u) columns(u * unit, std::min(n, (u + 1) * unit));
  });
}

void RunParallelJobs(int count, void (*run)(const void* job, int index), const void* job) {
  if (count <= 1) {
    run(job, 0);
    return;
  }
  Pool::Get().Run(count, run, job);
}

void BlasSgemm(int m, int n, int k, const float* a, const float* b, float* c) {
  (void)ThePath();
  cblas_sgemm(CblasColMajor, CblasNoTrans, CblasNoTrans, m, n, k, 1.0f, a, m, b, k, 0.0f, c, m);
}

}  // namespace needlerl::learner::kernels
