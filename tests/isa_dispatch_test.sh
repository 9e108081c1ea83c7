#!/usr/bin/env bash
# A portable build runs on any x86-64-v3 CPU: its only AVX-512 and AMX instructions are in the
# kernels chosen at run time (namespaces needlerl::learner::kernels::amx and ::avx512,
# learner/kernels_amx.h and kernels_avx512.h).
# Disassembles the linked binary and fails on any other function that holds one, naming it.
#   isa_dispatch_test.sh BINARY
#
# An AVX-512 instruction is one with an EVEX prefix (byte 0x62 first, after only address-size or
# segment prefixes: in 64-bit mode that byte is nothing else), or one on an opmask register
# (%k0-%k7: kmov, kand, ... are VEX-encoded); an AMX one is a tile instruction. That catches
# what -mavx512f can put into code every CPU runs: Eigen or a standard-library template
# instantiated in the kernels' file and kept by the linker, a memcpy inlined with zmm, a static
# initializer. The kernels themselves must hold both kinds, which shows that the detection sees
# them.
set -euo pipefail
bin="$1"
command -v objdump >/dev/null || { echo "FAIL: objdump not found (Debian package binutils)"; exit 1; }

# One line per function that holds any: "<kind> <count> <function>", kind evex, opmask or amx.
report=$(objdump -d -C -w "$bin" | awk -F'\t' '
  /^[0-9a-f]+ <.*>:$/ {
    fn = $0; sub(/^[0-9a-f]+ </, "", fn); sub(/>:$/, "", fn); next
  }
  NF >= 3 && $1 ~ /^ *[0-9a-f]+:$/ {
    n = split($2, bytes, " "); i = 1
    while (i <= n && bytes[i] ~ /^(67|26|2e|36|3e|64|65)$/) i++
    insn = $3
    if (i <= n && bytes[i] == "62") evex[fn]++
    else if (insn ~ /%k[0-7]([^0-9]|$)/) opmask[fn]++
    if (insn ~ /^(tileloadd|tileloaddt1|tilestored|tilezero|tilerelease|ldtilecfg|sttilecfg|tdp)/) amx[fn]++
  }
  END {
    for (f in evex) print "evex", evex[f], f
    for (f in opmask) print "opmask", opmask[f], f
    for (f in amx) print "amx", amx[f], f
  }')

# A function of those namespaces, after the return type a template's demangled name begins with
# ("void needlerl::…::avx512::(anonymous namespace)::Block<…>(…)"); a template of another
# namespace instantiated on their types ("void std::f<int, needlerl::…>") is not one.
allowed='^([A-Za-z_0-9:]+ )?needlerl::learner::kernels::(amx|avx512)::'
kernels=$(awk -v allowed="$allowed" '{ f = $0; sub(/^[a-z]+ [0-9]+ /, "", f) } f ~ allowed' <<<"$report")
others=$(awk -v allowed="$allowed" '{ f = $0; sub(/^[a-z]+ [0-9]+ /, "", f) } f !~ allowed' <<<"$report")

if [ -n "$others" ]; then
  echo "FAIL: AVX-512 or AMX instructions outside namespaces needlerl::learner::kernels::amx/avx512"
  echo "(kind, instructions, function):"
  sort -k3 <<<"$others" | head -40
  exit 1
fi
grep -q '^evex .*kernels::amx::' <<<"$kernels" || { echo "FAIL: no EVEX instruction seen in the AMX kernels"; exit 1; }
grep -q '^evex .*kernels::avx512::' <<<"$kernels" ||
  { echo "FAIL: no EVEX instruction seen in the AVX-512 kernels"; exit 1; }
grep -q '^amx ' <<<"$kernels" || { echo "FAIL: no tile instruction seen in the AMX kernels"; exit 1; }
echo "ok: AVX-512/AMX instructions only in the dispatched kernels:"
sort -k3 <<<"$kernels"
