#!/usr/bin/env bash
# A throwaway single-node Slurm cluster on loopback, for tests: munged with its own key and
# socket, slurmctld and slurmd with a minimal slurm.conf, all under one directory.
#   slurm_cluster.sh start DIR   starts it; prints `export SLURM_CONF=...` lines to source
#   slurm_cluster.sh stop DIR    stops every daemon it started (by pid)
set -euo pipefail
cmd="${1:?start|stop}"
dir="${2:?directory}"

free_port() {
  python3 - <<'PY' 2>/dev/null || shuf -i 20000-60000 -n 1
import socket
s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1]); s.close()
PY
}

stop() {
  for name in slurmd slurmctld munged; do
    if [ -f "$dir/$name.pid" ]; then
      pid=$(cat "$dir/$name.pid")
      kill "$pid" 2>/dev/null || true
      for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
      kill -9 "$pid" 2>/dev/null || true
      rm -f "$dir/$name.pid"
    fi
  done
}

start() {
  for tool in munged slurmctld slurmd sbatch squeue scancel; do
    command -v "$tool" >/dev/null || { echo "slurm_cluster.sh: $tool not found (apt-get install slurm-wlm munge)" >&2; exit 3; }
  done
  mkdir -p "$dir"/{munge,state,spool,log}
  chmod 700 "$dir/munge"
  dd if=/dev/urandom of="$dir/munge/munge.key" bs=1024 count=1 status=none
  chmod 400 "$dir/munge/munge.key"
  munged --force --key-file="$dir/munge/munge.key" --socket="$dir/munge/munge.socket" \
    --pid-file="$dir/munged.pid" --log-file="$dir/log/munged.log" --seed-file="$dir/munge/seed"
  local ctld_port slurmd_port cpus
  ctld_port=$(free_port); slurmd_port=$(free_port)
  cpus=$(nproc)
  cat > "$dir/slurm.conf" <<CONF
ClusterName=needlerltest
SlurmctldHost=localhost(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
AuthType=auth/munge
AuthInfo=socket=$dir/munge/munge.socket
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU_Memory
DefMemPerCPU=1000
ReturnToService=2
JobCompType=jobcomp/filetxt
JobCompLoc=$dir/log/jobcomp.log
# Memory is enforced by polling (cgroups are not usable in every container): a step over its
# --mem is killed within a second and the job ends OUT_OF_MEMORY.
JobAcctGatherType=jobacct_gather/linux
JobAcctGatherFrequency=task=1
JobAcctGatherParams=OverMemoryKill
AccountingStorageType=accounting_storage/none
# Time limits and kills act within seconds; ended jobs stay in scontrol for 10 minutes.
KillWait=5
OverTimeLimit=0
MinJobAge=600
# Preemption as on a shared cluster: a job in 'urgent' cancels jobs in 'debug' after a grace
# time, sending them their --signal first.
PreemptType=preempt/partition_prio
PreemptMode=CANCEL
SlurmctldParameters=preempt_send_user_signal
NodeName=needlerlnode NodeHostname=localhost NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$((cpus * 1000 + 1000)) State=UNKNOWN
PartitionName=debug Nodes=needlerlnode Default=YES MaxTime=INFINITE State=UP PriorityTier=1 PreemptMode=CANCEL GraceTime=30
PartitionName=urgent Nodes=needlerlnode MaxTime=INFINITE State=UP PriorityTier=2 PreemptMode=OFF
CONF
  export SLURM_CONF="$dir/slurm.conf"
  slurmctld -f "$SLURM_CONF"
  slurmd -f "$SLURM_CONF" -N needlerlnode
  for _ in $(seq 100); do
    if grep -qE '^(idle|mixed|allocated)' <<<"$(sinfo -h -o %T 2>/dev/null)"; then
      echo "export SLURM_CONF=$SLURM_CONF"
      return 0
    fi
    sleep 0.2
  done
  echo "slurm_cluster.sh: node did not come up; logs in $dir/log" >&2
  tail -5 "$dir"/log/*.log >&2 || true
  stop
  exit 1
}

case "$cmd" in
  start) start ;;
  stop) stop ;;
  *) echo "usage: slurm_cluster.sh start|stop DIR" >&2; exit 2 ;;
esac
