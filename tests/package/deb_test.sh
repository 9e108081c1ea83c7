#!/usr/bin/env bash
# The .deb as a user gets it: built by CPack, lintian-clean (no error, no warning), and holding
# what it must: the stripped binary, the man page, every file the dashboard imports, copyright,
# changelog, conffiles, the maintainer scripts.
#   deb_test.sh SOURCE_DIR BUILD_DIR
# The package is built from the `package` preset's tree when the project has that preset
# (configured and built there first: deploy/test.sh builds it beforehand, so this is a no-op
# then), else from BUILD_DIR as it is: cpack installs the already built tree, no rebuild.
set -euo pipefail
src=$(cd "$1" && pwd)
tree=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

if grep -q '^ *"package" ' <<<"$(cd "$src" && cmake --list-presets)"; then
  # Its tree is where configuring it writes (it may inherit its binaryDir, even this tree's).
  out=$(cd "$src" && cmake --preset package 2>&1) || { echo "$out"; fail "cmake --preset package"; }
  tree=$(sed -n 's/^-- Build files have been written to: //p' <<<"$out" | tail -1)
  [ -n "$tree" ] || fail "no build tree in: $out"
  echo "== the package preset's tree, $tree"
  cmake --build "$tree"
fi
tree=$(cd "$tree" && pwd)
echo "== cpack in $tree"
(cd "$tree" && cpack -G DEB -B "$work/out" >"$work/cpack.log" 2>&1) || { cat "$work/cpack.log"; fail "cpack"; }
deb=$(ls "$work"/out/needlerl_*.deb)
echo "built $(basename "$deb") ($(du -h "$deb" | cut -f1))"

echo "== lintian"
# Every tag is printed, info included; errors fail, and so do warnings: each is fixed (none is
# overridden; an override would need its reason, and --show-overrides would print it).
lintian --info --show-overrides --fail-on error,warning "$deb" || fail "lintian (tags above)"
echo "ok: lintian reports no error and no unexplained warning"

echo "== contents"
root="$work/root"
dpkg-deb -x "$deb" "$root"
dpkg-deb -e "$deb" "$work/control"
field() { dpkg-deb -f "$deb" "$1"; }
version=$(field Version)
[[ "$(field Maintainer)" != *@localhost* ]] || fail "the maintainer is at localhost"
[ "$(field Description | wc -l)" -ge 4 ] || fail "the long description is missing"

bin="$root/usr/bin/needlerl"
[ -x "$bin" ] || fail "no executable /usr/bin/needlerl"
grep -q '\.symtab\|\.debug_' <<<"$(readelf -S "$bin")" && fail "/usr/bin/needlerl is not stripped"
grep -q "^needlerl $version" <<<"$("$bin" version)" || fail "the packaged binary does not run as $version"

man=$(zcat "$root/usr/share/man/man1/needlerl.1.gz")
grep -q '^\.TH NEEDLERL 1 ' <<<"$man" || fail "the man page has no .TH line"
for sub in $("$bin" --help | awk '/^Subcommands:$/ { on = 1; next } /^[^ ]/ { on = 0 } on && /^  [^ ]/ { print $1 }'); do
  grep -qx "\.SS $sub" <<<"$man" || fail "the man page has no section for '$sub'"
done
grep -qF '\-\-token\-file' <<<"$man" || fail "the man page lacks the options"
for action in submit list status logs wait cancel retry delete download report; do
  grep -qx "\.SS job $action" <<<"$man" || fail "the man page has no section for 'job $action'"
done
grep -qx '\.SH EXIT STATUS' <<<"$man" && grep -qx '\.B 69' <<<"$man" || fail "the man page lacks the exit codes"

doc="$root/usr/share/doc/needlerl"
head -1 "$doc/copyright" | grep -qx 'Format: https://www.debian.org/doc/packaging-manuals/copyright-format/1.0/' ||
  fail "the copyright file is not machine-readable"
zcat "$doc/changelog.gz" | head -1 | grep -q "^needlerl ($version) " ||
  fail "changelog.gz does not begin with version $version"

grep -qx /etc/default/needlerl "$work/control/conffiles" || fail "/etc/default/needlerl is no conffile"
cmp -s "$root/etc/default/needlerl" "$src/deploy/systemd/needlerl.default" || fail "/etc/default/needlerl differs"
cmp -s "$root/lib/systemd/system/needlerl.service" "$src/deploy/systemd/needlerl.service" ||
  fail "the packaged unit differs from deploy/systemd/needlerl.service"
for script in postinst prerm postrm; do
  [ -x "$work/control/$script" ] || fail "no executable $script"
  cmp -s "$work/control/$script" "$src/deploy/debian/$script" || fail "$script differs from deploy/debian/"
done
[ -x "$root/usr/share/needlerl/slurm/needlerl.sbatch" ] || fail "needlerl.sbatch is not executable"

# What the dashboard imports, followed from index.html through the import map.
node "$src/deploy/web_imports.mjs" "$root/usr/share/needlerl/web" > "$work/libs" ||
  fail "the dashboard imports files the package does not have"
[ -n "$(grep -E 'node_modules/three(@[^/]+)?/' "$work/libs")" ] &&
  [ -n "$(grep -E 'node_modules/uplot(@[^/]+)?/' "$work/libs")" ] ||
  fail "the imports followed miss three or uPlot: $(cat "$work/libs")"
echo "ok: binary (stripped, runs), man page, copyright, changelog, conffile, unit, scripts," \
  "and the $(wc -l < "$work/libs") library files the dashboard imports"

echo "== trimmed: only the library files the dashboard loads"
modules="$root/usr/share/needlerl/web/node_modules"
(cd "$modules" && find . -type f ! -name package.json ! -name LICENSE | sed 's|^\./||' | sort) >"$work/shipped"
sed -E 's|^node_modules/([^@/]+)@[^/]+/|\1/|' "$work/libs" | sort >"$work/loaded"
diff "$work/loaded" "$work/shipped" >"$work/extra" ||
  fail "the package ships library files the dashboard does not load (or lacks some): $(cat "$work/extra")"
# The whole builds and examples they come from take 7.6 MiB; what loads, about 2.3.
kib=$(du -sk "$modules" | cut -f1)
[ "$kib" -lt 3072 ] || fail "the dashboard's libraries take $kib KiB"
for unloaded in three/build/three.cjs three/build/three.webgpu.js three/build/three.tsl.js; do
  [ ! -e "$modules/$unloaded" ] || fail "the package ships $unloaded, which never loads"
done
echo "ok: $(wc -l <"$work/shipped") library files, $kib KiB"

echo "== hardened: bind now, fortified, no .comment"
# Each listing read whole before grep looks (grep -q on a pipe stops reading at its first match,
# and under pipefail the writer's SIGPIPE then fails the check).
dynamic=$(readelf -d "$bin") segments=$(readelf -lW "$bin") symbols=$(nm -D "$bin") sections=$(readelf -SW "$bin")
grep -qE 'BIND_NOW|FLAGS_1.*NOW' <<<"$dynamic" || fail "/usr/bin/needlerl is not linked with -z now"
grep -q GNU_RELRO <<<"$segments" || fail "/usr/bin/needlerl has no RELRO segment"
grep -qE ' __[a-z_]+_chk(@|$)' <<<"$symbols" || fail "/usr/bin/needlerl calls no fortified function"
grep -q '\.comment' <<<"$sections" && fail "/usr/bin/needlerl has a .comment section"
grep -q 'hardening-no-' <<<"$(lintian --info "$deb" 2>&1)" && fail "lintian reports missing hardening"
echo "ok: -z now, relro, _FORTIFY_SOURCE, no .comment"

echo "== the packaged binary serves its dashboard without --web"
"$bin" serve --listen 127.0.0.1:0 --data "$work/data" >"$work/serve.log" 2>&1 &
serve_pid=$!
port=""
for _ in $(seq 1 300); do
  port=$(grep -o 'listening on http://127.0.0.1:[0-9]*' "$work/serve.log" | grep -o '[0-9]*$' || true)
  [ -n "$port" ] && break
  kill -0 "$serve_pid" 2>/dev/null || break
  sleep 0.1
done
page=$(curl -s "http://127.0.0.1:$port/" || true)
kill -TERM "$serve_pid" 2>/dev/null || true
wait "$serve_pid" || true
[ -n "$port" ] || fail "the packaged daemon did not start: $(cat "$work/serve.log")"
grep -q 'dashboard is not installed' "$work/serve.log" && fail "the packaged daemon warned: $(cat "$work/serve.log")"
grep -q 'type="importmap"' <<<"$page" || fail "/ is not the dashboard: ${page:0:300}"
echo "ok: / is the installed dashboard"

echo "== bash completion"
completion="$root/usr/share/bash-completion/completions/needlerl"
[ -f "$completion" ] || fail "no bash completion in the package"
# complete_words WORDS...: what the completion offers for the last word (the binary is the
# package's). Read whole before grep looks, as above: grep -q on a pipe stops at its first match
# and, under pipefail, the writer's SIGPIPE fails the check (it did, now and then).
complete_words() {
  bash -c 'source "$1"; shift; COMP_WORDS=("$@"); COMP_CWORD=$(($# - 1)); _needlerl; printf "%s\n" "${COMPREPLY[@]}"' \
    _ "$completion" "$bin" "$@"
}
grep -qx job <<<"$(complete_words "")" || fail "completion offers no 'job' subcommand"
grep -qx submit <<<"$(complete_words job s)" || fail "completion offers no 'job submit'"
grep -qx stop <<<"$(complete_words job s)" || fail "completion offers no 'job stop' (cancel's alias)"
grep -qx cancel <<<"$(complete_words job c)" || fail "completion offers no 'job cancel'"
grep -qx -- --dry-run <<<"$(complete_words job submit --dr)" || fail "completion offers no --dry-run"
grep -qx failed <<<"$(complete_words job list --state f)" || fail "completion offers no --state values"
grep -qx -- --workers <<<"$(complete_words serve --wor)" || fail "completion offers no serve options"
echo "ok: subcommands, actions, options and their values complete"
