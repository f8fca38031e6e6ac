#!/usr/bin/env bash
# Times every probe kernel of gen_probes.py on the selected adapter, one after another
# (nothing else should run). Usage: benchmarks/probes/run_probes.sh [DIR]
set -euo pipefail
dir="${1:-/tmp/attmc-probes}"
[ -n "${XDG_RUNTIME_DIR:-}" ] || export XDG_RUNTIME_DIR=/tmp
probe="$(dirname "$0")/../../target/release/kernel_probe"
for spec in a_loops b_unrolled "c_storage_soa --soa" d_storage_aos \
            a_loops_wg8 a_loops_wg16 a_loops_wg32 a_loops_wg128 a_loops_wg256 \
            b_unrolled_wg8 b_unrolled_wg16 b_unrolled_wg32 b_unrolled_wg128 b_unrolled_wg256 \
            "a_loops_f64 --f64" "b_unrolled_f64 --f64"; do
  set -- $spec
  name="$1"; shift
  "$probe" "$dir/$name.wgsl" --n 8192 --reps 16 --dispatches 3 "$@"
done
