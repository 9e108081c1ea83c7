#!/usr/bin/env bash
# The second of the README's two commands: install what is missing, build, run the whole suite.
#   deploy/test.sh              what CI runs:
#     1. release build (and the package preset's, if any)
#     2. formatting of project sources (clang-format; prettier and eslint for the dashboard's
#        JavaScript, from web/'s npm packages, so after they are installed): fails on any difference
#     3. the release tree's every test (labels unit, learning, e2e, browser, slurm, package; the
#        learning tests once per kernel path and precision, but those labelled `extra`)
#     4. sanitizer build (ASan + UBSan) of the libraries and the tests marked SANITIZE (the
#        parsers', the fuzz and hardening tests, the kernels' and buffers'): those tests
#   deploy/test.sh --sanitize   the same, with every unit test in the sanitizer build (a second
#                               build of every library and unit test, ~10 CPU-minutes more); run
#                               it before merging a change to memory handling
#
# The sanitizer tree builds from the start, beside the release build and then the release suite,
# at the lowest priority (nice 19): it takes the CPU they leave idle (link steps; the daemon and
# browser tests mostly wait) and yields the rest, so the tests' timeouts hold; once the suite
# is done it gets normal priority back. Its log is build/sanitize.log. The npm packages download
# during the build too (the suite needs them, the build does not). Each phase prints the time it
# starts at and the CPU time used until then.
set -euo pipefail
cd "$(dirname "$0")/.."
sanitize_all=OFF
case "${1:-}" in
  "") ;;
  --sanitize) sanitize_all=ON ;;
  *) echo "usage: deploy/test.sh [--sanitize]" >&2; exit 2 ;;
esac
# phase NAME: prints the phase, when it starts and the CPU time (user + sys) of the commands
# finished so far (a background build counts once it has been waited for).
phase() {
  times >build/.times
  local cpu
  cpu=$(awk 'NR == 2 { for (i = 1; i <= 2; ++i) { split($i, t, /[ms]/); s += t[1] * 60 + t[2] } }
             END { printf "%.0f", s }' build/.times)
  echo "== $1 (at ${SECONDS} s, ${cpu} CPU-s)"
}
mkdir -p build
deploy/setup.sh --slurm --apt
deploy/setup.sh --npm >build/npm.log 2>&1 &
npm=$!

# setsid: its own process group, to stop it as one. That also makes it its own autogroup, and
# the scheduler shares the CPU equally between autogroups whatever their processes' nice, so the
# group itself is set to nice 19 (/proc/self/autogroup) as well.
setsid bash -c 'echo 19 >/proc/self/autogroup 2>/dev/null || true
                cmake --preset sanitize -DNEEDLERL_SANITIZE_ALL='"$sanitize_all"' >/dev/null &&
                exec nice -n 19 deploy/build.sh sanitize' >build/sanitize.log 2>&1 &
sanitize_build=$!
trap 'kill -- -"$sanitize_build" 2>/dev/null || true' EXIT

phase "release build"
deploy/build.sh release
# The .deb is built from the package preset's tree when there is one (tests/package/deb_test.sh).
if grep -q '^ *"package" ' <<<"$(cmake --list-presets 2>/dev/null)"; then
  phase "package build"
  deploy/build.sh package
fi

phase "npm packages"
if ! wait "$npm"; then
  cat build/npm.log
  echo "test.sh: deploy/setup.sh --npm failed" >&2
  exit 1
fi
# After the npm packages: the check of the dashboard's JavaScript runs web/'s prettier and eslint.
phase "format check"
deploy/format.sh --check

phase "release test suite"
# Label `extra`: learning-test variants registered for runs by hand (tests/learner/CMakeLists.txt).
# One slot more than the cores: the Slurm and e2e tests spend most of their time waiting on
# daemons, and with as many slots as cores a waiting test left its core to the nice-19 sanitizer
# build alone (a quiet run at -j 2 kept 1.7 of 2 cores busy through the suite).
ctest --preset release -j "$(($(nproc) + 1))" -LE extra

phase "sanitizer build"
# The suite is done: what is left of the sanitizer build is on the critical path, so it gets
# normal priority back. At nice 19 it took the CPU only the suite left idle; on a machine busy
# with other work it would otherwise get ~1.5 % of a core and stall the run (as it did beside
# two busy loops: 2 of 39 steps in 150 s). Raising a priority needs root, which CI has.
echo 0 >"/proc/$sanitize_build/autogroup" 2>/dev/null || true
renice -n 0 -g "$sanitize_build" >/dev/null 2>&1 || true
if ! wait "$sanitize_build"; then
  tail -n 50 build/sanitize.log
  echo "test.sh: the sanitizer build failed (whole log: build/sanitize.log)" >&2
  exit 1
fi
trap - EXIT
phase "sanitizer tests"
ctest --preset sanitize -j 2
phase "done"
