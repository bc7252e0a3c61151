#!/usr/bin/env bash
# The learner's update against the same update in PyTorch from Python, side by side, on
# demand (never part of `make test`). Usage:
#
#   benches/learner_vs_pytorch.sh [OUT_DIR]
#
# Each round runs, one after the other: `learner bench` for each algorithm, the optional
# BASELINE learner binary (an older build, e.g. the commit before a speed-up), and
# benches/pytorch_update.py in its two flavours (plain: as the thesis's code writes it; tuned:
# fused Adam, foreach soft update, frozen critic for the actor step). Rounds interleave the
# rows so a noisy, shared machine slows every row alike; the table reports each row's median
# over the rounds and its ratio to PyTorch (plain) within each round, median over rounds.
#
# PyTorch: torch==2.13.0 (libtorch's version) pip-installed into <repo>/.torch-venv (ignored;
# the same folder `deploy/libtorch.sh --cuda` uses). PyPI's Linux wheel pulls in the CUDA
# libraries (~4.7 GB) even to run on CPU; the first run downloads them.
#
# Environment: ALGOS (default "td3 ddpg ddqn"), ROUNDS (3), UPDATES (3000), THREADS (1),
#              BASELINE (a learner binary; none by default), LEARNER (default: the release
#              build, built first), PYTHON (default: .torch-venv's).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="${1:-$root/runs/learner-vs-pytorch}"
algos="${ALGOS:-td3 ddpg ddqn}"
rounds="${ROUNDS:-3}"
updates="${UPDATES:-3000}"
threads="${THREADS:-1}"
baseline="${BASELINE:-}"
mkdir -p "$out"
say() { printf 'learner_vs_pytorch: %s\n' "$*" >&2; }

venv="$root/.torch-venv"
python="${PYTHON:-$venv/bin/python}"
if ! "$python" -c 'import torch' 2>/dev/null; then
  if [ -n "${PYTHON:-}" ]; then
    say "ERROR: $PYTHON cannot import torch"
    exit 1
  fi
  say "installing torch==2.13.0 into $venv (about 4.7 GB, once)"
  [ -x "$venv/bin/python" ] || python3 -m venv "$venv"
  "$venv/bin/python" -m pip install --quiet "torch==2.13.0"
fi

learner="${LEARNER:-}"
if [ -z "$learner" ]; then
  "$root/deploy/setup.sh" >/dev/null
  (cd "$root" && cargo build --release --quiet -p pour-learner)
  learner="$root/target/release/learner"
fi
[ -x "$learner" ] || { say "ERROR: no learner binary at $learner"; exit 1; }
[ -z "$baseline" ] || [ -x "$baseline" ] || { say "ERROR: BASELINE $baseline is not executable"; exit 1; }

results="$out/results.jsonl"
: > "$results"
# Appends one JSON line tagged with the row and round.
record() {
  local row="$1" round="$2" line
  line=$(tail -n 1)
  case "$line" in
    '{'*) printf '{"row":"%s","round":%s,"result":%s}\n' "$row" "$round" "$line" >> "$results" ;;
    *) say "ERROR: $row gave no JSON line: $line"; exit 1 ;;
  esac
}
for round in $(seq 1 "$rounds"); do
  for algo in $algos; do
    say "round $round/$rounds: $algo"
    "$learner" bench --algo "$algo" --threads "$threads" --updates "$updates" --json \
      | record "learner:$algo" "$round"
    if [ -n "$baseline" ]; then
      "$baseline" bench --algo "$algo" --threads "$threads" --updates "$updates" --json \
        | record "baseline:$algo" "$round"
    fi
    for flavour in plain tuned; do
      "$python" -W ignore "$root/benches/pytorch_update.py" --algo "$algo" --flavour "$flavour" \
        --threads "$threads" --updates "$updates" 2>/dev/null | record "pytorch-$flavour:$algo" "$round"
    done
  done
done

python3 - "$results" "$threads" "$updates" "$learner" "$baseline" <<'EOF' | tee "$out/table.md"
import collections, json, statistics, sys
path, threads, updates, learner, baseline = sys.argv[1:6]
rows = [json.loads(l) for l in open(path)]
ups = collections.defaultdict(dict)
for r in rows:
    ups[r["row"]][r["round"]] = r["result"]["updates_per_second"]
print(f"updates/s, {threads} thread(s), batch 64, {updates} updates per run, median of "
      f"{len({r['round'] for r in rows})} interleaved rounds; ratio = row / PyTorch plain "
      f"in the same round (median). learner: {learner}" + (f"; baseline: {baseline}" if baseline else ""))
print()
print("| algorithm | row | updates/s | × PyTorch plain | × PyTorch tuned |")
print("|---|---|---|---|---|")
for algo in dict.fromkeys(r["row"].split(":")[1] for r in rows):
    plain, tuned = ups[f"pytorch-plain:{algo}"], ups[f"pytorch-tuned:{algo}"]
    for kind in ["learner", "baseline", "pytorch-plain", "pytorch-tuned"]:
        row = ups.get(f"{kind}:{algo}")
        if not row:
            continue
        ratio = lambda ref: statistics.median(row[k] / ref[k] for k in row if k in ref)
        print(f"| {algo} | {kind} | {statistics.median(row.values()):.0f} | "
              f"{ratio(plain):.2f} | {ratio(tuned):.2f} |")
EOF
say "rows in $results, table in $out/table.md"
