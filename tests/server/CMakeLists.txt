# Tests of needlerl_server.
needlerl_test(server_version_test unit SOURCES version_test.cc LIBS needlerl_server)
needlerl_test(server_store_test unit SOURCES store_test.cc LIBS needlerl_server)
needlerl_test(server_http_test unit SOURCES http_test.cc
              LIBS needlerl_server PkgConfig::HTTPLIB PkgConfig::OPENSSL Threads::Threads)
needlerl_test(server_spec_test unit SOURCES spec_test.cc LIBS needlerl_server)
needlerl_test(server_results_test unit SOURCES results_test.cc LIBS needlerl_server)
