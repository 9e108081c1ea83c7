#!/usr/bin/env bash
# Formats project sources: C++ with clang-format, the dashboard's JavaScript (web/js, its browser
# tests) with prettier, both from the files' own configuration (.clang-format, web/.prettierrc.json);
# with --check, fails (and lists files) on any difference, and on any finding of eslint
# (web/eslint.config.js: its recommended rules, functions of at most 60 lines). prettier and
# eslint come from web/'s lockfile (npm ci, deploy/setup.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
mapfile -t files < <(git ls-files -co --exclude-standard -- 'base/*' 'sim/*' 'learner/*' 'server/*' 'client/*' 'tests/*' \
  | grep -E '\.(cc|h)$' | while read -r f; do [ -f "$f" ] && echo "$f"; done)
mapfile -t js < <(git ls-files -co --exclude-standard -- 'web/js/*.js' 'web/eslint.config.js' 'tests/browser/*.mjs' \
  | while read -r f; do [ -f "$f" ] && echo "$f"; done)
bin=web/node_modules/.bin
if [ ${#js[@]} -gt 0 ] && [ ! -x "$bin/prettier" ]; then
  echo "format.sh: $bin/prettier is missing (run deploy/setup.sh, or npm ci in web/)" >&2
  exit 1
fi
prettier=("$bin/prettier" --config web/.prettierrc.json)
if [ "${1:-}" = "--check" ]; then
  bad=()
  if [ ${#files[@]} -gt 0 ]; then
    # One clang-format for every file (a process per file costs 20 times the CPU): --dry-run
    # reports each difference as "FILE:LINE:COL: error: code should be clang-formatted".
    out=$(clang-format --style=file --dry-run -Werror "${files[@]}" 2>&1) && status=0 || status=$?
    mapfile -t bad < <(grep -o '^[^:]*:[0-9]*:[0-9]*: error: code should be clang-formatted' \
                         <<<"$out" | cut -d: -f1 | sort -u)
    if [ "$status" -ne 0 ] && [ ${#bad[@]} -eq 0 ]; then
      echo "format.sh: clang-format failed (exit $status):" >&2
      echo "$out" >&2
      exit 1
    fi
  fi
  if [ ${#js[@]} -gt 0 ]; then
    mapfile -t -O "${#bad[@]}" bad < <("${prettier[@]}" --list-different "${js[@]}" || true)
  fi
  if [ ${#bad[@]} -gt 0 ]; then
    echo "format.sh: these files differ from clang-format or prettier (run deploy/format.sh):" >&2
    printf '  %s\n' "${bad[@]}" >&2
    exit 1
  fi
  [ ${#js[@]} -eq 0 ] || "$bin/eslint" -c web/eslint.config.js --max-warnings 0 "${js[@]}"
else
  [ ${#files[@]} -eq 0 ] || clang-format --style=file -i "${files[@]}"
  [ ${#js[@]} -eq 0 ] || "${prettier[@]}" --log-level warn --write "${js[@]}"
fi
