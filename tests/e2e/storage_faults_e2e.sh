#!/usr/bin/env bash
# A full disk, a read-only data directory and a corrupt checkpoint under a real `needlerl serve`
# (issue 32). The data directory is a small tmpfs the test mounts:
#   1. disk full: a job that has checkpointed waits (waiting_for_storage, storage_full), /healthz
#      says 503 store degraded, /metrics needlerl_store_degraded 1, a submission is 507; once the
#      filler is removed it goes on by itself and succeeds on its one attempt (max_attempts 1:
#      a burnt attempt would fail it), with the same curve and result as the same spec run
#      without a fault, nothing lost;
#   2. read-only: the data directory bound read-only over itself under the running daemon: the
#      job waits at its next checkpoint (storage_unwritable) and goes on once it is writable;
#   3. corrupt checkpoint: a byte of a finished job's checkpoint changed; its download is 500
#      checkpoint_corrupt and an evaluation of it fails with that reason, never using it.
# Needs root and mount(2) (CI runs as root); exits 77 (skip) only where a tmpfs cannot be
# mounted. Usage: storage_faults_e2e.sh PATH/TO/needlerl
set -euo pipefail

# shellcheck source=tests/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/../lib.sh"
bin=$(realpath "$1")
new_workspace storage
data="$work/data"
mkdir -p "$data"
fail_logs=("$work/daemon.log")

cleanup() {
  if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then kill -KILL "$pid" 2>/dev/null || true; fi
  if [ -n "$pid" ]; then wait "$pid" 2>/dev/null || true; fi
  while mountpoint -q "$data" 2>/dev/null; do umount "$data" 2>/dev/null || umount -l "$data"; done
  rm -rf "$work"
}
trap cleanup EXIT

if ! mount -t tmpfs -o size=24m,mode=0755 needlerl-storage-test "$data" 2>"$work/mount.err"; then
  echo "SKIP: cannot mount a tmpfs here (needs root and CAP_SYS_ADMIN): $(cat "$work/mount.err")"
  exit 77
fi

step() { echo "== [${SECONDS} s] $*"; }
job() { curl_api GET "/api/v1/jobs/$1"; }
# code METHOD PATH [curl args...]: the status of the request; the body in $work/answer.
code() {
  local method=$1 path=$2
  shift 2
  curl -s -o "$work/answer" -w '%{http_code}' -X "$method" -H "Authorization: Bearer $token" \
    "$@" "http://127.0.0.1:$port$path"
}
submit() {
  curl_api POST /api/v1/jobs -H 'Content-Type: application/json' -d "$1" | jq -r .id
}
# wait_health STATUS: until /healthz answers STATUS.
wait_health() {
  local start=$SECONDS
  until [ "$(code GET /healthz)" = "$1" ]; do
    [ $((SECONDS - start)) -lt 60 ] || fail "/healthz never answered $1: $(cat "$work/answer")"
    sleep 0.2
  done
}
# The checks while the store is degraded with CODE, for job ID.
check_degraded() {
  local id=$1 want=$2
  jq -e --arg c "$want" '.error.code == $c and (.error.message | test("store degraded"))' \
    "$work/answer" >/dev/null ||
    fail "/healthz while degraded: $(cat "$work/answer")"
  wait_for "$id" ".waiting_for_storage.code == \"$want\"" 30
  job "$id" | jq -e '.state == "running" and .attempts == 1 and .error == null' >/dev/null ||
    fail "the waiting job: $(job "$id" | jq -c '{state, attempts, error, waiting_for_storage}')"
  [ "$(code POST /api/v1/jobs -H 'Content-Type: application/json' -d "$spec")" = 507 ] ||
    fail "a submission while degraded: $(cat "$work/answer")"
  jq -e --arg c "$want" '.error.code == $c and (.error.message | test("cannot take writes"))' \
    "$work/answer" >/dev/null || fail "the 507's body: $(cat "$work/answer")"
  curl_api GET /metrics >"$work/metrics"
  grep -qx 'needlerl_store_degraded 1' "$work/metrics" || fail "/metrics not degraded"
}
# series ID: the job's eval/success_rate points, as [[step, value], ...].
series() {
  curl_api GET "/api/v1/jobs/$1/metrics?names=eval/success_rate" | jq -c '.series["eval/success_rate"]'
}

start_daemon "$work/daemon.log" --listen 127.0.0.1:0 --data "$data" --web "$work/web" \
  --token-file "$work/token" --workers 1 --header-timeout 5 --max-streams 64 \
  --max-streams-per-client 8
spec='{"kind": "prior", "preset": "smoke", "task": "PointReach2D", "seed": 3, "max_attempts": 1,
       "config": {"total_steps": 12000, "checkpoint_every": 2000, "eval_every": 2000,
                  "eval_episodes": 5, "val_episodes": 5}}'

step "reference: the spec without a fault"
reference=$(submit "$spec")
wait_for "$reference" '.state == "succeeded"' 240

step "disk full: the job waits and says why"
full=$(submit "$spec")
wait_for "$full" '.state == "running" and .progress.steps_done >= 2000' 120
# Everything the tmpfs has left (dd stops at ENOSPC), to the last page.
dd if=/dev/zero of="$data/filler" bs=64k 2>/dev/null || true
dd if=/dev/zero of="$data/filler.tail" bs=4k 2>/dev/null || true
wait_health 503
check_degraded "$full" storage_full
sleep 2 # the job stays put while the disk is full (a wait, not synchronisation)
job "$full" | jq -e '.state == "running" and .attempts == 1' >/dev/null ||
  fail "while full: $(job "$full" | jq -c '{state, attempts, error}')"

step "space is back: the job goes on by itself on its one attempt"
rm -f "$data/filler" "$data/filler.tail"
wait_health 200
wait_for "$full" '.state == "succeeded"' 240
job "$full" | jq -e '.attempts == 1 and .waiting_for_storage == null' >/dev/null ||
  fail "after the disk was full: $(job "$full" | jq -c '{attempts, waiting_for_storage}')"
[ "$(series "$full")" = "$(series "$reference")" ] ||
  fail "the curve differs from the reference's: $(series "$full") vs $(series "$reference")"
[ "$(job "$full" | jq -c '.result | {peak_success, final_success, steps}')" = \
  "$(job "$reference" | jq -c '.result | {peak_success, final_success, steps}')" ] ||
  fail "the result differs from the reference's"
grep -q "store degraded" "$work/daemon.log" || fail "the log does not say the store degraded"
grep -q "store recovered" "$work/daemon.log" || fail "the log does not say the store recovered"

step "read-only: the job waits at its next checkpoint"
ro=$(submit "$spec")
wait_for "$ro" '.state == "running" and .progress.steps_done >= 2000' 120
mount --bind "$data" "$data"
mount -o remount,bind,ro "$data"
wait_health 503
check_degraded "$ro" storage_unwritable
# Lazily if a file is open through the read-only mount: new opens then reach the tmpfs again.
umount "$data" 2>/dev/null || umount -l "$data"
wait_health 200
wait_for "$ro" '.state == "succeeded"' 240
job "$ro" | jq -e '.attempts == 1' >/dev/null || fail "read-only: $(job "$ro" | jq -c .attempts)"
[ "$(series "$ro")" = "$(series "$reference")" ] || fail "the read-only run's curve differs"

step "corrupt checkpoint: refused at load with a named error"
curl_api GET "/api/v1/jobs/$reference/checkpoints" | jq -c '.checkpoints[-1]' >"$work/ckpt"
ckpt=$(jq -r .id "$work/ckpt")
# Where server/common/data_paths.h keeps it: checkpoints/JOB/aATTEMPT-STEP-KIND.ckpt.
path="$data/checkpoints/$reference/a1-$(jq -r .step "$work/ckpt")-$(jq -r .kind "$work/ckpt").ckpt"
[ -f "$path" ] || fail "no file for checkpoint $ckpt at $path"
size=$(stat -c %s "$path")
printf '\xff' | dd of="$path" bs=1 seek=$((size / 2)) conv=notrunc 2>/dev/null
[ "$(code GET "/api/v1/checkpoints/$ckpt")" = 500 ] || fail "download of a corrupt checkpoint"
jq -e '.error.code == "checkpoint_corrupt"' "$work/answer" >/dev/null ||
  fail "the download's error: $(cat "$work/answer")"
eval_job=$(submit "{\"kind\": \"eval\", \"checkpoint\": $ckpt, \"episodes\": 2, \"record_episodes\": 0}")
wait_for "$eval_job" '.state == "failed"' 60
job "$eval_job" | jq -e --arg c "$ckpt" '.error.reason == "checkpoint_corrupt" and
    (.error.message | test("checkpoint " + $c) and test("sha256"))' >/dev/null ||
  fail "the evaluation's error: $(job "$eval_job" | jq -c .error)"

kill -TERM "$pid"
wait "$pid" || fail "daemon exited with an error after SIGTERM"
pid=""
echo "storage faults e2e: all checks passed"
