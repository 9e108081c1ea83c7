# The dashboard's tests, run by node's own test runner (node:test):
#   browser.model      its pure logic (JSON readers, statistics, spec building), label unit
#   browser.*          the page in Debian's chromium driven by playwright-core (from web/'s
#                      lockfile, installed by deploy/setup.sh) against a daemon each test starts,
#                      label browser; screenshots go to ${CMAKE_CURRENT_BINARY_DIR}/artifacts.
find_program(NODE_EXECUTABLE node REQUIRED)

set(NEEDLERL_BROWSER_ENV
  "NEEDLERL_BIN=$<TARGET_FILE:needlerl>"
  "NEEDLERL_WEB=${PROJECT_SOURCE_DIR}/web"
  "ARTIFACTS_DIR=${CMAKE_CURRENT_BINARY_DIR}/artifacts")

add_test(NAME browser.model
  COMMAND ${NODE_EXECUTABLE} --test ${CMAKE_CURRENT_SOURCE_DIR}/model_test.mjs)
set_tests_properties(browser.model PROPERTIES LABELS unit TIMEOUT 60)
