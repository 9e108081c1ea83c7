#!/usr/bin/env bash
# The portable binary on a CPU without AVX-512: qemu's user-mode emulator as an Intel Haswell
# (AVX2 and FMA; its TCG has no AVX-512 at all, so one such instruction kills the process with
# SIGILL, as a -march=native build here does). There `needlerl version` must say the kernels
# chose the AVX2 path, and the kernels' cheap tests (bf16 rounding against hand values, NaN
# through the epilogue, the CPU's features; under a second emulated) must pass there. The full
# products against double precision take 35 CPU-s emulated: they run natively on the same path
# (NEEDLERL_ISA=avx2, learner.kernels_avx2). Needs qemu-user (deploy/setup.sh installs it).
#   isa_haswell_test.sh NEEDLERL_BINARY KERNELS_TEST_BINARY
set -euo pipefail
bin="$1"
kernels_test="$2"
command -v qemu-x86_64 >/dev/null ||
  { echo "FAIL: qemu-x86_64 not found (Debian package qemu-user; deploy/setup.sh installs it)"; exit 1; }
haswell() { qemu-x86_64 -cpu Haswell-v4 "$@" 2>/dev/null; }  # stderr: TCG's feature warnings

out=$(haswell "$bin" version) || { echo "FAIL: needlerl version on Haswell exited $?"; exit 1; }
line=$(grep '^  kernels ' <<<"$out") || { echo "FAIL: no kernels line in:"; echo "$out"; exit 1; }
echo "on Haswell:$line"
grep -Eq '^  kernels +avx2 [(]cpu: avx2 fma[)]$' <<<"$line" ||
  { echo "FAIL: expected the avx2 kernels on a CPU with avx2 fma and no more"; exit 1; }

haswell "$kernels_test" --gtest_filter='*Bf16RoundsTheOperands*:*NanSurvives*:KernelsTest.*' \
  --gtest_brief=1 || { echo "FAIL: the kernels' tests on Haswell"; exit 1; }
echo "ok: on an emulated Haswell the kernels take the AVX2 path and their tests pass"
