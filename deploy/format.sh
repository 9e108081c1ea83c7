#!/usr/bin/env bash
# Formats project sources with clang-format; with --check, fails (and lists files) on any difference.
set -euo pipefail
cd "$(dirname "$0")/.."
mapfile -t files < <(git ls-files -co --exclude-standard -- 'base/*' 'sim/*' 'learner/*' 'server/*' 'tests/*' \
  | grep -E '\.(cc|h)$' | while read -r f; do [ -f "$f" ] && echo "$f"; done)
[ ${#files[@]} -gt 0 ] || exit 0
if [ "${1:-}" = "--check" ]; then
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
  if [ ${#bad[@]} -gt 0 ]; then
    echo "format.sh: these files differ from clang-format (run deploy/format.sh):" >&2
    printf '  %s\n' "${bad[@]}" >&2
    exit 1
  fi
else
  clang-format --style=file -i "${files[@]}"
fi
