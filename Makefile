# The project's two commands. Each does its own set-up on a fresh clone (Rust components,
# libtorch into ./libtorch).
.PHONY: run test setup

# The main job. Its final form is `supervisor start --actors 8` with the default config, which
# arrives with issue #5; until then it runs the most complete thing that exists: the release
# build and `supervisor selfcheck` (libtorch, rapier3d, MCAP, iceoryx2 between processes).
run: setup
	cargo build --release --workspace --locked
	target/release/supervisor selfcheck
	@echo "run: 'supervisor start --actors 8' (training) is not implemented yet (issue #5); ran the self-check instead."

# Format check, clippy with warnings as errors, and the whole test suite; prints stage timings.
test:
	deploy/test.sh

setup:
	deploy/setup.sh
