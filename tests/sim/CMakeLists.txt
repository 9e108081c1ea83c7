# Tests of needlerl_sim.
needlerl_test(sim_version_test unit SOURCES ode_version_test.cc LIBS needlerl_sim)
needlerl_test(sim_kinematics_test unit SOURCES kinematics_test.cc LIBS needlerl_sim Eigen3::Eigen)
