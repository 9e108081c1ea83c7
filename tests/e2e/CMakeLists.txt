# End-to-end checks with curl and jq against a real `needlerl serve` (label e2e).
add_test(NAME e2e.server COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/server_e2e.sh $<TARGET_FILE:needlerl>)
# The daemon runs two workers: the two cores of the machine.
set_tests_properties(e2e.server PROPERTIES LABELS e2e TIMEOUT 240 PROCESSORS 2)
# `needlerl job ...`, every subcommand against a real daemon with one worker (issue 28).
add_test(NAME e2e.client COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/client_e2e.sh $<TARGET_FILE:needlerl>)
set_tests_properties(e2e.client PROPERTIES LABELS e2e TIMEOUT 240)
add_test(NAME e2e.run COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_e2e.sh $<TARGET_FILE:needlerl>)
set_tests_properties(e2e.run PROPERTIES LABELS e2e TIMEOUT 60)
add_test(NAME e2e.hardening
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/hardening_e2e.sh $<TARGET_FILE:needlerl>)
set_tests_properties(e2e.hardening PROPERTIES LABELS e2e TIMEOUT 60)
# 100 clients x 20 s, 20 event streams and a /healthz monitor while a smoke prior trains (Node).
find_program(NODE_EXECUTABLE node REQUIRED)
add_test(NAME e2e.load
  COMMAND ${NODE_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/load_test.mjs $<TARGET_FILE:needlerl>)
set_tests_properties(e2e.load PROPERTIES LABELS e2e TIMEOUT 90 PROCESSORS 2)
# The two that take two slots start early (a high COST, as slurm's: tests/slurm/CMakeLists.txt):
# left to their turn, ctest held them until two slots were free, and a run ended with e2e.server
# and then e2e.load alone (60 s with a core left to the sanitizer build at most).
set_tests_properties(e2e.server e2e.load PROPERTIES COST 5000)
# The daemon under systemd's protocols without systemd: READY=1/STOPPING=1 on $NOTIFY_SOCKET, the
# token as a credential, exit 78 on configuration errors, a database backup (issue 17).
add_test(NAME e2e.systemd
  COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/systemd_e2e.py $<TARGET_FILE:needlerl>
          ${PROJECT_SOURCE_DIR})
set_tests_properties(e2e.systemd PROPERTIES LABELS e2e TIMEOUT 120)
# A full disk, a read-only data directory and a corrupt checkpoint on a tmpfs the test mounts
# (issue 32); skipped (77) only where a tmpfs cannot be mounted.
add_test(NAME e2e.storage_faults
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/storage_faults_e2e.sh $<TARGET_FILE:needlerl>)
set_tests_properties(e2e.storage_faults PROPERTIES LABELS e2e TIMEOUT 300 SKIP_RETURN_CODE 77)
