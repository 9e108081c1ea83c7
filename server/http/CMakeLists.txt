# server/http: HTTP over cpp-httplib, knowing no route of ours: the server (connections, deadlines), the
# guard, the route wrapper and the error body, request bodies, HTTP semantics (ranges, tags), request
# metrics and the static files.

add_library(needlerl_server_http STATIC
  http_error.cc
  http_guard.cc
  http_route.cc
  http_semantics.cc
  httplib_adapter.cc
  json_body.cc
  request_metrics.cc
  static_files.cc
)
target_link_libraries(needlerl_server_http
  PRIVATE PkgConfig::HTTPLIB PkgConfig::OPENSSL PkgConfig::ZLIB)
