#!/usr/bin/env bash
# The command line's conventions (issue 28): one exit-code table in --help; messages naming the
# unknown subcommand or the bad value; --version with the libraries and the kernels; a config
# file and environment variables behind the options (the command line first); the default data
# directory of a user (XDG) and of the service ($STATE_DIRECTORY); a warning when the dashboard
# is missing. Usage: cli_conventions_test.sh PATH/TO/needlerl
set -euo pipefail
bin=$(realpath "$1")
work=$(mktemp -d "${TMPDIR:-/tmp}/needlerl-cli.XXXXXX")
pid=""
cleanup() {
  if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then kill -KILL "$pid" 2>/dev/null || true; fi
  rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
# run CODE ARGS...: the binary's stdout and stderr in $out; fails unless it exits CODE.
run() {
  local want=$1 rc=0
  shift
  out=$("$bin" "$@" 2>&1) || rc=$?
  [ "$rc" = "$want" ] || fail "needlerl $*: exit $rc, expected $want: $out"
}
has() { grep -qF -- "$1" <<<"$out" || fail "no '$1' in: $out"; }

# The exit-code table, in --help, with every code the commands use.
run 0 --help
for code in 0 1 2 3 4 5 65 66 69 74 75 77 78; do
  grep -qE "^  $code +[a-z]" <<<"$out" || fail "--help's exit table lacks $code: $out"
done
has "Exit status (every subcommand):"
for sub in serve run eval bench work export-study report job version; do
  run 0 "$sub" --help
  has "Exit status"
done
run 0 job submit --help
has "--dry-run"
has "Exit status: the table in \`needlerl --help\`."

# Usage errors: 2, naming what is wrong, for every subcommand.
run 2 frobnicate
has "needlerl: unknown subcommand 'frobnicate'; it must be serve, run, eval, bench, work, export-study, report, job or version"
run 2 job frobnicate
has "needlerl job: unknown subcommand 'frobnicate'; it must be submit, list,"
run 2 serve --workers x
has "needlerl serve: --workers: must be an integer in [0, 256], got 'x'"
run 2 serve --log-level loud
has "--log-level: must be trace, debug, info, warn, error or off, got 'loud'"
run 2 bench gpu
has "must be sim, learner or server, got 'gpu'"
run 2 run
has "needlerl run: spec is required"
run 2 job wait
has "needlerl job wait: id is required"
run 2 job status 0
has "id: must be an integer in [1, 9223372036854775807], got '0'"
run 2 eval x.ckpt --episodes 0
has "--episodes: must be an integer in [1, 100000], got '0'"

# --version as `needlerl version`: the libraries and the kernel path.
run 0 --version
has "needlerl 0.1.0"
for lib in ODE Eigen OpenBLAS SQLite cpp-httplib nlohmann-json spdlog CLI11 OpenSSL; do has "  $lib"; done
grep -qE "^  kernels +[a-z0-9+-]+ \(cpu: " <<<"$out" || fail "--version has no kernel path: $out"
version=$out
run 0 version
[ "$out" = "$version" ] || fail "--version and version differ"

# serve_until_listening LOG ARGS...: starts the daemon, waits for its port, stops it; the log.
serve_until_listening() {
  local log=$1
  shift
  "$bin" serve "$@" >"$log" 2>&1 &
  pid=$!
  for _ in $(seq 1 300); do
    grep -q 'listening on http://' "$log" && break
    kill -0 "$pid" 2>/dev/null || fail "the daemon exited: $(cat "$log")"
    sleep 0.1
  done
  grep -q 'listening on http://' "$log" || fail "the daemon did not start: $(cat "$log")"
  kill -TERM "$pid"
  wait "$pid" || true
  pid=""
}

# A config file's [serve] section, the environment, the command line: the first that names a
# value wins (command line, then config file, then environment).
cat >"$work/config.toml" <<EOF
[serve]
listen = "127.0.0.1:0"
data = "$work/from-config"
workers = 1
EOF
export HOME="$work/home" XDG_DATA_HOME="$work/xdg" XDG_CONFIG_HOME="$work/xdg-config"
NEEDLERL_CONFIG="$work/config.toml" serve_until_listening "$work/a.log" --web "$work/none"
grep -q "data in $work/from-config" "$work/a.log" || fail "the config file's data: $(cat "$work/a.log")"
grep -q "with 1 worker(s)" "$work/a.log" || fail "the config file's workers: $(cat "$work/a.log")"
NEEDLERL_CONFIG="$work/config.toml" NEEDLERL_DATA="$work/from-env" \
  serve_until_listening "$work/b.log" --data "$work/from-flag"
grep -q "data in $work/from-flag" "$work/b.log" || fail "the flag did not win: $(cat "$work/b.log")"
NEEDLERL_LISTEN=127.0.0.1:0 NEEDLERL_DATA="$work/from-env" NEEDLERL_WORKERS=1 \
  serve_until_listening "$work/c.log"
grep -q "data in $work/from-env" "$work/c.log" || fail "NEEDLERL_DATA: $(cat "$work/c.log")"
# The user's config file is read when it exists.
mkdir -p "$XDG_CONFIG_HOME/needlerl"
cp "$work/config.toml" "$XDG_CONFIG_HOME/needlerl/config.toml"
serve_until_listening "$work/d.log"
grep -q "data in $work/from-config" "$work/d.log" || fail "the user's config.toml: $(cat "$work/d.log")"
rm "$XDG_CONFIG_HOME/needlerl/config.toml"
run 78 serve --config "$work/absent.toml"
has "config file"
NEEDLERL_CONFIG="$work/absent.toml" run 78 version
has "NEEDLERL_CONFIG: no file '$work/absent.toml'"
printf '[serve]\nlisten_on = "127.0.0.1:0"\n' >"$work/typo.toml"
run 78 serve --config "$work/typo.toml"
has "listen_on"

# Default data directories: a user's under XDG_DATA_HOME, the service's in $STATE_DIRECTORY.
serve_until_listening "$work/e.log" --listen 127.0.0.1:0
grep -q "data in $XDG_DATA_HOME/needlerl" "$work/e.log" || fail "the user's default data: $(cat "$work/e.log")"
STATE_DIRECTORY="$work/state" serve_until_listening "$work/f.log" --listen 127.0.0.1:0
grep -q "data in $work/state" "$work/f.log" || fail "the service's default data: $(cat "$work/f.log")"
[ -f "$work/state/needlerl.db" ] || fail "no database in \$STATE_DIRECTORY"
[ ! -e var ] || fail "a ./var appeared"

# A missing dashboard is a warning at start; the build tree's binary finds the source's.
grep -q "dashboard is not installed: no index.html in '$work/none'" "$work/a.log" ||
  fail "no warning for a missing dashboard: $(cat "$work/a.log")"
grep -q "dashboard is not installed" "$work/e.log" && fail "a build tree's daemon warned: $(cat "$work/e.log")"
echo "cli conventions: all checks passed"
