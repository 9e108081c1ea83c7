# server/store: the persistence: SQLite (db.cc, the migrations), the job queue, the results store, their
# one connection pool and the storage health, behind Store (store.h).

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
"// Generated from schema/*.sql by server/store/CMakeLists.txt; do not edit.
#include \"server/store/db.h\"

namespace needlerl::server {

const std::vector<Migration>& EmbeddedMigrations() {
  static const std::vector<Migration> migrations = {
@needlerl_migration_entries@  };
  return migrations;
}

}  // namespace needlerl::server
")

add_library(needlerl_server_store STATIC
  db.cc
  db_pool.cc
  downsample.cc
  job_log.cc
  job_queue.cc
  job_queue_lifecycle.cc
  job_queue_slurm.cc
  job_queue_summary.cc
  queue_metrics.cc
  result_store.cc
  result_store_metrics.cc
  storage_health.cc
  store.cc
  "${CMAKE_CURRENT_BINARY_DIR}/migrations.cc"
)
target_link_libraries(needlerl_server_store
  PUBLIC needlerl_learner
  PRIVATE PkgConfig::SQLITE3)
