# Installs the files of the dashboard's npm libraries that it loads, and no others: those
# deploy/web_imports.mjs reaches from web/index.html through the import map and each module's
# imports (three.js's other builds, three.cjs, three.webgpu*.js and three.tsl.js, about 5 MB,
# never load). Run by cmake/Install.cmake's install(SCRIPT) with these variables set:
#   needlerl_node         the node executable
#   needlerl_web_source   the source tree's web/ (with node_modules from `npm ci`)
#   needlerl_web_dest     where the dashboard is installed (under CMAKE_INSTALL_PREFIX)
if(NOT needlerl_node)
  message(FATAL_ERROR "node is missing, and listing the dashboard's library files needs it: "
                      "apt-get install nodejs (or run deploy/setup.sh)")
endif()
execute_process(
  COMMAND "${needlerl_node}" "${needlerl_web_source}/../deploy/web_imports.mjs" "${needlerl_web_source}"
  OUTPUT_VARIABLE reached ERROR_VARIABLE why RESULT_VARIABLE failed)
if(failed)
  message(FATAL_ERROR "the dashboard's library files cannot be listed (deploy/web_imports.mjs): ${why}")
endif()
string(REPLACE "\n" ";" reached "${reached}")
foreach(path IN LISTS reached)
  # node_modules/NAME@VERSION/REST, served from node_modules/NAME/REST (server/http/static_files.cc).
  if(NOT path MATCHES "^node_modules/([^@/]+)@[^/]+/(.+)$")
    continue()
  endif()
  set(lib "${CMAKE_MATCH_1}")
  set(rest "${CMAKE_MATCH_2}")
  get_filename_component(dir "${rest}" DIRECTORY)
  file(INSTALL DESTINATION "${CMAKE_INSTALL_PREFIX}/${needlerl_web_dest}/node_modules/${lib}/${dir}"
       TYPE FILE FILES "${needlerl_web_source}/node_modules/${lib}/${rest}")
endforeach()
