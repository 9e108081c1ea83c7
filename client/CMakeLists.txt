# client: `needlerl job ...`, the daemon's REST API from a shell. It talks to the daemon over HTTP
# only: it links no part of the server library.
add_library(needlerl_client
  api_client.cc
  cli.cc
  format.cc
  job_command.cc
  job_files.cc
  job_follow.cc
)
target_include_directories(needlerl_client PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(needlerl_client
  PUBLIC needlerl_base nlohmann_json::nlohmann_json CLI11::CLI11
  PRIVATE PkgConfig::HTTPLIB PkgConfig::OPENSSL)
