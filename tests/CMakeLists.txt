# Tests mirror the libraries. Labels: unit (fast, also run under the sanitizers), learning
# (bounded-minute learning checks), e2e (curl + jq against a real daemon), browser (chromium),
# slurm (a real single-node Slurm), package (the .deb and the systemd unit).
#
# The sanitize test preset (CMakePresets.json) leaves out three statistical sim tests, which
# repeat one episode loop over hundreds of seeds (a third of the sanitizer run's time); the
# release suite runs them, and the same sim code runs under the sanitizers in the env, world,
# grasp and planner tests.
#
# Every test has its own TIMEOUT, at least 3x its time on a quiet 2-core machine, so that a hung
# test fails in minutes while a machine with one core taken by something else (each test about
# half as fast) still passes. The sanitizers make a test 2-4x slower: under NEEDLERL_SANITIZE each
# timeout is scaled by needlerl_timeout_scale. (A test registered without one gets the test
# preset's default, 120 s in release and 360 s under the sanitizers.) ctest runs two tests at a time (-j 2, one per
# core); a test that keeps both cores busy (a daemon with two workers, a browser) says
# PROCESSORS 2 and runs alone, so two CPU-bound learning tests never share the machine with it.
include(GoogleTest)

if(NEEDLERL_SANITIZE)
  set(needlerl_timeout_scale 3)
else()
  set(needlerl_timeout_scale 1)
endif()

# needlerl_test(NAME LABEL SOURCES... LIBS... [TIMEOUT s] [PROCESSORS n]): a GoogleTest binary
# registered test by test, each with LABEL and TIMEOUT (default 60 s, each test's quiet time is
# under 3 s). Not built when LABEL is not in NEEDLERL_TEST_LABELS.
function(needlerl_test name label)
  cmake_parse_arguments(ARG "" "TIMEOUT;PROCESSORS" "SOURCES;LIBS" ${ARGN})
  if(NOT label IN_LIST NEEDLERL_TEST_LABELS)
    return()
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  set_property(GLOBAL APPEND PROPERTY needlerl_test_binaries ${name})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 60)
  endif()
  if(NOT ARG_PROCESSORS)
    set(ARG_PROCESSORS 1)
  endif()
  math(EXPR timeout "${ARG_TIMEOUT} * ${needlerl_timeout_scale}")
  # Listing the tests at ctest time (PRE_TEST), not as a step of the build: a build running at
  # low priority beside the release suite would otherwise starve the listing into its timeout.
  gtest_discover_tests(${name} PROPERTIES LABELS ${label} TIMEOUT ${timeout}
                       PROCESSORS ${ARG_PROCESSORS} DISCOVERY_TIMEOUT 60 DISCOVERY_MODE PRE_TEST)
endfunction()

if(NEEDLERL_PCH)
  needlerl_pch_owner(needlerl_pch_test HEADERS <gtest/gtest.h>
                     LIBS nlohmann_json::nlohmann_json Eigen3::Eigen GTest::gtest)
endif()

add_subdirectory(base)
add_subdirectory(sim)
add_subdirectory(learner)
add_subdirectory(server)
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
endif()

# A portable build (NEEDLERL_NATIVE=OFF, the release preset) runs on a CPU without AVX-512: no
# AVX-512 or AMX instruction outside the kernels chosen at run time, checked on the disassembled
# binary; and the binary run on an emulated Haswell (AVX2, no AVX-512: qemu's TCG has none)
# chooses the AVX2 path and computes the kernels' products right there.
if(NOT NEEDLERL_SANITIZE AND NOT NEEDLERL_NATIVE)
  add_test(NAME isa.dispatch_only_in_kernels
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/isa_dispatch_test.sh $<TARGET_FILE:needlerl>)
  set_tests_properties(isa.dispatch_only_in_kernels PROPERTIES LABELS unit TIMEOUT 60)
  if(TARGET learner_kernels_test)
    add_test(NAME isa.runs_without_avx512
      COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/isa_haswell_test.sh $<TARGET_FILE:needlerl>
              $<TARGET_FILE:learner_kernels_test>)
    set_tests_properties(isa.runs_without_avx512 PROPERTIES LABELS unit TIMEOUT 60)
  endif()
endif()

# A missing dependency stops the configure step with the Debian package to install.
add_test(NAME cmake.missing_dependency
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/missing_dependency_test.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(cmake.missing_dependency PROPERTIES LABELS unit TIMEOUT 120)
