# server/common: what every room below the routes shares: the log, durable files, every path of a data
# directory, timestamps, short renderings of values for messages, the heartbeat and wake loop, systemd's
# readiness datagram.

# A binary in its build tree serves the source tree's dashboard when none is installed
# (install_paths.h).
set_source_files_properties(install_paths.cc PROPERTIES
  COMPILE_DEFINITIONS "NEEDLERL_SOURCE_DIR=\"${PROJECT_SOURCE_DIR}\"")

add_library(needlerl_server_common STATIC
  files.cc
  heartbeat.cc
  install_paths.cc
  json_text.cc
  log.cc
  notify.cc
  timestamp.cc
  wake_loop.cc
)
target_link_libraries(needlerl_server_common
  PUBLIC needlerl_base nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE spdlog::spdlog PkgConfig::OPENSSL)
