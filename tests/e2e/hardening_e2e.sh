#!/usr/bin/env bash
# The daemon against hostile pages and restarts, with curl against a real `needlerl serve` (issue
# 16): cross-site and rebound requests refused, a plain `curl -X POST` cancel answered at once, a
# second daemon refused the port in use, and kill -9 restarts not using up a job's attempts.
# Usage: hardening_e2e.sh PATH/TO/needlerl
set -euo pipefail

# shellcheck source=tests/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/../lib.sh"
bin=$(realpath "$1")
new_workspace hardening
fail_logs=("$work/daemon.*.log" "$work/second.log")

cleanup() {
  if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then kill -KILL "$pid" 2>/dev/null || true; fi
  rm -rf "$work"
}
trap cleanup EXIT

step() { echo "== [${SECONDS} s] $*"; }
run=0
start_one() {
  run=$((run + 1))
  start_daemon "$work/daemon.$run.log" --listen "127.0.0.1:${1:-0}" --data "$work/data" \
    --web "$work/web" --token-file "$work/token" --workers 1
}
# code [curl args...]: the status of a request with the token.
code() { curl -s -o "$work/answer" -w '%{http_code}' -H "Authorization: Bearer $token" "$@"; }
base() { echo "http://127.0.0.1:$port"; }
error_code() { jq -r .error.code "$work/answer"; }
job() { curl_api GET "/api/v1/jobs/$1"; }

start_one

step "a page on another origin cannot submit, cancel or read"
spec='{"kind": "prior", "preset": "smoke", "max_attempts": 1, "config": {"total_steps": 400000}}'
[ "$(code -X POST "$(base)/api/v1/jobs" -H 'Content-Type: text/plain' -d "$spec")" = 415 ] ||
  fail "text/plain submission: $(cat "$work/answer")"
[ "$(code -X POST "$(base)/api/v1/jobs" -H 'Content-Type: application/json' \
  -H 'Origin: http://evil.example' -d "$spec")" = 403 ] || fail "foreign Origin: $(cat "$work/answer")"
[ "$(error_code)" = forbidden_origin ] || fail "403 code: $(cat "$work/answer")"
[ "$(code "$(base)/api/v1/jobs" -H 'Host: attacker.example:8080')" = 421 ] ||
  fail "rebound Host: $(cat "$work/answer")"
[ "$(curl_api GET /api/v1/jobs | jq '.jobs | length')" = 0 ] || fail "a refused request made a job"

step "a plain curl -X POST cancel is answered at once"
long=$(curl_api POST /api/v1/jobs -H 'Content-Type: application/json' -d "$spec" | jq -r .id)
wait_for "$long" '.state == "running"' 60
start_ms=$(date +%s%3N)
[ "$(code -X POST "$(base)/api/v1/jobs/$long/retry")" = 409 ] || fail "retry of a running job"
elapsed=$(($(date +%s%3N) - start_ms))
[ "$elapsed" -lt 2000 ] || fail "a POST without a body took $elapsed ms"

step "a second daemon on the same port exits naming it"
set +e
timeout 20 "$bin" serve --listen "127.0.0.1:$port" --data "$work/second" --web "$work/web" \
  --token-file "$work/token" --workers 1 >"$work/second.log" 2>&1
status=$?
set -e
[ "$status" -ne 0 ] && [ "$status" -ne 124 ] || fail "the second daemon ran (exit $status)"
grep -q "port $port is in use" "$work/second.log" || fail "the error does not name port $port"

step "kill -9 three times: the job's one attempt is not used up"
for round in 1 2 3; do
  kill -KILL "$pid"
  wait "$pid" 2>/dev/null || true
  start_one
  grep -q "requeued 1 interrupted job" "$work/daemon.$run.log" || fail "restart $round requeued nothing"
  wait_for "$long" '.state == "running"' 60
done
job "$long" | jq -e '.interrupted == 3 and .max_attempts == 1 and .error == null' >/dev/null ||
  fail "after 3 restarts: $(job "$long" | jq -c '{state, attempts, interrupted, error}')"
[ "$(code -X POST "$(base)/api/v1/jobs/$long/cancel")" = 200 ] || fail "cancel: $(cat "$work/answer")"
wait_for "$long" '.state == "cancelled"' 60

kill -TERM "$pid"
wait "$pid" || fail "daemon exited with an error after SIGTERM"
pid=""
echo "hardening e2e: all checks passed"
