#!/usr/bin/env python3
"""Compares two run directories of `supervisor start --serial` for a behaviour-unchanged check.

    benches/compare_runs.py RUN_A RUN_B

- metrics.csv: every column but wall_s (a clock reading) must be identical, row by row;
- every checkpoint (checkpoints/latest, checkpoints/best): every tensor of every *.safetensors
  file must hold the same bytes (compared by tensor name, since the files' header order may
  differ), and state.json must be equal.

Prints what differs and exits 1, or prints a one-line summary and exits 0. Standard library only.
"""
import csv
import json
import os
import struct
import sys


def tensors(path):
    with open(path, "rb") as f:
        n = struct.unpack("<Q", f.read(8))[0]
        header = json.loads(f.read(n))
        data = f.read()
    out = {}
    for name, info in header.items():
        if name == "__metadata__":
            continue
        a, b = info["data_offsets"]
        out[name] = (info["dtype"], tuple(info["shape"]), data[a:b])
    return out


def metrics(run):
    with open(os.path.join(run, "metrics.csv")) as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        r.pop("wall_s", None)
    return rows


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    a, b = sys.argv[1:]
    problems = []
    ma, mb = metrics(a), metrics(b)
    if len(ma) != len(mb):
        problems.append(f"metrics.csv: {len(ma)} rows vs {len(mb)}")
    for i, (ra, rb) in enumerate(zip(ma, mb)):
        if ra != rb:
            diff = {k: (ra.get(k), rb.get(k)) for k in ra if ra.get(k) != rb.get(k)}
            problems.append(f"metrics.csv row {i + 1}: {diff}")
            break
    n_tensors = 0
    for ck in ("latest", "best"):
        da, db = os.path.join(a, "checkpoints", ck), os.path.join(b, "checkpoints", ck)
        if os.path.isdir(da) != os.path.isdir(db):
            problems.append(f"checkpoints/{ck} exists in only one run")
            continue
        if not os.path.isdir(da):
            continue
        files = sorted(f for f in os.listdir(da) if f.endswith(".safetensors"))
        if files != sorted(f for f in os.listdir(db) if f.endswith(".safetensors")):
            problems.append(f"checkpoints/{ck}: different files")
            continue
        for f in files:
            ta, tb = tensors(os.path.join(da, f)), tensors(os.path.join(db, f))
            if ta.keys() != tb.keys():
                problems.append(f"{ck}/{f}: different tensor names")
            for name in ta:
                n_tensors += 1
                if ta[name] != tb.get(name):
                    problems.append(f"{ck}/{f}: tensor {name} differs")
        sa = json.load(open(os.path.join(da, "state.json")))
        sb = json.load(open(os.path.join(db, "state.json")))
        if sa != sb:
            problems.append(f"{ck}/state.json: {sa} vs {sb}")
    if problems:
        print("DIFFERENT:\n  " + "\n  ".join(problems))
        sys.exit(1)
    print(f"identical: {len(ma)} metrics rows (all columns but wall_s), {n_tensors} tensors, state.json")


if __name__ == "__main__":
    main()
