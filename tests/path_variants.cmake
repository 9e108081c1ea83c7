# Run by ctest when it loads the tests (a TEST_INCLUDE_FILES script written by
# needlerl_path_variants in tests/CMakeLists.txt, which sets `binary`, `label`, `timeout` and
# `working_dir`): registers every GoogleTest test of `binary` once per kernel path and precision,
# as SUITE.NAME.PATH.PRECISION, each with its environment (tests/learner/learning_variant.h):
#   PATH       default   the CPU's own path
#              avx512    NEEDLERL_ISA=avx512
#              avx2      NEEDLERL_ISA=avx2 and OPENBLAS_CORETYPE=Haswell (an AVX2 CPU's BLAS too)
#   PRECISION  fp32, bf16 (NEEDLERL_TEST_PRECISION)
# gtest_discover_tests cannot do this: it passes a test's ENVIRONMENT on as separate words, so a
# test gets only the first of several variables.
if(NOT EXISTS "${binary}")
  add_test("${label}_NOT_BUILT" "${label}_NOT_BUILT")
  return()
endif()
execute_process(COMMAND "${binary}" --gtest_list_tests
                OUTPUT_VARIABLE listing RESULT_VARIABLE status TIMEOUT 60)
if(NOT status EQUAL 0)
  message(FATAL_ERROR "${binary} --gtest_list_tests failed (${status}):\n${listing}")
endif()
string(REPLACE "\n" ";" lines "${listing}")
set(suite "")
foreach(line IN LISTS lines)
  if(line MATCHES "^([A-Za-z0-9_/]+)\\.")
    set(suite "${CMAKE_MATCH_1}")
  elseif(line MATCHES "^  ([A-Za-z0-9_/]+)" AND NOT suite STREQUAL "")
    set(test "${suite}.${CMAKE_MATCH_1}")
    foreach(path default avx512 avx2)
      set(path_env "NEEDLERL_TEST_PATH=${path}")
      if(path STREQUAL "avx512")
        list(APPEND path_env "NEEDLERL_ISA=avx512")
      elseif(path STREQUAL "avx2")
        list(APPEND path_env "NEEDLERL_ISA=avx2" "OPENBLAS_CORETYPE=Haswell")
      endif()
      foreach(precision fp32 bf16)
        set(name "${test}.${path}.${precision}")
        add_test("${name}" "${binary}" "--gtest_filter=${test}")
        set_tests_properties("${name}" PROPERTIES
          LABELS "${label}" TIMEOUT "${timeout}" WORKING_DIRECTORY "${working_dir}"
          ENVIRONMENT "${path_env};NEEDLERL_TEST_PRECISION=${precision}"
          SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
      endforeach()
    endforeach()
  endif()
endforeach()
