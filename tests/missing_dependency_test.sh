#!/usr/bin/env bash
# Configures the project with one dependency hidden and checks that CMake stops with an error
# naming the Debian package to install.
#   missing_dependency_test.sh SOURCE_DIR
set -euo pipefail
src="$1"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

expect_missing() {  # expect_missing PACKAGE [env/cmake args...]
  local package="$1"; shift
  local out
  if out=$(env "$@" 2>&1); then
    echo "FAIL: configure succeeded with $package hidden"; exit 1
  fi
  if ! tr -s " \n" "  " <<<"$out" | grep -q "apt-get install $package"; then
    echo "FAIL: error does not name $package:"; echo "$out" | tail -20; exit 1
  fi
  echo "ok: hidden $package -> error names it"
}

# pkg-config finds nothing: ODE is the first pkg-config dependency, so its package is named.
expect_missing libode-dev PKG_CONFIG_LIBDIR="$work/empty" \
  cmake -S "$src" -B "$work/b1" -DNEEDLERL_BUILD_TESTS=OFF
# A CMake-config package disabled.
expect_missing libcli11-dev cmake -S "$src" -B "$work/b2" -DNEEDLERL_BUILD_TESTS=OFF \
  -DCMAKE_DISABLE_FIND_PACKAGE_CLI11=ON
expect_missing libeigen3-dev cmake -S "$src" -B "$work/b3" -DNEEDLERL_BUILD_TESTS=OFF \
  -DCMAKE_DISABLE_FIND_PACKAGE_Eigen3=ON
expect_missing libvalijson-dev cmake -S "$src" -B "$work/b4" -DNEEDLERL_BUILD_TESTS=OFF \
  -DCMAKE_DISABLE_FIND_PACKAGE_valijson=ON
expect_missing libspdlog-dev cmake -S "$src" -B "$work/b5" -DNEEDLERL_BUILD_TESTS=OFF \
  -DCMAKE_DISABLE_FIND_PACKAGE_spdlog=ON
