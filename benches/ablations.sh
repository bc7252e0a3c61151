#!/usr/bin/env bash
# The learning ablations of docs/results.md ("Learning (issue 14)"): each of our changes to the
# thesis's learning numbers reverted on its own, TD3 non-visual κ, serial training, two seeds,
# each agent's best checkpoint evaluated on the testing setting (the benchmark's seeds).
#
#   benches/ablations.sh OUT [EPISODES] [EVAL_EPISODES] [SEEDS] [VARIANTS]
#
# critic-kappa is the other way round: a change tried on top of the default.
# Two agents train side by side (one libtorch thread each). Every variant's config is
# deploy/pour.toml with one line changed; OUT/results.jsonl gets one line per agent, and
# OUT/table.md the rows. Uses the release binaries (`cargo build --release` first).
set -euo pipefail
out=${1:?usage: benches/ablations.sh OUT [EPISODES] [EVAL_EPISODES] [SEEDS] [VARIANTS]}
episodes=${2:-200}
eval_episodes=${3:-200}
seeds=${4:-"0 1"}
variants=${5:-"default no-random-starts fan-in-init timeouts-bootstrap no-action-l2 best-by-training-reward critic-kappa"}
bin=${BIN:-target/release}
mkdir -p "$out"
# Every variant edits this copy, taken once: editing deploy/pour.toml while the script runs
# changes nothing here.
base="$out/pour.base.toml"
cp deploy/pour.toml "$base"

# Double-DQN on the default config (the ddqn variants revert its still bias and target period,
# or change its ε schedule).
ddqn() { sed 's/^algo = "td3" /algo = "ddqn" /' "$base"; }

# variant → the line of pour.toml it replaces and the replacement.
edit() {
  case "$1" in
    default) cat "$base" ;;
    no-random-starts) sed 's/^random_starts = 0.5 /random_starts = 0.0 /' "$base" ;;
    fan-in-init) sed 's/^output_init = 0.003 /output_init = 0.0 /' "$base" ;;
    timeouts-bootstrap) sed 's/^timeouts_terminal = true /timeouts_terminal = false /' "$base" ;;
    no-action-l2) sed 's/^action_l2 = 0.1 /action_l2 = 0.0 /' "$base" ;;
    best-by-training-reward) sed 's/^validate_every = 10 /validate_every = 0 /' "$base" ;;
    critic-kappa) sed 's/^critic_kappa = false /critic_kappa = true /' "$base" ;;
    ddqn) ddqn ;;
    ddqn-no-still-bias) ddqn | sed 's/^still_bias = 0.5 /still_bias = 0.0 /' ;;
    ddqn-target2) ddqn | sed 's/^target_update_every = 100 /target_update_every = 2 /' ;;
    ddqn-thesis) ddqn | sed 's/^still_bias = 0.5 /still_bias = 0.0 /' \
      | sed 's/^target_update_every = 100 /target_update_every = 2 /' ;;
    ddqn-slow-epsilon) ddqn | sed 's/^epsilon_decay = 0.001$/epsilon_decay = 0.0001/' ;;
    ddqn-ez) ddqn | sed 's/^epsilon_repeat_mu = 0.0 /epsilon_repeat_mu = 2.0 /' ;;
    ddqn-ez-slow-epsilon) ddqn | sed 's/^epsilon_repeat_mu = 0.0 /epsilon_repeat_mu = 2.0 /' \
      | sed 's/^epsilon_decay = 0.001$/epsilon_decay = 0.0001/' ;;
    *) echo "unknown variant $1" >&2; exit 2 ;;
  esac
}

one() {
  local v=$1 s=$2 dir="$out/$1-s$2"
  mkdir -p "$dir"
  edit "$v" > "$dir/config.in.toml"
  if [ "$v" != default ] && cmp -s "$dir/config.in.toml" "$base"; then
    echo "variant $v changed nothing in deploy/pour.toml" >&2; exit 2
  fi
  # A Double-DQN variant must change more than the algorithm (a line its sed missed).
  if [ "${v#ddqn-}" != "$v" ] && cmp -s "$dir/config.in.toml" <(ddqn); then
    echo "variant $v changed nothing in Double-DQN's config" >&2; exit 2
  fi
  local t0=$SECONDS
  "$bin/supervisor" start --serial --json --config "$dir/config.in.toml" --seed "$s" \
    --episodes "$episodes" --run-dir "$dir" > "$dir/train.json" 2> "$dir/train.log"
  local train_s=$((SECONDS - t0))
  local ckpt="$dir/checkpoints/best"; [ -d "$ckpt" ] || ckpt="$dir/checkpoints/latest"
  "$bin/actor" eval --setting testing --seed 1000000 --episodes "$eval_episodes" --jobs 1 \
    --json --checkpoint "$ckpt" > "$dir/eval.jsonl" 2> "$dir/eval.log"
  python3 - "$v" "$s" "$train_s" "$dir" >> "$out/results.jsonl" <<'PY'
import json, sys
v, s, train_s, d = sys.argv[1:]
ev = json.loads(open(f"{d}/eval.jsonl").read().strip().splitlines()[-1])
tr = json.loads(open(f"{d}/train.json").read().strip().splitlines()[-1])
print(json.dumps({"variant": v, "seed": int(s), "train_s": int(train_s), "episodes": tr["episodes"],
  "mean_outliers": ev["mean_outliers"], "acceptable_successes": ev["acceptable_successes"],
  "mean_reward": ev["mean_reward"], "eval_episodes": ev["episodes"],
  "in_box_fraction": ev["in_box_fraction"], "kept_in_cup": ev["kept_in_cup"]}))
PY
  echo "done $v seed $s: $(tail -n 1 "$out/results.jsonl")" >&2
}

jobs=()
for v in $variants; do for s in $seeds; do jobs+=("$v $s"); done; done
i=0
while [ $i -lt ${#jobs[@]} ]; do
  one ${jobs[$i]} &
  if [ $((i + 1)) -lt ${#jobs[@]} ]; then one ${jobs[$((i + 1))]} & fi
  wait
  i=$((i + 2))
done

python3 - "$out" > "$out/table.md" <<'PY'
import json, sys, collections
rows = [json.loads(l) for l in open(f"{sys.argv[1]}/results.jsonl")]
by = collections.OrderedDict()
for r in rows: by.setdefault(r["variant"], []).append(r)
# In box and kept in cup tell a pour from a pile that never left the cup (0 outliers either way).
print("| variant | seeds | testing outliers per seed | mean | AS per seed | mean reward | in box % per seed | episodes kept in cup per seed |")
print("|---|---|---|---|---|---|---|---|")
for v, rs in by.items():
    rs.sort(key=lambda r: r["seed"])
    outl = ", ".join("%.2f" % r["mean_outliers"] for r in rs)
    acc = ", ".join(str(r["acceptable_successes"]) for r in rs)
    mean = sum(r["mean_outliers"] for r in rs) / len(rs)
    rew = sum(r["mean_reward"] for r in rs) / len(rs)
    inbox = ", ".join("%.1f" % (100 * r["in_box_fraction"]) for r in rs)
    kept = ", ".join(str(r["kept_in_cup"]) for r in rs)
    print(f"| {v} | {len(rs)} | {outl} | {mean:.2f} | {acc} | {rew:.1f} | {inbox} | {kept} |")
PY
cat "$out/table.md"
