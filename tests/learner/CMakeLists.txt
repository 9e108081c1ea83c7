# Tests of needlerl_learner.
needlerl_test(learner_version_test unit SOURCES version_test.cc LIBS needlerl_learner)
needlerl_test(learner_mlp_test unit SOURCES mlp_test.cc LIBS needlerl_learner)
needlerl_test(learner_kernels_test unit SOURCES kernels_test.cc LIBS needlerl_learner)
needlerl_test(learner_bench_test unit SOURCES bench_test.cc LIBS needlerl_learner)
needlerl_test(learner_replay_test unit SOURCES replay_test.cc LIBS needlerl_learner)
# The checkpoint's named, versioned records; version-1 files from tests/learner/data (issue 19).
needlerl_test(learner_checkpoint_test unit SOURCES checkpoint_test.cc LIBS needlerl_learner)
target_compile_definitions(learner_checkpoint_test PRIVATE
  NEEDLERL_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data")
# Learning tests: one CPU-bound thread each; TIMEOUT over 3x the slowest test's quiet time.
# Toy: 2.6 CPU-s.
needlerl_test(learner_toy_learning_test learning SOURCES toy_learning_test.cc LIBS needlerl_learner)
needlerl_test(learner_job_test unit SOURCES job_test.cc LIBS needlerl_learner)
# NeedleReach smoke: 13.5 CPU-s.
needlerl_test(learner_needle_reach_learning_test learning SOURCES needle_reach_learning_test.cc
              LIBS needlerl_learner TIMEOUT 120)
needlerl_test(learner_td3_test unit SOURCES td3_test.cc LIBS needlerl_learner)
needlerl_test(learner_transfer_test unit SOURCES transfer_test.cc LIBS needlerl_learner)
needlerl_test(learner_target_job_test unit SOURCES target_job_test.cc LIBS needlerl_learner)
needlerl_test(learner_study_test unit SOURCES study_test.cc LIBS needlerl_learner)
needlerl_test(learner_seeds_test unit SOURCES seeds_test.cc LIBS needlerl_learner)
# Transfer: the small-budget ours-vs-her comparison 63 CPU-s, the planner demos 48 CPU-s (173 s
# and 141 s wall on this 2-core machine at load 7: 300 s leaves room for a busy machine).
needlerl_test(learner_transfer_learning_test learning SOURCES transfer_learning_test.cc
              LIBS needlerl_learner TIMEOUT 300)
# The kernels, the gradients, the TD3 step and the toy's learning on the forced AVX2 path, as the
# portable binary runs on a CPU without AVX-512: NEEDLERL_ISA keeps the products off AMX (the rest
# of a portable build has no AVX-512 at all: tests/isa_dispatch_test.sh; OpenBLAS still picks its
# kernels for this CPU, and tests/isa_haswell_test.sh runs the kernels on an emulated Haswell).
# The toy's learning adds 2.6 CPU-s.
add_test(NAME learner.kernels_avx2 COMMAND learner_kernels_test)
add_test(NAME learner.mlp_avx2 COMMAND learner_mlp_test)
add_test(NAME learner.td3_avx2 COMMAND learner_td3_test)
# OPENBLAS_CORETYPE=Haswell: OpenBLAS's kernels for an AVX2 CPU too, whose bits depend on the
# shape of a call (the thread-count tests failed on them before Gemm's fixed BLAS chunks).
set_tests_properties(learner.kernels_avx2 learner.mlp_avx2 learner.td3_avx2 PROPERTIES
                     LABELS unit TIMEOUT 60
                     ENVIRONMENT "NEEDLERL_ISA=avx2;OPENBLAS_CORETYPE=Haswell")
# The same on the AVX-512 path without VDPBF16PS (bf16 emulated on its FMAs), as an Intel
# Skylake-SP to Ice Lake runs it, and the BLAS's path (generic), as far as this CPU has them (the
# tests skip what a path cannot run; EveryElementIsOneChainOfFmas holds on avx2 and avx512).
add_test(NAME learner.kernels_avx512 COMMAND learner_kernels_test)
add_test(NAME learner.td3_avx512 COMMAND learner_td3_test)
add_test(NAME learner.kernels_generic COMMAND learner_kernels_test)
set_tests_properties(learner.kernels_avx512 learner.td3_avx512 PROPERTIES
                     LABELS unit TIMEOUT 60 ENVIRONMENT "NEEDLERL_ISA=avx512")
set_tests_properties(learner.kernels_generic PROPERTIES
                     LABELS unit TIMEOUT 60 ENVIRONMENT "NEEDLERL_ISA=generic")
if(TARGET learner_toy_learning_test)
  add_test(NAME learner.toy_learning_avx2 COMMAND learner_toy_learning_test)
  set_tests_properties(learner.toy_learning_avx2 PROPERTIES LABELS learning TIMEOUT 60
                       ENVIRONMENT NEEDLERL_ISA=avx2)
endif()
