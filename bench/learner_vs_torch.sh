#!/usr/bin/env bash
# The learner beside its peer, in one run: on every kernel path this CPU has, `needlerl bench
# learner` (forced with NEEDLERL_ISA) and the same TD3 update in PyTorch (bench/torch_td3.py, from
# Debian's python3-torch) with OpenBLAS at that path's kernels (OPENBLAS_CORETYPE) and as many
# BLAS threads as the case's (OPENBLAS_NUM_THREADS), and their ratio. PyTorch runs in float32 (its
# default, on OpenBLAS) and in bf16 (autocast, on oneDNN) where the path has native bf16.
#   bench/learner_vs_torch.sh [NEEDLERL_BINARY [OUT_JSON]]
# prints a markdown table (per path, precision, batch, threads) and writes every figure to
# OUT_JSON (default build/release/bench_vs_torch.json). PyTorch is timed right after needlerl on
# each path, so a ratio is of one minute of the machine; absolute figures drift here.
# Needs python3-torch (apt-get install python3-torch); PyPI is not used.
set -euo pipefail
cd "$(dirname "$0")/.."
bin="${1:-build/release/needlerl}"
out="${2:-build/release/bench_vs_torch.json}"
python=/usr/bin/python3  # Debian's, where python3-torch is
"$python" -c 'import torch' 2>/dev/null ||
  { echo "learner_vs_torch.sh: no PyTorch for $python (apt-get install python3-torch)" >&2; exit 1; }
[ -x "$bin" ] || { echo "learner_vs_torch.sh: no binary at $bin" >&2; exit 1; }

# The paths this CPU runs, best first, and OpenBLAS's kernels for each.
best=$(env -u NEEDLERL_ISA "$bin" version | awk '/^  kernels /{print $2}')
paths=()
case "$best" in
  amx-bf16+avx512) paths=(amx-bf16+avx512 avx512 avx2) ;;  # AMX CPUs have AVX512_BF16 too
  avx512-bf16) paths=(avx512-bf16 avx512 avx2) ;;
  avx512) paths=(avx512 avx2) ;;
  avx2) paths=(avx2) ;;
  *) echo "learner_vs_torch.sh: no kernel path to compare on ($best)" >&2; exit 1 ;;
esac
core_of() {
  case "$1" in
    amx-bf16+avx512 | avx512-bf16) echo Cooperlake ;;
    avx512) echo SkylakeX ;;
    *) echo Haswell ;;
  esac
}

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for path in "${paths[@]}"; do
  core=$(core_of "$path")
  isa=$path
  [ "$path" = "amx-bf16+avx512" ] && isa=amx
  echo "== $path (OpenBLAS $core)" >&2
  NEEDLERL_ISA=$isa OPENBLAS_CORETYPE=$core "$bin" bench learner >"$tmp/needlerl_$path.json"
  native=$(jq -r .default_precision "$tmp/needlerl_$path.json")
  precisions=(fp32)
  [ "$native" = bf16 ] && precisions+=(bf16)
  for precision in "${precisions[@]}"; do
    for threads in 1 2; do
      OPENBLAS_CORETYPE=$core OPENBLAS_NUM_THREADS=$threads OMP_NUM_THREADS=$threads \
        "$python" bench/torch_td3.py --threads "$threads" --precision "$precision" \
        >"$tmp/torch_${path}_${precision}_$threads.json"
    done
  done
done

# One JSON object: per path, needlerl's bench and PyTorch's cases.
{
  echo '{"paths": {'
  first=1
  for path in "${paths[@]}"; do
    ((first)) || echo ','
    first=0
    printf '"%s": {"needlerl": ' "$path"
    cat "$tmp/needlerl_$path.json"
    printf ', "torch": ['
    sep=""
    for f in "$tmp"/torch_"${path}"_*.json; do
      printf '%s' "$sep"
      cat "$f"
      sep=","
    done
    printf ']}'
  done
  echo '}}'
} | jq . >"$out"

# The table: needlerl's default precision for the path against PyTorch's float32 (and bf16).
jq -r '
  "| path | needlerl precision | batch | threads | needlerl updates/s | PyTorch fp32 | ratio | PyTorch bf16 | ratio | gemm_fraction (yardstick GFLOP/s, core) |",
  "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
  (.paths | to_entries[] | .key as $path | .value as $v
   | ($v.needlerl.default_precision) as $p
   | $v.needlerl.cases[] | select(.precision == $p or .precision == "fp32")
   | . as $c
   | ([$v.torch[] | select(.precision == "fp32") | .cases[]
       | select(.batch == $c.batch and .threads == $c.threads) | .updates_per_s][0]) as $t32
   | ([$v.torch[] | select(.precision == "bf16") | .cases[]
       | select(.batch == $c.batch and .threads == $c.threads) | .updates_per_s][0]) as $t16
   | "| \($path) | \($c.precision) | \($c.batch) | \($c.threads) | \($c.updates_per_s | floor) | "
     + "\($t32 // 0 | floor) | \(if $t32 then ($c.updates_per_s / $t32 * 100 | round / 100) else "–" end) | "
     + "\(if $t16 then ($t16 | floor) else "–" end) | "
     + "\(if $t16 then ($c.updates_per_s / $t16 * 100 | round / 100) else "–" end) | "
     + "\($c.gemm_fraction * 100 | round / 100) (\($v.needlerl.gemm_gflops | floor), \($v.needlerl.gemm_core)) |")
' "$out"
echo
echo "Two threads over one at batch 2048 (needlerl):"
jq -r '.paths | to_entries[] | .key as $path | .value.needlerl.cases as $c
  | ($c | map(select(.batch == 2048)) | group_by(.precision)[]
     | (map(select(.threads == 1))[0].updates_per_s) as $one
     | (map(select(.threads == 2))[0].updates_per_s) as $two
     | "  \($path) \(.[0].precision): \($two / $one * 100 | round / 100) x")' "$out"
echo "bf16 GEMM 256³ one thread: needlerl's own, oneDNN's (PyTorch):"
jq -r '.paths | to_entries[] | "  \(.key): \(.value.needlerl.own_gemm_gflops.bf16 | floor) GFLOP/s, "
  + "\([.value.torch[] | .bf16_gemm_gflops // empty][0] // "–" | if type == "number" then floor else . end)"' "$out"
echo "(all figures: $out)"
