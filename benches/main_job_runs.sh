#!/usr/bin/env bash
# The main job N times (`supervisor start --actors 8`, the default config, as `make run` runs
# it), each run's checkpoints/best and checkpoints/latest evaluated on the testing setting
# (200 episodes). Prints, per run, the training summary line and both evaluations.
#
#   benches/main_job_runs.sh OUT_DIR [RUNS]      (release binaries: cargo build --release)
set -euo pipefail
out="$1"
runs="${2:-3}"
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
mkdir -p "$out"
for i in $(seq 1 "$runs"); do
  d="$out/main$i"
  rm -rf "$d"
  t0=$SECONDS
  "$root/target/release/supervisor" start --actors 8 --run-dir "$d" --json >"$d.train.json" 2>"$d.train.log"
  echo "main$i trained in $((SECONDS - t0)) s: $(tail -1 "$d.train.json")"
  for c in best latest; do
    "$root/target/release/actor" eval --setting testing --json --jobs 2 \
      --checkpoint "$d/checkpoints/$c" 2>/dev/null | tail -1 >"$d.$c.json"
    echo "main$i $c: $(python3 -c 'import json,sys; d=json.load(open(sys.argv[1])); print(d["mean_outliers"], d["acceptable_successes"])' "$d.$c.json")"
  done
done
