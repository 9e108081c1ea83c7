# learner: TD3 + HER on Eigen, the prior and the transfer (see ../shared/design/learner.md).
add_library(needlerl_learner
  bench.cc
  checkpoint.cc
  config.cc
  cost_model.cc
  job.cc
  kernels.cc
  kernels_amx.cc
  kernels_avx2.cc
  kernels_avx512.cc
  kernels_cpu.cc
  metric_names.cc
  needle_task.cc
  replay.cc
  run_spec.cc
  stage2.cc
  stats.cc
  study.cc
  td3.cc
  toy_task.cc
  trainer.cc
  trainer_checkpoint.cc
  variants.cc
  version.cc
)
target_include_directories(needlerl_learner PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(needlerl_learner PUBLIC needlerl_base needlerl_sim Eigen3::Eigen nlohmann_json::nlohmann_json Threads::Threads
                      PRIVATE PkgConfig::OPENBLAS)
# The AMX kernels are compiled alone with the instructions they use and run only where the CPU
# has them (kernels_cpu.cc asks first), so the rest of the learner does not depend on them: a
# portable build (NEEDLERL_NATIVE=OFF) has AVX-512 and AMX instructions in this file only, which
# tests/isa_dispatch_test.sh checks on the linked binary (kernels_amx.h says what may be here).
set_source_files_properties(kernels_amx.cc PROPERTIES COMPILE_OPTIONS
  "-mamx-tile;-mamx-bf16;-mavx512f;-mavx512bw;-mavx512vl;-mavx512bf16")
# Likewise the AVX-512 and AVX2 kernels (kernels_avx512.h, kernels_avx2.h): the AVX2 file has its
# own flags because a portable build's baseline may be below x86-64-v3.
set_source_files_properties(kernels_avx512.cc PROPERTIES COMPILE_OPTIONS
  "-mavx512f;-mavx512bw;-mavx512vl;-mavx512dq;-mavx512bf16;-mfma")
set_source_files_properties(kernels_avx2.cc PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma")
# The bench reports which -march the build targets.
if(NEEDLERL_NATIVE)
  set_property(SOURCE bench.cc APPEND PROPERTY COMPILE_DEFINITIONS NEEDLERL_MARCH="native")
else()
  set_property(SOURCE bench.cc APPEND PROPERTY COMPILE_DEFINITIONS
               NEEDLERL_MARCH="${NEEDLERL_BASELINE_ARCH}")
endif()
