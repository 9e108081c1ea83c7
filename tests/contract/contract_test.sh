#!/usr/bin/env bash
# The OpenAPI document as third-party tools read it (issue 28), with the npm packages of
# tests/server/package-lock.json (deploy/setup.sh runs npm ci there):
#   1. the file in the repository, and the copy a real daemon serves saved to a file, each pass
#      `redocly lint` (its recommended rules) and `spectral lint` (spectral:oas) with 0 errors;
#   2. openapi-typescript makes a client's types from the saved copy, `tsc --strict` compiles
#      client.mts against them, and node runs it against the daemon (a prior trained, its result
#      read through the types).
# Usage: contract_test.sh PATH/TO/needlerl SOURCE_DIR
set -euo pipefail

# shellcheck source=tests/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/../lib.sh"
bin=$(realpath "$1")
src=$(realpath "$2")
modules="$src/tests/server/node_modules"
[ -x "$modules/.bin/redocly" ] || { echo "FAIL: $modules has no redocly: run deploy/setup.sh" >&2; exit 1; }
new_workspace contract
fail_logs=("$work/daemon.log")
cleanup() {
  if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then kill -TERM "$pid" 2>/dev/null || true; fi
  rm -rf "$work"
}
trap cleanup EXIT
# No telemetry, no update checks: the tools talk to nothing but the daemon.
export REDOCLY_TELEMETRY=off REDOCLY_SUPPRESS_UPDATE_NOTICE=true SCARF_ANALYTICS=false
export NO_UPDATE_NOTIFIER=1 DO_NOT_TRACK=1

# lint NAME FILE: both linters on FILE; fails on any error, prints the counts.
lint() {
  local name=$1 file=$2 errors warnings
  "$modules/.bin/redocly" lint "$file" --format=json >"$work/$name.redocly.out" 2>"$work/$name.redocly.err" ||
    true
  errors=$(jq '[.problems[] | select(.severity == "error")] | length' "$work/$name.redocly.out") ||
    fail "redocly lint $file printed no report: $(tail -5 "$work/$name.redocly.err")"
  warnings=$(jq '[.problems[] | select(.severity == "warn")] | length' "$work/$name.redocly.out")
  echo "redocly lint $name: $errors errors, $warnings warnings"
  [ "$errors" -eq 0 ] || fail "redocly lint $file: $(jq -c '[.problems[] | select(.severity == "error") | {ruleId, message, location: .location[0].pointer}]' "$work/$name.redocly.out")"
  printf 'extends: ["spectral:oas"]\n' >"$work/spectral.yaml"
  "$modules/.bin/spectral" lint --ruleset "$work/spectral.yaml" --format json --fail-severity error \
    --output "$work/$name.spectral.out" "$file" >/dev/null 2>"$work/$name.spectral.err" || true
  [ -s "$work/$name.spectral.out" ] || fail "spectral lint $file printed no report: $(tail -5 "$work/$name.spectral.err")"
  errors=$(jq '[.[] | select(.severity == 0)] | length' "$work/$name.spectral.out")
  warnings=$(jq '[.[] | select(.severity == 1)] | length' "$work/$name.spectral.out")
  echo "spectral lint $name: $errors errors, $warnings warnings"
  [ "$errors" -eq 0 ] || fail "spectral lint $file: $(jq -c '[.[] | select(.severity == 0) | {code, message, path: (.path | join("."))}]' "$work/$name.spectral.out")"
}

lint repository "$src/server/api/openapi.json"

start_daemon "$work/daemon.log" --listen 127.0.0.1:0 --data "$work/data" --web "$work/web" \
  --token-file "$work/token" --workers 1
url="http://127.0.0.1:$port"
# Saved where nothing else of the source tree or the daemon is.
mkdir "$work/saved"
curl -sSf -H "Authorization: Bearer $token" "$url/api/v1/openapi.json" -o "$work/saved/openapi.json" ||
  fail "GET /api/v1/openapi.json failed"
cmp -s "$work/saved/openapi.json" "$src/server/api/openapi.json" ||
  fail "the daemon serves another document than server/api/openapi.json (rebuild?)"
lint saved "$work/saved/openapi.json"

mkdir "$work/client"
"$modules/.bin/openapi-typescript" "$work/saved/openapi.json" -o "$work/client/api.ts" \
  >"$work/openapi-typescript.out" 2>&1 || fail "openapi-typescript: $(tail -5 "$work/openapi-typescript.out")"
cp "$(dirname "${BASH_SOURCE[0]}")/client.mts" "$work/client/"
"$modules/.bin/tsc" --strict --noEmit false --target es2022 --module nodenext \
  --moduleResolution nodenext --lib es2022,dom --types node --typeRoots "$modules/@types" \
  --outDir "$work/client/out" "$work/client/client.mts" >"$work/tsc.out" 2>&1 ||
  fail "tsc --strict: $(head -20 "$work/tsc.out")"
node "$work/client/out/client.mjs" "$url" "$token" >"$work/client.out" 2>&1 ||
  fail "the typed client: $(cat "$work/client.out")"
cat "$work/client.out"
echo "contract: 2 documents linted, the typed client ran"
