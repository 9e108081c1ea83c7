# Tests of needlerl_base.
needlerl_test(base_status_test unit SOURCES status_test.cc LIBS needlerl_base SANITIZE)
