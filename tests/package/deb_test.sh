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

if (cd "$src" && cmake --list-presets) | grep -q '^ *"package" '; then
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
readelf -S "$bin" | grep -q '\.symtab\|\.debug_' && fail "/usr/bin/needlerl is not stripped"
"$bin" version | grep -q "^needlerl $version" || fail "the packaged binary does not run as $version"

man=$(zcat "$root/usr/share/man/man1/needlerl.1.gz")
grep -q '^\.TH NEEDLERL 1 ' <<<"$man" || fail "the man page has no .TH line"
for sub in $("$bin" --help | awk '/^Subcommands:$/ { on = 1; next } on && /^  [^ ]/ { print $1 }'); do
  grep -qx "\.SS $sub" <<<"$man" || fail "the man page has no section for '$sub'"
done
grep -qF '\-\-token\-file' <<<"$man" || fail "the man page lacks the options"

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
node "$src/tests/package/web_imports.mjs" "$root/usr/share/needlerl/web" > "$work/libs" ||
  fail "the dashboard imports files the package does not have"
[ -n "$(grep -E 'node_modules/three(@[^/]+)?/' "$work/libs")" ] &&
  [ -n "$(grep -E 'node_modules/uplot(@[^/]+)?/' "$work/libs")" ] ||
  fail "the imports followed miss three or uPlot: $(cat "$work/libs")"
echo "ok: binary (stripped, runs), man page, copyright, changelog, conffile, unit, scripts," \
  "and the $(wc -l < "$work/libs") library files the dashboard imports"
