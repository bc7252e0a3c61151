#!/usr/bin/env bash
# Where an update's time goes: `perf record` of `learner bench`, samples grouped into
# categories by symbol. Usage:
#
#   benches/profile_learner.sh [LEARNER_BINARY]   (default: target/release/learner)
#
# Environment: ALGO (td3), UPDATES (2000), FREQ (1999 Hz). Needs `perf` (linux-perf).
# The shares cover the whole process (start-up and the 200 untimed updates included; at
# these lengths start-up is under 5 %).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
learner="${1:-$root/target/release/learner}"
algo="${ALGO:-td3}"
updates="${UPDATES:-2000}"
command -v perf >/dev/null || { echo "profile_learner: perf not found (apt-get install linux-perf)" >&2; exit 1; }
data="$(mktemp -d)/perf.data"
perf record -q -F "${FREQ:-1999}" -o "$data" "$learner" bench --algo "$algo" --threads 1 \
  --updates "$updates" --json 2>/dev/null | tail -n 1 >&2
perf report -i "$data" --no-children --sort dso,sym 2>/dev/null | python3 -c '
import re, sys
cats = [
    ("matrix products (MKL sgemm)", lambda d, s: "mkl_blas" in s or "gemm" in s),
    ("fused host loops: Adam, the soft update, LayerNorm, ReLU and bias of the host networks (the old Adam in element-wise kernels)", lambda d, s: "adam::" in s or "soft_update" in s or "fused::" in s or "host::" in s),
    ("LayerNorm kernels", lambda d, s: "LayerNorm" in s or "RowwiseMoments" in s),
    ("element-wise kernels", lambda d, s: "VectorizedLoop" in s or "cpu_kernel" in s or "_kernel" in s),
    ("allocator (glibc malloc/free, page faults)", lambda d, s: d in ("libc.so.6", "[kernel.kallsyms]") and re.search("malloc|free|alloc|page|unlink|consolidate|fault|clear_page|mmap|unmap", s)),
    ("dispatch, autograd and tensor bookkeeping", lambda d, s: d in ("libtorch_cpu.so", "libc10.so", "libtorch.so", "ld-linux-x86-64.so.2", "libstdc++.so.6.0.30")),
]
share = {name: 0.0 for name, _ in cats}
other = 0.0
for line in sys.stdin:
    m = re.match(r"\s*([0-9.]+)%\s+(\S+)\s+\[.\]\s+(.*)", line)
    if not m:
        continue
    pct, dso, sym = float(m.group(1)), m.group(2), m.group(3)
    for name, test in cats:
        if test(dso, sym):
            share[name] += pct
            break
    else:
        other += pct
print("| where | share of samples |")
print("|---|---|")
for name, _ in cats:
    print(f"| {name} | {share[name]:.1f} % |")
print(f"| other (our code, tch wrappers, kernel) | {other:.1f} % |")
'
