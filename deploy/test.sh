#!/usr/bin/env bash
# The second of the README's two commands: install what is missing, build, run the whole suite.
#   1. formatting of project sources (clang-format, fails on any difference)
#   2. release build: every test (labels unit, learning, e2e, browser, slurm)
#   3. sanitizer build (ASan + UBSan): the unit tests
# The sanitizer tree builds while the release suite runs, at the lowest priority (nice 19): it
# takes the CPU the tests leave idle (the daemon and browser tests mostly wait) and yields the
# rest, so the tests' timeouts hold. Its log is build/sanitize.log.
set -euo pipefail
cd "$(dirname "$0")/.."
deploy/setup.sh --slurm

echo "== format check"
deploy/format.sh --check

echo "== release build"
deploy/build.sh release

echo "== release test suite (the sanitizer build runs beside it at nice 19)"
setsid nice -n 19 deploy/build.sh sanitize >build/sanitize.log 2>&1 &
sanitize_build=$!
trap 'kill -- -"$sanitize_build" 2>/dev/null || true' EXIT
ctest --preset release -j 2

echo "== sanitizer build, unit tests"
if ! wait "$sanitize_build"; then
  tail -n 50 build/sanitize.log
  echo "test.sh: the sanitizer build failed (whole log: build/sanitize.log)" >&2
  exit 1
fi
trap - EXIT
ctest --preset sanitize -j 2
