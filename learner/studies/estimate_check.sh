#!/usr/bin/env bash
# Checks a dry run's cost estimate against the study it describes, run to its end: a daemon on a
# free port with one worker and one thread per job, `needlerl job submit --dry-run` of the study,
# then the study itself. The estimate is of core time, so the check is the daemon's CPU time
# (user + system, /proc/PID/stat) over the study against the estimated core-seconds; each run's
# wall time (started_at to finished_at) is printed beside its estimate too, which equals its core
# time only on an otherwise idle machine. The study runs twice, the second time with other seeds
# ("seeds" replaced by SEEDS2): the first estimate is the calibration's alone (a fresh daemon),
# the second prices env steps from the first study's finished runs (cost_estimate.h) and is
# checked against runs it has not seen. A measurement, not a test (it takes minutes): the
# results are in learner/studies/README.md.
#   learner/studies/estimate_check.sh BUILD/needlerl [SPEC.json [SEEDS2]]
# The default spec is the smoke study: a smoke prior, then ours and her on seeds 0 and 1, then 2
# and 3.
set -euo pipefail
bin=$(realpath "$1")
work=$(mktemp -d "${TMPDIR:-/tmp}/needlerl-estimate.XXXXXX")
pid=""
cleanup() {
  if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then kill -TERM "$pid"; wait "$pid" || true; fi
  rm -rf "$work"
}
trap cleanup EXIT
if [ $# -ge 2 ]; then
  cp "$2" "$work/spec.json"
else
  echo '{"kind": "ablation", "name": "smoke study", "preset": "smoke", "prior": {"train": {"preset": "smoke"}},
         "variants": ["ours", "her"], "seeds": [0, 1]}' >"$work/spec.json"
fi
jq --argjson seeds "${3:-[2, 3]}" '.seeds = $seeds' "$work/spec.json" >"$work/spec2.json"

"$bin" serve --listen 127.0.0.1:0 --data "$work/data" --workers 1 --threads-per-job 1 \
  >"$work/daemon.log" 2>&1 &
pid=$!
port=""
for _ in $(seq 1 300); do
  port=$(grep -o 'listening on http://127.0.0.1:[0-9]*' "$work/daemon.log" | grep -o '[0-9]*$' || true)
  [ -n "$port" ] && break
  sleep 0.1
done
[ -n "$port" ] || { cat "$work/daemon.log"; exit 1; }
export NEEDLERL_URL="http://127.0.0.1:$port"

# The daemon's CPU seconds so far (utime + stime, fields 14 and 15 of /proc/PID/stat).
cpu_s() { awk -v tck="$(getconf CLK_TCK)" '{ print ($14 + $15) / tck }' "/proc/$pid/stat"; }

# check NAME SPEC: the dry run of SPEC, then SPEC itself, each run's estimate beside its wall
# time, and the total estimate against the daemon's CPU time over the study.
check() {
  local name=$1 spec=$2
  echo "== $name: dry run ($(date -u +%FT%TZ), load $(cut -d' ' -f1-3 /proc/loadavg))"
  local start=$SECONDS
  "$bin" job submit "$spec" --dry-run --json >"$work/dry.json"
  echo "answered in $((SECONDS - start)) s (the rates measured on first use)"
  jq -r '.estimate.basis_text' "$work/dry.json"
  echo "== $name: the study itself"
  local cpu_before study cpu_used
  cpu_before=$(cpu_s)
  "$bin" job submit "$spec" --wait
  study=$("$bin" job list --kind ablation --json | jq '.jobs[0].id')
  cpu_used=$(awk -v a="$cpu_before" -v b="$(cpu_s)" 'BEGIN { print b - a }')
  echo "finished $(date -u +%FT%TZ), load $(cut -d' ' -f1-3 /proc/loadavg)"
  "$bin" job list --parent "$study" --all --json | jq '.jobs | sort_by(.id)' >"$work/runs.json"
  jq -r --slurpfile dry "$work/dry.json" '
    def secs(t): if (t | type) == "number" then t else (t | sub("\\.[0-9]+"; "") | fromdateiso8601) end;
    ($dry[0].runs) as $est
    | ["run", "kind", "variant", "seed", "priced_from", "estimated_core_s", "wall_s"],
      (to_entries[] | .key as $i | .value as $job
       | [$i, $job.kind, ($job.spec.variant // "-"), $job.spec.seed, ($est[$i].priced_from | sub(" "; "_")),
          ($est[$i].core_seconds | floor), ((secs($job.finished_at) - secs($job.started_at)) | floor)])
    | @tsv' "$work/runs.json" | column -t
  jq -rn --slurpfile dry "$work/dry.json" --argjson m "$cpu_used" '
    ($dry[0].estimate.core_seconds) as $e
    | "total: estimated \($e | floor) core-s, the daemon used \($m | floor) CPU-s: ratio \(($m / $e) * 100 | floor / 100) (\(if ($m / $e - 1) | fabs <= 0.3 then "within" else "outside" end) 30 %)"'
}

check "fresh daemon" "$work/spec.json"
check "other seeds, after the first study" "$work/spec2.json"
