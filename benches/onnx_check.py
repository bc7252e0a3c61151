#!/usr/bin/env python3
"""Checks an exported policy with onnxruntime against the Rust policy.

    target/release/actor export --checkpoint models/td3-nonvisual-kappa \
        --onnx /tmp/p.onnx --samples /tmp/s.json
    python3 benches/onnx_check.py /tmp/p.onnx /tmp/s.json     # pip install onnxruntime numpy

`--samples` holds a real episode's observations and what the Rust policy output on each
(`pour_actor::export::Samples`). This runs the whole episode through onnxruntime as one batch
and prints the largest difference per output; it fails (exit 1) above 1e-5.
"""
import json
import sys

import numpy as np
import onnxruntime as ort


def main(model_path, samples_path, tolerance=1e-5):
    samples = json.load(open(samples_path))
    session = ort.InferenceSession(model_path, providers=["CPUExecutionProvider"])
    obs = np.array(samples["observations"], dtype=np.float32)
    names = [o.name for o in session.get_outputs()]
    out = dict(zip(names, session.run(names, {"observation": obs})))
    expected = {"action": samples["actions"]}
    if samples["q"]:
        expected["q"] = samples["q"]
        expected["index"] = samples["index"]
    meta = session.get_modelmeta().custom_metadata_map
    worst = {}
    for name, want in expected.items():
        got = out[name].astype(np.float64)
        worst[name] = float(np.max(np.abs(got - np.array(want, dtype=np.float64))))
    print(json.dumps({
        "model": model_path,
        "algo": meta.get("pour.algo"),
        "obs": meta.get("pour.obs"),
        "observations": len(obs),
        "onnxruntime": ort.__version__,
        "max_abs_difference": worst,
        "within": tolerance,
        "ok": all(w <= tolerance for w in worst.values()),
    }))
    return 0 if all(w <= tolerance for w in worst.values()) else 1


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    sys.exit(main(sys.argv[1], sys.argv[2]))
