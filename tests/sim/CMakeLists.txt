# Tests of needlerl_sim.
needlerl_test(sim_version_test unit SOURCES ode_version_test.cc LIBS needlerl_sim)
needlerl_test(sim_kinematics_test unit SOURCES kinematics_test.cc LIBS needlerl_sim Eigen3::Eigen)
needlerl_test(sim_env_test unit SOURCES env_test.cc LIBS needlerl_sim Eigen3::Eigen PkgConfig::ODE)
needlerl_test(sim_planner_test unit SOURCES planner_test.cc LIBS needlerl_sim)
needlerl_test(sim_grasp_test unit SOURCES grasp_test.cc LIBS needlerl_sim Eigen3::Eigen PkgConfig::ODE)
needlerl_test(sim_world_test unit SOURCES world_test.cc LIBS needlerl_sim Eigen3::Eigen PkgConfig::ODE)
needlerl_test(sim_shortcut_test unit SOURCES shortcut_test.cc LIBS needlerl_sim)
