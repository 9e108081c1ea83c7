#!/usr/bin/env bash
# The package's maintainer scripts, run as dpkg runs them but on a scratch root ($DPKG_ROOT) with
# stand-ins for the tools that touch the system (getent, adduser, addgroup, deluser, delgroup,
# chown, chgrp, systemctl, deb-systemd-helper, deb-systemd-invoke): each records its call, and
# the user tools keep passwd and group files under the root. No chroot, nothing installed.
#   maintainer_scripts_test.sh SCRIPTS_DIR DEFAULT_FILE
# SCRIPTS_DIR holds postinst, prerm and postrm; DEFAULT_FILE is /etc/default/needlerl's source.
set -euo pipefail
scripts=$(cd "$1" && pwd)
default_file=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; [ -f "$root/calls" ] && sed 's/^/  call: /' "$root/calls" >&2; exit 1; }

# The stand-ins, on PATH before the real tools.
fake="$work/bin"
mkdir -p "$fake"
record='echo "$(basename "$0") $*" >> "$DPKG_ROOT/calls"'
for tool in chown chgrp systemctl deb-systemd-helper deb-systemd-invoke; do
  printf '#!/bin/sh\n%s\n' "$record" > "$fake/$tool"
done
cat > "$fake/getent" <<'TOOL'
#!/bin/sh
grep "^$2:" "$DPKG_ROOT/etc/$1"
TOOL
cat > "$fake/addgroup" <<'TOOL'
#!/bin/sh
echo "addgroup $*" >> "$DPKG_ROOT/calls"
gid=999
while [ $# -gt 1 ]; do [ "$1" = --gid ] && gid=$2; shift; done
echo "$1:x:$gid:" >> "$DPKG_ROOT/etc/group"
TOOL
cat > "$fake/adduser" <<'TOOL'
#!/bin/sh
echo "adduser $*" >> "$DPKG_ROOT/calls"
uid=999 group=
while [ $# -gt 1 ]; do
  case "$1" in --uid) uid=$2 ;; --ingroup) group=$2 ;; esac
  shift
done
gid=$(grep "^$group:" "$DPKG_ROOT/etc/group" | cut -d: -f3)
echo "$1:x:$uid:$gid::/var/lib/needlerl:/usr/sbin/nologin" >> "$DPKG_ROOT/etc/passwd"
TOOL
for pair in deluser:passwd delgroup:group; do
  cat > "$fake/${pair%%:*}" <<TOOL
#!/bin/sh
echo "${pair%%:*} \$*" >> "\$DPKG_ROOT/calls"
for name; do :; done
grep -v "^\$name:" "\$DPKG_ROOT/etc/${pair##*:}" > "\$DPKG_ROOT/tmp.\$\$" || true
mv "\$DPKG_ROOT/tmp.\$\$" "\$DPKG_ROOT/etc/${pair##*:}"
TOOL
done
chmod +x "$fake"/*

# A fresh root: the conffile unpacked, systemd running (or not: systemd=0).
new_root() {  # new_root NAME [systemd=1]
  root="$work/$1"
  mkdir -p "$root/etc/default"
  : > "$root/etc/passwd"
  : > "$root/etc/group"
  : > "$root/calls"
  cp "$default_file" "$root/etc/default/needlerl"
  if [ "${2:-1}" = 1 ]; then mkdir -p "$root/run/systemd/system"; fi
}
run() {  # run SCRIPT ARGS... (the environment's NEEDLERL_* pass through)
  DPKG_ROOT="$root" PATH="$fake:$PATH" sh "$scripts/$1" "${@:2}"
}
called() { grep -qxF "$1" "$root/calls"; }
mode() { stat -c %a "$1"; }

# 1. First install, with a fixed uid from /etc/default/needlerl: the user, the data directory,
#    a generated token; the service is not started.
new_root fresh
sed -i 's/^#NEEDLERL_UID=990$/NEEDLERL_UID=4242/' "$root/etc/default/needlerl"
grep -qx NEEDLERL_UID=4242 "$root/etc/default/needlerl" || fail "the default file has no NEEDLERL_UID line"
run postinst configure ""
grep -qx 'needlerl:x:4242:4242::/var/lib/needlerl:/usr/sbin/nologin' "$root/etc/passwd" ||
  fail "no needlerl user with uid 4242: $(cat "$root/etc/passwd")"
grep -qx 'needlerl:x:4242:' "$root/etc/group" || fail "no needlerl group with gid 4242"
[ "$(mode "$root/var/lib/needlerl")" = 750 ] || fail "the data directory is not mode 750"
called "chown needlerl:needlerl $root/var/lib/needlerl" || fail "the data directory is not chowned"
token=$(cat "$root/etc/needlerl/token")
[[ "$token" =~ ^[0-9a-f]{64}$ ]] || fail "the generated token is '$token'"
[ "$(mode "$root/etc/needlerl/token")" = 640 ] || fail "the token is not mode 640"
called "chgrp needlerl $root/etc/needlerl/token" || fail "the token's group is not needlerl"
called "deb-systemd-helper update-state needlerl.service" || fail "the unit's state is not recorded"
grep -q '^deb-systemd-invoke' "$root/calls" && fail "a first install started the service"
echo "ok: first install: user 4242, data dir, a 64-hex-digit token, not started"

# 2. An upgrade keeps the token and the user and restarts a running daemon; prerm leaves it
#    running for that.
: > "$root/calls"
run prerm upgrade 0.1.1
grep -q '^deb-systemd-invoke' "$root/calls" && fail "prerm upgrade stopped the service"
run postinst configure 0.1.0
[ "$(cat "$root/etc/needlerl/token")" = "$token" ] || fail "the upgrade replaced the token"
grep -q '^adduser' "$root/calls" && fail "the upgrade made the user again"
called "deb-systemd-invoke try-restart needlerl.service" || fail "the upgrade did not restart it"
echo "ok: upgrade: token and user kept, the daemon restarted (try-restart)"

# 3. Remove stops the daemon and keeps the data; purge deletes data, token, user and group.
: > "$root/calls"
run prerm remove
called "deb-systemd-invoke stop needlerl.service" || fail "remove did not stop the service"
run postrm remove
[ -d "$root/var/lib/needlerl" ] && [ -f "$root/etc/needlerl/token" ] || fail "remove deleted data"
grep -q '^needlerl:' "$root/etc/passwd" || fail "remove deleted the user"
run postrm purge
[ ! -e "$root/var/lib/needlerl" ] || fail "purge left /var/lib/needlerl"
[ ! -e "$root/etc/needlerl" ] || fail "purge left /etc/needlerl"
grep -q '^needlerl:' "$root/etc/passwd" "$root/etc/group" && fail "purge left the user or group"
called "deb-systemd-helper purge needlerl.service" || fail "purge did not purge the unit's state"
echo "ok: remove stops and keeps data; purge deletes data, token, user and group"

# 4. A token the admin provides (the installer's environment): linked, never generated; purge
#    removes the link, not the shared file.
new_root shared
mkdir -p "$root/shared"
echo "0123456789abcdef0123456789abcdef" > "$root/shared/token"
NEEDLERL_TOKEN_FILE=/shared/token run postinst configure ""
[ "$(readlink "$root/etc/needlerl/token")" = /shared/token ] || fail "no link to the shared token"
run postrm purge
[ -f "$root/shared/token" ] || fail "purge deleted the shared token itself"
echo "ok: NEEDLERL_TOKEN_FILE: /etc/needlerl/token links to it; purge keeps the shared file"

# 5. A shared token that is not there fails the install, naming it.
new_root missing
if out=$(NEEDLERL_TOKEN_FILE=/nowhere/token run postinst configure "" 2>&1); then
  fail "postinst succeeded with a missing NEEDLERL_TOKEN_FILE"
fi
grep -q "NEEDLERL_TOKEN_FILE=/nowhere/token" <<<"$out" || fail "the error does not name it: $out"
[ ! -e "$root/etc/needlerl/token" ] || fail "a token was generated anyway"
echo "ok: a missing NEEDLERL_TOKEN_FILE fails the install, naming it"

# 6. A token file and a user already there are kept as they are; without systemd running no
#    service is touched.
new_root existing 0
mkdir -p "$root/etc/needlerl"
echo "admin-provided-token-0123456789" > "$root/etc/needlerl/token"
echo "needlerl:x:1234:" > "$root/etc/group"
echo "needlerl:x:1234:1234::/var/lib/needlerl:/usr/sbin/nologin" > "$root/etc/passwd"
out=$(NEEDLERL_UID=4242 run postinst configure 0.1.0 2>&1)
[ "$(cat "$root/etc/needlerl/token")" = admin-provided-token-0123456789 ] || fail "token replaced"
grep -q "uid 1234" <<<"$out" || fail "no warning about the user's other uid: $out"
grep -q '^adduser\|^addgroup' "$root/calls" && fail "the existing user was made again"
grep -q '^systemctl\|^deb-systemd-invoke' "$root/calls" && fail "services touched without systemd"
echo "ok: an existing token and user are kept (a uid mismatch is reported); no systemd, no calls"
