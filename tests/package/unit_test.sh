#!/usr/bin/env bash
# The systemd unit: systemd-analyze verify finds nothing to say, the security review rates it
# 3.0 ("OK") or below, and the directives the daemon relies on are there.
#   unit_test.sh UNIT_FILE NEEDLERL_BINARY
# Without systemd-analyze (not a Debian 12 host with systemd), only the directives are checked.
set -euo pipefail
unit=$1
binary=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

# The directives, read from the unit: readiness, the credential, no restart on a usage or config
# error, the sandbox the issue asks for.
for directive in "Type=notify" "LoadCredential=token:/etc/needlerl/token" \
    "RestartPreventExitStatus=2 78" "PrivateDevices=true" "ProtectKernelTunables=true" \
    "ProtectKernelModules=true" "ProtectKernelLogs=true" "ProtectControlGroups=true" \
    "ProtectClock=true" "ProtectHostname=true" "RestrictAddressFamilies=AF_INET AF_INET6 AF_UNIX" \
    "SystemCallFilter=@system-service" "SystemCallArchitectures=native" "UMask=0077" \
    "NoNewPrivileges=true" "ProtectSystem=strict" "StateDirectory=needlerl" "ProtectHome=true" \
    "PrivateTmp=true" "CapabilityBoundingSet=" "LockPersonality=true" \
    "MemoryDenyWriteExecute=true" "RestrictNamespaces=true" "RestrictRealtime=true" \
    "RestrictSUIDSGID=true" "DevicePolicy=closed"; do
  grep -qxF "$directive" "$unit" || fail "the unit lacks '$directive'"
done
# The token is the credential, not a file the daemon opens itself.
grep '^ExecStart=' "$unit" | grep -q -- '--token-file' && fail "ExecStart passes --token-file"
echo "ok: the unit has every required directive"

if ! command -v systemd-analyze >/dev/null 2>&1; then
  echo "skip: no systemd-analyze; the directives were checked by reading the unit"
  exit 0
fi

# The daemon's system calls beyond the basics are in the filter's set (arch_prctl: the AMX tile
# permission; prlimit64: the descriptor limit; link: the database backup; sendto: READY=1).
allowed="$work/allowed"
expand() {
  systemd-analyze syscall-filter "$1" | sed -n 's/^ \+\([@a-z0-9_-]*\)$/\1/p' | while read -r entry; do
    case "$entry" in
      @*) expand "$entry" ;;
      *) echo "$entry" ;;
    esac
  done
}
expand @system-service | sort -u > "$allowed"
for call in arch_prctl prlimit64 setrlimit link sendto socket flock bind listen accept4 \
    clone3 execve pipe2; do
  grep -qx "$call" "$allowed" || fail "@system-service does not allow $call"
done
echo "ok: @system-service allows the daemon's system calls"

# verify: the unit as installed, with ExecStart pointed at the built binary (verify checks that
# it exists and is executable). It exits 0 on unknown keys and bad values, so any word fails.
sed "s|/usr/bin/needlerl|$binary|" "$unit" > "$work/needlerl.service"
out=$(systemd-analyze verify --man=no "$work/needlerl.service" 2>&1) || fail "verify: $out"
[ -z "$out" ] || fail "systemd-analyze verify: $out"
echo "ok: systemd-analyze verify has nothing to say"

out=$(systemd-analyze security --offline=yes "$unit" 2>&1) || true
score=$(sed -n 's/.*Overall exposure level for [^:]*: \([0-9.]*\) .*/\1/p' <<<"$out")
[ -n "$score" ] || fail "no exposure level in: $out"
grep '✗' <<<"$out" || true
awk -v s="$score" 'BEGIN { exit !(s <= 3.0) }' || fail "exposure $score is above 3.0"
echo "ok: systemd-analyze security --offline=yes rates the unit $score (3.0 or below is OK)"
