#!/usr/bin/env bash
# Slurm's faults against a real single-node Slurm on loopback (label slurm; slurm_cluster.sh
# starts it with preemption, memory enforcement and short kill waits), each with the daemon on
# --executor slurm:
#   1. preemption: a job in the partition 'urgent' that needs every CPU preempts a running step
#      (PreemptMode=CANCEL with a grace time; Slurm sends the step its --signal, USR1). The step
#      checkpoints and exits 75; the daemon resubmits it without using an attempt, and it resumes
#      to a curve identical to an uninterrupted run of the same spec and seed.
#   2. time limit: a step of a daemon with --slurm-time 1 and --slurm-signal-lead 20 outlives
#      its limit (it is held with SIGSTOP, which costs no CPU, until Slurm has sent the lead's
#      USR1); requeued the same way, with the same curve.
#   3. memory: a daemon with --slurm-mem 8M; the step is killed by Slurm's OverMemoryKill and
#      the job fails as out_of_memory with its peak RSS.
# Slurm's accounting is disabled on this cluster (no slurmdbd): the daemon finds sacct says so
# and reads ended jobs from `scontrol show job` and the steps' output; the test checks it did.
# Every process it starts, it stops by pid. Exits 77 (skip) only when Slurm cannot be installed
# or started. Usage: slurm_faults.sh PATH/TO/needlerl
set -euo pipefail

# shellcheck source=tests/slurm/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
bin=$(realpath "$1")
new_workspace slurm-faults
fail_logs=("$work/daemon*.log" "$work/slurm/log/slurmctld.log" "$work/slurm/log/slurmd.log" "$work/data/slurm/*.out")

trap cleanup EXIT

start_slurm sbatch squeue scancel scontrol slurmctld slurmd munged

# daemon N [serve args...]: (re)starts the daemon on the same data directory.
daemon() {
  local n=$1
  shift
  stop_daemon
  start_daemon "$work/daemon$n.log" --executor slurm --slurm-cpus-per-job 1 --slurm-poll 1 \
    --slurm-template "$repo/deploy/slurm/needlerl.sbatch" \
    --listen 127.0.0.1:0 --data "$work/data" --web "$work/web" --token-file "$work/token" "$@"
}
# Every metric series of a job, in full, but its wall-clock timings (perf/*).
curve() {
  api GET "/api/v1/jobs/$1/metrics?max_points=100000" |
    jq -S '.series | with_entries(select(.key | startswith("perf/") | not))'
}
# catches PID SIGNAL_NUMBER: whether the process has a handler for the signal (/proc's SigCgt).
catches() {
  local mask
  mask=$(awk '/^SigCgt:/ {print $2}' "/proc/$1/status" 2>/dev/null) || return 1
  [ -n "$mask" ] && (( 16#$mask & (1 << ($2 - 1)) ))
}
# stopped_step ID: the pid of job ID's batch step, stopped (SIGSTOP: no CPU, no heartbeats) the
# moment it is found (looked for every 0.02 s), seconds of work before it could finish its run.
# Until it catches SIGUSR1 a signal that came while it is stopped would kill it, so until its
# handler is set it runs in slices of 0.01 s.
stopped_step() {
  local id=$1 start=$SECONDS p=""
  until [ -n "$p" ]; do
    [ $((SECONDS - start)) -lt 120 ] || fail "no batch step process for job $id"
    p=$(step_pids "$id" | head -1)
    [ -n "$p" ] || sleep 0.02
  done
  kill -STOP "$p" 2>/dev/null || fail "the batch step of job $id ended before it could be held"
  until catches "$p" 10; do
    [ -d "/proc/$p" ] && [ $((SECONDS - start)) -lt 120 ] ||
      fail "the batch step of job $id never set its SIGUSR1 handler"
    kill -CONT "$p"
    sleep 0.01
    kill -STOP "$p"
  done
  echo "$p"
}
# run_to_checkpoint ID PID: lets the stopped step PID of job ID run in slices of 0.1 s (continued,
# then stopped again) until the job has a checkpoint, and returns with the step stopped. The test
# looks at the job only while the step cannot move, so however slow the machine (or the test's
# own requests), the step is held a slice past its first checkpoint (step 1000 of 4000), never
# at the end of its run.
run_to_checkpoint() {
  local id=$1 p=$2 start=$SECONDS
  until [ "$(api GET "/api/v1/jobs/$id/checkpoints" | jq '.checkpoints | length')" -ge 1 ]; do
    [ $((SECONDS - start)) -lt 120 ] || fail "job $id made no checkpoint"
    kill -CONT "$p"
    sleep 0.1
    kill -STOP "$p"
  done
}
# hold_until_signalled PID SIGNAL_NUMBER SECONDS: keeps the stopped process stopped until SIGNAL
# is pending for it, then continues it; returns early when Slurm continued it itself (a
# preemption sends SIGCONT with its signal) or it ended. After SECONDS (under the 60 s lease) it
# continues it anyway: the signal may have come just before the stop, and what the step did is
# checked afterwards, not here.
hold_until_signalled() {
  local p=$1 bit=$(( 1 << ($2 - 1) )) limit=$3 start=$SECONDS status mask
  while true; do
    status=$(cat "/proc/$p/status" 2>/dev/null) || return 0
    grep -q '^State:.*stopped' <<<"$status" || return 0
    for mask in $(awk '/^(ShdPnd|SigPnd):/ {print $2}' <<<"$status"); do
      if (( 16#$mask & bit )); then kill -CONT "$p"; return 0; fi
    done
    if [ $((SECONDS - start)) -ge "$limit" ]; then
      echo "   signal $2 not pending for $p after ${limit}s; continuing it"
      kill -CONT "$p"
      return 0
    fi
    sleep 0.2
  done
}
# check_requeued ID REFERENCE: succeeded after one interruption, no attempt used, resumed from a
# checkpoint, its first Slurm job ended with exit 75, and the same curve as REFERENCE.
check_requeued() {
  local id=$1 ref=$2
  wait_for "$id" '.state == "succeeded"' 240
  # The last Slurm job's end is recorded by the daemon's next pass after the step exits.
  wait_for "$id" '.result.slurm[-1].state == "COMPLETED"' 60
  job "$id" >"$work/job.json"
  jq -e '.interrupted == 1 and .attempts - .interrupted == 1' "$work/job.json" >/dev/null ||
    fail "job $id: expected one interruption and no attempt used: $(jq -c '{attempts, interrupted}' "$work/job.json")"
  jq -e '(.result.slurm | length) == 2 and .result.slurm[0].exit_code == 75 and
         .result.slurm[0].state == "FAILED" and .result.slurm[1].exit_code == 0 and
         .result.slurm[1].state == "COMPLETED" and .result.slurm[1].attempt == 2 and
         (.result.slurm | all(.node == "needlerlnode" and (.elapsed_s | type == "number")))' \
    "$work/job.json" >/dev/null || fail "job $id: result.slurm is wrong: $(jq -c .result.slurm "$work/job.json")"
  grep -q "resuming" "$work/data/slurm/needlerl-$daemon_id-j$id-a2-"*.out ||
    fail "job $id: attempt 2 did not resume from a checkpoint"
  echo "   job $id: $(jq -c '[.result.slurm[] | {job_id, state, exit_code, elapsed_s}]' "$work/job.json")"
  [ "$(curve "$id")" = "$(curve "$ref")" ] || {
    diff <(curve "$ref") <(curve "$id") | head -20 >&2 || true
    fail "job $id: its curve differs from the uninterrupted run's"
  }
  curve "$id" | jq -e '(.["eval/success_rate"] | length) >= 3 and ([.[] | length] | add) >= 20' >/dev/null ||
    fail "job $id has almost no metrics: $(curve "$id" | jq -c 'map_values(length)')"
}

spec='{"kind": "prior", "preset": "smoke", "seed": 3, "config": {"total_steps": 4000, "preload_steps": 500,
  "eval_every": 1000, "checkpoint_every": 1000, "eval_episodes": 5}}'

step "daemon 1; an uninterrupted reference run"
daemon 1 --slurm-signal-lead 20
daemon_id=$(cat "$work/data/daemon_id")
ref=$(submit "$spec")
wait_for "$ref" '.state == "succeeded"' 240
job "$ref" | jq -e '.interrupted == 0 and .attempts == 1 and (.result.slurm | length) == 1' >/dev/null ||
  fail "reference run: $(job "$ref" | jq -c '{attempts, interrupted, slurm: .result.slurm}')"

step "1. preemption by a job in a higher-priority partition"
pre=$(submit "$spec")
victim=$(stopped_step "$pre")
run_to_checkpoint "$pre" "$victim"
urgent=$(sbatch --parsable -p urgent -n "$(nproc)" -o /dev/null --wrap "sleep 2")
hold_until_signalled "$victim" 10 60
check_requeued "$pre" "$ref"
scontrol show job -o "$urgent" | grep -q "JobState=COMPLETED" || fail "the preempting job did not complete"

step "2. a time limit: --slurm-time 1 with a 20 s signal lead"
daemon 2 --slurm-signal-lead 20 --slurm-time 1
timed=$(submit "$spec")
# Held from its start: Slurm checks limits every 30 s or so and may signal up to a minute early,
# so with a 1 minute limit the signal comes at its first check.
victim=$(stopped_step "$timed")
hold_until_signalled "$victim" 10 50
check_requeued "$timed" "$ref"
scontrol show job -o "$(job "$timed" | jq -r '.result.slurm[0].job_id')" | grep -q "TimeLimit=00:01:00" ||
  fail "the first Slurm job of job $timed did not have the 1 minute limit"

step "3. over --slurm-mem: out_of_memory"
daemon 3 --slurm-mem 8M
big=$(submit "$spec")
wait_for "$big" '.state == "failed"' 120
job "$big" >"$work/job.json"
jq -e '.error.reason == "out_of_memory" and .attempts == 1 and
       (.result.slurm | length) == 1 and .result.slurm[0].state == "OUT_OF_MEMORY" and
       .result.slurm[0].max_rss_bytes > 8 * 1048576 and .result.max_rss_bytes > 8 * 1048576' \
  "$work/job.json" >/dev/null || fail "job $big: $(jq -c '{state, error, result}' "$work/job.json")"
jq -r .error.message "$work/job.json" | grep -q "exceeded its memory limit (--mem 8M); peak RSS" ||
  fail "job $big: the message lacks the limit and peak: $(jq -r .error.message "$work/job.json")"

echo "   job $big: $(jq -r .error.message "$work/job.json")"

step "which look-up the daemon used"
grep -q "Slurm accounting is disabled; ended jobs are looked up with scontrol" "$work/daemon1.log" ||
  fail "the daemon did not fall back to scontrol"
echo "slurm faults: all checks passed, ended jobs read through scontrol (no slurmdbd) ($SECONDS s)"
