#!/usr/bin/env bash
# Installs libtorch for tch 0.26 (libtorch 2.13.0) into <repo>/libtorch, with no manual step.
#
# Default (CPU): takes only what a CPU build needs from the PyPI wheels, not the 4 GB CUDA stack:
#   torch==2.13.0              -> torch/lib/{libtorch_cpu,libtorch,libc10,libgomp,...}.so, torch/include
#   nvidia-cuda-runtime 13.0.96 -> libcudart.so.13  (libtorch_cpu.so links against it even on CPU)
#   nvidia-cuda-cupti 13.0.85   -> libcupti.so.13   (same)
# libtorch_cuda.so and the cuDNN/cuBLAS/NCCL wheels are left out, so the folder stays under 1 GB.
#
# Opt-in CUDA (GPU machines): POUR_TORCH=cuda deploy/libtorch.sh   (or: deploy/libtorch.sh --cuda)
#   pip-installs the full torch==2.13.0 (about 4.7 GB) into <repo>/.torch-venv and points
#   <repo>/libtorch at its torch package, so the same cargo config builds against it.
#
# Idempotent: when <repo>/libtorch already holds a checked install of the requested flavour it
# downloads nothing and exits 0. Every install is checked (version file, headers, every library's
# dependencies resolve) before it is marked done.
#
# Environment: POUR_TORCH=cpu|cuda (default cpu), POUR_LIBTORCH_DIR (default <repo>/libtorch),
#              PIP (default "python3 -m pip").
set -euo pipefail

TORCH_VERSION=2.13.0
CUDART_VERSION=13.0.96
CUPTI_VERSION=13.0.85

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
dest="${POUR_LIBTORCH_DIR:-$root/libtorch}"
flavour="${POUR_TORCH:-cpu}"
for arg in "$@"; do
  case "$arg" in
    --cuda) flavour=cuda ;;
    --cpu) flavour=cpu ;;
    -h|--help) sed -n '2,20p' "$0"; exit 0 ;;
    *) echo "libtorch.sh: unknown argument '$arg' (try --help)" >&2; exit 2 ;;
  esac
done
case "$flavour" in
  cpu|cuda) ;;
  *) echo "libtorch.sh: POUR_TORCH must be 'cpu' or 'cuda', not '$flavour'" >&2; exit 2 ;;
esac
stamp_text="libtorch $TORCH_VERSION $flavour"
stamp="$dest/.pour-install"

script=libtorch.sh
# shellcheck source=deploy/wheels.sh
source "$root/deploy/wheels.sh"

# Checks an install: version, headers, and that ldd resolves every library the CPU build links.
verify() {
  local dir="$1"
  [ -f "$dir/include/torch/csrc/api/include/torch/torch.h" ] || { say "missing torch headers in $dir/include"; return 1; }
  [ -f "$dir/build-version" ] || { say "missing $dir/build-version"; return 1; }
  case "$(cat "$dir/build-version")" in
    "$TORCH_VERSION"*) ;;
    *) say "$dir/build-version says '$(cat "$dir/build-version")', tch 0.26 needs $TORCH_VERSION"; return 1 ;;
  esac
  local lib missing
  [ -f "$dir/lib/libtorch.so" ] || { say "missing $dir/lib/libtorch.so"; return 1; }
  # libtorch.so is only a shim that names libtorch_cuda.so; the linker drops it (--as-needed) as no
  # symbol comes from it, so the CPU libraries are the ones that must resolve.
  for lib in libtorch_cpu.so libc10.so; do
    [ -f "$dir/lib/$lib" ] || { say "missing $dir/lib/$lib"; return 1; }
    # LD_LIBRARY_PATH is not needed at run time (binaries carry an rpath); here it only stands in
    # for that rpath so ldd can tell whether the folder is complete.
    missing=$(LD_LIBRARY_PATH="$dir/lib" ldd "$dir/lib/$lib" | grep 'not found' || true)
    [ -z "$missing" ] || { say "$lib has unresolved dependencies:"; say "$missing"; return 1; }
  done
}

exit_if_installed
begin_install libtorch

if [ "$flavour" = cpu ]; then
  fetch_wheel "torch==$TORCH_VERSION" manylinux_2_28_x86_64
  fetch_wheel "nvidia-cuda-runtime==$CUDART_VERSION" manylinux2014_x86_64
  fetch_wheel "nvidia-cuda-cupti==$CUPTI_VERSION" manylinux_2_25_x86_64
  torch_whl=$(ls "$work"/wheels/torch-*.whl)
  say "extracting the CPU libraries and headers"
  # Only the libraries a CPU build loads; libtorch_cuda.so (and its cuDNN/cuBLAS deps) stay out.
  extract "$torch_whl" "$stage" \
    torch/include/=include/ \
    torch/lib/libtorch_cpu.so=lib/libtorch_cpu.so \
    torch/lib/libtorch.so=lib/libtorch.so \
    torch/lib/libc10.so=lib/libc10.so \
    torch/lib/libgomp=lib/libgomp \
    torch/lib/libshm.so=lib/libshm.so \
    torch/lib/libtorch_global_deps.so=lib/libtorch_global_deps.so \
    torch/version.py=version.py
  # Only the two sonames libtorch_cpu.so names; the wheels' headers, static libraries and
  # profiler extras are not loaded by a CPU build.
  extract "$(ls "$work"/wheels/nvidia_cuda_runtime-*.whl)" "$stage" nvidia/cu13/lib/libcudart.so.13=lib/libcudart.so.13
  extract "$(ls "$work"/wheels/nvidia_cuda_cupti-*.whl)" "$stage" nvidia/cu13/lib/libcupti.so.13=lib/libcupti.so.13
  python3 -c "import re,sys; print(re.search(r\"__version__ *= *'([^']+)'\", open(sys.argv[1]).read()).group(1))" \
    "$stage/version.py" > "$stage/build-version"
  rm -f "$stage/version.py"
  verify "$stage" || die "the extracted libtorch in $stage failed its check" \
    "the wheel layout may have changed; run with 'bash -x deploy/libtorch.sh' and see REFERENCE.md section 5"
  echo "$stamp_text" > "$stage/.pour-install"
  rm -rf "$dest"
  mkdir -p "$(dirname "$dest")"
  mv "$stage" "$dest"
else
  venv="$root/.torch-venv"
  if [ ! -x "$venv/bin/python" ]; then
    say "creating $venv"
    python3 -m venv "$venv" || die "python3 -m venv failed" "install python3-venv"
  fi
  say "pip-installing the full torch==$TORCH_VERSION with CUDA (about 4.7 GB)"
  "$venv/bin/python" -m pip install --quiet "torch==$TORCH_VERSION" \
    || die "pip install torch==$TORCH_VERSION failed" "check the network and disk space (about 5 GB)"
  torch_dir=$("$venv/bin/python" -c 'import torch, os; print(os.path.dirname(torch.__file__))')
  "$venv/bin/python" -c 'import torch; print(torch.__version__)' > "$torch_dir/build-version"
  # libtorch is a link to the real package: the rpath that deploy/rpath.rs writes canonicalises
  # it, so the CUDA libraries' own $ORIGIN-relative paths to the nvidia wheels keep working.
  rm -rf "$dest"
  ln -s "$torch_dir" "$dest"
  verify "$dest" || die "the CUDA torch in $torch_dir failed its check"
  echo "$stamp_text" > "$dest/.pour-install"
fi

size=$(du -sh "$(readlink -f "$dest")" | cut -f1)
say "installed $stamp_text in $dest ($size)"
