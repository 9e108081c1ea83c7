# `cmake --install` layout and the .deb built with CPack (`cpack -G DEB` in the build dir; the
# test package.deb builds it and checks it with lintian, tests/package/):
#   /usr/bin/needlerl, /usr/share/man/man1/needlerl.1.gz (made from the binary's --help)
#   /usr/share/needlerl/web/          dashboard (with the files of the npm libraries it loads)
#   /usr/share/bash-completion/completions/needlerl
#   /usr/share/needlerl/slurm/        the batch script template and the cluster guide
#   /usr/share/doc/needlerl/          copyright, changelog.gz
#   /lib/systemd/system/needlerl.service, /etc/default/needlerl (a conffile)
# Maintainer scripts: deploy/debian/{postinst,prerm,postrm}. The sanitizer tree is not packaged.
if(NEEDLERL_SANITIZE)
  return()
endif()
include(GNUInstallDirs)

# The dashboard's libraries, as web/index.html's import map names them (the package test checks
# that every module the dashboard imports is in the package). They come from `npm ci`: a tree
# without them fails to install or package, rather than shipping a dashboard that cannot load.
# This is the first install rule, so that it is the error a fresh clone gets.
set(needlerl_web_modules "${PROJECT_SOURCE_DIR}/web/node_modules")
set(needlerl_web_libs uplot/dist three/build three/examples/jsm/controls)
install(CODE "set(needlerl_web_modules \"${needlerl_web_modules}\")
set(needlerl_web_libs \"${needlerl_web_libs}\")")
install(CODE [[
  foreach(lib IN LISTS needlerl_web_libs)
    if(NOT EXISTS "${needlerl_web_modules}/${lib}")
      message(FATAL_ERROR "${needlerl_web_modules}/${lib} is missing, and the dashboard imports "
                          "it: run deploy/setup.sh (npm ci in web/) before installing or packaging")
    endif()
  endforeach()
]])

install(TARGETS needlerl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# No .comment section (the compiler's and the C runtime's version strings) in the installed
# binary; after install(TARGETS), which strips it when packaging.
install(CODE "execute_process(COMMAND \"${CMAKE_OBJCOPY}\" --remove-section=.comment
  \"\$ENV{DESTDIR}\${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_BINDIR}/needlerl\" COMMAND_ERROR_IS_FATAL ANY)")
install(DIRECTORY ${PROJECT_SOURCE_DIR}/web/ DESTINATION ${CMAKE_INSTALL_DATADIR}/needlerl/web
  PATTERN "node_modules" EXCLUDE
  PATTERN "package*.json" EXCLUDE
  PATTERN "README.md" EXCLUDE)
# Of the libraries, only the files the dashboard loads (cmake/InstallWebLibs.cmake).
find_program(NODE_EXECUTABLE node)
install(CODE "set(needlerl_node \"${NODE_EXECUTABLE}\")
set(needlerl_web_source \"${PROJECT_SOURCE_DIR}/web\")
set(needlerl_web_dest \"${CMAKE_INSTALL_DATADIR}/needlerl/web\")")
install(SCRIPT ${PROJECT_SOURCE_DIR}/cmake/InstallWebLibs.cmake)
# Their package.json too: the daemon serves node_modules/NAME@VERSION/... only when NAME's
# package.json has that version (server/http/static_files.cc).
install(FILES ${needlerl_web_modules}/three/LICENSE ${needlerl_web_modules}/three/package.json
  DESTINATION ${CMAKE_INSTALL_DATADIR}/needlerl/web/node_modules/three)
install(FILES ${needlerl_web_modules}/uplot/LICENSE ${needlerl_web_modules}/uplot/package.json
  DESTINATION ${CMAKE_INSTALL_DATADIR}/needlerl/web/node_modules/uplot)

install(FILES ${PROJECT_SOURCE_DIR}/deploy/systemd/needlerl.service DESTINATION /lib/systemd/system)
install(FILES ${PROJECT_SOURCE_DIR}/deploy/systemd/needlerl.default
  DESTINATION /etc/default RENAME needlerl)
# Bash completion of subcommands, options, their values and job ids (read from --help at
# completion time).
install(FILES ${PROJECT_SOURCE_DIR}/deploy/completion/needlerl.bash
  DESTINATION ${CMAKE_INSTALL_DATADIR}/bash-completion/completions RENAME needlerl)
# The Slurm executor's example batch template (a script: executable) and guide.
install(PROGRAMS ${PROJECT_SOURCE_DIR}/deploy/slurm/needlerl.sbatch
  DESTINATION ${CMAKE_INSTALL_DATADIR}/needlerl/slurm)
install(FILES ${PROJECT_SOURCE_DIR}/deploy/slurm/README.md
  DESTINATION ${CMAKE_INSTALL_DATADIR}/needlerl/slurm)

# The package's changelog (deploy/debian/changelog): its first entry must be this version's. The
# package is native (built by upstream, version without a Debian revision), so lintian wants it
# as changelog.gz, not changelog.Debian.gz.
set(needlerl_changelog "${PROJECT_SOURCE_DIR}/deploy/debian/changelog")
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${needlerl_changelog}")
file(STRINGS "${needlerl_changelog}" needlerl_changelog_lines)
list(GET needlerl_changelog_lines 0 needlerl_changelog_top)
string(REPLACE "." "\\." needlerl_version_regex "${PROJECT_VERSION}")
if(NOT needlerl_changelog_top MATCHES "^needlerl \\(${needlerl_version_regex}\\) ")
  message(FATAL_ERROR "deploy/debian/changelog begins with '${needlerl_changelog_top}', but the "
                      "project is version ${PROJECT_VERSION}: add an entry for it")
endif()
# The date of that entry dates the man page (not the build: the same source makes the same page).
foreach(line IN LISTS needlerl_changelog_lines)
  if(line MATCHES "^ -- .*  [A-Z][a-z][a-z], ([0-9]+ [A-Z][a-z][a-z] [0-9][0-9][0-9][0-9])")
    set(needlerl_release_date "${CMAKE_MATCH_1}")
    break()
  endif()
endforeach()
execute_process(COMMAND gzip -9nc "${needlerl_changelog}"
  OUTPUT_FILE "${CMAKE_BINARY_DIR}/changelog.gz" COMMAND_ERROR_IS_FATAL ANY)
install(FILES "${CMAKE_BINARY_DIR}/changelog.gz" ${PROJECT_SOURCE_DIR}/deploy/debian/copyright
  DESTINATION ${CMAKE_INSTALL_DOCDIR})

# needlerl(1), from the built binary's help (deploy/debian/manpage.sh), compressed as Debian wants.
set(needlerl_man "${CMAKE_BINARY_DIR}/needlerl.1")
add_custom_command(OUTPUT "${needlerl_man}.gz"
  COMMAND sh ${PROJECT_SOURCE_DIR}/deploy/debian/manpage.sh $<TARGET_FILE:needlerl>
          ${PROJECT_VERSION} "${needlerl_release_date}" > "${needlerl_man}"
  COMMAND gzip -9nf "${needlerl_man}"
  DEPENDS needlerl ${PROJECT_SOURCE_DIR}/deploy/debian/manpage.sh
  COMMENT "Writing the man page needlerl.1 from needlerl --help"
  VERBATIM)
add_custom_target(needlerl_man ALL DEPENDS "${needlerl_man}.gz")
install(FILES "${needlerl_man}.gz" DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME needlerl)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
# No project address exists yet: a no-reply placeholder that is not a local one (lintian).
set(CPACK_PACKAGE_CONTACT "needlerl maintainers <needlerl@users.noreply.github.com>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "reinforcement learning of surgical needle pick-and-place")
# The long description, one string per line (Debian wants lines under 80 columns; an empty one
# separates paragraphs).
string(JOIN "\n" CPACK_PACKAGE_DESCRIPTION
  "needlerl learns surgical needle pick-and-place with TD3 and hindsight"
  "experience replay, without expert demonstrations: a reach agent trained first"
  "guides the pick-and-place agent as a prior."
  ""
  "It runs as an experiment daemon: training and evaluation jobs are submitted"
  "over an HTTP API, queued in SQLite, run by local worker threads or as Slurm"
  "batch jobs, and watched in a browser dashboard that plots their learning"
  "curves and replays recorded episodes."
  ""
  "The package installs the daemon as a sandboxed systemd service (disabled until"
  "enabled) with its own user, data directory and bearer token.")
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "adduser")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    ${PROJECT_SOURCE_DIR}/deploy/debian/conffiles
    ${PROJECT_SOURCE_DIR}/deploy/debian/postinst
    ${PROJECT_SOURCE_DIR}/deploy/debian/prerm
    ${PROJECT_SOURCE_DIR}/deploy/debian/postrm)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION TRUE)
set(CPACK_STRIP_FILES ON)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
include(CPack)
