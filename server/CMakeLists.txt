# server: the experiment daemon (see ../shared/design/server.md).
add_library(needlerl_server
  commands.cc
  version.cc
)
target_include_directories(needlerl_server PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(needlerl_server
  PUBLIC needlerl_learner needlerl_sim nlohmann_json::nlohmann_json
  PRIVATE PkgConfig::SQLITE3 PkgConfig::HTTPLIB PkgConfig::OPENSSL Threads::Threads)
