#!/usr/bin/env bash
# Environment speed of two `actor` binaries, interleaved rounds (the machines are noisy: only
# ratios within one run mean anything). Prints one line per run: round, policy, binary, steps/s,
# rapier steps per RL step.
#
#   benches/interleaved_env_bench.sh BASE_ACTOR NEW_ACTOR [ROUNDS]
#
# Issue 32's AVX2 build was made with
#   RUSTFLAGS="-C target-cpu=x86-64-v3" CARGO_TARGET_DIR=/tmp/tgt-v3 \
#     cargo build --release -p pour-actor --features rapier3d/simd8
# (rapier3d's `simd8` enabled from the command line; it is not a feature of ours).
set -euo pipefail
base="$1"
new="$2"
rounds="${3:-2}"
for round in $(seq 1 "$rounds"); do
  for policy in stay sweep; do
    for which in base new; do
      exe="$base"
      [ "$which" = new ] && exe="$new"
      line=$("$exe" bench --obs nonvisual --objects 50 --policy "$policy" --json 2>/dev/null | tail -1)
      echo "$round $policy $which $(python3 -c 'import sys,json; d=json.loads(sys.argv[1]); print(d["steps_per_second"], d["rapier_steps_per_step_mean"])' "$line")"
    done
  done
done
