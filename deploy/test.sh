#!/usr/bin/env bash
# The second of the README's two commands: install what is missing, build, run the whole suite.
#   1. formatting of project sources (clang-format, fails on any difference)
#   2. release build: every test (labels unit, learning, e2e, browser, slurm)
#   3. sanitizer build (ASan + UBSan): the unit tests
# The sanitizer tree builds from the start, beside the release build and then the release suite,
# at the lowest priority (nice 19): it takes the CPU they leave idle (link steps; the daemon and
# browser tests mostly wait) and yields the rest, so the tests' timeouts hold. Its log is
# build/sanitize.log. Each phase prints its wall time.
set -euo pipefail
cd "$(dirname "$0")/.."
phase() { echo "== $1 (at ${SECONDS} s)"; }
deploy/setup.sh --slurm

phase "format check"
deploy/format.sh --check

mkdir -p build
# setsid: its own process group, to stop it as one. That also makes it its own autogroup, and
# the scheduler shares the CPU equally between autogroups whatever their processes' nice, so
# the group itself is set to nice 19 (/proc/self/autogroup) as well.
setsid bash -c 'echo 19 >/proc/self/autogroup 2>/dev/null || true
                exec nice -n 19 deploy/build.sh sanitize' >build/sanitize.log 2>&1 &
sanitize_build=$!
trap 'kill -- -"$sanitize_build" 2>/dev/null || true' EXIT

phase "release build (the sanitizer tree builds beside it at nice 19)"
deploy/build.sh release

phase "release test suite"
ctest --preset release -j 2

phase "sanitizer build, unit tests"
if ! wait "$sanitize_build"; then
  tail -n 50 build/sanitize.log
  echo "test.sh: the sanitizer build failed (whole log: build/sanitize.log)" >&2
  exit 1
fi
trap - EXIT
phase "sanitizer unit tests"
ctest --preset sanitize -j 2
phase "done"
