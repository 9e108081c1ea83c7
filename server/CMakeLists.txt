# server: the experiment daemon (see ../shared/design/server.md), in rooms: each a folder and a
# library needlerl_server_ROOM, using only the rooms it names below (and base/, sim/, learner/).
# This table is the one declaration of the order: each room links the rooms it names, and the test
# server.rooms (tests/server/rooms_check.cmake) fails when a file of a room includes a header of a
# room it does not name. Bottom first; a room names only rooms above it in the list.
set(needlerl_server_rooms
  "common:"                                      # log, files, data paths, timestamps, messages
  "store:common"                                 # SQLite, the job queue, the results store
  "http:common store"                            # cpp-httplib and HTTP itself, no route of ours
  "jobs:common store"                            # specs, the runner seam, queue policy, reports
  "exec:common store jobs"                       # one attempt, the worker pool, Slurm
  "study:common store jobs"                      # export-study, the paper's figures and table
  "api:common store http jobs exec"              # the routes: REST API, worker protocol, /metrics
  "cli:common store http jobs exec study api")   # the subcommands: serve, run, work, report, ...

add_library(needlerl_server INTERFACE)
set(needlerl_server_declared "")
set(needlerl_server_room_lines "")
foreach(entry IN LISTS needlerl_server_rooms)
  string(REPLACE ":" ";" parts "${entry}")
  list(GET parts 0 room)
  list(LENGTH parts n)
  set(uses "")
  if(n GREATER 1)
    list(GET parts 1 uses_text)
    separate_arguments(uses UNIX_COMMAND "${uses_text}")
  endif()
  foreach(used IN LISTS uses)
    if(NOT used IN_LIST needlerl_server_declared)
      message(FATAL_ERROR "server room ${room} uses ${used}, which is not declared above it")
    endif()
  endforeach()
  add_subdirectory(${room})
  target_include_directories(needlerl_server_${room} PUBLIC ${PROJECT_SOURCE_DIR})
  list(TRANSFORM uses PREPEND needlerl_server_ OUTPUT_VARIABLE used_targets)
  target_link_libraries(needlerl_server_${room} PUBLIC needlerl_base ${used_targets})
  needlerl_use_pch(needlerl_server_${room} needlerl_pch_lib)
  set_target_properties(needlerl_server_${room} PROPERTIES UNITY_BUILD ${NEEDLERL_UNITY})
  if(NEEDLERL_SANITIZE)
    # Built for the tests that link it (../CMakeLists.txt).
    set_target_properties(needlerl_server_${room} PROPERTIES EXCLUDE_FROM_ALL ON)
  endif()
  target_link_libraries(needlerl_server INTERFACE needlerl_server_${room})
  list(APPEND needlerl_server_declared ${room})
  string(APPEND needlerl_server_room_lines "${room}:${uses_text}\n")
  unset(uses_text)
endforeach()
# The table as the include-direction test reads it: one line "ROOM:USED USED ...", bottom first.
file(CONFIGURE OUTPUT "${CMAKE_CURRENT_BINARY_DIR}/rooms.txt" CONTENT "${needlerl_server_room_lines}")
set(NEEDLERL_SERVER_ROOMS_FILE "${CMAKE_CURRENT_BINARY_DIR}/rooms.txt" PARENT_SCOPE)
