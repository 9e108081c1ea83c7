# Tests of needlerl_server.
needlerl_test(server_version_test unit SOURCES version_test.cc LIBS needlerl_server)
needlerl_test(server_store_test unit SOURCES store_test.cc LIBS needlerl_server)
