#include "learner/kernels_cpu.h"

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <string>
#include <vector>

#include <cblas.h>
#include <cpuid.h>
#include <dlfcn.h>
#include <sys/syscall.h>
#include <unistd.h>

#include "learner/kernels.h"

// OpenBLAS's own: ends its thread pool (started when the library loads).
extern "C" int blas_thread_shutdown_(void);

namespace needlerl::learner::kernels {
namespace {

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

}  // namespace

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

}  // namespace needlerl::learner::kernels
