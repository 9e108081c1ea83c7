# shellcheck shell=bash
# Helpers shared by the Slurm tests (slurm_e2e.sh, slurm_faults.sh), on top of those of
# tests/lib.sh, which this sources. Sourced, not run:
#   source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
#
# Sets `here` (this directory), `repo` (the source tree) and, in start_slurm, `cluster_up`; the
# caller sets what tests/lib.sh asks for, and new_workspace sets `work`, `token`, `pid`, `port`.

# shellcheck source=tests/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/../lib.sh"
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(cd "$here/../.." && pwd)
cluster_up=""

# skip MESSAGE: the test cannot run here (exit 77, ctest's SKIP_RETURN_CODE).
skip() {
  echo "SKIP: $*"
  exit 77
}

# step TITLE: announces a part of the test, with the seconds it has taken so far.
step() { echo "== $* ($SECONDS s)"; }

# step_pids [JOB]: the pids of the `needlerl work` steps that report to this test's daemon (of
# needlerl job JOB only, when given). Reads /proc with builtins only (no process per entry), so
# it takes milliseconds however loaded the machine.
step_pids() {
  local p args pattern="work --server http://127.0.0.1:$port "
  [ -n "${1:-}" ] && pattern+="--job $1 "
  for p in /proc/[0-9]*; do
    mapfile -d '' -t args 2>/dev/null <"$p/cmdline" || continue
    [[ "${args[*]} " == *"$pattern"* ]] && echo "${p#/proc/}"
  done
  return 0
}

# api METHOD PATH [curl args...]: a JSON request to the daemon; job ID: the job's JSON;
# submit SPEC: submits a job and prints its id.
api() { curl_api "$1" "$2" -H 'Content-Type: application/json' "${@:3}"; }
job() { api GET "/api/v1/jobs/$1"; }
submit() { api POST /api/v1/jobs -d "$1" | jq -r .id; }

# stop_daemon: stops the daemon started last ($pid), with SIGTERM, then SIGKILL after 10 s.
stop_daemon() {
  if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then
    kill -TERM "$pid" 2>/dev/null
    for _ in $(seq 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$pid" 2>/dev/null || true
  fi
  pid=""
}

# start_slurm TOOL...: installs Slurm through the set-up script when it is missing (as CI does),
# checks that every TOOL is there, then starts a single-node cluster in $work/slurm
# (slurm_cluster.sh) and exports its environment. Skips the test when Slurm cannot be installed
# or started.
start_slurm() {
  local tool exports
  if ! command -v sbatch >/dev/null || ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    "$repo/deploy/setup.sh" --slurm >/dev/null 2>&1 || true
  fi
  for tool in "$@"; do
    command -v "$tool" >/dev/null || skip "Slurm cannot be installed here ($tool missing after deploy/setup.sh --slurm)"
  done
  cluster_up=1
  exports=$("$here/slurm_cluster.sh" start "$work/slurm" 2>"$work/cluster.err") ||
    skip "a single-node Slurm cannot be started here: $(tail -3 "$work/cluster.err" | tr '\n' ' ')"
  eval "$exports"
}

# stop_slurm_jobs: cancels every job of the cluster (Slurm's steps outlive slurmd) and waits up to
# 10 s for them to go; stop_slurm: stops the cluster. Neither does anything when start_slurm did
# not get to start it.
stop_slurm_jobs() {
  [ -n "$cluster_up" ] || return 0
  local id
  for id in $(squeue -h -o %i 2>/dev/null); do scancel "$id" 2>/dev/null; done
  for _ in $(seq 100); do [ -z "$(squeue -h -o %i 2>/dev/null)" ] && break; sleep 0.1; done
  return 0
}
stop_slurm() {
  [ -n "$cluster_up" ] || return 0
  "$here/slurm_cluster.sh" stop "$work/slurm" >/dev/null 2>&1
}

# cleanup: the EXIT trap of a Slurm test. Cancels the cluster's jobs, stops the daemon, kills any
# batch step of it still there (continued first: a test may have stopped it), stops the cluster
# and removes the workspace.
cleanup() {
  set +e
  stop_slurm_jobs
  stop_daemon
  if [ -n "$port" ]; then
    for p in $(step_pids ""); do kill -CONT "$p" 2>/dev/null; kill -KILL "$p" 2>/dev/null; done
  fi
  stop_slurm
  rm -rf "$work"
}
