# Tests of needlerl_client; its requests against a real daemon are tests/e2e/client_e2e.sh's.
needlerl_test(client_format_test unit SOURCES format_test.cc LIBS needlerl_client)
needlerl_test(client_api_client_test unit SOURCES api_client_test.cc LIBS needlerl_client)
