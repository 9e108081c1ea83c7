#!/usr/bin/env bash
# A fresh clone (the repository's files, without web/node_modules: `npm ci` has not run)
# configures, but installing or packaging it fails, naming deploy/setup.sh: the dashboard's
# libraries can no longer be left out of a package silently.
#   fresh_clone_test.sh SOURCE_DIR
# The clone is the working tree's tracked and untracked-but-not-ignored files (what `git clone`
# of a commit of them gives); it is configured without tests, and not built.
set -euo pipefail
src=$(cd "$1" && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

(cd "$src" && git ls-files -z --cached --others --exclude-standard) |
  (cd "$src" && tar --null -T - -cf -) | tar -xf - -C "$work" --one-top-level=clone
[ ! -e "$work/clone/web/node_modules" ] || fail "the copy has web/node_modules"
cmake -S "$work/clone" -B "$work/build" -G Ninja -DNEEDLERL_BUILD_TESTS=OFF >"$work/configure.log" 2>&1 ||
  { tail -20 "$work/configure.log"; fail "the fresh clone does not configure"; }
if out=$(cmake --install "$work/build" --prefix "$work/prefix" 2>&1); then
  fail "installing without web/node_modules succeeded"
fi
tr -s ' \n' '  ' <<<"$out" | grep -q "web/node_modules/uplot/dist is missing.*run deploy/setup.sh" ||
  fail "the install error does not name the library and deploy/setup.sh: $out"
echo "ok: without web/node_modules the install stops: $(grep -o 'web/node_modules/[^ ]* is missing' <<<"$out" | head -1)"
