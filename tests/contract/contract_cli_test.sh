#!/usr/bin/env bash
# needlerl-contract's command line: --help prints the usage and succeeds, an unknown option is a
# usage error (2), and a directory that is not a source tree is an error naming SOURCE_DIR (1),
# never an uncaught exception. Usage: contract_cli_test.sh PATH/TO/needlerl-contract
set -uo pipefail
bin=$1
fail() { echo "FAIL: $*" >&2; exit 1; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

out=$("$bin" --help 2>&1); rc=$?
[ "$rc" -eq 0 ] || fail "--help exited $rc: $out"
grep -q '^usage: needlerl-contract \[--check\] SOURCE_DIR$' <<<"$out" || fail "--help printed: $out"

out=$("$bin" --bogus 2>&1); rc=$?
[ "$rc" -eq 2 ] || fail "--bogus exited $rc, not 2: $out"
grep -q '^usage:' <<<"$out" || fail "--bogus printed no usage: $out"

out=$("$bin" --check "$work/none" 2>&1); rc=$?
[ "$rc" -eq 1 ] || fail "a missing SOURCE_DIR exited $rc, not 1: $out"
grep -q "SOURCE_DIR: expected a source tree with schema/, got \"$work/none\"" <<<"$out" ||
  fail "a missing SOURCE_DIR printed: $out"
echo "ok: --help, an unknown option and a missing source tree"
