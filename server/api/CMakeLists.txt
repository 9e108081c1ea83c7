# server/api: needlerl's routes: the public REST API (Api), the worker protocol (WorkApi), results, the event
# stream, /metrics, the OpenAPI document.

# The OpenAPI document (server/api/openapi.json, the API's single description) is compiled into the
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
"// Generated from server/api/openapi.json by server/api/CMakeLists.txt; do not edit.
#include \"server/api/openapi.h\"

namespace needlerl::server {

std::string_view OpenApiDocument() {
  static constexpr std::string_view kDocument = R\"needlerl_openapi(@needlerl_openapi_text@)needlerl_openapi\";
  return kDocument;
}

}  // namespace needlerl::server
")

add_library(needlerl_server_api STATIC
  http_access.cc
  http_api.cc
  http_pages.cc
  http_prometheus.cc
  http_results.cc
  http_stream.cc
  http_work.cc
  process_metrics.cc
  "${CMAKE_CURRENT_BINARY_DIR}/openapi_document.cc"
)
target_link_libraries(needlerl_server_api
  PRIVATE PkgConfig::HTTPLIB PkgConfig::OPENSSL)
