# Tests of needlerl_server. A test run under the sanitizers (SANITIZE) links only the rooms it
# uses: a sanitizer tree builds no other (../../CMakeLists.txt).
needlerl_test(server_version_test unit SOURCES version_test.cc LIBS needlerl_server)
needlerl_test(server_store_test unit SOURCES store_test.cc LIBS needlerl_server)
# One job attempt (store channel, inputs, outcome) and the queue's policy (issue 19).
needlerl_test(server_attempt_test unit SOURCES attempt_test.cc LIBS needlerl_server)
needlerl_test(server_job_service_test unit SOURCES job_service_test.cc LIBS needlerl_server)
# A dry run's expansion, pricing and schedule (issue 28).
needlerl_test(server_cost_estimate_test unit SOURCES cost_estimate_test.cc LIBS needlerl_server)
# A newer database refused, an older one backed up before it is migrated (issue 17).
needlerl_test(server_db_test unit SOURCES db_test.cc LIBS needlerl_server)
# Migrations that rebuild a table (schema/005): rows, foreign keys, failure and kill (issue 30).
needlerl_test(server_db_rebuild_test unit SOURCES db_rebuild_test.cc LIBS needlerl_server)
# The systemd readiness datagram (issue 17).
needlerl_test(server_notify_test unit SOURCES notify_test.cc LIBS needlerl_server)
# The downsampled metric query over pre-aggregated blocks (issue 20).
needlerl_test(server_store_metrics_test unit SOURCES store_metrics_test.cc LIBS needlerl_server)
needlerl_test(server_heartbeat_test unit SOURCES heartbeat_test.cc LIBS needlerl_server)
needlerl_test(server_wake_loop_test unit SOURCES wake_loop_test.cc LIBS needlerl_server)
needlerl_test(server_http_test unit SOURCES http_test.cc
              LIBS needlerl_server PkgConfig::HTTPLIB PkgConfig::OPENSSL Threads::Threads)
# Ranges, digests, entity tags and methods (issue 20).
needlerl_test(server_http_semantics_test unit SOURCES http_semantics_test.cc
              LIBS needlerl_server_api PkgConfig::HTTPLIB PkgConfig::OPENSSL Threads::Threads
              SANITIZE)
needlerl_test(server_hardening_test unit SOURCES hardening_test.cc TIMEOUT 60
              LIBS needlerl_server_api PkgConfig::HTTPLIB PkgConfig::OPENSSL Threads::Threads
              SANITIZE)
# A seeded fuzzer: 4 categories x 300 requests (NEEDLERL_FUZZ_CASES scales it).
needlerl_test(server_fuzz_test unit SOURCES fuzz_test.cc TIMEOUT 60
              LIBS needlerl_server_api PkgConfig::HTTPLIB PkgConfig::OPENSSL Threads::Threads
              SANITIZE)
# The error codes' HTTP statuses and the error body (issue 19).
needlerl_test(server_http_error_test unit SOURCES http_error_test.cc
              LIBS needlerl_server PkgConfig::HTTPLIB PkgConfig::OPENSSL Threads::Threads)
# Each vocabulary's table against the schemas, the OpenAPI document and the dashboard (issue 19).
needlerl_test(server_vocab_test unit SOURCES vocab_test.cc LIBS needlerl_server
              DEFINITIONS NEEDLERL_WEB_JS_DIR="${PROJECT_SOURCE_DIR}/web/js")
needlerl_test(server_spec_test unit SOURCES spec_test.cc LIBS needlerl_server_jobs SANITIZE)
needlerl_test(server_results_test unit SOURCES results_test.cc LIBS needlerl_server)
needlerl_test(server_spec_schema_test unit SOURCES spec_schema_test.cc LIBS needlerl_server_jobs
              DEFINITIONS NEEDLERL_SPEC_CASES="${CMAKE_CURRENT_SOURCE_DIR}/spec_cases.json"
              NEEDLERL_STUDIES_DIR="${PROJECT_SOURCE_DIR}/learner/studies" SANITIZE)
needlerl_test(server_json_schema_test unit SOURCES json_schema_test.cc LIBS needlerl_server_jobs
              DEFINITIONS NEEDLERL_SCHEMA_DIR="${PROJECT_SOURCE_DIR}/schema" SANITIZE)
needlerl_test(server_spec_round_trip_test unit SOURCES spec_round_trip_test.cc
              LIBS needlerl_server_api PkgConfig::HTTPLIB PkgConfig::OPENSSL Threads::Threads
              SANITIZE)
# The same cases against the JSON Schemas, with ajv from tests/server/package-lock.json
# (deploy/setup.sh runs npm ci here).
if(needlerl_every_test)
  add_test(NAME server.schema_agreement
    COMMAND node ${CMAKE_CURRENT_SOURCE_DIR}/schema_check.mjs ${PROJECT_SOURCE_DIR}/schema
            ${CMAKE_CURRENT_SOURCE_DIR}/spec_cases.json)
  set_tests_properties(server.schema_agreement PROPERTIES LABELS unit TIMEOUT 60)
endif()
# The Slurm executor against a fake Slurm, and the batch step's routes and client.
needlerl_test(server_slurm_executor_test unit SOURCES slurm_executor_test.cc LIBS needlerl_server)
needlerl_test(server_slurm_accounting_test unit SOURCES slurm_accounting_test.cc
              LIBS needlerl_server_exec SANITIZE)
needlerl_test(server_slurm_work_test unit SOURCES slurm_work_test.cc
              LIBS needlerl_server PkgConfig::HTTPLIB PkgConfig::OPENSSL Threads::Threads)
# The study artifact: export-study from a store, and the report's figures and table.
needlerl_test(server_study_export_test unit SOURCES study_export_test.cc LIBS needlerl_server)
# Cursor pagination of every list, with Link headers (issue 20).
needlerl_test(server_pagination_test unit SOURCES pagination_test.cc
              LIBS needlerl_server PkgConfig::HTTPLIB PkgConfig::OPENSSL Threads::Threads)
# /metrics scraped from a real server, and parsed by the Prometheus Python client's parser
# (Debian's python3-prometheus-client, under the system's python3).
needlerl_test(server_metrics_test unit SOURCES metrics_test.cc
              LIBS needlerl_server PkgConfig::HTTPLIB PkgConfig::OPENSSL Threads::Threads)
# An ablation's state and progress computed over its children.
needlerl_test(server_ablation_progress_test unit SOURCES ablation_progress_test.cc
              LIBS needlerl_server PkgConfig::HTTPLIB PkgConfig::OPENSSL Threads::Threads)
# The OpenAPI document against Api::Routes() (every route documented, every documented route
# registered) and as the daemon serves it (issue 20).
needlerl_test(server_openapi_test unit SOURCES openapi_test.cc
              LIBS needlerl_server PkgConfig::HTTPLIB PkgConfig::OPENSSL Threads::Threads
              DEFINITIONS NEEDLERL_OPENAPI_FILE="${PROJECT_SOURCE_DIR}/server/api/openapi.json"
                          NEEDLERL_SCHEMA_DIR="${PROJECT_SOURCE_DIR}/schema")
# The document is valid OpenAPI 3.1 and its schemas compile (ajv, from package-lock.json); the
# e2e run (tests/e2e/server_e2e.sh) validates its live responses with the same script.
if(needlerl_every_test)
  add_test(NAME server.openapi_document
    COMMAND node ${CMAKE_CURRENT_SOURCE_DIR}/openapi_check.mjs
            ${PROJECT_SOURCE_DIR}/server/api/openapi.json)
  set_tests_properties(server.openapi_document PROPERTIES LABELS unit TIMEOUT 60)
endif()
# The daemon's log: formats, levels, access lines and job lifecycle lines (issue 20).
needlerl_test(server_log_test unit SOURCES log_test.cc
              LIBS needlerl_server PkgConfig::HTTPLIB PkgConfig::OPENSSL Threads::Threads)
# Kept-alive connections as fast as fresh ones, and the operator's connection knobs (issue 32).
needlerl_test(server_connection_test unit SOURCES connection_test.cc TIMEOUT 60
              LIBS needlerl_server PkgConfig::HTTPLIB PkgConfig::OPENSSL Threads::Threads)
# A full or read-only disk as a state: storage faults, the health a probe clears, an attempt
# that waits losing nothing, and the API meanwhile (issue 32; the real disk in e2e.storage_faults).
needlerl_test(server_storage_test unit SOURCES storage_test.cc TIMEOUT 60
              LIBS needlerl_server PkgConfig::HTTPLIB PkgConfig::OPENSSL Threads::Threads
                   PkgConfig::SQLITE3)
# The server's rooms keep their order: no file includes a header of a room its room does not use
# (the table in server/CMakeLists.txt), and no source file stands outside a room.
add_test(NAME server.rooms
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
          -DROOMS_FILE=${NEEDLERL_SERVER_ROOMS_FILE} -P ${CMAKE_CURRENT_SOURCE_DIR}/rooms_check.cmake)
set_tests_properties(server.rooms PROPERTIES LABELS unit TIMEOUT 30)
