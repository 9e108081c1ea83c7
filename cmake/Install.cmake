# `cmake --install` layout and a .deb built with CPack (`cpack -G DEB` in the build dir):
#   /usr/bin/needlerl
#   /usr/share/needlerl/web/          dashboard (with the npm libraries it imports)
#   /lib/systemd/system/needlerl.service, /etc/default/needlerl
include(GNUInstallDirs)

install(TARGETS needlerl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/web/ DESTINATION ${CMAKE_INSTALL_DATADIR}/needlerl/web
  PATTERN "node_modules" EXCLUDE
  PATTERN "package*.json" EXCLUDE)
# Only the browser builds of the dashboard's libraries, not the whole node_modules tree.
foreach(lib uplot/dist three/build three/examples/jsm/controls)
  if(EXISTS ${PROJECT_SOURCE_DIR}/web/node_modules/${lib})
    install(DIRECTORY ${PROJECT_SOURCE_DIR}/web/node_modules/${lib}/
      DESTINATION ${CMAKE_INSTALL_DATADIR}/needlerl/web/node_modules/${lib})
  endif()
endforeach()
install(FILES ${PROJECT_SOURCE_DIR}/deploy/systemd/needlerl.service DESTINATION /lib/systemd/system)
install(FILES ${PROJECT_SOURCE_DIR}/deploy/systemd/needlerl.default
  DESTINATION /etc/default RENAME needlerl)
# The Slurm executor's example batch template and guide.
install(FILES ${PROJECT_SOURCE_DIR}/deploy/slurm/needlerl.sbatch
  ${PROJECT_SOURCE_DIR}/deploy/slurm/README.md DESTINATION ${CMAKE_INSTALL_DATADIR}/needlerl/slurm)

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME needlerl)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_CONTACT "needlerl maintainers <needlerl@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "Learn surgical needle pick-and-place with TD3 + HER, as an experiment daemon")
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "adduser")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA ${PROJECT_SOURCE_DIR}/deploy/debian/postinst)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION TRUE)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
include(CPack)
