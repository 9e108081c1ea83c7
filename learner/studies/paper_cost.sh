#!/usr/bin/env bash
# What one run of the `paper` preset costs on this machine, measured (issue 29 item 5):
#   learner/studies/paper_cost.sh [NEEDLERL] [UPDATE_STEPS]
# Runs paper-preset jobs in the foreground, one update thread each, twice per kind: once to the
# end of its preload (no updates) and once UPDATE_STEPS (default 3000) steps further, and takes
# the difference of their CPU time (user + sys), so the figure is CPU-seconds per training step
# of batch 2048 (one update per step), whatever else runs on the machine. Prints the rates and
# the paper study's cost (learner/studies/paper_study.json: a 500k-step prior, then 7 variants x
# 5 seeds of 2M-step targets with 50k preloaded) in CPU-hours. Needs /usr/bin/time (Debian: time).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
needlerl=${1:-$root/build/release/needlerl}
updates=${2:-3000}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# Prints the value of an arithmetic expression.
calc() { awk "BEGIN { print $1 }"; }

# Prints the CPU seconds (user + sys) of `needlerl run SPEC` (its store: $work/out).
cpu_seconds() {
  local spec=$1
  echo "$spec" > "$work/spec.json"
  /usr/bin/time -f "%U %S" -o "$work/time" "$needlerl" run "$work/spec.json" --out "$work/out" \
    --threads 1 > "$work/run.log" 2>&1 || { cat "$work/run.log" >&2; exit 1; }
  awk '{print $1 + $2}' "$work/time"
}

# The prior: fast's 10k preload, then batch-2048 updates.
prior() {
  echo "{\"kind\":\"prior\",\"preset\":\"paper\",\"seed\":0,\"config\":{\"total_steps\":$1,\
\"eval_every\":100000,\"checkpoint_every\":100000}}"
}
# A target of `variant` on job 1 (the short prior) as its prior: 50k preloaded, then updates.
target() {
  echo "{\"kind\":\"target\",\"preset\":\"paper\",\"variant\":\"$1\",\"seed\":0,\"prior\":{\"job\":1},\
\"config\":{\"total_steps\":$2,\"eval_every\":100000,\"checkpoint_every\":100000}}"
}

p0=$(cpu_seconds "$(prior 10000)")  # job 1: the prior the targets below use
p1=$(cpu_seconds "$(prior $((10000 + updates)))")
declare -A per_step
per_step[prior]=$(calc "($p1 - $p0) / $updates")
for variant in her ours; do
  t0=$(cpu_seconds "$(target $variant 50000)")
  t1=$(cpu_seconds "$(target $variant $((50000 + updates)))")
  per_step[$variant]=$(calc "($t1 - $t0) / $updates")
done
"$needlerl" version | grep -Ei 'kernel|precision' || true
for kind in prior her ours; do
  printf '%-6s %.2f steps per CPU-second\n' "$kind" "$(calc "1 / ${per_step[$kind]}")"
done
prior_h=$(calc "490000 * ${per_step[prior]} / 3600")
target_h=$(calc "1950000 * (${per_step[her]} + ${per_step[ours]}) / 2 / 3600")
printf 'paper prior: %.1f CPU-h; one paper target: %.1f CPU-h; the 7x5 study: %.0f CPU-h\n' \
  "$prior_h" "$target_h" "$(calc "$prior_h + 35 * $target_h")"
