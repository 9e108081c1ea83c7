# Every dependency is a Debian package found on the system; nothing is vendored.
# A missing one stops the configure step with the package to install.
find_package(PkgConfig QUIET)

macro(needlerl_missing what package)
  message(FATAL_ERROR
    "needlerl: ${what} not found. Install the Debian package: apt-get install ${package}\n"
    "(or run deploy/setup.sh, which installs everything needlerl needs)")
endmacro()

if(NOT PKG_CONFIG_FOUND)
  needlerl_missing("pkg-config" "pkg-config")
endif()

find_package(Threads REQUIRED)

pkg_check_modules(ODE QUIET IMPORTED_TARGET ode)
if(NOT ODE_FOUND)
  needlerl_missing("ODE (Open Dynamics Engine)" "libode-dev")
endif()

find_package(Eigen3 3.3 QUIET NO_MODULE)
if(NOT Eigen3_FOUND)
  needlerl_missing("Eigen 3" "libeigen3-dev")
endif()

pkg_check_modules(SQLITE3 QUIET IMPORTED_TARGET sqlite3)
if(NOT SQLITE3_FOUND)
  needlerl_missing("SQLite 3" "libsqlite3-dev")
endif()

pkg_check_modules(HTTPLIB QUIET IMPORTED_TARGET cpp-httplib)
if(NOT HTTPLIB_FOUND)
  needlerl_missing("cpp-httplib" "libcpp-httplib-dev")
endif()

# zlib: the dashboard's files are served gzip-compressed (server/http/static_files.h); it comes with
# cpp-httplib's own compression support.
pkg_check_modules(ZLIB QUIET IMPORTED_TARGET zlib)
if(NOT ZLIB_FOUND)
  needlerl_missing("zlib" "zlib1g-dev")
endif()

# The learner's float32 products, and the GEMM yardstick of its benchmark.
pkg_check_modules(OPENBLAS QUIET IMPORTED_TARGET openblas)
if(NOT OPENBLAS_FOUND)
  needlerl_missing("OpenBLAS" "libopenblas-dev")
endif()

find_package(nlohmann_json 3 QUIET)
if(NOT nlohmann_json_FOUND)
  needlerl_missing("nlohmann-json" "nlohmann-json3-dev")
endif()

# The validator of submitted job specs against schema/*.schema.json (header-only).
find_package(valijson QUIET)
if(NOT valijson_FOUND)
  needlerl_missing("valijson (JSON Schema validator)" "libvalijson-dev")
endif()

find_package(CLI11 QUIET)
if(NOT CLI11_FOUND)
  needlerl_missing("CLI11" "libcli11-dev")
endif()

# The daemon's log (server/common/log.h); Debian's build is compiled against its libfmt.
find_package(spdlog 1.10 QUIET)
if(NOT spdlog_FOUND)
  needlerl_missing("spdlog" "libspdlog-dev")
endif()

pkg_check_modules(OPENSSL QUIET IMPORTED_TARGET openssl)
if(NOT OPENSSL_FOUND)
  needlerl_missing("OpenSSL (for sha256)" "libssl-dev")
endif()

if(NEEDLERL_BUILD_TESTS)
  find_package(GTest QUIET)
  if(NOT GTest_FOUND)
    needlerl_missing("GoogleTest" "libgtest-dev libgmock-dev")
  endif()
endif()

set(NEEDLERL_ODE_VERSION "${ODE_VERSION}")
