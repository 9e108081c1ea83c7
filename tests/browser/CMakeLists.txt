# The dashboard's tests, run by node's own test runner (node:test):
#   browser.model       its pure logic (JSON readers, statistics, spec building, kind rows), label unit
#   browser.dashboard   the page in Debian's chromium driven by playwright-core (installed from
#   browser.live        web/'s lockfile by deploy/setup.sh) against a daemon each test starts on
#   browser.replay      a free port with a fresh data dir, label browser; screenshots of each
#   browser.token       view go to ${CMAKE_CURRENT_BINARY_DIR}/artifacts.
#   browser.compare     (a failing scenario leaves failed-<name>.png there too.)
#   browser.cross_origin  hostile pages on other origins and a rebound DNS name (issue 16)
#   browser.charts      the chart toolbar shared by a page's charts (issue 18)
#   browser.runs        the runs table: lineage, replay links, search, filters, sort, compare
#   browser.pages       axe-core on every page, the screenshot set at 1366x768 and 1920x1080
#   browser.study_page  a synthetic 35-run study: curve ends, intervals, ETA, report, requests (issue 31)
#   browser.manage      failed, retried, deleted, waiting and evaluation jobs; banner, errors (issue 31)
#   browser.table       the runs table at 1366 px, held still through refreshes; exact seeds (issue 31)
#   browser.kinds       each job shown as its kind's row in /info says, under renamed kinds (issue 30)
find_program(NODE_EXECUTABLE node REQUIRED)

if(needlerl_every_test)
  add_test(NAME browser.model
    COMMAND ${NODE_EXECUTABLE} --test ${CMAKE_CURRENT_SOURCE_DIR}/model_test.mjs
            ${CMAKE_CURRENT_SOURCE_DIR}/spec_test.mjs ${CMAKE_CURRENT_SOURCE_DIR}/modules_test.mjs
            ${CMAKE_CURRENT_SOURCE_DIR}/kind_table_test.mjs)
  set_tests_properties(browser.model PROPERTIES LABELS unit TIMEOUT 60)
endif()

set(browser_env
  "NEEDLERL_BIN=$<TARGET_FILE:needlerl>"
  "NEEDLERL_WEB=${PROJECT_SOURCE_DIR}/web"
  "ARTIFACTS_DIR=${CMAKE_CURRENT_BINARY_DIR}/artifacts")
foreach(part dashboard live replay token compare cross_origin bands study layout charts runs pages study_page manage table kinds)
  add_test(NAME browser.${part}
    COMMAND ${NODE_EXECUTABLE} --test ${CMAKE_CURRENT_SOURCE_DIR}/${part}_test.mjs)
  # A daemon with two workers and a browser, but they mostly wait (on the page, the daemon's
  # short jobs): about one core on average. Two at a time, then: on a quiet 2-core machine the
  # 15 took 214 s one by one (PROCESSORS 2), 124 s two at a time, with 123 CPU-s.
  set_tests_properties(browser.${part} PROPERTIES LABELS browser TIMEOUT 180 PROCESSORS 1
    ENVIRONMENT "${browser_env}")
endforeach()
# browser.live watches a job train in the daemon (42 s quiet): on a machine at load 13 (CI beside
# two builds and a study) its first part alone took 134 s, and the test hit 180 s.
set_tests_properties(browser.live PROPERTIES TIMEOUT 360)
