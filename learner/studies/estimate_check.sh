#!/usr/bin/env bash
# Checks a dry run's cost estimate against the study it describes, run to its end: a daemon on a
# free port with one worker and one thread per job, `needlerl job submit --dry-run` of the study,
# then the study itself. The estimate is of core time, so the check is the daemon's CPU time
# (user + system, /proc/PID/stat) over the study against the estimated core-seconds; each run's
# wall time (started_at to finished_at) is printed beside its estimate too, which equals its core
# time only on an otherwise idle machine. A measurement, not a test (it takes minutes): the
# results are in learner/studies/README.md.
#   learner/studies/estimate_check.sh BUILD/needlerl [SPEC.json]
# The default spec is the smoke study: a smoke prior, then ours and her on 2 seeds each.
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

echo "== dry run ($(date -u +%FT%TZ), load $(cut -d' ' -f1-3 /proc/loadavg))"
start=$SECONDS
"$bin" job submit "$work/spec.json" --dry-run --json >"$work/dry.json"
echo "answered in $((SECONDS - start)) s (the rates measured on first use)"
jq -r '.estimate.basis_text' "$work/dry.json"

# The daemon's CPU seconds so far (utime + stime, fields 14 and 15 of /proc/PID/stat).
cpu_s() { awk -v tck="$(getconf CLK_TCK)" '{ print ($14 + $15) / tck }' "/proc/$pid/stat"; }

echo "== the study itself"
cpu_before=$(cpu_s)
"$bin" job submit "$work/spec.json" --wait
study=$("$bin" job list --kind ablation --json | jq '.jobs[0].id')
cpu_used=$(awk -v a="$cpu_before" -v b="$(cpu_s)" 'BEGIN { print b - a }')
echo "finished $(date -u +%FT%TZ), load $(cut -d' ' -f1-3 /proc/loadavg)"

"$bin" job list --parent "$study" --all --json | jq '.jobs | sort_by(.id)' >"$work/runs.json"
jq -r --slurpfile dry "$work/dry.json" '
  def secs(t): if (t | type) == "number" then t else (t | sub("\\.[0-9]+"; "") | fromdateiso8601) end;
  ($dry[0].runs) as $est
  | ["run", "kind", "variant", "seed", "estimated_core_s", "wall_s", "wall/estimated"],
    (to_entries[] | .key as $i | .value as $job
     | (secs($job.finished_at) - secs($job.started_at)) as $m
     | [$i, $job.kind, ($job.spec.variant // "-"), $job.spec.seed, ($est[$i].core_seconds | floor),
        ($m | floor), (($m / $est[$i].core_seconds) * 100 | floor / 100)])
  | @tsv' "$work/runs.json" | column -t
jq -rn --slurpfile dry "$work/dry.json" --argjson m "$cpu_used" '
  ($dry[0].estimate.core_seconds) as $e
  | "total: estimated \($e | floor) core-s, the daemon used \($m | floor) CPU-s: ratio \(($m / $e) * 100 | floor / 100) (\(if ($m / $e - 1) | fabs <= 0.3 then "within" else "outside" end) 30 %)"'

