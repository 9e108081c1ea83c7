#!/bin/sh
# Example batch script template for `needlerl serve --executor slurm --slurm-template FILE`.
# The daemon fills in the {{...}} fields for every submission and pipes the result to sbatch.
# It always passes these on sbatch's command line (they win over #SBATCH lines here):
#   --job-name=needlerl-<daemon id>-j<job>-a<attempt>   (its tag; do not override)
#   --comment="needlerl daemon=<id> job=<job> attempt=<attempt>"
#   --cpus-per-task=<--slurm-cpus-per-job>  and  --partition=<--slurm-partition> when given
# Fields: {{NEEDLERL}} the daemon's own binary, {{SERVER_URL}} the URL steps report to,
# {{JOB_ID}}, {{ATTEMPT}}, {{TOKEN_ARGS}} (" --token-file PATH" when the daemon has one),
# {{LOG_DIR}} (the daemon's DATA/slurm), {{JOB_NAME}}.
#
# Site settings go here: a time limit, memory, an account, a QOS, modules to load.
#SBATCH --output={{LOG_DIR}}/%x-%j.out
#SBATCH --open-mode=append
#SBATCH --time=24:00:00
##SBATCH --mem=4G
##SBATCH --account=myproject
##SBATCH --qos=normal

# One job is single-threaded Eigen; keep libraries from spawning more threads than requested.
export OMP_NUM_THREADS=1

# The step pulls its spec and checkpoints from the daemon, streams progress, uploads
# checkpoints and reports its end. SIGTERM (scancel, the time limit) makes it checkpoint first;
# the daemon then resubmits the job, which resumes. `exec` lets the signal reach it.
exec {{NEEDLERL}} work --server {{SERVER_URL}} --job {{JOB_ID}} --attempt {{ATTEMPT}}{{TOKEN_ARGS}}
