# Tests mirror the libraries. Labels: unit (fast, also run under the sanitizers), learning
# (bounded-minute learning checks), e2e (curl + jq against a real daemon), browser (chromium),
# slurm (a real single-node Slurm), package (the .deb and the systemd unit).
#
# A sanitizer tree leaves out three statistical sim tests (needlerl_test_filter), which
# repeat one episode loop over hundreds of seeds (a third of a sanitizer run's time with every
# unit test); the release suite runs them, and the same sim code runs under the sanitizers in the
# env, world, grasp and planner tests (deploy/test.sh --sanitize).
#
# Every test has its own TIMEOUT, at least 3x its time on a quiet 2-core machine, so that a hung
# test fails in minutes while a machine with one core taken by something else (each test about
# half as fast) still passes. The sanitizers make a test 2-4x slower: under NEEDLERL_SANITIZE each
# timeout is scaled by needlerl_timeout_scale. (A test registered without one gets the test
# preset's default, 120 s in release and 360 s under the sanitizers.) ctest runs two tests at a time (-j 2, one per
# core); a test that keeps both cores busy (a daemon training with two workers) says PROCESSORS 2
# and runs alone, so two CPU-bound learning tests never share the machine with it.
include(GoogleTest)

if(NEEDLERL_SANITIZE)
  set(needlerl_timeout_scale 3)
else()
  set(needlerl_timeout_scale 1)
endif()

# Test code compiles at -Og in an optimised tree: the libraries it tests keep the tree's -O3 (or
# the sanitizers' -O0), and a test file's own code, mostly GoogleTest macros and JSON literals,
# compiles in half the time (a server test: 14 CPU-s at -O3, 7 at -Og) with no test the slower
# for it. The precompiled header of the tests is built with the same option.
if(CMAKE_BUILD_TYPE MATCHES "^(Release|RelWithDebInfo)$")
  set(needlerl_test_options -Og)
else()
  set(needlerl_test_options "")
endif()

# Whether this tree builds every test: not a sanitizer tree's CI subset (NEEDLERL_SANITIZE_ALL).
if(NEEDLERL_SANITIZE AND NOT NEEDLERL_SANITIZE_ALL)
  set(needlerl_every_test OFF)
else()
  set(needlerl_every_test ON)
endif()

# needlerl_test(NAME LABEL SOURCES... LIBS... [DEFINITIONS...] [TIMEOUT s] [PROCESSORS n]
#               [PATHS [RUN_REPEATS] [EXTRA_PATHS path...]] [SANITIZE]): GoogleTest
# sources (compiled with DEFINITIONS) registered test by test, each with LABEL and TIMEOUT
# (default 60 s, each test's quiet time is under 3 s). The sources join their directory's
# binary for LABEL, DIR_LABEL_tests, one unity build: the tests of a directory share their
# headers' parsing (most of a test file's compile: 4 server test files take 27 CPU-s one by one,
# 9 as one) and one link. With PATHS (the learning tests), NAME is its own binary, and every test
# is registered once per kernel path and precision instead (needlerl_path_variants). Not built
# when LABEL is not in NEEDLERL_TEST_LABELS, nor without SANITIZE in a sanitizer tree's CI subset
# (NEEDLERL_SANITIZE_ALL off).
function(needlerl_test name label)
  cmake_parse_arguments(ARG "PATHS;RUN_REPEATS;SANITIZE" "TIMEOUT;PROCESSORS"
                        "SOURCES;LIBS;DEFINITIONS;EXTRA_PATHS" ${ARGN})
  if(NOT label IN_LIST NEEDLERL_TEST_LABELS OR NOT (needlerl_every_test OR ARG_SANITIZE))
    return()
  endif()
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 60)
  endif()
  if(NOT ARG_PROCESSORS)
    set(ARG_PROCESSORS 1)
  endif()
  math(EXPR timeout "${ARG_TIMEOUT} * ${needlerl_timeout_scale}")
  if(ARG_PATHS)
    set(binary ${name})
    needlerl_test_binary(${binary})
  else()
    cmake_path(GET CMAKE_CURRENT_SOURCE_DIR FILENAME dir)
    set(binary ${dir}_${label}_tests)
    if(NOT TARGET ${binary})
      needlerl_test_binary(${binary})
      set_target_properties(${binary} PROPERTIES UNITY_BUILD ${NEEDLERL_UNITY}
                            needlerl_timeout 0 needlerl_processors 1)
      # Registered once the directory has added every member: the timeout is the members' most.
      cmake_language(EVAL CODE
        "cmake_language(DEFER CALL needlerl_discover_tests [[${binary}]] [[${label}]])")
    endif()
  endif()
  set_property(GLOBAL PROPERTY needlerl_binary_of_${name} ${binary})
  target_sources(${binary} PRIVATE ${ARG_SOURCES})
  target_link_libraries(${binary} PRIVATE ${ARG_LIBS})
  target_compile_definitions(${binary} PRIVATE ${ARG_DEFINITIONS})
  if(ARG_PATHS)
    needlerl_path_variants(${binary} ${label} ${timeout} "${ARG_RUN_REPEATS}" "${ARG_EXTRA_PATHS}")
  else()
    get_target_property(group_timeout ${binary} needlerl_timeout)
    get_target_property(group_processors ${binary} needlerl_processors)
    if(timeout GREATER group_timeout)
      set_property(TARGET ${binary} PROPERTY needlerl_timeout ${timeout})
    endif()
    if(ARG_PROCESSORS GREATER group_processors)
      set_property(TARGET ${binary} PROPERTY needlerl_processors ${ARG_PROCESSORS})
    endif()
  endif()
endfunction()

# needlerl_test_binary(NAME): an empty GoogleTest executable with the tests' options.
function(needlerl_test_binary name)
  add_executable(${name})
  target_link_libraries(${name} PRIVATE GTest::gtest GTest::gtest_main)
  target_compile_options(${name} PRIVATE ${needlerl_test_options})
  set_property(GLOBAL APPEND PROPERTY needlerl_test_binaries ${name})
endfunction()

# needlerl_test_binary_of(NAME OUT): the binary NAME's tests were built into ("" if not built).
function(needlerl_test_binary_of name out)
  get_property(binary GLOBAL PROPERTY needlerl_binary_of_${name})
  set(${out} "${binary}" PARENT_SCOPE)
endfunction()

# The tests of a sanitizer tree, as a GoogleTest filter: all but the three statistical sim tests
# (top of this file).
if(NEEDLERL_SANITIZE)
  set(needlerl_test_filter
      "-Grasp.OffGraspsLiftLessThanTheCorrectOne:Grasp.RandomActionsRarelyLiftTheNeedle:EnvStep.RandomActionsStayFiniteWithinLimitsAndAbovePad")
else()
  set(needlerl_test_filter "*")
endif()

# needlerl_discover(BINARY LABEL TIMEOUT PROCESSORS): registers BINARY's tests one by one.
# Listing the tests at ctest time (PRE_TEST), not as a step of the build: a build running at
# low priority beside the release suite would otherwise starve the listing into its timeout.
function(needlerl_discover binary label timeout processors)
  gtest_discover_tests(${binary} TEST_FILTER ${needlerl_test_filter}
                       PROPERTIES LABELS ${label} TIMEOUT ${timeout} PROCESSORS ${processors}
                       DISCOVERY_TIMEOUT 60 DISCOVERY_MODE PRE_TEST)
endfunction()

# needlerl_discover_tests(BINARY LABEL): a directory binary's tests, with its members' timeout.
# CI's sanitizer subset runs each binary as one test instead, all its tests in one process:
# under the sanitizers a process's start and leak check take ~0.3 s, and its 88 tests took 56 s
# of test time one process each, 19 s as their three binaries. Its timeout is twice its slowest
# member's, and so is its COST, which starts the longest first; a failure's output names the
# test. (With every unit test, deploy/test.sh --sanitize, a binary is too long for that: the sim
# tests took 143 s in one process.)
function(needlerl_discover_tests binary label)
  get_target_property(timeout ${binary} needlerl_timeout)
  get_target_property(processors ${binary} needlerl_processors)
  if(NOT needlerl_every_test)
    math(EXPR timeout "${timeout} * 2")
    add_test(NAME ${binary} COMMAND ${binary} --gtest_filter=${needlerl_test_filter})
    set_tests_properties(${binary} PROPERTIES LABELS ${label} TIMEOUT ${timeout} COST ${timeout}
                         PROCESSORS ${processors})
  else()
    needlerl_discover(${binary} ${label} ${timeout} ${processors})
  endif()
endfunction()

# needlerl_path_variants(BINARY LABEL TIMEOUT RUN_REPEATS EXTRA_PATHS): registers each test of
# BINARY, when ctest loads the tests, once per kernel path (the CPU's default, NEEDLERL_ISA=avx512,
# avx2 and generic) and per precision (fp32, bf16), as SUITE.NAME.PATH.PRECISION with LABEL and
# TIMEOUT (tests/path_variants.cmake; tests/learner/learning_variant.h is the tests' side). A
# variant whose products another computes on this CPU skips, unless RUN_REPEATS is true. The
# variants of the paths in EXTRA_PATHS have the label `extra` too, which deploy/test.sh leaves out.
function(needlerl_path_variants binary label timeout run_repeats extra_paths)
  set(script "${CMAKE_CURRENT_BINARY_DIR}/${binary}_variants.cmake")
  file(GENERATE OUTPUT "${script}" CONTENT
"set(binary [==[$<TARGET_FILE:${binary}>]==])
set(label ${label})
set(timeout ${timeout})
set(working_dir [==[${CMAKE_CURRENT_BINARY_DIR}]==])
set(run_repeats \"${run_repeats}\")
set(extra_paths \"${extra_paths}\")
include([==[${PROJECT_SOURCE_DIR}/tests/path_variants.cmake]==])
")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES "${script}")
endfunction()

if(NEEDLERL_PCH)
  needlerl_pch_owner(needlerl_pch_test HEADERS <gtest/gtest.h>
                     LIBS nlohmann_json::nlohmann_json Eigen3::Eigen GTest::gtest)
  target_compile_options(needlerl_pch_test PRIVATE ${needlerl_test_options})
endif()

add_subdirectory(base)
add_subdirectory(sim)
add_subdirectory(learner)
add_subdirectory(server)
add_subdirectory(client)
add_subdirectory(e2e)
add_subdirectory(contract)
add_subdirectory(browser)
add_subdirectory(slurm)
add_subdirectory(package)

# The precompiled header, once every test binary's options are set.
get_property(needlerl_test_binaries GLOBAL PROPERTY needlerl_test_binaries)
foreach(binary IN LISTS needlerl_test_binaries)
  needlerl_use_pch(${binary} needlerl_pch_test)
endforeach()

# A smoke check of the binary itself (not built in the sanitizer tree).
if(NOT NEEDLERL_SANITIZE)
  add_test(NAME cli.version COMMAND needlerl version)
  set_tests_properties(cli.version PROPERTIES LABELS unit TIMEOUT 30
    PASS_REGULAR_EXPRESSION "ODE +[0-9].*Eigen +3.*SQLite +3.*cpp-httplib +0.*vector ISA.*kernels +[a-z0-9+-]+ [(]cpu: ")
  add_test(NAME cli.bad_flag COMMAND needlerl serve --workers=-3)
  set_tests_properties(cli.bad_flag PROPERTIES LABELS unit WILL_FAIL TRUE TIMEOUT 30)
  # A log option out of its names is refused with a message naming the option and its names;
  # the text lines under journald.
  add_test(NAME cli.log_options
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_log_options_test.sh $<TARGET_FILE:needlerl>)
  set_tests_properties(cli.log_options PROPERTIES LABELS unit TIMEOUT 30)
  # One exit-code table, messages naming the bad word, --version, the config file and the
  # environment behind the options, default data directories, the missing-dashboard warning.
  add_test(NAME cli.conventions
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_conventions_test.sh $<TARGET_FILE:needlerl>)
  set_tests_properties(cli.conventions PROPERTIES LABELS unit TIMEOUT 60)
endif()

# A portable build (NEEDLERL_NATIVE=OFF, the release preset) runs on a CPU without AVX-512: no
# AVX-512 or AMX instruction outside the kernels chosen at run time, checked on the disassembled
# binary; and the binary run on an emulated Haswell (AVX2, no AVX-512: qemu's TCG has none)
# chooses the AVX2 path and computes the kernels' products right there.
if(NOT NEEDLERL_SANITIZE AND NOT NEEDLERL_NATIVE)
  add_test(NAME isa.dispatch_only_in_kernels
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/isa_dispatch_test.sh $<TARGET_FILE:needlerl>)
  set_tests_properties(isa.dispatch_only_in_kernels PROPERTIES LABELS unit TIMEOUT 60)
  needlerl_test_binary_of(learner_kernels_test kernels_binary)
  if(kernels_binary)
    add_test(NAME isa.runs_without_avx512
      COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/isa_haswell_test.sh $<TARGET_FILE:needlerl>
              $<TARGET_FILE:${kernels_binary}>)
    set_tests_properties(isa.runs_without_avx512 PROPERTIES LABELS unit TIMEOUT 60)
  endif()
endif()

# A missing dependency stops the configure step with the Debian package to install.
if(needlerl_every_test)
  add_test(NAME cmake.missing_dependency
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/missing_dependency_test.sh ${PROJECT_SOURCE_DIR})
  set_tests_properties(cmake.missing_dependency PROPERTIES LABELS unit TIMEOUT 120)
endif()
