# Run by ctest when it loads the tests (a TEST_INCLUDE_FILES script written by
# needlerl_path_variants in tests/CMakeLists.txt, which sets `binary`, `label`, `timeout`,
# `working_dir`, `run_repeats` and `extra_paths`): registers every GoogleTest test of `binary`
# once per kernel path and precision, as SUITE.NAME.PATH.PRECISION, each with its environment
# (tests/learner/learning_variant.h):
#   PATH       default   the CPU's own path
#              avx512    NEEDLERL_ISA=avx512
#              avx2      NEEDLERL_ISA=avx2
#              generic   NEEDLERL_ISA=generic (the BLAS's sgemm)
#   PRECISION  fp32, bf16 (NEEDLERL_TEST_PRECISION)
# With `run_repeats` on, NEEDLERL_TEST_RUN_REPEATS=1 too: variants that repeat another's
# products run all the same (else they skip, and NEEDLERL_TEST_RUN_REPEATS=1 in ctest's own
# environment runs them). The variants of a path in `extra_paths` have the label `extra` too.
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
    foreach(path default avx512 avx2 generic)
      set(path_env "NEEDLERL_TEST_PATH=${path}")
      if(NOT path STREQUAL "default")
        list(APPEND path_env "NEEDLERL_ISA=${path}")
      endif()
      if(run_repeats)
        list(APPEND path_env "NEEDLERL_TEST_RUN_REPEATS=1")
      endif()
      set(labels "${label}")
      # list(FIND), not IN_LIST: ctest runs this script without the project's policies.
      list(FIND extra_paths "${path}" extra_index)
      if(NOT extra_index EQUAL -1)
        list(APPEND labels extra)
      endif()
      foreach(precision fp32 bf16)
        set(name "${test}.${path}.${precision}")
        add_test("${name}" "${binary}" "--gtest_filter=${test}")
        set_tests_properties("${name}" PROPERTIES
          LABELS "${labels}" TIMEOUT "${timeout}" WORKING_DIRECTORY "${working_dir}"
          ENVIRONMENT "${path_env};NEEDLERL_TEST_PRECISION=${precision}"
          SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
      endforeach()
    endforeach()
  endif()
endforeach()
