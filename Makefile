# The project's two commands. Each does its own set-up on a fresh clone (Rust components,
# libtorch into ./libtorch).
.PHONY: run test setup

# The main job. Its final form is `supervisor start --actors 8` (issue #5). Until then it trains
# the thesis's headline agent (TD3, non-visual with κ, default config `deploy/pour.toml`) with
# serial training in `runs/main` (resumes if that run exists), then evaluates its best checkpoint
# on the testing setting with the thesis's protocol (200 episodes). `make run EPISODES=50` caps
# the training episodes.
RUN_DIR ?= runs/main
EPISODES ?=
run: setup
	cargo build --release --workspace --locked
	target/release/supervisor selfcheck
	target/release/supervisor start --serial --run-dir $(RUN_DIR) $(if $(EPISODES),--episodes $(EPISODES))
	ckpt=$(RUN_DIR)/checkpoints/best; test -d $$ckpt || ckpt=$(RUN_DIR)/checkpoints/latest; \
	target/release/actor eval --setting testing --checkpoint $$ckpt

# Format check, clippy with warnings as errors, and the whole test suite; prints stage timings.
test:
	deploy/test.sh

setup:
	deploy/setup.sh
