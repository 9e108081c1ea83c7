# base: what every library shares, below sim (header-only): base/status.h, the one error type
# (Status, Result) and the one table of error codes.
add_library(needlerl_base INTERFACE)
target_include_directories(needlerl_base INTERFACE ${PROJECT_SOURCE_DIR})
