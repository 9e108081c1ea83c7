#!/usr/bin/env bash
# `needlerl run` and `needlerl eval` without a daemon: a short smoke prior (its spec on standard
# input) to its summary, its exact step count, its checkpoint on disk with the sha256 the summary
# names, then that checkpoint evaluated; bad specs refused before anything is made.
# Usage: run_e2e.sh PATH/TO/needlerl
set -euo pipefail
bin=$(realpath "$1")
work=$(mktemp -d "${TMPDIR:-/tmp}/needlerl-run.XXXXXX")
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

# The spec from standard input; 3010 steps, not a multiple of the 50-step episodes: the run
# counts exactly that many (its last episode is cut there), never more.
echo '{"kind": "prior", "preset": "smoke", "config": {"total_steps": 3010, "eval_every": 1500}}' >"$work/spec.json"
"$bin" run - --out "$work/out" <"$work/spec.json" >"$work/summary.txt" 2>"$work/progress.txt" ||
  fail "run exited with $?: $(cat "$work/summary.txt")"
grep -q '^job 1 (prior) succeeded$' "$work/summary.txt" || fail "summary: $(cat "$work/summary.txt")"
grep -q '^3010/3010 steps (100%)' "$work/progress.txt" || fail "no exact last progress line: $(cat "$work/progress.txt")"
awk -F'[/ ]' '/steps \(/ && $1 > $2 { bad = 1 } END { exit bad }' "$work/progress.txt" ||
  fail "a progress line counts past the total: $(cat "$work/progress.txt")"
[ "$(sqlite3 "$work/out/needlerl.db" "SELECT steps_done FROM jobs WHERE id = 1")" = 3010 ] ||
  fail "the stored progress is not 3010 steps"
line=$(grep '  checkpoint: ' "$work/summary.txt")
path=$(echo "$line" | awk '{print $2}')
sha=$(echo "$line" | sed 's/.*sha256 \([0-9a-f]*\)).*/\1/')
[ -f "$path" ] || fail "checkpoint $path missing"
[ "$(sha256sum "$path" | awk '{print $1}')" = "$sha" ] || fail "checkpoint sha256 differs"
[ "$(sqlite3 "$work/out/needlerl.db" "SELECT count(*) FROM metrics WHERE name = 'eval/success_rate'")" -ge 2 ] ||
  fail "metrics not stored"

"$bin" eval "$path" --episodes 3 >"$work/eval.json" 2>/dev/null || fail "eval exited with $?"
jq -e '.episodes == 3 and (.success_rate | type) == "number"' "$work/eval.json" >/dev/null ||
  fail "eval output: $(cat "$work/eval.json")"

# A bad spec is refused (65, naming the field) before anything is made: no --out directory.
echo '{"kind": "prior", "seed": -1}' >"$work/bad.json"
rc=0
"$bin" run "$work/bad.json" --out "$work/bad" 2>"$work/bad.txt" || rc=$?
[ "$rc" = 65 ] || fail "bad spec: exit $rc, expected 65"
grep -q 'invalid spec: seed' "$work/bad.txt" || fail "bad spec message: $(cat "$work/bad.txt")"
[ ! -e "$work/bad" ] || fail "a refused spec created its --out directory"
rc=0
echo '{"kind": ' | "$bin" run - --out "$work/bad" 2>"$work/bad.txt" || rc=$?
[ "$rc" = 65 ] && grep -q 'standard input is not valid JSON' "$work/bad.txt" || fail "bad JSON on stdin: exit $rc: $(cat "$work/bad.txt")"
rc=0
"$bin" run "$work/absent.json" --out "$work/bad" 2>"$work/bad.txt" || rc=$?
[ "$rc" = 66 ] && [ ! -e "$work/bad" ] || fail "a missing spec file: exit $rc"
echo "run e2e: all checks passed"
