#!/usr/bin/env bash
# Installs ONNX Runtime's C library (libonnxruntime.so 1.31.1, the version the `ort` crate
# 2.0.0-rc.15 is written for) into <repo>/onnxruntime/lib, with no manual step. It comes from
# the PyPI wheel `onnxruntime`, which carries the same library as the C release; only that one
# file is taken (the Python bindings are left out).
#
# The test suite runs the exported policies through it (`actor/tests/onnx_export.rs`, via `ort`
# with `load-dynamic`: the library is opened at run time, so nothing links against it).
#
# Idempotent: when <repo>/onnxruntime holds a checked install it downloads nothing and exits 0.
# Environment: POUR_ONNXRUNTIME_DIR (default <repo>/onnxruntime), PIP (default "python3 -m pip").
set -euo pipefail

ORT_VERSION=1.31.1

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
dest="${POUR_ONNXRUNTIME_DIR:-$root/onnxruntime}"
stamp_text="onnxruntime $ORT_VERSION"
stamp="$dest/.pour-install"
script=onnxruntime.sh
# shellcheck source=deploy/wheels.sh
source "$root/deploy/wheels.sh"

# Checks an install: the library is there and ldd resolves everything it needs.
verify() {
  local lib="$1/lib/libonnxruntime.so"
  [ -f "$lib" ] || { say "missing $lib"; return 1; }
  local missing
  missing=$(ldd "$lib" | grep 'not found' || true)
  [ -z "$missing" ] || { say "$lib has unresolved dependencies:"; say "$missing"; return 1; }
}

exit_if_installed
begin_install onnxruntime
fetch_wheel "onnxruntime==$ORT_VERSION" manylinux_2_28_x86_64
extract "$(ls "$work"/wheels/onnxruntime-*.whl)" "$stage" \
  "onnxruntime/capi/libonnxruntime.so.$ORT_VERSION=lib/libonnxruntime.so"
verify "$stage" || die "the extracted library in $stage failed its check" \
  "the wheel layout may have changed; run with 'bash -x deploy/onnxruntime.sh'"
echo "$stamp_text" > "$stage/.pour-install"
rm -rf "$dest"
mkdir -p "$(dirname "$dest")"
mv "$stage" "$dest"
say "installed $stamp_text in $dest ($(du -sh "$dest" | cut -f1))"
