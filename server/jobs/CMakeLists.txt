# server/jobs: what a job is: its spec checked (the JSON Schemas, spec.cc), the runner seam to the learner,
# the queue's policy (claims, the best checkpoint, study summaries), progress, reports and the cost of a
# dry run.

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
"// Generated from schema/*.schema.json by server/jobs/CMakeLists.txt; do not edit.
#include \"server/jobs/json_schema.h\"

namespace needlerl::server {

const std::vector<EmbeddedSchema>& EmbeddedSchemas() {
  static const std::vector<EmbeddedSchema> schemas = {
@needlerl_schema_entries@  };
  return schemas;
}

}  // namespace needlerl::server
")

# GCC 12 reports false -Warray-bounds and -Wrestrict inside valijson's JSON-pointer code (std::string::replace
# inlined; GCC bug 105329), which json_schema.cc alone includes.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  set_source_files_properties(json_schema.cc PROPERTIES COMPILE_OPTIONS "-Wno-array-bounds;-Wno-restrict")
endif()

add_library(needlerl_server_jobs STATIC
  contract.cc
  cost_estimate.cc
  job_progress.cc
  job_service.cc
  json_schema.cc
  learner_runner.cc
  report.cc
  spec.cc
  "${CMAKE_CURRENT_BINARY_DIR}/schemas.cc"
)
target_link_libraries(needlerl_server_jobs
  PUBLIC needlerl_learner needlerl_sim
  PRIVATE valijson)

# The generator of the contract's derived parts (contract.h): not installed; the test
# server.contract_generated runs it with --check against the source tree.
add_executable(needlerl-contract contract_main.cc)
target_link_libraries(needlerl-contract PRIVATE needlerl_server_jobs)
set_target_properties(needlerl-contract PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}")
# A sanitizer tree's CI subset (tests/CMakeLists.txt) does not run it.
if(NEEDLERL_SANITIZE AND NOT NEEDLERL_SANITIZE_ALL)
  set_target_properties(needlerl-contract PROPERTIES EXCLUDE_FROM_ALL ON)
endif()
