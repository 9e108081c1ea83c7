#!/usr/bin/env bash
# The second of the README's two commands: install what is missing, build, run the whole suite.
#   1. formatting of project sources (clang-format, fails on any difference)
#   2. release build: every test (labels unit, learning, e2e, browser, slurm)
#   3. sanitizer build (ASan + UBSan): the unit tests
set -euo pipefail
cd "$(dirname "$0")/.."
deploy/setup.sh --slurm

echo "== format check"
deploy/format.sh --check

echo "== release build and full test suite"
deploy/build.sh release
ctest --preset release -j 2 --timeout 900

echo "== sanitizer build, unit tests"
deploy/build.sh sanitize
ctest --preset sanitize -j 2 --timeout 900
