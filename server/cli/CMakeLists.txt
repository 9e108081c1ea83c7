# server/cli: the subcommands: serve (the daemon assembled from every room), run, work (the Slurm batch
# step), eval, export-study, report, bench, version. main.cc and cli_commands.cc (the command line) are
# the needlerl executable's (../../CMakeLists.txt).

add_library(needlerl_server_cli STATIC
  bench_server.cc
  commands.cc
  foreground.cc
  serve.cc
  study_commands.cc
  version.cc
  work.cc
)
target_link_libraries(needlerl_server_cli
  PUBLIC needlerl_learner needlerl_sim
  PRIVATE PkgConfig::SQLITE3 PkgConfig::HTTPLIB PkgConfig::OPENSSL spdlog::spdlog)
