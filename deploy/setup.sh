#!/usr/bin/env bash
# Installs what needlerl needs on Debian 12, and nothing when all is there (quiet, idempotent).
#   deploy/setup.sh            build tools, libraries, curl/jq, Node.js, chromium, qemu-user, npm packages
#   deploy/setup.sh --slurm    also slurm-wlm and munge (for the tests labelled slurm)
#   deploy/setup.sh --apt      only the Debian packages (what a build needs)
#   deploy/setup.sh --npm      only the npm packages (what the tests and the package need), whose
#                              download deploy/test.sh overlaps with the build
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(
  g++ cmake ninja-build pkg-config git
  libode-dev libeigen3-dev libsqlite3-dev libcpp-httplib-dev zlib1g-dev nlohmann-json3-dev libvalijson-dev libcli11-dev libopenblas-dev
  libspdlog-dev
  libgtest-dev libgmock-dev libssl-dev
  clang-format clang-tidy
  curl jq sqlite3 chromium python3-prometheus-client
  prometheus  # for promtool (server_metrics_test: promtool check metrics)
  # the package tests (lintian; dpkg-shlibdeps for cpack; systemd-analyze) and e2e.systemd
  lintian dpkg-dev systemd python3
  qemu-user  # runs the portable binary as a CPU without AVX-512 (tests/isa_haswell_test.sh)
)
apt=1
npm=1
for arg in "$@"; do
  case "$arg" in
    --slurm) packages+=(slurm-wlm munge) ;;
    --apt) npm=0 ;;
    --npm) apt=0 ;;
    *) echo "setup.sh: unknown option '$arg' (expected --slurm, --apt or --npm)" >&2; exit 2 ;;
  esac
done
# Node.js may come from another source than Debian (with its own npm); only ask Debian when absent.
command -v node >/dev/null 2>&1 || packages+=(nodejs)
command -v npm >/dev/null 2>&1 || packages+=(npm)

missing=()
if ((apt)); then
  for p in "${packages[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
fi

if [ ${#missing[@]} -gt 0 ]; then
  echo "setup.sh: installing ${missing[*]}"
  sudo_cmd=""
  [ "$(id -u)" -eq 0 ] || sudo_cmd="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $sudo_cmd apt-get update -qq
  $sudo_cmd apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
  # Only its promtool is wanted: where systemd started the Prometheus server this just installed,
  # stop it and keep it from starting at boot.
  if [[ " ${missing[*]} " == *" prometheus "* ]] && [ -d /run/systemd/system ]; then
    $sudo_cmd systemctl disable --now prometheus.service >/dev/null 2>&1 || true
  fi
fi

((npm)) || exit 0
# npm_ci DIR: `npm ci` in DIR from its committed lockfile, unless node_modules already holds it.
npm_ci() {
  local stamp=$1/node_modules/.needlerl-lock
  [ -f "$1/package-lock.json" ] || return 0
  if [ ! -f "$stamp" ] || ! cmp -s "$1/package-lock.json" "$stamp"; then
    echo "setup.sh: npm ci in $1/"
    (cd "$1" && npm ci --no-audit --no-fund --loglevel=error >/dev/null)
    cp "$1/package-lock.json" "$stamp"
  fi
}
# The dashboard's libraries and the browser test's driver; the JSON Schema validator of the spec
# agreement test and the OpenAPI linters, openapi-typescript and tsc of the contract test
# (tests/contract): both at once (each mostly waits on the registry).
npm_ci web &
web=$!
npm_ci tests/server
wait "$web"
