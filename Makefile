# The project's two commands. Each does its own set-up on a fresh clone (Rust components,
# libtorch into ./libtorch).
.PHONY: run test setup fuzz

# The main job: `supervisor start --actors 8` with the default config (`deploy/pour.toml`):
# replay, learner and 8 actors over iceoryx2 train the thesis's headline agent (TD3, non-visual
# with κ) in `runs/main` until 1000 episodes (or Ctrl-C), then its best checkpoint (by greedy
# validation; the final one if no validation ran) is evaluated on the testing setting with the
# thesis's protocol (200 episodes). Run again, it continues the run in `runs/main` (`--resume`;
# nothing to train once at its cap) and evaluates again. `make run EPISODES=50` caps
# the episodes, `ACTORS=4` changes the actor count.
RUN_DIR ?= runs/main
EPISODES ?=
ACTORS ?= 8
run: setup
	cargo build --release --workspace --locked
	target/release/supervisor selfcheck
	@# A run directory that already holds a run is continued, and it says so: `make run` twice
	@# trains on to the cap (nothing, once reached) and evaluates again. A new run: RUN_DIR=…
	if [ -e $(RUN_DIR)/config.toml ]; then \
	  echo "make run: $(RUN_DIR) holds a run: continuing it (supervisor start --resume $(RUN_DIR)); make run RUN_DIR=runs/NEW starts a new one"; \
	  target/release/supervisor start --resume $(RUN_DIR) --actors $(ACTORS) $(if $(EPISODES),--episodes $(EPISODES)); \
	else \
	  target/release/supervisor start --actors $(ACTORS) --run-dir $(RUN_DIR) $(if $(EPISODES),--episodes $(EPISODES)); \
	fi
	@# The checkpoint is chosen by the shell once the run has ended: make would expand a
	@# $$(wildcard …) before the recipe's first line, when a fresh clone has no run yet.
	ckpt=$(RUN_DIR)/checkpoints/best; [ -d "$$ckpt" ] || ckpt=$(RUN_DIR)/checkpoints/latest; \
	  echo "evaluating $$ckpt"; target/release/actor eval --setting testing --checkpoint "$$ckpt"

# Format check, clippy with warnings as errors, and the whole test suite; prints stage timings.
test:
	deploy/test.sh

setup:
	deploy/setup.sh

# Mutation fuzzing of every reader (logs, dumps, checkpoints, configs, wire records) on the
# stable toolchain; prints a JSON summary last (executions, failures, hangs, slowest_ms).
# `make fuzz FUZZ_ITERATIONS=10000` for a short run. Failing inputs go to target/fuzz-failures/.
FUZZ_ITERATIONS ?= 1000000
fuzz: setup
	cargo build --release --locked -p pour-fuzz
	target/release/fuzz --iterations $(FUZZ_ITERATIONS)
