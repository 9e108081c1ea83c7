# Tests mirror the libraries. Labels: unit (fast, also run under the sanitizers), learning
# (bounded-minute learning checks), e2e (curl + jq against a real daemon), browser (chromium),
# slurm (a real single-node Slurm).
include(GoogleTest)

# needlerl_test(NAME LABEL SOURCES... LIBS ...): a GoogleTest binary registered test-by-test.
function(needlerl_test name label)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  gtest_discover_tests(${name} PROPERTIES LABELS ${label} TIMEOUT ${ARG_TIMEOUT}
                       DISCOVERY_TIMEOUT 60)
endfunction()

add_subdirectory(sim)
add_subdirectory(learner)
add_subdirectory(server)
add_subdirectory(e2e)
add_subdirectory(browser)
add_subdirectory(slurm)

# A smoke check of the binary itself.
add_test(NAME cli.version COMMAND needlerl version)
set_tests_properties(cli.version PROPERTIES LABELS unit
  PASS_REGULAR_EXPRESSION "ODE +[0-9].*Eigen +3.*SQLite +3.*cpp-httplib +0.*vector ISA")
add_test(NAME cli.bad_flag COMMAND needlerl serve --workers=-3)
set_tests_properties(cli.bad_flag PROPERTIES LABELS unit WILL_FAIL TRUE)

# A missing dependency stops the configure step with the Debian package to install.
add_test(NAME cmake.missing_dependency
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/missing_dependency_test.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(cmake.missing_dependency PROPERTIES LABELS unit TIMEOUT 120)
