#include "learner/kernels.h"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <condition_variable>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

#include <cblas.h>
#include <cpuid.h>
#include <dlfcn.h>
#include <sys/syscall.h>
#include <unistd.h>
#include <xmmintrin.h>
#include <Eigen/Core>

#include "learner/kernels_amx.h"
#include "learner/kernels_avx2.h"
#include "learner/kernels_avx512.h"

// OpenBLAS's own: ends its thread pool (started when the library loads).
extern "C" int blas_thread_shutdown_(void);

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

// What the CPU offers the kernels, asked once: cpuid, and for AMX the kernel's grant of the tile
// state. This file is compiled for the baseline only, so asking runs on every CPU.
struct Cpu {
  bool avx2 = false, fma = false, avx512f = false, avx512bf16 = false, amx_bf16 = false;
  bool avx512_core = false;  // F, BW, VL and DQ: what kernels_avx512.cc is compiled for
  bool amx_granted = false;  // Linux handed this process the 8 KiB tile data state
};

constexpr long kArchReqXcompPerm = 0x1023;  // arch_prctl: ask for an XSAVE feature
constexpr long kXfeatureXtiledata = 18;     // the tile data state of AMX

Cpu DetectCpu() {
  Cpu cpu;
  // __builtin_cpu_supports also checks that the OS saves the vector state (XCR0).
  cpu.avx2 = __builtin_cpu_supports("avx2");
  cpu.fma = __builtin_cpu_supports("fma");
  cpu.avx512f = __builtin_cpu_supports("avx512f");
  cpu.avx512_core = cpu.avx512f && __builtin_cpu_supports("avx512bw") &&
                    __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512dq");
  unsigned eax = 0, ebx = 0, ecx = 0, edx = 0;
  if (__get_cpuid_count(7, 0, &eax, &ebx, &ecx, &edx)) {
    cpu.amx_bf16 = (edx & (1u << 22)) && (edx & (1u << 24));  // AMX-BF16 and AMX-TILE
  }
  cpu.avx512bf16 =
      cpu.avx512_core && __get_cpuid_count(7, 1, &eax, &ebx, &ecx, &edx) && (eax & (1u << 5));
  // Asked only when the tiles would be used (once per process; refused where XCR0 lacks them).
  if (cpu.amx_bf16 && cpu.avx512bf16) {
    cpu.amx_granted = syscall(SYS_arch_prctl, kArchReqXcompPerm, kXfeatureXtiledata) == 0;
  }
  return cpu;
}

const Cpu& TheCpu() {
  static const Cpu cpu = DetectCpu();
  return cpu;
}

// The paths from least to best; NEEDLERL_ISA names one (or "amx" for the last).
enum class Path { kGeneric, kAvx2, kAvx512, kAvx512Bf16, kAmx };
constexpr const char* kPathNames[] = {"generic", "avx2", "avx512", "avx512-bf16",
                                      "amx-bf16+avx512"};

Path BestPath(const Cpu& cpu) {
  if (cpu.amx_granted) return Path::kAmx;
  if (cpu.avx512bf16) return Path::kAvx512Bf16;
  if (cpu.avx512_core && cpu.fma) return Path::kAvx512;
  if (cpu.avx2 && cpu.fma) return Path::kAvx2;
  return Path::kGeneric;
}

// The path after NEEDLERL_ISA = `forced`: the CPU's best unless it names a lesser one (an unknown
// name, or none, is ignored).
Path PathAfter(std::string_view forced) {
  const Path best = BestPath(TheCpu());
  const std::string_view want = forced == "amx" ? kPathNames[4] : forced;
  for (int p = 0; p < 5; ++p) {
    if (want == kPathNames[p]) return std::min(static_cast<Path>(p), best);
  }
  return best;
}

Path DetectPath() {
  const char* forced = std::getenv("NEEDLERL_ISA");
  return PathAfter(forced == nullptr ? "" : forced);
}

// OpenBLAS's kernels ("core") for a path, when its own choice is a lesser one: Debian's 0.3.21
// does not know AMD's Zen 4 and 5 and takes its Haswell (AVX2) kernels there, half the speed of
// its AVX-512 ones. Forcing a lesser path (NEEDLERL_ISA=avx2) takes OpenBLAS down with it, so
// that both run what a CPU of that kind would. An OPENBLAS_CORETYPE set by the user stands.
const char* WantedBlasCore(Path path, const Cpu& cpu, const std::string& current) {
  const bool avx512_core =
      current == "SkylakeX" || current == "Cooperlake" || current == "SapphireRapids";
  if (path >= Path::kAvx512) {
    if (avx512_core) return nullptr;
    return cpu.avx512bf16 ? "Cooperlake" : "SkylakeX";
  }
  if (path == Path::kAvx2 && avx512_core) return "Haswell";
  return nullptr;
}

// What ChooseBlasCore did, for BlasName.
std::string& BlasCoreNote() {
  static std::string note;
  return note;
}

// Re-runs OpenBLAS's core selection (its gotoblas_dynamic_init, which reads OPENBLAS_CORETYPE)
// with `core`. Only where the library exports its DYNAMIC_ARCH table (`gotoblas`, as Debian's
// does); elsewhere it keeps its choice and this returns false. Sets the variable only for the
// call (restoring a value the user set): a child process chooses for its own CPU.
bool SwitchBlasCore(const char* core) {
  void** table = static_cast<void**>(dlsym(RTLD_DEFAULT, "gotoblas"));
  auto* init = reinterpret_cast<void (*)()>(dlsym(RTLD_DEFAULT, "gotoblas_dynamic_init"));
  if (table == nullptr || init == nullptr) return false;
  const char* user = std::getenv("OPENBLAS_CORETYPE");
  const std::string saved = user ? user : "";
  setenv("OPENBLAS_CORETYPE", core, 1);
  *table = nullptr;
  init();
  if (user) {
    setenv("OPENBLAS_CORETYPE", saved.c_str(), 1);
  } else {
    unsetenv("OPENBLAS_CORETYPE");
  }
  return true;
}

// Sets OpenBLAS to the core the path wants, before the first product.
void ChooseBlasCore(Path path) {
  if (std::getenv("OPENBLAS_CORETYPE") != nullptr) {
    BlasCoreNote() = "OPENBLAS_CORETYPE";
    return;
  }
  const std::string current = openblas_get_corename();
  const char* want = WantedBlasCore(path, TheCpu(), current);
  if (want == nullptr) return;
  if (!SwitchBlasCore(want)) {
    BlasCoreNote() = std::string("kept: no DYNAMIC_ARCH table to choose ") + want;
    return;
  }
  BlasCoreNote() = "chosen by needlerl for " + std::string(kPathNames[static_cast<int>(path)]) +
                   "; OpenBLAS chose " + current;
}

Path ThePath();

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

Path ThePath() {
  static const Path path = [] {
    // One BLAS thread: parallelism is ours (Gemm's threads, one job per worker). The pool that
    // OpenBLAS started at load time is ended too: its threads do not block the signals that a
    // daemon takes with sigwait, so a SIGTERM could land on one and kill the process.
    openblas_set_num_threads(1);
    blas_thread_shutdown_();
    const Path chosen = DetectPath();
    ChooseBlasCore(chosen);
    return chosen;
  }();
  return path;
}

}  // namespace

const std::string& Isa() {
  static const std::string isa = kPathNames[static_cast<int>(ThePath())];
  return isa;
}

const char* IsaUnder(std::string_view forced) {
  return kPathNames[static_cast<int>(PathAfter(forced))];
}

bool AmxActive() { return ThePath() == Path::kAmx; }

Precision NativePrecision() {
  return ThePath() >= Path::kAvx512Bf16 ? Precision::kBf16 : Precision::kFp32;
}

std::string CpuFeatures() {
  const Cpu& cpu = TheCpu();
  std::string out;
  const std::pair<bool, const char*> features[] = {
      {cpu.avx2, "avx2"},
      {cpu.fma, "fma"},
      {cpu.avx512f, "avx512f"},
      {cpu.avx512_core, "avx512bw/vl/dq"},
      {cpu.avx512bf16, "avx512bf16"},
      {cpu.amx_bf16, cpu.amx_granted ? "amx-bf16" : "amx-bf16(denied)"}};
  for (const auto& [has, name] : features) {
    if (!has) continue;
    if (!out.empty()) out += ' ';
    out += name;
  }
  return out.empty() ? "none of avx2 fma avx512f avx512bf16 amx-bf16" : out;
}

std::string IsaReport() {
  const char* forced = std::getenv("NEEDLERL_ISA");
  std::string report = Isa() + " (cpu: " + CpuFeatures();
  if (forced != nullptr && *forced != '\0') report += "; NEEDLERL_ISA=" + std::string(forced);
  return report + ")";
}

std::string BlasName() {
  (void)ThePath();  // the core is chosen with the path
  std::string name = std::string(openblas_get_config()) + " (core " + openblas_get_corename();
  if (!BlasCoreNote().empty()) name += ", " + BlasCoreNote();
  return name + ")";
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

std::vector<std::string> BlasCores() {
  (void)ThePath();
  if (dlsym(RTLD_DEFAULT, "gotoblas") == nullptr) return {};
  const Cpu& cpu = TheCpu();
  std::vector<std::string> cores;
  if (cpu.avx2 && cpu.fma) cores.push_back("Haswell");
  if (cpu.avx512_core) cores.push_back("SkylakeX");
  if (cpu.avx512bf16) cores.push_back("Cooperlake");
  return cores;
}

std::string BlasCore() {
  (void)ThePath();
  return openblas_get_corename();
}

bool UseBlasCore(const std::string& core) {
  (void)ThePath();
  const std::vector<std::string> cores = BlasCores();
  if (std::find(cores.begin(), cores.end(), core) == cores.end()) return false;
  if (!SwitchBlasCore(core.c_str())) return false;
  // OpenBLAS names its cores in lower case once chosen ("cooperlake").
  std::string now = openblas_get_corename(), want = core;
  for (char& ch : now) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  for (char& ch : want) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return now == want;
}

void BlasSgemm(int m, int n, int k, const float* a, const float* b, float* c) {
  (void)ThePath();
  cblas_sgemm(CblasColMajor, CblasNoTrans, CblasNoTrans, m, n, k, 1.0f, a, m, b, k, 0.0f, c, m);
}

}  // namespace needlerl::learner::kernels
