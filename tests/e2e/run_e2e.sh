#!/usr/bin/env bash
# `needlerl run` and `needlerl eval` without a daemon: a short smoke prior to its summary, its
# checkpoint on disk with the sha256 the summary names, then that checkpoint evaluated.
# Usage: run_e2e.sh PATH/TO/needlerl
set -euo pipefail
bin=$(realpath "$1")
work=$(mktemp -d "${TMPDIR:-/tmp}/needlerl-run.XXXXXX")
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

echo '{"kind": "prior", "preset": "smoke", "config": {"total_steps": 3000, "eval_every": 1500}}' >"$work/spec.json"
"$bin" run "$work/spec.json" --out "$work/out" >"$work/summary.txt" 2>"$work/progress.txt" ||
  fail "run exited with $?: $(cat "$work/summary.txt")"
grep -q '^job 1 (prior) succeeded$' "$work/summary.txt" || fail "summary: $(cat "$work/summary.txt")"
grep -q 'steps (100%)' "$work/progress.txt" || fail "no progress lines"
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

echo '{"kind": "prior", "seed": -1}' >"$work/bad.json"
if "$bin" run "$work/bad.json" --out "$work/bad" 2>"$work/bad.txt"; then fail "bad spec accepted"; fi
grep -q 'invalid spec: seed' "$work/bad.txt" || fail "bad spec message: $(cat "$work/bad.txt")"
echo "run e2e: all checks passed"
