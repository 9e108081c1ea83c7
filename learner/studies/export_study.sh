#!/usr/bin/env bash
# Exports a daemon's ablation study as committed data and renders its figures:
#   learner/studies/export_study.sh DATA_DIR ABLATION_JOB OUT_DIR [NEEDLERL]
# The daemon's store is copied first (sqlite's online backup: the daemon may keep running), and
# a copy older than this build's schema gets the migrations it lacks (the issue-14 study's
# daemon runs an older binary), so the export reads a consistent snapshot without touching the
# live store. Then `needlerl export-study` writes report.json and the curves, and
# `needlerl report` the figures and table.md (OUT_DIR/figures).
set -euo pipefail
if (($# < 3)); then
  echo "usage: $0 DATA_DIR ABLATION_JOB OUT_DIR [NEEDLERL]" >&2
  exit 2
fi
data=$1 job=$2 out=$3
root=$(cd "$(dirname "$0")/../.." && pwd)
needlerl=${4:-$root/build/release/needlerl}
copy=$(mktemp -d)
trap 'rm -rf "$copy"' EXIT
sqlite3 "$data/needlerl.db" ".backup $copy/needlerl.db"
version=$(sqlite3 "$copy/needlerl.db" "pragma user_version")
for migration in "$root"/schema/[0-9][0-9][0-9]_*.sql; do
  n=$((10#$(basename "$migration" | cut -c1-3)))
  if ((n > version)); then
    sqlite3 "$copy/needlerl.db" < "$migration"
    sqlite3 "$copy/needlerl.db" "pragma user_version=$n"
  fi
done
ln -s "$(cd "$data" && pwd)/checkpoints" "$copy/checkpoints"
"$needlerl" export-study --data "$copy" --job "$job" --out "$out"
"$needlerl" report --study "$out" --out "$out/figures"
