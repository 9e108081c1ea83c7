#!/usr/bin/env bash
# Checks a dry run's cost estimate against the study it describes, run to its end: a daemon on a
# free port with one worker and one thread per job (so each run's wall time is its core time),
# `needlerl job submit --dry-run` of the study, then the study itself; prints, per run and in
# all, the estimated core-seconds beside the measured ones (started_at to finished_at) and
# their ratio. A measurement, not a test (it takes minutes, and this machine's speed drifts):
# the results are in learner/studies/README.md.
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
  echo '{"kind": "ablation", "name": "smoke study", "preset": "smoke", "prior": {"train": {}},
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

echo "== the study itself"
"$bin" job submit "$work/spec.json" --wait
study=$("$bin" job list --kind ablation --json | jq '.jobs[0].id')
echo "finished $(date -u +%FT%TZ), load $(cut -d' ' -f1-3 /proc/loadavg)"

"$bin" job list --parent "$study" --all --json | jq '.jobs | sort_by(.id)' >"$work/runs.json"
jq -r --slurpfile dry "$work/dry.json" '
  def secs(t): if (t | type) == "number" then t else (t | sub("\\.[0-9]+"; "") | fromdateiso8601) end;
  ($dry[0].runs) as $est
  | ["run", "kind", "variant", "seed", "estimated_s", "measured_s", "measured/estimated"],
    (to_entries[] | .key as $i | .value as $job
     | (secs($job.finished_at) - secs($job.started_at)) as $m
     | [$i, $job.kind, ($job.spec.variant // "-"), $job.spec.seed, ($est[$i].core_seconds | floor),
        ($m | floor), (($m / $est[$i].core_seconds) * 100 | floor / 100)])
  | @tsv' "$work/runs.json" | column -t
jq -r --slurpfile dry "$work/dry.json" '
  def secs(t): if (t | type) == "number" then t else (t | sub("\\.[0-9]+"; "") | fromdateiso8601) end;
  (map(secs(.finished_at) - secs(.started_at)) | add) as $m
  | ($dry[0].estimate.core_seconds) as $e
  | "total: estimated \($e | floor) core-s, measured \($m | floor) s on one core: ratio \(($m / $e) * 100 | floor / 100) (\(if ($m / $e - 1) | fabs <= 0.3 then "within" else "outside" end) 30 %)"' \
  "$work/runs.json"
