#!/usr/bin/env bash
# End-to-end check of `needlerl serve` with curl and jq: a real daemon on a free loopback port with
# a fresh data directory, stopped by pid. Usage: server_e2e.sh PATH/TO/needlerl
set -euo pipefail

# shellcheck source=tests/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/../lib.sh"
bin=$(realpath "$1")
new_workspace e2e
fail_logs=("$work/daemon.*.log")

cleanup() {
  if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then kill -KILL "$pid" 2>/dev/null || true; fi
  rm -rf "$work"
}
trap cleanup EXIT

step() { echo "== [${SECONDS} s] $*"; }

# The daemon on port 0 with its log in daemon.N.log. Two workers, so that jobs really run side
# by side (each ODE world steps on its own threading implementation).
start_e2e_daemon() {
  start_daemon "$work/daemon.$1.log" --listen 127.0.0.1:0 --data "$work/data" --web "$work/web" \
    --token-file "$work/token" --workers 2
}

# api METHOD PATH [curl args...]: prints the body, then the status on the last line.
api() { curl_api "$1" "$2" -w '\n%{http_code}' "${@:3}"; }
body() { sed '$d'; }
status() { tail -n1; }
expect_status() {
  local want=$1 got
  shift
  got=$(api "$@" | status)
  [ "$got" = "$want" ] || fail "$* answered $got, expected $want"
}
submit() { api POST /api/v1/jobs -H 'Content-Type: application/json' -d "$1" | body | jq -r .id; }
job() { api GET "/api/v1/jobs/$1" | body; }

# record NAME METHOD TEMPLATE PATH [curl args...]: the response to METHOD PATH, kept as
# responses/NAME (body) and NAME.headers for the OpenAPI check at the end (openapi_check.mjs
# validates each against the document's route TEMPLATE); $recorded is the body's path.
mkdir -p "$work/responses"
record() {
  local name=$1 method=$2 template=$3 path=$4
  shift 4
  recorded="$work/responses/$name"
  # (curl's -m ends an event stream with exit 28; what it read is kept.)
  curl_api "$method" "$path" -D "$recorded.headers" -o "$recorded" "$@" || true
  printf '%s\t%s\t%s\n' "$method" "$template" "$name" >>"$work/responses/manifest.tsv"
}

start_e2e_daemon 1

step "auth and health"
code=$(curl -s -o /dev/null -w '%{http_code}' "http://127.0.0.1:$port/api/v1/jobs")
[ "$code" = 401 ] || fail "no token answered $code, expected 401"
curl -s "http://127.0.0.1:$port/api/v1/jobs" | jq -e '.error.code == "unauthorized"' >/dev/null ||
  fail "401 body is not the error shape"
curl -sf "http://127.0.0.1:$port/healthz" | jq -e '.ok == true' >/dev/null || fail "healthz"
# (grep -q reads from a variable, not a pipe: under pipefail an early exit of grep -q would fail
# the writer with SIGPIPE even on a match.)
prometheus=$(curl -sf "http://127.0.0.1:$port/metrics")
grep -q '^needlerl_workers{executor="local"} 2$' <<<"$prometheus" || fail "/metrics: no needlerl_workers{executor=\"local\"} 2"
record healthz GET /healthz /healthz
record prometheus GET /metrics /metrics
record info GET /api/v1/info /api/v1/info
record openapi.json GET /api/v1/openapi.json /api/v1/openapi.json
etag=$(grep -i '^etag:' "$recorded.headers" | cut -d' ' -f2- | tr -d '\r')
record openapi-304 GET /api/v1/openapi.json /api/v1/openapi.json -H "If-None-Match: $etag"
grep -q '^HTTP/1.1 304' "$work/responses/openapi-304.headers" || fail "openapi.json: If-None-Match is not a 304"
record schemas GET /api/v1/schemas /api/v1/schemas
record schema-prior GET '/api/v1/schemas/{name}' /api/v1/schemas/job.prior.schema.json
curl -s -D "$work/responses/no-token.headers" -o "$work/responses/no-token" "http://127.0.0.1:$port/api/v1/info"
printf 'GET\t/api/v1/info\tno-token\n' >>"$work/responses/manifest.tsv"

step "bad requests"
json=(-H 'Content-Type: application/json')
expect_status 400 POST /api/v1/jobs "${json[@]}" -d '{"kind": "prior",'
api POST /api/v1/jobs "${json[@]}" -d '{"kind": "prior",' | body | jq -e '.error.code == "malformed_json"' >/dev/null ||
  fail "malformed JSON error code"
head -c 2000000 /dev/zero | tr '\0' ' ' >"$work/big.json"
expect_status 413 POST /api/v1/jobs "${json[@]}" --data-binary "@$work/big.json"
expect_status 400 POST /api/v1/jobs "${json[@]}" -d '{"kind": "prior", "seed": -4}'
api POST /api/v1/jobs "${json[@]}" -d '{"kind": "prior", "seed": -4}' | body | jq -e '.error.field == "seed"' >/dev/null ||
  fail "invalid spec does not name the field"
expect_status 400 GET /../../etc/passwd --path-as-is
expect_status 400 GET /%2e%2e/%2e%2e/etc/passwd --path-as-is
expect_status 404 GET /api/v1/jobs/424242
record submit-malformed POST /api/v1/jobs /api/v1/jobs "${json[@]}" -d '{"kind": "prior",'
record submit-invalid POST /api/v1/jobs /api/v1/jobs "${json[@]}" -d '{"kind": "prior", "seed": -4}'
record submit-too-large POST /api/v1/jobs /api/v1/jobs "${json[@]}" --data-binary "@$work/big.json"
record submit-text POST /api/v1/jobs /api/v1/jobs -H 'Content-Type: text/plain' -d '{}'
record job-missing GET '/api/v1/jobs/{id}' /api/v1/jobs/424242
record list-bad-state GET /api/v1/jobs '/api/v1/jobs?state=bogus'

step "smoke prior to succeeded"
prior=$(submit '{"kind": "prior", "name": "e2e prior", "preset": "smoke"}')
[ "$prior" -ge 1 ] || fail "no job id"
job "$prior" | jq -e '.spec.config.total_steps > 0 and .spec.preset == "smoke"' >/dev/null ||
  fail "stored spec is not normalized"
wait_for "$prior" '.state == "succeeded"' 240
job "$prior" | jq -e '.result.peak_success >= 0 and .progress.fraction == 1' >/dev/null ||
  fail "result or progress missing"
record prior GET '/api/v1/jobs/{id}' "/api/v1/jobs/$prior"

step "metrics and downsampling"
api GET "/api/v1/jobs/$prior/metrics" | body >"$work/metrics.json"
n=$(jq '.series["eval/success_rate"] | length' "$work/metrics.json")
[ "$n" -ge 3 ] || fail "expected >= 3 evaluation points, got $n"
api GET "/api/v1/jobs/$prior/metrics?names=eval/success_rate&max_points=2" | body >"$work/few.json"
jq -e '.downsampled == true and (.series["eval/success_rate"] | length) <= 2' "$work/few.json" >/dev/null ||
  fail "max_points=2 not honoured: $(cat "$work/few.json")"
record metrics GET '/api/v1/jobs/{id}/metrics' "/api/v1/jobs/$prior/metrics"
record metrics-few GET '/api/v1/jobs/{id}/metrics' "/api/v1/jobs/$prior/metrics?names=eval/success_rate&max_points=2&from=0"
record metrics-bad GET '/api/v1/jobs/{id}/metrics' "/api/v1/jobs/$prior/metrics?max_points=1"

step "checkpoint download and sha256"
ckpt=$(api GET "/api/v1/jobs/$prior/checkpoints" | body | jq -r '[.checkpoints[] | select(.kind == "final")][0].id')
[ "$ckpt" != null ] || fail "no final checkpoint"
curl -sf -D "$work/headers" -H "Authorization: Bearer $token" -o "$work/ckpt.bin" \
  "http://127.0.0.1:$port/api/v1/checkpoints/$ckpt" || fail "download"
want=$(grep -i '^x-checkpoint-sha256:' "$work/headers" | awk '{print $2}' | tr -d '\r')
got=$(sha256sum "$work/ckpt.bin" | awk '{print $1}')
[ -n "$want" ] && [ "$want" = "$got" ] || fail "sha256 header '$want' != file '$got'"
record checkpoints GET '/api/v1/jobs/{id}/checkpoints' "/api/v1/jobs/$prior/checkpoints"
record checkpoints-page GET '/api/v1/jobs/{id}/checkpoints' "/api/v1/jobs/$prior/checkpoints?limit=1"
record download GET '/api/v1/checkpoints/{id}' "/api/v1/checkpoints/$ckpt"
record download-range GET '/api/v1/checkpoints/{id}' "/api/v1/checkpoints/$ckpt" -H 'Range: bytes=0-99'
record download-past-end GET '/api/v1/checkpoints/{id}' "/api/v1/checkpoints/$ckpt" -H 'Range: bytes=999999999-'
record download-304 GET '/api/v1/checkpoints/{id}' "/api/v1/checkpoints/$ckpt" -H "If-None-Match: \"$want\""
record download-missing GET '/api/v1/checkpoints/{id}' /api/v1/checkpoints/424242

step "idempotent resubmit"
first=$(api POST /api/v1/jobs "${json[@]}" -H 'Idempotency-Key: e2e-1' -d '{"kind": "eval", "checkpoint": '"$ckpt"', "episodes": 3, "record_episodes": 1}')
again=$(api POST /api/v1/jobs "${json[@]}" -H 'Idempotency-Key: e2e-1' -d '{"kind": "eval", "checkpoint": '"$ckpt"', "episodes": 3, "record_episodes": 1}')
[ "$(echo "$first" | status)" = 201 ] && [ "$(echo "$again" | status)" = 200 ] || fail "idempotency statuses"
[ "$(echo "$first" | body | jq .id)" = "$(echo "$again" | body | jq .id)" ] || fail "resubmit made a new job"
record resubmit POST /api/v1/jobs /api/v1/jobs "${json[@]}" -H 'Idempotency-Key: e2e-1' -d '{"kind": "eval", "checkpoint": '"$ckpt"', "episodes": 3, "record_episodes": 1}'
record resubmit-conflict POST /api/v1/jobs /api/v1/jobs "${json[@]}" -H 'Idempotency-Key: e2e-1' -d '{"kind": "eval", "checkpoint": '"$ckpt"', "episodes": 4, "record_episodes": 1}'
eval_job=$(echo "$first" | body | jq .id)
wait_for "$eval_job" '.state == "succeeded"' 120
api GET "/api/v1/jobs/$eval_job/episodes" | body | jq -e '.episodes | length == 1' >/dev/null ||
  fail "eval recorded no episode"
record episodes GET '/api/v1/jobs/{id}/episodes' "/api/v1/jobs/$eval_job/episodes"
record eval GET '/api/v1/jobs/{id}' "/api/v1/jobs/$eval_job"

step "targets and a 2 variants x 2 seeds ablation name the prior"
# Stage-2 runs with tiny budgets: the point is the pipeline (dependency, transfer, report), not
# what they learn. All are submitted at once, so that the workers share them. One target names
# the prior by job, one by its checkpoint (preloading from the prior's actor).
tiny='{"total_steps": 3000, "preload_steps": 1000, "eval_every": 1500, "eval_episodes": 3, "checkpoint_every": 1500}'
target=$(submit '{"kind": "target", "prior": {"job": '"$prior"'}, "preset": "smoke", "config": '"$tiny"'}')
job "$target" | jq -e --argjson p "$prior" '.depends_on == [$p] and .spec.variant == "ours" and .spec.config.total_steps == 3000' >/dev/null ||
  fail "target does not depend on its prior or lost its overrides: $(job "$target" | jq -c .spec)"
by_ckpt=$(submit '{"kind": "target", "prior": {"checkpoint": '"$ckpt"'}, "variant": "preload_only", "seed": 3, "preset": "smoke", "config": '"$tiny"'}')
record submit-ablation POST /api/v1/jobs /api/v1/jobs "${json[@]}" -d '{"kind": "ablation", "name": "e2e study", "variants": ["ours", "her"], "seeds": 2, "prior": {"job": '"$prior"'}, "preset": "smoke", "config": '"$tiny"'}'
study=$(jq -r .id "$recorded")
record study-running GET '/api/v1/jobs/{id}' "/api/v1/jobs/$study"
record report-early GET '/api/v1/jobs/{id}/report' "/api/v1/jobs/$study/report"
job "$study" | jq -e '.children | length == 4' >/dev/null || fail "ablation did not expand to 4 runs"

for t in "$target" "$by_ckpt"; do
  wait_for "$t" '.state | IN("succeeded", "failed", "cancelled")' 300
  job "$t" | jq -e '.state == "succeeded" and (.result.peak_success | type) == "number"' >/dev/null ||
    fail "target $t: $(job "$t" | jq -c '{state, error, result}')"
  api GET "/api/v1/jobs/$t/metrics?names=eval/success_rate" | body |
    jq -e '.series["eval/success_rate"] | length >= 2' >/dev/null || fail "target $t has no evaluation curve"
done

wait_for "$study" '.state | IN("succeeded", "failed", "cancelled")' 600
job "$study" | jq -e '.state == "succeeded"' >/dev/null || fail "study: $(job "$study" | jq -c '{state, error}')"
api GET "/api/v1/jobs/$study/report" | body >"$work/report.json"
# Per variant: both seeds succeeded, and each measure has n = 2 and a 95 % CI around its mean.
jq -e '.complete == true and .finished == 4 and .total == 4 and (.variants | keys) == ["her", "ours"] and
       all(.variants[]; .runs == 2 and .succeeded == 2 and (.seeds | sort) == [0, 1] and
           all(.peak_of_mean_success, .mean_of_seed_peak_success, .final_success, .mean_episode_length;
               .n == 2 and (.mean | type) == "number" and .ci95[0] <= .mean and .mean <= .ci95[1]))' \
  "$work/report.json" >/dev/null || fail "ablation report: $(jq -c . "$work/report.json")"
record report GET '/api/v1/jobs/{id}/report' "/api/v1/jobs/$study/report"
record report-not-ablation GET '/api/v1/jobs/{id}/report' "/api/v1/jobs/$prior/report"
record study GET '/api/v1/jobs/{id}' "/api/v1/jobs/$study"
record target GET '/api/v1/jobs/{id}' "/api/v1/jobs/$target"
record children GET /api/v1/jobs "/api/v1/jobs?parent=$study&limit=2"
record list GET /api/v1/jobs /api/v1/jobs
record list-succeeded GET /api/v1/jobs '/api/v1/jobs?state=succeeded&kind=prior'

step "cancel a running job and retry it"
long=$(submit '{"kind": "prior", "preset": "smoke", "config": {"total_steps": 400000, "checkpoint_every": 2000}}')
wait_for "$long" '.state == "running" and .progress.steps_done > 2000' 120
expect_status 409 DELETE "/api/v1/jobs/$long"
record running GET '/api/v1/jobs/{id}' "/api/v1/jobs/$long"
record events GET '/api/v1/jobs/{id}/events' "/api/v1/jobs/$long/events" -m 2 2>/dev/null
record delete-running DELETE '/api/v1/jobs/{id}' "/api/v1/jobs/$long"
record cancel POST '/api/v1/jobs/{id}/cancel' "/api/v1/jobs/$long/cancel" -d ""
wait_for "$long" '.state == "cancelled"' 60
record retry POST '/api/v1/jobs/{id}/retry' "/api/v1/jobs/$long/retry" -d ""
grep -q '^HTTP/1.1 200' "$recorded.headers" || fail "retry: $(cat "$recorded")"
record retry-again POST '/api/v1/jobs/{id}/retry' "/api/v1/jobs/$long/retry" -d ""
wait_for "$long" '.state == "running"' 60
expect_status 200 POST "/api/v1/jobs/$long/cancel" -d ""
wait_for "$long" '.state == "cancelled"' 60
record delete DELETE '/api/v1/jobs/{id}' "/api/v1/jobs/$long"
grep -q '^HTTP/1.1 204' "$recorded.headers" || fail "delete: $(cat "$recorded")"
expect_status 404 GET "/api/v1/jobs/$long"

step "kill -9 mid-run, restart, resume"
crash=$(submit '{"kind": "prior", "preset": "smoke", "config": {"total_steps": 24000, "checkpoint_every": 4000, "eval_every": 4000}}')
wait_for "$crash" '.state == "running"' 60
start=$SECONDS
until [ "$(api GET "/api/v1/jobs/$crash/checkpoints" | body | jq '.checkpoints | length')" -ge 1 ] &&
  [ "$(api GET "/api/v1/jobs/$crash/metrics?names=eval/success_rate" | body | jq '.series["eval/success_rate"] | length')" -ge 1 ]; do
  [ $((SECONDS - start)) -lt 120 ] || fail "no checkpoint before the kill"
  sleep 0.2
done
before=$(api GET "/api/v1/jobs/$crash/metrics?names=eval/success_rate" | body | jq '.series["eval/success_rate"] | length')
kill -KILL "$pid"
wait "$pid" 2>/dev/null || true
start_e2e_daemon 2
grep -q "requeued 1 interrupted job" "$work/daemon.2.log" || fail "restart did not requeue the job"
wait_for "$crash" '.state == "succeeded"' 240
# The daemon's death was not the job's fault: the attempt is counted as interrupted.
job "$crash" | jq -e '.attempts == 2 and .interrupted == 1' >/dev/null ||
  fail "expected a second attempt, the first interrupted: $(job "$crash" | jq -c .)"
after=$(api GET "/api/v1/jobs/$crash/metrics?names=eval/success_rate" | body | jq '.series["eval/success_rate"] | length')
[ "$before" -ge 1 ] && [ "$after" -gt "$before" ] || fail "metrics lost across the crash: $before then $after"
# The stream stays open: curl's -m ends it (exit 28), so keep what it read and ignore its status.
events=$(api GET "/api/v1/jobs/$crash/events" -H 'Last-Event-ID: 0-0' -m 10 || true)
grep -q 'requeued to resume' <<<"$events" || fail "event stream lacks the requeue"

step "graceful stop on SIGTERM"
kill -TERM "$pid"
start=$SECONDS
while kill -0 "$pid" 2>/dev/null; do
  [ $((SECONDS - start)) -lt 30 ] || fail "daemon did not stop within 30 s of SIGTERM"
  sleep 0.1
done
wait "$pid" || fail "daemon exited with an error after SIGTERM"
pid=""
[ "$(sqlite3 "$work/data/needlerl.db" 'PRAGMA integrity_check')" = ok ] || fail "integrity_check"
step "live responses against the OpenAPI document the daemon served"
# (tests/server/node_modules comes from npm ci there: deploy/setup.sh.)
node "$(dirname "${BASH_SOURCE[0]}")/../server/openapi_check.mjs" "$work/responses/openapi.json" "$work/responses" ||
  fail "responses differ from /api/v1/openapi.json (above)"
echo "e2e: all checks passed"
