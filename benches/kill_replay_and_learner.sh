#!/usr/bin/env bash
# Issue 15's acceptance run: `supervisor start --actors 2 --duration 70 --json`, SIGKILL of the
# replay at ~20 s and of the learner at ~40 s. Prints `supervisor status --json`'s updates and
# policy version every second around each kill, then the run's summary.
#
#   benches/kill_replay_and_learner.sh [RUN_DIR]     (uses target/release; BIN= to change)
set -euo pipefail
bin=${BIN:-target/release}
dir=${1:-runs/kill-replay-and-learner}
rm -rf "$dir"
"$bin/supervisor" start --actors 2 --duration 70 --json --run-dir "$dir" > "$dir.summary.json" \
  2> "$dir.progress.log" &
sup=$!
# `supervisor status --json` prints status.json (the supervisor rewrites it every second) with
# `running` added; the per-second lines read the file directly, which is quicker.
field() { python3 -c "import json,sys; d=json.loads(sys.stdin.read()); print(d$1)"; }
status() { cat "$dir/status.json"; }
kill_at() {
  local name=$1 at=$2 until=$3 t0=$4
  while [ $((SECONDS - t0)) -lt "$at" ]; do sleep 0.2; done
  local pid
  pid=$(status | field "['pids']['$name']")
  echo "t=$((SECONDS - t0)) s: SIGKILL $name (pid $pid); before: $(status | field "['updates'], d['policy_version']") (updates, policy version)"
  kill -9 "$pid"
  local k=$SECONDS
  while [ $((SECONDS - t0)) -lt "$until" ]; do
    sleep 1
    echo "  +$((SECONDS - k)) s: updates, policy version, $name restarts: $(status | field "['updates'], d['policy_version'], d['${name}_restarts']")"
  done
  echo "  supervisor status --json: $("$bin/supervisor" status --run-dir "$dir" --json | field "['updates'], d['policy_version'], d['running']") (updates, policy version, running)"
}
t0=$SECONDS
until [ -f "$dir/status.json" ]; do sleep 0.2; done
kill_at replay 20 34 "$t0"
kill_at learner 40 55 "$t0"
wait "$sup" || true
echo "summary:"
cat "$dir.summary.json"
python3 - "$dir.summary.json" <<'PY'
import json, sys
s = json.loads(open(sys.argv[1]).read().strip().splitlines()[-1])
p, r, d, l = (s[k] for k in ["transitions_published", "transitions_received", "transitions_dropped", "transitions_lost"])
print(f"published {p} = received {r} + dropped {d} + lost {l}: {p == r + d + l}; lost {100 * l / max(p, 1):.2f} % of published")
print("clean_exits:", s["clean_exits"])
PY
