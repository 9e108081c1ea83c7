#!/usr/bin/env bash
# Installs what needlerl needs on Debian 12, and nothing when all is there (quiet, idempotent).
#   deploy/setup.sh            build tools, libraries, curl/jq, Node.js, chromium, qemu-user, npm packages
#   deploy/setup.sh --slurm    also slurm-wlm and munge (for the tests labelled slurm)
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
for arg in "$@"; do
  case "$arg" in
    --slurm) packages+=(slurm-wlm munge) ;;
    *) echo "setup.sh: unknown option '$arg' (expected --slurm)" >&2; exit 2 ;;
  esac
done
# Node.js may come from another source than Debian (with its own npm); only ask Debian when absent.
command -v node >/dev/null 2>&1 || packages+=(nodejs)
command -v npm >/dev/null 2>&1 || packages+=(npm)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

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

# The dashboard's libraries and the browser test's driver, from the committed lockfile.
if [ -f web/package-lock.json ]; then
  stamp=web/node_modules/.needlerl-lock
  if [ ! -f "$stamp" ] || ! cmp -s web/package-lock.json "$stamp"; then
    echo "setup.sh: npm ci in web/"
    (cd web && npm ci --no-audit --no-fund --loglevel=error >/dev/null)
    cp web/package-lock.json "$stamp"
  fi
fi
# The JSON Schema validator of the spec agreement test, and the OpenAPI linters, openapi-typescript
# and tsc of the contract test (tests/contract), from their committed lockfile.
stamp=tests/server/node_modules/.needlerl-lock
if [ ! -f "$stamp" ] || ! cmp -s tests/server/package-lock.json "$stamp"; then
  echo "setup.sh: npm ci in tests/server/"
  (cd tests/server && npm ci --no-audit --no-fund --loglevel=error >/dev/null)
  cp tests/server/package-lock.json "$stamp"
fi
