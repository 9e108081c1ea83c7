# The Slurm executor against a real single-node Slurm started by the test (label slurm). It
# skips (exit 77) only where Slurm cannot be installed or started.
add_test(NAME slurm.executor COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/slurm_e2e.sh $<TARGET_FILE:needlerl>)
set_tests_properties(slurm.executor PROPERTIES LABELS slurm TIMEOUT 300 SKIP_RETURN_CODE 77
  RESOURCE_LOCK slurm)
# Preemption, a time limit and out of memory on the same kind of cluster (slurm_faults.sh).
add_test(NAME slurm.faults COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/slurm_faults.sh $<TARGET_FILE:needlerl>)
set_tests_properties(slurm.faults PROPERTIES LABELS slurm TIMEOUT 300 SKIP_RETURN_CODE 77
  RESOURCE_LOCK slurm)
# Both mostly wait on Slurm (about 80 s together, on one core at most): a high COST starts them
# first, beside the CPU-bound tests, instead of alone at the end of the run (ctest orders a run
# without cost data by COST, then by declaration).
set_tests_properties(slurm.executor slurm.faults PROPERTIES COST 10000)
