# Tests of needlerl_learner.
needlerl_test(learner_version_test unit SOURCES version_test.cc LIBS needlerl_learner)
needlerl_test(learner_mlp_test unit SOURCES mlp_test.cc LIBS needlerl_learner)
needlerl_test(learner_kernels_test unit SOURCES kernels_test.cc LIBS needlerl_learner SANITIZE)
needlerl_test(learner_bench_test unit SOURCES bench_test.cc LIBS needlerl_learner)
needlerl_test(learner_replay_test unit SOURCES replay_test.cc LIBS needlerl_learner SANITIZE)
# The checkpoint's named, versioned records, against the files in tests/learner/data.
needlerl_test(learner_checkpoint_test unit SOURCES checkpoint_test.cc LIBS needlerl_learner
              DEFINITIONS NEEDLERL_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data" SANITIZE)
# Learning tests: one CPU-bound thread each, registered once per kernel path and precision
# (PATHS: TEST.PATH.PRECISION, tests/learner/learning_variant.h); TIMEOUT over 3x the slowest
# test's quiet time. The toy (1-2 CPU-s) and NeedleReach (2-3.5 CPU-s) run every variant
# (RUN_REPEATS). The transfer tests (20-30 and 6-21 CPU-s) skip the variants that repeat
# another's products, and their generic variants (the BLAS's sgemm, the path of a CPU without
# AVX2: 92 CPU-s for the four) are `extra`, left out of CI: deploy/test.sh runs them on our
# chains in both precisions, the bits of the avx2, avx512 and avx512-bf16 paths on every CPU.
needlerl_test(learner_toy_learning_test learning SOURCES toy_learning_test.cc LIBS needlerl_learner
              PATHS RUN_REPEATS)
needlerl_test(learner_job_test unit SOURCES job_test.cc LIBS needlerl_learner)
# A spec parsed once into types; a bad name in a Config an error naming the field (issue 30).
needlerl_test(learner_run_spec_test unit SOURCES run_spec_test.cc LIBS needlerl_learner)
# The dry run's cost model: about 2 CPU-s of calibration runs.
needlerl_test(learner_cost_model_test unit SOURCES cost_model_test.cc LIBS needlerl_learner)
needlerl_test(learner_needle_reach_learning_test learning SOURCES needle_reach_learning_test.cc
              LIBS needlerl_learner PATHS RUN_REPEATS)
needlerl_test(learner_td3_test unit SOURCES td3_test.cc LIBS needlerl_learner)
needlerl_test(learner_transfer_test unit SOURCES transfer_test.cc LIBS needlerl_learner)
needlerl_test(learner_target_job_test unit SOURCES target_job_test.cc LIBS needlerl_learner)
needlerl_test(learner_study_test unit SOURCES study_test.cc LIBS needlerl_learner)
needlerl_test(learner_seeds_test unit SOURCES seeds_test.cc LIBS needlerl_learner)
# 300 s: a transfer test took 128 s wall at a load of 10 on this 2-core machine.
needlerl_test(learner_transfer_learning_test learning SOURCES transfer_learning_test.cc
              LIBS needlerl_learner TIMEOUT 300 PATHS EXTRA_PATHS generic)
# The kernels, the gradients and the TD3 step on the forced AVX2 path, as the portable binary
# runs on a CPU without AVX-512: NEEDLERL_ISA keeps the products off AMX (the rest of a portable
# build has no AVX-512 at all: tests/isa_dispatch_test.sh; tests/isa_haswell_test.sh runs the
# kernels on an emulated Haswell). OPENBLAS_CORETYPE=Haswell: OpenBLAS's kernels for an AVX2 CPU
# too, whose bits depend on the shape of a call (the thread-count tests failed on them before
# Gemm's fixed BLAS chunks).
# needlerl_path_test(PART PATH ENV): the tests of PART_test.cc again as learner.PART_PATH, with
# ENV: learner_unit_tests filtered to the suites the file declares (a TEST_P's under any prefix).
function(needlerl_path_test part path env)
  needlerl_test_binary_of(learner_${part}_test binary)
  if(NOT binary)
    return()
  endif()
  file(STRINGS ${part}_test.cc declarations REGEX "^TEST(_F|_P)?\\([A-Za-z0-9_]+,")
  set(filter "")
  foreach(declaration IN LISTS declarations)
    string(REGEX REPLACE "^TEST(_F|_P)?\\(([A-Za-z0-9_]+),.*" "\\2" suite "${declaration}")
    list(APPEND filter "${suite}.*" "*/${suite}.*")
  endforeach()
  list(REMOVE_DUPLICATES filter)
  list(JOIN filter ":" filter)
  add_test(NAME learner.${part}_${path}
           COMMAND ${binary} --gtest_filter=${filter} --gtest_brief=1)
  set_tests_properties(learner.${part}_${path} PROPERTIES LABELS unit TIMEOUT 60
                       ENVIRONMENT "${env}")
endfunction()
foreach(part kernels mlp td3)
  needlerl_path_test(${part} avx2 "NEEDLERL_ISA=avx2;OPENBLAS_CORETYPE=Haswell")
endforeach()
# The same on the AVX-512 path without VDPBF16PS (bf16 emulated on its FMAs), as an Intel
# Skylake-SP to Ice Lake runs it, and the BLAS's path (generic), as far as this CPU has them (the
# tests skip what a path cannot run; EveryElementIsOneChainOfFmas holds on avx2 and avx512).
foreach(part kernels td3)
  needlerl_path_test(${part} avx512 NEEDLERL_ISA=avx512)
endforeach()
needlerl_path_test(kernels generic NEEDLERL_ISA=generic)
