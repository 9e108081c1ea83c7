#!/usr/bin/env bash
# The Slurm executor against a real single-node Slurm on loopback (label slurm). Installs Slurm
# through the set-up script when it is missing, starts the cluster (slurm_cluster.sh) and the
# daemon with --executor slurm on a free port with a fresh data directory, then checks:
#   1. a 2-variant x 2-seed smoke ablation (targets) with its own prior runs as Slurm jobs
#      (jobcomp log, result.slurm), the four runs as one job array once the prior succeeded,
#      their metrics and checkpoints reach the daemon, and its report is complete;
#   2. cancelling a running job scancels its Slurm job;
#   3. a batch step killed with SIGKILL has its job requeued, resumed and completed.
# Every daemon and Slurm process it starts, it stops by pid. Exits 77 (skip) only when Slurm
# cannot be installed or started. Usage: slurm_e2e.sh PATH/TO/needlerl
set -euo pipefail

# shellcheck source=tests/slurm/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
bin=$(realpath "$1")
new_workspace slurm
fail_logs=("$work/daemon.log" "$work/slurm/log/slurmctld.log" "$work/data/slurm/*.out")

trap cleanup EXIT

start_slurm sbatch squeue scancel slurmctld slurmd munged
jobcomp="$work/slurm/log/jobcomp.log"

step "daemon with the slurm executor"
start_daemon "$work/daemon.log" --executor slurm --slurm-cpus-per-job 1 --slurm-poll-ms 300 \
  --slurm-template "$repo/deploy/slurm/needlerl.sbatch" \
  --listen 127.0.0.1:0 --data "$work/data" --web "$work/web" --token-file "$work/token"
daemon_id=$(cat "$work/data/daemon_id")
grep -q "slurm executor (daemon id $daemon_id" "$work/daemon.log" || fail "daemon is not on the slurm executor"

# The Slurm job id squeue lists for a needlerl job and attempt, or nothing.
slurm_id() { squeue -h --states=all -o '%i %j' | awk -v n="needlerl-$daemon_id-j$1-a$2" '$2 == n {print $1}' | tail -1; }
# A job ran in Slurm: its result lists a Slurm job that completed (recorded by the daemon's next
# pass after the step exits), and Slurm's job completion log has a job of its name (alone, or
# the job array it was a task of).
ran_in_slurm() {
  wait_for "$1" '.result.slurm | length >= 1 and .[-1].state == "COMPLETED"' 30
  grep -q "Name=needlerl-$daemon_id-\(j$1-a\|array-j\)" "$jobcomp" 2>/dev/null
}

step "2-variant x 2-seed smoke ablation with its own prior"
small='"config": {"total_steps": 3000, "preload_steps": 500, "eval_every": 1000, "checkpoint_every": 1000, "eval_episodes": 5}'
study=$(submit '{"kind": "ablation", "name": "slurm study", "variants": ["ours", "her"], "seeds": 2,
  "preset": "smoke", '"$small"', "prior": {"train": {"preset": "smoke", '"$small"'}}}')
[ "$study" -ge 1 ] 2>/dev/null || fail "study was not accepted: $study"
job "$study" | jq -e '.children | length == 5' >/dev/null || fail "study did not expand to a prior and 4 runs"
prior=$(job "$study" | jq '.children[0]')
wait_for "$study" '.state == "succeeded"' 600
for child in $(job "$study" | jq '.children[]'); do
  ran_in_slurm "$child" || fail "job $child did not run as a Slurm job (jobcomp log)"
  job "$child" | jq -e '.state == "succeeded" and .progress.fraction == 1 and .result.peak_success >= 0' >/dev/null ||
    fail "job $child did not succeed: $(job "$child" | jq -c '{kind, state, error}')"
  # Its metrics and checkpoints came over HTTP from its batch step.
  api GET "/api/v1/jobs/$child/metrics?names=eval/success_rate" |
    jq -e '.series["eval/success_rate"] | length >= 1' >/dev/null || fail "job $child's metrics did not reach the daemon"
  api GET "/api/v1/jobs/$child/checkpoints" >"$work/ckpts.json"
  jq -e '[.checkpoints[] | select(.kind == "final")] | length == 1' "$work/ckpts.json" >/dev/null ||
    fail "job $child's final checkpoint did not reach the daemon: $(cat "$work/ckpts.json")"
done
# The four runs became ready together when the prior succeeded: one job array of four tasks.
job "$study" | jq -r '.children[1:][]' >"$work/runs.txt"
arrays=$(for child in $(cat "$work/runs.txt"); do job "$child" | jq -r '.result.slurm[0].job_id'; done |
  sed 's/_[0-9]*$//' | sort -u | wc -l)
tasks=$(for child in $(cat "$work/runs.txt"); do job "$child" | jq -r '.result.slurm[0].job_id'; done | grep -c '_')
[ "$arrays" = 1 ] && [ "$tasks" = 4 ] || fail "the study's runs were not one job array: $arrays array(s), $tasks task(s)"
api GET "/api/v1/jobs/$prior/metrics?names=eval/success_rate" |
  jq -e '.series["eval/success_rate"] | length >= 3' >/dev/null || fail "prior's metrics did not reach the daemon"
api GET "/api/v1/jobs/$prior/checkpoints" >"$work/ckpts.json"
ckpt=$(jq -r '[.checkpoints[] | select(.kind == "final")][0].id' "$work/ckpts.json")
want=$(jq -r '[.checkpoints[] | select(.kind == "final")][0].sha256' "$work/ckpts.json")
api GET "/api/v1/checkpoints/$ckpt" -o "$work/final.ckpt"
[ "$(sha256sum "$work/final.ckpt" | cut -d' ' -f1)" = "$want" ] || fail "final checkpoint does not match its sha256"
api GET "/api/v1/jobs/$study/report" >"$work/report.json"
jq -e '.total == 4 and .complete and ([.variants.ours, .variants.her] |
    all(.runs == 2 and .succeeded == 2 and .peak_of_mean_success.n == 2 and .final_success.n == 2 and
        (.peak_of_mean_success.mean | type == "number")))' "$work/report.json" >/dev/null ||
  fail "report incomplete: $(cat "$work/report.json")"
api GET "/api/v1/jobs/$prior/events" -m 3 -H 'Last-Event-ID: 0-0' >"$work/events.txt" || true
grep -q "submitted to Slurm as job" "$work/events.txt" || fail "prior's events lack the Slurm submission"

step "cancel a running job: its Slurm job goes away"
long=$(submit '{"kind": "prior", "preset": "smoke", "config": {"total_steps": 400000, "checkpoint_every": 2000}}')
wait_for "$long" '.state == "running" and .progress.steps_done > 0' 180
sid=$(slurm_id "$long" 1)
[ -n "$sid" ] || fail "no Slurm job for job $long"
code=$(api POST "/api/v1/jobs/$long/cancel" -d '' -o /dev/null -w '%{http_code}')
[ "$code" = 200 ] || fail "cancel answered $code"
wait_for "$long" '.state == "cancelled"' 60
start=$SECONDS
while grep -qE 'PENDING|RUNNING|CONFIGURING|COMPLETING|SUSPENDED' <<<"$(squeue -h -j "$sid" -o %T 2>/dev/null)"; do
  [ $((SECONDS - start)) -lt 90 ] || fail "Slurm job $sid still listed after the cancel: $(squeue -h -j "$sid" -o %T)"
  sleep 0.2
done

step "SIGKILL a batch step: its job is requeued and completes"
crash=$(submit '{"kind": "prior", "preset": "smoke", "config": {"total_steps": 20000, "preload_steps": 500, "checkpoint_every": 2000, "eval_every": 5000, "eval_episodes": 5}}')
wait_for "$crash" '.state == "running"' 180
start=$SECONDS
until [ "$(api GET "/api/v1/jobs/$crash/checkpoints" | jq '.checkpoints | length')" -ge 1 ]; do
  [ $((SECONDS - start)) -lt 240 ] || fail "no checkpoint before the kill"
  sleep 0.2
done
victim=$(step_pids "$crash" | tail -1)
[ -n "$victim" ] || fail "no batch step process for job $crash"
first_sid=$(slurm_id "$crash" 1)
kill -KILL "$victim"
wait_for "$crash" '.state == "succeeded"' 300
job "$crash" | jq -e '.attempts == 2' >/dev/null || fail "expected a second attempt: $(job "$crash" | jq -c '{attempts, state}')"
api GET "/api/v1/jobs/$crash/events" -m 3 -H 'Last-Event-ID: 0-0' >"$work/events.txt" || true
grep -q "ended .* without reporting\|vanished from squeue" "$work/events.txt" || fail "events lack the lost batch step"
grep -q "resuming" "$work/data/slurm/needlerl-$daemon_id-j$crash-a2-"*.out || fail "attempt 2 did not resume from the checkpoint"
grep -q "JobId=$first_sid .*JobState=FAILED" "$jobcomp" || fail "Slurm did not record job $first_sid as failed"

echo "slurm: all checks passed ($SECONDS s)"
