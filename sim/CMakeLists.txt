# sim: the ODE needle world (see ../shared/design/sim.md).
add_library(needlerl_sim
  bench.cc
  env.cc
  planner.cc
  grasp.cc
  world.cc
  world_contacts.cc
  world_fast.cc
  world_model.cc
  kinematics.cc
  version.cc
)
target_include_directories(needlerl_sim PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(needlerl_sim PUBLIC needlerl_base nlohmann_json::nlohmann_json Eigen3::Eigen
                      PRIVATE PkgConfig::ODE Threads::Threads)
target_compile_definitions(needlerl_sim PRIVATE NEEDLERL_ODE_VERSION="${NEEDLERL_ODE_VERSION}")
