#!/usr/bin/env bash
# The first of the README's two commands: install what is missing, build, start the daemon.
#   deploy/serve.sh [needlerl serve flags...]   (default: --listen 127.0.0.1:8080 --data ./var)
set -euo pipefail
cd "$(dirname "$0")/.."
deploy/setup.sh
# Only the daemon and the libraries it links, not the tests.
deploy/build.sh release needlerl
exec build/release/needlerl serve --listen 127.0.0.1:8080 --data ./var --web web "$@"
