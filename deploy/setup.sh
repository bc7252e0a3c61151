#!/usr/bin/env bash
# Everything a fresh machine needs before building pour: the Rust components the checks use
# (rustfmt, clippy), libtorch (deploy/libtorch.sh) and ONNX Runtime for the ONNX test
# (deploy/onnxruntime.sh). Idempotent: a second run changes nothing.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

if ! command -v cargo >/dev/null; then
  echo "setup: cargo not found; install Rust with rustup (https://rustup.rs), then run this again" >&2
  exit 1
fi
for component in rustfmt clippy; do
  probe=$([ "$component" = rustfmt ] && echo "cargo fmt --version" || echo "cargo clippy --version")
  if ! $probe >/dev/null 2>&1; then
    command -v rustup >/dev/null || {
      echo "setup: $component is missing and rustup is not available to add it" >&2
      exit 1
    }
    echo "setup: adding the Rust component $component" >&2
    rustup component add "$component"
  fi
done
"$root/deploy/libtorch.sh"
"$root/deploy/onnxruntime.sh"
