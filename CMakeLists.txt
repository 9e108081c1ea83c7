cmake_minimum_required(VERSION 3.25)
project(needlerl VERSION 0.1.0 LANGUAGES CXX)

# needlerl: learn surgical needle pick-and-place with TD3 + HER, served as an experiment daemon.
# Libraries: base (the error type, exit codes), sim (ODE needle world), learner (TD3 + HER), server
# (HTTP daemon, SQLite queue), client (`needlerl job`, over the HTTP API); the needlerl executable
# is a thin main over them.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(NEEDLERL_NATIVE "Compile for the host's vector instructions (-march=native)" OFF)
# Without NEEDLERL_NATIVE every file but the dispatched kernels (learner/CMakeLists.txt) targets
# this baseline, so the binary runs on any x86-64 CPU that has it; the kernels pick AMX or not at
# run time. x86-64-v3: AVX2, FMA, BMI2 (Intel Haswell 2013, AMD Zen 1 and later).
set(NEEDLERL_BASELINE_ARCH "x86-64-v3" CACHE STRING
    "-march of a portable build (NEEDLERL_NATIVE=OFF): x86-64-v3, x86-64-v2 or x86-64")
option(NEEDLERL_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
# A sanitizer tree builds only the tests marked SANITIZE (tests/CMakeLists.txt: the parsers', the
# fuzz and hardening tests, the kernels' and the buffers'), which CI runs; with this, every test.
option(NEEDLERL_SANITIZE_ALL "In a sanitizer tree, build every test, not only those marked SANITIZE"
       OFF)
option(NEEDLERL_BUILD_TESTS "Build the test suite" ON)
# Unity builds of the libraries: each compiles as a few files that include 8 of its sources
# each, so the headers and templates they share are parsed and compiled once per 8 files, not
# per file (a clean release build: 651 CPU-s file by file, 511 in unity; the libraries' part 385
# and 240). OFF compiles file by file (with NEEDLERL_PCH=OFF: the way to check that a file
# includes what it uses); the tests compile file by file either way.
option(NEEDLERL_UNITY "Compile the libraries as unity builds (8 sources per file)" ON)
# The sanitize preset builds only the unit tests it runs; a label left out builds no binary.
set(NEEDLERL_TEST_LABELS "unit;learning;e2e;browser;slurm" CACHE STRING
    "Test labels whose tests are built and registered")

if(NEEDLERL_NATIVE)
  add_compile_options(-march=native)
else()
  add_compile_options(-march=${NEEDLERL_BASELINE_ARCH})
endif()
# Math functions leave errno alone (nothing here reads it after one): the learner's Adam sqrt
# vectorizes only so. Every target has it, so that every library shares one precompiled header
# (with the learner's own, a tree built two: 7 CPU-s more, 8 under the sanitizers). A correctly
# rounded sqrt gives the same bits inline or called.
add_compile_options(-fno-math-errno)
# UBSan's vptr check (dynamic types of polymorphic objects) is left out: it adds a third to the
# instrumented compile of a file, for a class of bug this code, with few class hierarchies and no
# unchecked downcasts, hardly has (http_api.cc: 26 CPU-s with it, 19.5 without, 15 under ASan alone).
if(NEEDLERL_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize=vptr -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
# GCC 12 reports false maybe-uninitialized warnings inside Eigen's AVX-512 kernels; designated
# initializers that leave fields at their defaults are idiomatic here.
add_compile_options(-Wall -Wextra -Wno-unused-parameter -Wno-maybe-uninitialized
                    -Wno-missing-field-initializers)
# GCC 12 at -O3 also warns that std::string's own memcpy may copy more than 2^63 bytes, in
# ordinary appends (a known false positive of GCC 12; newer compilers keep the warning).
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  add_compile_options(-Wno-stringop-overflow)
endif()

# Hardening, as Debian builds its packages (lintian checks the .deb for both): glibc's checked
# string and memory functions where the optimizer can size their buffers (optimized builds
# without the sanitizers, which replace those functions), and every symbol bound at load time so
# that the GOT can be read-only (-z now, with the default -z relro).
if(NOT NEEDLERL_SANITIZE)
  add_compile_definitions($<$<CONFIG:Release,RelWithDebInfo,MinSizeRel>:_FORTIFY_SOURCE=2>)
endif()
add_link_options(-Wl,-z,relro -Wl,-z,now)

include(cmake/Dependencies.cmake)
include(cmake/Precompiled.cmake)

add_subdirectory(base)
add_subdirectory(sim)
add_subdirectory(learner)
add_subdirectory(server)
add_subdirectory(client)

add_executable(needlerl server/cli/main.cc server/cli/cli_commands.cc)
target_link_libraries(needlerl PRIVATE needlerl_server needlerl_client needlerl_learner needlerl_sim
                      CLI11::CLI11)
# (server/CMakeLists.txt gives each of its rooms the header.)
foreach(target needlerl_sim needlerl_learner needlerl_client needlerl)
  needlerl_use_pch(${target} needlerl_pch_lib)
endforeach()
# (server/CMakeLists.txt makes each of its rooms a unity build.)
set_target_properties(needlerl_sim needlerl_learner needlerl_client PROPERTIES
                      UNITY_BUILD ${NEEDLERL_UNITY})
# The sanitizer tree runs the unit tests of the libraries; the release tree tests the binary. A
# library is built there only for a test that links it: in CI's subset none links the client
# (~100 CPU-s saved), the server's cli or study room (~45 CPU-s; server/CMakeLists.txt).
if(NEEDLERL_SANITIZE)
  set_target_properties(needlerl needlerl_client PROPERTIES EXCLUDE_FROM_ALL ON)
endif()

if(NEEDLERL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

include(cmake/Install.cmake OPTIONAL)
