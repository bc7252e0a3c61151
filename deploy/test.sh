#!/usr/bin/env bash
# The test command (`make test`, and so CI): set-up, format check, build, clippy, docs, tests.
# Prints how long each stage took.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

# No incremental caches: a build from nothing (a fresh clone, CI) skips writing them, 113 s
# instead of 161 s for the workspace's own crates here (`cargo test --workspace --no-run`).
# Set CARGO_INCREMENTAL=1 to keep them when running `make test` again and again.
export CARGO_INCREMENTAL="${CARGO_INCREMENTAL:-0}"

declare -a report=()
stage() { # name command...
  local name="$1"
  shift
  local start=$SECONDS
  echo "==> $name: $*" >&2
  "$@"
  report+=("$(printf '%-8s %4ds' "$name" $((SECONDS - start)))")
}
total_start=$SECONDS
trap 'echo "==> timings:" >&2; printf "    %s\n" "${report[@]}" >&2; echo "    total    $((SECONDS - total_start))s" >&2' EXIT

stage setup deploy/setup.sh
stage fmt cargo fmt --all -- --check
stage build cargo test --workspace --no-run --locked
stage clippy cargo clippy --workspace --all-targets --locked -- -D warnings
# The library crates warn on missing docs (`#![warn(missing_docs)]`); clippy above makes that an
# error, and rustdoc must build every crate's docs without a warning (broken links included).
stage doc env RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --locked
# Every test binary `cargo test --workspace` runs, two at a time (deploy/run_tests.py: the long
# ones mostly wait on child processes); then the doc tests.
stage tests deploy/run_tests.py
