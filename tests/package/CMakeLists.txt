# The .deb and the systemd unit (issue 17), label package. In the default release run (CI);
# cpack installs the already built tree, so the whole label costs well under a minute.
if(NEEDLERL_SANITIZE)
  return()
endif()
add_test(NAME package.deb
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/deb_test.sh ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR})
# Lintian takes most of it (about 20 s on a quiet machine).
set_tests_properties(package.deb PROPERTIES LABELS package TIMEOUT 300)
add_test(NAME package.fresh_clone
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/fresh_clone_test.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(package.fresh_clone PROPERTIES LABELS package TIMEOUT 180)
add_test(NAME package.maintainer_scripts
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/maintainer_scripts_test.sh
          ${PROJECT_SOURCE_DIR}/deploy/debian ${PROJECT_SOURCE_DIR}/deploy/systemd/needlerl.default)
set_tests_properties(package.maintainer_scripts PROPERTIES LABELS package TIMEOUT 60)
add_test(NAME package.unit
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/unit_test.sh
          ${PROJECT_SOURCE_DIR}/deploy/systemd/needlerl.service $<TARGET_FILE:needlerl>)
set_tests_properties(package.unit PROPERTIES LABELS package TIMEOUT 60)
