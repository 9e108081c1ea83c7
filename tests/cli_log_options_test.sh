#!/usr/bin/env bash
# `needlerl serve`'s log options: a --log-format or --log-level it does not know is refused before
# anything starts, with a message naming the option and the values it takes; under journald the
# text lines carry their priority instead of a timestamp.
#   cli_log_options_test.sh NEEDLERL
set -uo pipefail
bin="$1"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# expect_refused OPTION VALUE ALLOWED...: serve exits non-zero, naming OPTION and each ALLOWED.
expect_refused() {
  local option=$1 value=$2 out status
  shift 2
  out=$(cd "$work" && "$bin" serve --listen 127.0.0.1:0 --data "$work/data" "$option" "$value" 2>&1)
  status=$?
  [ "$status" -ne 0 ] || { echo "FAIL: $option $value accepted"; exit 1; }
  grep -q -- "$option" <<<"$out" || { echo "FAIL: the error does not name $option: $out"; exit 1; }
  for allowed in "$@"; do
    grep -qw -- "$allowed" <<<"$out" || { echo "FAIL: the error does not name $allowed: $out"; exit 1; }
  done
  [ ! -e "$work/data" ] || { echo "FAIL: serve created its data directory first"; exit 1; }
  echo "ok: $option $value -> $out"
}

expect_refused --log-format yaml text json
expect_refused --log-level verbose trace debug info warn error off

# With stderr on journald's stream ($JOURNAL_STREAM names its device and inode; here a file
# stands in for it), text lines lose the timestamp journald adds and start with their priority.
log="$work/journal.log"
: >"$log"
JOURNAL_STREAM="$(stat -c '%d:%i' "$log")" "$bin" serve --listen 127.0.0.1:0 --data "$work/jdata" \
  --workers 1 --web "$work" 2>>"$log" &
pid=$!
for _ in $(seq 1 300); do
  grep -q 'listening on' "$log" && break
  kill -0 "$pid" 2>/dev/null || { echo "FAIL: daemon exited: $(cat "$log")"; exit 1; }
  sleep 0.1
done
kill -TERM "$pid"
wait "$pid"
grep -q '^<6>info listening on http://127.0.0.1:[0-9]' "$log" ||
  { echo "FAIL: no '<6>info listening on' line:"; cat "$log"; exit 1; }
if grep -q '^<6>[0-9]\{4\}-' "$log"; then echo "FAIL: a journald line kept its timestamp"; exit 1; fi
echo "ok: journald lines: $(head -1 "$log")"
