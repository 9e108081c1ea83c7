#!/bin/sh
# Example batch script template for `needlerl serve --executor slurm --slurm-template FILE`.
# The daemon fills in the {{...}} fields for every submission and pipes the result to sbatch.
# It always passes these on sbatch's command line (they win over #SBATCH lines here):
#   --job-name=needlerl-<daemon id>-j<job>-a<attempt>   (its tag; do not override)
#   --comment="needlerl daemon=<id> job=<job> attempt=<attempt>"
#   --no-requeue (needlerl requeues)  --signal=B:USR1@<--slurm-signal-lead>
#   --cpus-per-task=<--slurm-cpus-per-job>, and --partition, --time, --mem, --account, --qos
#   from --slurm-partition, --slurm-time, --slurm-mem, --slurm-account, --slurm-qos when given
# Fields: {{NEEDLERL}} the daemon's own binary, {{SERVER_URL}} the URL steps report to,
# {{JOB_ID}}, {{ATTEMPT}}, {{TOKEN_ARGS}} (" --token-file PATH" when the daemon has one),
# {{LOG_DIR}} (the daemon's DATA/slurm), {{JOB_NAME}}.
#
# Site settings go here (modules to load, a constraint); the daemon's --slurm-* flags are the
# place for time, memory, account and QOS.
#SBATCH --output={{LOG_DIR}}/%x-%j.out
#SBATCH --open-mode=append

# One job is single-threaded Eigen; keep libraries from spawning more threads than requested.
export OMP_NUM_THREADS=1

# The step pulls its spec and checkpoints from the daemon, streams progress, uploads
# checkpoints and reports its end. SIGUSR1 (the --signal lead before the time limit, a
# preemption) or SIGTERM makes it checkpoint and exit 75; the daemon then resubmits the job
# without using an attempt, and it resumes. `exec` makes the step the batch shell, which is what
# --signal=B: signals.
exec {{NEEDLERL}} work --server {{SERVER_URL}} --job {{JOB_ID}} --attempt {{ATTEMPT}}{{TOKEN_ARGS}}
