# server/exec: where a claimed job runs: one attempt over its channel, the local worker pool, the Slurm
# executor (sbatch, squeue, sacct).

add_library(needlerl_server_exec STATIC
  attempt.cc
  attempt_run.cc
  execute.cc
  run_command.cc
  slurm_accounting.cc
  slurm_executor.cc
  slurm_lookup.cc
  slurm_submit.cc
  workers.cc
)
target_link_libraries(needlerl_server_exec
  PUBLIC needlerl_learner)
