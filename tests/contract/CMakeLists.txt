# The API's contract as third-party tools read it (issue 28): the generated parts are what
# needlerl-contract makes (server/jobs/contract.h), and the document lints clean and types a client
# that runs against a real daemon (contract_test.sh; npm packages of tests/server/).
if(needlerl_every_test)
  add_test(NAME contract.generated
    COMMAND $<TARGET_FILE:needlerl-contract> --check ${PROJECT_SOURCE_DIR})
  set_tests_properties(contract.generated PROPERTIES LABELS unit TIMEOUT 30)
  add_test(NAME contract.cli
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/contract_cli_test.sh $<TARGET_FILE:needlerl-contract>)
  set_tests_properties(contract.cli PROPERTIES LABELS unit TIMEOUT 30)
endif()
add_test(NAME contract.tools
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/contract_test.sh $<TARGET_FILE:needlerl> ${PROJECT_SOURCE_DIR})
set_tests_properties(contract.tools PROPERTIES LABELS e2e TIMEOUT 240)
