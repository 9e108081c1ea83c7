# shellcheck shell=bash
# Helpers shared by the shell tests that drive a real `needlerl serve` (tests/e2e/server_e2e.sh,
# tests/slurm/slurm_e2e.sh). Sourced, not run: `source "$(dirname "${BASH_SOURCE[0]}")/../lib.sh"`.
#
# The caller sets `bin` (the needlerl binary) and, for fail, the array `fail_logs` (paths or glob
# patterns, expanded when fail runs, of the logs worth showing); new_workspace sets `work`,
# `token`, `pid` and `port`. wait_for needs a function `job ID` that prints the job's JSON.

# new_workspace NAME: a fresh work directory ($work, needlerl-NAME.XXXXXX under $TMPDIR) with a
# random bearer token in $work/token ($token) and an empty $work/web; no daemon yet.
new_workspace() {
  work=$(mktemp -d "${TMPDIR:-/tmp}/needlerl-$1.XXXXXX")
  token="$1-token-$(od -An -N8 -tx1 /dev/urandom | tr -d ' \n')"
  printf '%s\n' "$token" >"$work/token"
  mkdir -p "$work/web"
  pid=""
  port=""
}

# fail MESSAGE: prints it, then the last 20 lines (ODE's chatter and blank lines left out) of each
# log in fail_logs that exists, and exits 1.
fail() {
  echo "FAIL: $*" >&2
  local pattern log
  for pattern in "${fail_logs[@]}"; do
    while IFS= read -r log; do
      [ -f "$log" ] && { echo "--- $log" >&2; grep -v "^ODE Message\|^$" "$log" | tail -20 >&2; }
    done < <(compgen -G "$pattern")
  done
  exit 1
}

# start_daemon LOG [serve args...]: starts `needlerl serve ARGS` in the background with its output
# in LOG ($pid), then reads from LOG the loopback port it bound ($port; the caller passes
# --listen 127.0.0.1:0). Fails when the daemon exits first or has not said within 30 s.
start_daemon() {
  local log=$1
  shift
  "$bin" serve "$@" >"$log" 2>&1 &
  pid=$!
  for _ in $(seq 1 300); do
    port=$(grep -o 'listening on http://127.0.0.1:[0-9]*' "$log" | grep -o '[0-9]*$' || true)
    [ -n "$port" ] && return 0
    kill -0 "$pid" 2>/dev/null || fail "daemon exited at start"
    sleep 0.1
  done
  fail "daemon did not report its port"
}

# curl_api METHOD PATH [curl args...]: the request to the daemon with the bearer token; prints
# what curl prints.
curl_api() {
  local method=$1 path=$2
  shift 2
  curl -sS -X "$method" -H "Authorization: Bearer $token" "$@" "http://127.0.0.1:$port$path"
}

# wait_for ID JQ_CONDITION SECONDS: polls the job until the condition holds; fails with the job's
# state after SECONDS.
wait_for() {
  local id=$1 cond=$2 limit=$3 start=$SECONDS
  until job "$id" | jq -e "$cond" >/dev/null 2>&1; do
    [ $((SECONDS - start)) -lt "$limit" ] ||
      fail "job $id: '$cond' not reached in ${limit}s: $(job "$id" | jq -c '{state, attempts, error, progress}')"
    sleep 0.2
  done
}
