#!/usr/bin/env bash
# `needlerl job ...` against a real daemon (issue 28): every subcommand, its output and its exit
# code (base/exit_codes.h). The daemon runs on a free loopback port with a token and one worker;
# the client finds both through NEEDLERL_URL and NEEDLERL_TOKEN_FILE, or --url and --token-file.
# A restart of the daemon under `job logs -f` checks that the follower resumes with Last-Event-ID
# (no line twice). Usage: client_e2e.sh PATH/TO/needlerl
set -euo pipefail

# shellcheck source=tests/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/../lib.sh"
bin=$(realpath "$1")
new_workspace client
fail_logs=("$work/daemon.*.log" "$work/out" "$work/err")
follower=""
cleanup() {
  [ -n "$follower" ] && kill "$follower" 2>/dev/null || true
  if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then kill -KILL "$pid" 2>/dev/null || true; fi
  rm -rf "$work"
}
trap cleanup EXIT
step() { echo "== [${SECONDS} s] $*"; }

# nj ARGS...: `needlerl job ARGS` with stdout in $work/out, stderr in $work/err; $rc its exit.
nj() {
  set +e
  "$bin" job "$@" >"$work/out" 2>"$work/err"
  rc=$?
  set -e
}
# expect CODE ARGS...: nj ARGS, failing unless it exits CODE.
expect() {
  local want=$1
  shift
  nj "$@"
  [ "$rc" = "$want" ] || fail "needlerl job $*: exit $rc, expected $want: $(cat "$work/out" "$work/err")"
}
out_has() { grep -qE -- "$1" "$work/out" || fail "stdout of the last command lacks /$1/: $(cat "$work/out")"; }
err_has() { grep -qE -- "$1" "$work/err" || fail "stderr of the last command lacks /$1/: $(cat "$work/err")"; }
spec() { printf '%s\n' "$2" >"$work/$1.json"; echo "$work/$1.json"; }
state_of() { "$bin" job status "$1" --json | jq -r .state; }
wait_state() {
  local id=$1 want=$2 start=$SECONDS
  until [ "$(state_of "$id")" = "$want" ]; do
    [ $((SECONDS - start)) -lt 120 ] || fail "job $id is $(state_of "$id"), not $want, after 120 s"
    sleep 0.2
  done
}

start_daemon "$work/daemon.1.log" --listen 127.0.0.1:0 --data "$work/data" --web "$work/web" \
  --token-file "$work/token" --workers 1
url="http://127.0.0.1:$port"

step "connection: no daemon, no token, a bad URL"
# A port nothing listens on (this daemon's, plus one, is not bound by it): retried, then 69.
expect 69 list --url "http://127.0.0.1:1" --token-file "$work/token"
err_has "cannot reach the daemon at http://127.0.0.1:1"
expect 77 list --url "$url"
err_has "Bearer .*\(pass --token-file"
expect 2 list --url "ftp://nowhere" --token-file "$work/token"
err_has "^needlerl job list: --url: must be http"
export NEEDLERL_URL="$url" NEEDLERL_TOKEN_FILE="$work/token"

step "submit --wait: a short smoke prior, exactly its steps"
prior_spec=$(spec prior '{"kind": "prior", "name": "client prior", "preset": "smoke",
  "config": {"total_steps": 3010, "preload_steps": 500, "eval_every": 1000, "checkpoint_every": 1000}}')
expect 0 submit "$prior_spec" --wait
out_has "^job 1 submitted: prior, (queued|running), \"client prior\"$"
out_has "^job 1 succeeded$"
expect 0 status 1
out_has "^job 1  prior  succeeded  \"client prior\"$"
out_has "progress +3010/3010 \(100%\)"
out_has "attempts +1 of 3"
expect 0 status 1 --json
[ "$(jq -r '.progress.steps_done' "$work/out")" = 3010 ] || fail "status --json: $(cat "$work/out")"

step "submit: bad input never reaches the queue"
expect 65 submit "$(spec bad '{"kind": "prior", "seed": -4}')"
err_has "^needlerl job submit: seed: "
printf '{"kind": "prior",' >"$work/broken.json"
expect 65 submit "$work/broken.json"
err_has "'$work/broken.json' is not a JSON spec: parse error"
expect 66 submit "$work/absent.json"
err_has "cannot read the spec file '$work/absent.json'"
expect 0 list --json
[ "$(jq '.jobs | length' "$work/out")" = 1 ] || fail "a refused submission made a job: $(cat "$work/out")"

step "submit --dry-run: the expansion and the estimate, nothing stored"
study_spec=$(spec study '{"kind": "ablation", "preset": "smoke", "prior": {"job": 1},
  "variants": ["ours", "her"], "seeds": [0],
  "config": {"total_steps": 1200, "preload_steps": 600, "eval_every": 1200, "checkpoint_every": 1200}}')
expect 0 submit "$study_spec" --dry-run --json
jq -e '.dry_run == true and .stored == false and (.runs | length) == 2 and .totals.env_steps == 2400
       and .totals.updates == (.runs | map(.updates) | add) and .estimate.core_hours > 0
       and ([.runs[].priced_from] | unique) == ["calibration"]
       and .estimate.wall_s > 0 and .estimate.parallel == 1 and (.runs[0].spec.variant == "ours")' \
  "$work/out" >/dev/null || fail "dry run: $(cat "$work/out")"
expect 0 submit "$study_spec" --dry-run --parallel 2
out_has "^dry run \(nothing was stored\): 2 run\(s\)$"
out_has "^estimate +[0-9.e+-]+ core-hours \([0-9.]+s of one core\) on the daemon's machine; wall [0-9.]+s on 2 worker\(s\)$"
out_has "^  0 +target +ours +0 +1200 +[0-9]+ +[0-9.e+-]+ +calibration$"
expect 0 list --json
[ "$(jq '.jobs | length' "$work/out")" = 1 ] || fail "a dry run stored a job: $(cat "$work/out")"

step "submit - (standard input), report of the finished study"
set +e
"$bin" job submit - --wait <"$study_spec" >"$work/out" 2>"$work/err"
rc=$?
set -e
[ "$rc" = 0 ] || fail "submit - --wait: exit $rc: $(cat "$work/out" "$work/err")"
out_has "^job 2 submitted: ablation"
out_has "^job 2 succeeded$"
expect 0 report 2
out_has "^\| variant \| seeds \| peak of mean success"
out_has "^\| ours \| 1/1 \| [0-9.]+ "
out_has "^\| her \| 1/1 \| "
expect 0 report 2 --format csv
out_has "^variant,runs,succeeded,peak_step,peak_of_mean_success_mean"
out_has "^ours,1,1,"
expect 0 report 2 --json
jq -e '.variants.ours.runs == 1 and .variants.her.runs == 1' "$work/out" >/dev/null || fail "report --json"
expect 5 report 1
err_has "not_an_ablation|is a prior job"
# The study's runs have finished: a dry run of the same trainers prices their env steps as the
# finished runs had them (their perf/ metrics), the prior-less rest as before.
expect 0 submit "$study_spec" --dry-run --json
jq -e '([.runs[].priced_from] | unique) == ["finished runs"] and (.runs | map(.rates.finished_runs) | unique) == [1]
       and (.estimate.basis_text | test("1 finished here: [0-9]+ us per env step outside updates"))' \
  "$work/out" >/dev/null || fail "dry run after the study: $(cat "$work/out")"

step "list: the API's filters, a table or JSON"
expect 0 list
out_has "^ID +KIND +STATE +PROGRESS +CREATED +NAME$"
out_has "^1 +prior +succeeded +3010/3010 \(100%\) +[0-9-]+ [0-9:]+ +client prior$"
expect 0 list --kind target --json
[ "$(jq '[.jobs[] | select(.kind == "target")] | length' "$work/out")" = 2 ] || fail "list --kind target"
expect 0 list --parent 2 --state succeeded --json
[ "$(jq '.jobs | length' "$work/out")" = 2 ] || fail "list --parent 2 --state succeeded"
expect 0 list --limit 1 --all --json
[ "$(jq '.jobs | length' "$work/out")" = 4 ] || fail "list --limit 1 --all: $(cat "$work/out")"
expect 2 list --state bogus
err_has "--state: must be waiting, queued, running, succeeded, failed or cancelled, got 'bogus'"

step "logs: the job's event log"
expect 0 logs 1
out_has "  info   submitted$"
out_has "  info   succeeded$"

step "download: the final checkpoint, resumed from a partial file, verified"
cd "$work"
expect 0 download 1
file=$(ls needlerl-job1-step3010-final.ckpt)
out_has "^checkpoint [0-9]+ \(job 1, step 3010, final\) saved to $file: [0-9]+ bytes, sha256 [0-9a-f]{64} verified$"
sha=$(sha256sum "$file" | cut -d' ' -f1)
"$bin" job download 1 --list --json >"$work/ckpts.json"
[ "$(jq -r '.checkpoints[] | select(.kind == "final") | .sha256' "$work/ckpts.json")" = "$sha" ] ||
  fail "the downloaded file's sha256 is not the checkpoint's"
size=$(stat -c %s "$file")
etag="\"$sha\""
head -c 1000 "$file" >"$work/part.ckpt.part"
printf '%s\n' "$etag" >"$work/part.ckpt.part.etag"
expect 0 download 1 -o "$work/part.ckpt"
out_has "saved to $work/part.ckpt: $size bytes, resumed after 1000, sha256 $sha verified"
cmp -s "$file" "$work/part.ckpt" || fail "the resumed download differs"
[ ! -e "$work/part.ckpt.part" ] || fail "the .part file was left"
grep -qE 'route=/api/v1/checkpoints/\{id\} .*status=206' "$work/daemon.1.log" ||
  fail "no 206 (ranged) answer in the daemon's log"
# A partial file whose bytes are not the checkpoint's: the digest fails, the download restarts.
head -c 1000 /dev/urandom >"$work/bad.ckpt.part"
printf '%s\n' "$etag" >"$work/bad.ckpt.part.etag"
expect 0 download 1 -o "$work/bad.ckpt"
cmp -s "$file" "$work/bad.ckpt" || fail "a corrupt partial download was kept"
expect 66 download 1 --checkpoint 999999
err_has "--checkpoint 999999: not a checkpoint of job 1"
cd - >/dev/null

step "cancel, wait, retry, delete; their exit codes"
long_spec=$(spec long '{"kind": "prior", "preset": "smoke", "config": {"total_steps": 200000}}')
expect 0 submit "$long_spec" --idempotency-key client-long
long=$(sed -n 's/^job \([0-9]*\) submitted.*/\1/p' "$work/out")
[ -n "$long" ] || fail "submit printed no job id: $(cat "$work/out")"
expect 0 submit "$long_spec" --idempotency-key client-long --json
[ "$(jq .id "$work/out")" = "$long" ] || fail "the same Idempotency-Key made another job"
waiting_spec=$(spec waiting '{"kind": "prior", "preset": "smoke", "depends_on": ['"$long"']}')
expect 0 submit "$waiting_spec" --json
waiting=$(jq .id "$work/out")
[ "$(jq -r .state "$work/out")" = waiting ] || fail "the dependent job is not waiting: $(cat "$work/out")"
wait_state "$long" running
expect 5 delete "$long"
err_has "has not finished"
expect 75 wait "$long" --timeout 0.5
err_has "job $long has not ended after 0.5 s"

step "logs -f across a daemon restart (Last-Event-ID)"
"$bin" job logs "$waiting" -f >"$work/follow" 2>"$work/follow.err" &
follower=$!
until grep -q "submitted" "$work/follow"; do sleep 0.1; done
kill -TERM "$pid"
wait "$pid" || true
pid=""
start_daemon "$work/daemon.2.log" --listen "127.0.0.1:$port" --data "$work/data" --web "$work/web" \
  --token-file "$work/token" --workers 1
expect 0 cancel "$long"
out_has "^job $long (cancel requested|cancelled)"
wait "$follower" || fail "logs -f exited $?: $(cat "$work/follow.err")"
follower=""
[ "$(grep -c 'submitted$' "$work/follow")" = 1 ] || fail "logs -f printed a line twice: $(cat "$work/follow")"
grep -q "dependency job $long did not succeed" "$work/follow" || fail "logs -f missed the end: $(cat "$work/follow")"
tail -1 "$work/follow" | grep -qx -- "-- cancelled" || fail "logs -f did not end on the state: $(cat "$work/follow")"
expect 4 wait "$long"
out_has "^job $long cancelled: cancelled: cancelled by request$"
expect 4 wait "$waiting"
expect 5 cancel 1
err_has "job 1 has already finished"
expect 0 retry "$waiting"
out_has "^job $waiting requeued: (waiting|queued)$"
expect 0 stop "$waiting"  # cancel's alias, as `ray job stop`
out_has "^job $waiting cancelled$"
expect 66 delete 99999
expect 0 delete "$waiting" "$long"
out_has "^job $waiting deleted$"
expect 66 status "$long"
err_has "job $long does not exist|not_found|no job"

step "wait: a job that fails exits 1 with its reason"
ckpt=$(jq -r '[.checkpoints[] | select(.kind == "latest")][0] | .id' "$work/ckpts.json")
path=$(sqlite3 "$work/data/needlerl.db" "SELECT path FROM checkpoints WHERE id = $ckpt")
rm "$work/data/$path"
expect 1 submit "$(spec eval '{"kind": "eval", "checkpoint": '"$ckpt"', "episodes": 2}')" --wait
out_has "^job [0-9]+ failed: [a-z_]+: "

step "--json everywhere, and the flags after the action"
unset NEEDLERL_URL NEEDLERL_TOKEN_FILE
expect 0 status 1 --url "$url" --token-file "$work/token" --json
jq -e '.id == 1 and .state == "succeeded"' "$work/out" >/dev/null || fail "status --json with flags"
echo "client e2e: all checks passed"
