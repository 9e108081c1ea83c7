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

add_library(needlerl_server
  bench_server.cc
  commands.cc
  db.cc
  downsample.cc
  execute.cc
  files.cc
  foreground.cc
  heartbeat.cc
  http_access.cc
  http_api.cc
  http_guard.cc
  http_pages.cc
  http_prometheus.cc
  http_results.cc
  http_semantics.cc
  http_server.cc
  http_stream.cc
  http_work.cc
  job_log.cc
  job_progress.cc
  json_body.cc
  learner_runner.cc
  log.cc
  process_metrics.cc
  report.cc
  request_metrics.cc
  run_command.cc
  serve.cc
  slurm_executor.cc
  spec.cc
  store.cc
  store_lifecycle.cc
  store_metrics.cc
  store_summary.cc
  study_export.cc
  study_report.cc
  svg_plot.cc
  version.cc
  work.cc
  workers.cc
  "${CMAKE_CURRENT_BINARY_DIR}/migrations.cc"
)
target_include_directories(needlerl_server PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(needlerl_server
  PUBLIC needlerl_learner needlerl_sim nlohmann_json::nlohmann_json
  PRIVATE PkgConfig::SQLITE3 PkgConfig::HTTPLIB PkgConfig::OPENSSL spdlog::spdlog Threads::Threads)
