# server: the experiment daemon (see ../shared/design/server.md).

# The numbered migrations in schema/ are compiled into the binary, so a daemon never runs against
# a schema directory of another version. Editing a .sql file re-runs the configure step.
file(GLOB needlerl_migrations CONFIGURE_DEPENDS "${PROJECT_SOURCE_DIR}/schema/[0-9][0-9][0-9]_*.sql")
list(SORT needlerl_migrations)
set(needlerl_migration_entries "")
foreach(migration IN LISTS needlerl_migrations)
  file(READ "${migration}" migration_sql)
  get_filename_component(migration_name "${migration}" NAME)
  string(SUBSTRING "${migration_name}" 0 3 migration_number)
  math(EXPR migration_version "${migration_number}")
  string(APPEND needlerl_migration_entries
         "      {${migration_version}, \"${migration_name}\", R\"needlerl_sql(${migration_sql})needlerl_sql\"},\n")
endforeach()
file(CONFIGURE OUTPUT "${CMAKE_CURRENT_BINARY_DIR}/migrations.cc" @ONLY CONTENT
"// Generated from schema/*.sql by server/CMakeLists.txt; do not edit.
#include \"server/db.h\"

namespace needlerl::server {

const std::vector<Migration>& EmbeddedMigrations() {
  static const std::vector<Migration> migrations = {
@needlerl_migration_entries@  };
  return migrations;
}

}  // namespace needlerl::server
")

# The JSON Schemas of the job specs, compiled in too: the validator of every submitted spec and
# what GET /api/v1/schemas/{name} serves are then the same bytes as schema/*.schema.json.
file(GLOB needlerl_schemas CONFIGURE_DEPENDS "${PROJECT_SOURCE_DIR}/schema/*.schema.json")
list(SORT needlerl_schemas)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${needlerl_schemas})
set(needlerl_schema_entries "")
foreach(schema IN LISTS needlerl_schemas)
  file(READ "${schema}" schema_text)
  get_filename_component(schema_name "${schema}" NAME)
  string(APPEND needlerl_schema_entries
         "      {\"${schema_name}\", R\"needlerl_json(${schema_text})needlerl_json\"},\n")
endforeach()
file(CONFIGURE OUTPUT "${CMAKE_CURRENT_BINARY_DIR}/schemas.cc" @ONLY CONTENT
"// Generated from schema/*.schema.json by server/CMakeLists.txt; do not edit.
#include \"server/json_schema.h\"

namespace needlerl::server {

const std::vector<EmbeddedSchema>& EmbeddedSchemas() {
  static const std::vector<EmbeddedSchema> schemas = {
@needlerl_schema_entries@  };
  return schemas;
}

}  // namespace needlerl::server
")

# The OpenAPI document (server/openapi.json, the API's single description) is compiled into the
# binary too, so an installed daemon serves the document of its own version from anywhere.
# Editing it re-runs the configure step.
set(needlerl_openapi_file "${CMAKE_CURRENT_SOURCE_DIR}/openapi.json")
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${needlerl_openapi_file}")
file(READ "${needlerl_openapi_file}" needlerl_openapi_text)
string(FIND "${needlerl_openapi_text}" ")needlerl_openapi\"" needlerl_openapi_clash)
if(NOT needlerl_openapi_clash EQUAL -1)
  message(FATAL_ERROR "${needlerl_openapi_file} contains the raw string delimiter )needlerl_openapi\"")
endif()
file(CONFIGURE OUTPUT "${CMAKE_CURRENT_BINARY_DIR}/openapi_document.cc" @ONLY CONTENT
"// Generated from server/openapi.json by server/CMakeLists.txt; do not edit.
#include \"server/openapi.h\"

namespace needlerl::server {

std::string_view OpenApiDocument() {
  static constexpr std::string_view kDocument = R\"needlerl_openapi(@needlerl_openapi_text@)needlerl_openapi\";
  return kDocument;
}

}  // namespace needlerl::server
")

add_library(needlerl_server
  attempt.cc
  attempt_run.cc
  bench_server.cc
  commands.cc
  contract.cc
  cost_estimate.cc
  db.cc
  downsample.cc
  execute.cc
  files.cc
  foreground.cc
  heartbeat.cc
  http_access.cc
  http_api.cc
  http_error.cc
  http_guard.cc
  http_pages.cc
  http_prometheus.cc
  http_results.cc
  http_route.cc
  http_semantics.cc
  http_server.cc
  http_stream.cc
  static_files.cc
  http_work.cc
  install_paths.cc
  job_log.cc
  job_progress.cc
  job_service.cc
  json_body.cc
  json_text.cc
  json_schema.cc
  learner_runner.cc
  log.cc
  notify.cc
  process_metrics.cc
  queue_metrics.cc
  report.cc
  request_metrics.cc
  run_command.cc
  serve.cc
  slurm_accounting.cc
  slurm_executor.cc
  slurm_lookup.cc
  slurm_submit.cc
  spec.cc
  store.cc
  storage_health.cc
  result_store.cc
  job_queue.cc
  db_pool.cc
  job_queue_lifecycle.cc
  job_queue_slurm.cc
  result_store_metrics.cc
  job_queue_summary.cc
  study_commands.cc
  study_export.cc
  study_report.cc
  svg_plot.cc
  timestamp.cc
  version.cc
  wake_loop.cc
  work.cc
  workers.cc
  "${CMAKE_CURRENT_BINARY_DIR}/migrations.cc"
  "${CMAKE_CURRENT_BINARY_DIR}/schemas.cc"
  "${CMAKE_CURRENT_BINARY_DIR}/openapi_document.cc"
)
target_include_directories(needlerl_server PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(needlerl_server
  PUBLIC needlerl_base needlerl_learner needlerl_sim nlohmann_json::nlohmann_json PkgConfig::ZLIB
  PRIVATE valijson PkgConfig::SQLITE3 PkgConfig::HTTPLIB PkgConfig::OPENSSL spdlog::spdlog
          Threads::Threads)

# A binary in its build tree serves the source tree's dashboard when none is installed
# (install_paths.h).
set_source_files_properties(install_paths.cc PROPERTIES
  COMPILE_DEFINITIONS "NEEDLERL_SOURCE_DIR=\"${PROJECT_SOURCE_DIR}\"")

# GCC 12 reports false -Warray-bounds and -Wrestrict inside valijson's JSON-pointer code (std::string::replace
# inlined; GCC bug 105329), which json_schema.cc alone includes.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  set_source_files_properties(json_schema.cc PROPERTIES COMPILE_OPTIONS "-Wno-array-bounds;-Wno-restrict")
endif()

# The generator of the contract's derived parts (server/contract.h): not installed; the test
# server.contract_generated runs it with --check against the source tree.
add_executable(needlerl-contract contract_main.cc)
target_link_libraries(needlerl-contract PRIVATE needlerl_server)
set_target_properties(needlerl-contract PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}")
