#!/usr/bin/env python3
"""The test stage of `make test`: every test binary of the workspace, two at a time.

`cargo test` runs its test binaries one after another, and the long ones (a distributed run, two
hosts, a chaos run) mostly wait on child processes: over the whole suite a second core sat idle
a third of the time. This runner builds the binaries with cargo (`cargo test --no-run`, the
same units `cargo test` builds), then runs them as cargo would (each from its package's folder,
with the same arguments) with JOBS of them at once, and prints each one's result as it ends.
A failing binary's whole output is printed; the exit status is 1 if any failed.

Usage: deploy/run_tests.py [--jobs N] [-- ARGS for every test binary]
Environment: POUR_TEST_JOBS (default 2), POUR_TEST_TIMEOUT_S (per binary, default 1800: the
tests have watchdogs of their own; this one only keeps a hung binary from hanging CI).
"""

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor

RESULT = re.compile(
    r"test result: (\w+)\. (\d+) passed; (\d+) failed; (\d+) ignored; (\d+) measured; (\d+) filtered out"
)


def binaries(root):
    """Every test binary `cargo test --workspace` would run: (package, name, kind, path, dir)."""
    cmd = ["cargo", "test", "--workspace", "--locked", "--no-run", "--message-format=json-render-diagnostics"]
    proc = subprocess.run(cmd, cwd=root, stdout=subprocess.PIPE, check=False)
    if proc.returncode != 0:
        sys.exit(f"run_tests: {' '.join(cmd)} failed ({proc.returncode})")
    found = []
    for line in proc.stdout.decode().splitlines():
        try:
            msg = json.loads(line)
        except json.JSONDecodeError:
            continue
        if msg.get("reason") != "compiler-artifact" or not msg.get("profile", {}).get("test"):
            continue
        exe = msg.get("executable")
        if not exe:
            continue
        target = msg["target"]
        package = msg["package_id"]
        # "path+file:///…/deploy#pour-deploy@0.1.0" or "pour-deploy 0.1.0 (path+file:///…)"
        name = re.search(r"#([^@]+)@|^(\S+) ", package)
        package = (name.group(1) or name.group(2)) if name else package
        found.append((package, target["name"], target["kind"][0], exe, os.path.dirname(msg["manifest_path"])))
    return found


def order(found):
    """Longest first, as far as a fresh clone can know: the integration tests of pour-deploy (whole
    runs of processes), then those of pour-actor (episodes of physics), then the rest."""
    rank = {"pour-deploy": 0, "pour-actor": 1}
    return sorted(found, key=lambda b: (b[2] != "test", rank.get(b[0], 2), b[0], b[1]))


def run_one(b, extra, timeout_s, lock, totals):
    package, name, kind, exe, cwd = b
    label = f"{package} {name}" + (f" ({kind})" if kind != "test" else "")
    env = dict(os.environ, CARGO_MANIFEST_DIR=cwd, CARGO_PKG_NAME=package)
    start = time.monotonic()
    with tempfile.TemporaryFile() as out:
        # Its own process group: a binary past the timeout is killed with the children it spawned.
        p = subprocess.Popen([exe, *extra], cwd=cwd, env=env, stdout=out, stderr=subprocess.STDOUT,
                             start_new_session=True)
        try:
            code = p.wait(timeout=timeout_s)
            timed_out = False
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            code = p.wait()
            timed_out = True
        out.seek(0)
        text = out.read().decode(errors="replace")
    secs = time.monotonic() - start
    counts = [0, 0, 0]
    for m in RESULT.finditer(text):
        counts = [counts[0] + int(m.group(2)), counts[1] + int(m.group(3)), counts[2] + int(m.group(4))]
    ok = code == 0 and not timed_out
    with lock:
        totals["passed"] += counts[0]
        totals["failed"] += counts[1]
        totals["ignored"] += counts[2]
        if not ok:
            totals["failed_binaries"].append(label)
        why = "" if ok else (f" (killed after {timeout_s} s)" if timed_out else f" (exit {code})")
        print(f"{'ok  ' if ok else 'FAIL'} {label}: {counts[0]} passed, {counts[1]} failed, "
              f"{counts[2]} ignored, {secs:.1f} s{why}", flush=True)
        if not ok:
            print(f"---- output of {label} ({exe}) ----\n{text}---- end of {label} ----", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=int(os.environ.get("POUR_TEST_JOBS", "2")))
    ap.add_argument("extra", nargs="*", help="arguments for every test binary (after --)")
    a = ap.parse_args()
    if a.jobs < 1:
        sys.exit("run_tests: --jobs must be at least 1")
    timeout_s = int(os.environ.get("POUR_TEST_TIMEOUT_S", "1800"))
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    found = order(binaries(root))
    print(f"run_tests: {len(found)} test binaries, {a.jobs} at a time", flush=True)
    lock = threading.Lock()
    totals = {"passed": 0, "failed": 0, "ignored": 0, "failed_binaries": []}
    start = time.monotonic()
    with ThreadPoolExecutor(max_workers=a.jobs) as pool:
        for f in [pool.submit(run_one, b, a.extra, timeout_s, lock, totals) for b in found]:
            f.result()
    # Doc tests: rustdoc compiles them; cargo runs them (none today, but a new one must run).
    doc = subprocess.run(["cargo", "test", "--workspace", "--locked", "--doc", "-q"], cwd=root, check=False)
    if doc.returncode != 0:
        totals["failed_binaries"].append("doc tests")
    print(f"run_tests: {totals['passed']} passed, {totals['failed']} failed, {totals['ignored']} ignored "
          f"in {len(found)} binaries, {time.monotonic() - start:.0f} s", flush=True)
    if totals["failed_binaries"]:
        print("run_tests: FAILED: " + ", ".join(totals["failed_binaries"]), flush=True)
        sys.exit(1)


if __name__ == "__main__":
    main()
