// The kernels' side of the CPU (kernels_cpu.cc): which path this process's products take, and
// OpenBLAS's threads and core set for it. Internal to the kernels; kernels.h is the interface.
#ifndef NEEDLERL_LEARNER_KERNELS_CPU_H_
#define NEEDLERL_LEARNER_KERNELS_CPU_H_

namespace needlerl::learner::kernels {

// The paths from least to best; NEEDLERL_ISA names one (or "amx" for the last).
enum class Path { kGeneric, kAvx2, kAvx512, kAvx512Bf16, kAmx };

// The path of this process, chosen at the first call from the CPU and NEEDLERL_ISA. That call
// also gives OpenBLAS one thread (ending the pool it started at load time) and the core the path
// wants, so call it before the first product.
Path ThePath();

}  // namespace needlerl::learner::kernels

#endif  // NEEDLERL_LEARNER_KERNELS_CPU_H_
