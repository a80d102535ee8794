"""Rewrite committed int8 ONNX models so that ONNX Runtime computes them exactly on every x86 CPU.

    python benches/int8_to_uint8.py python/humomo/models_onnx/keypose/keypose-h36m.onnx [...]

Each ``MatMulInteger`` weight (and zero point) stored as int8 becomes uint8 + 128
(:func:`humomo.export.int8_weights_as_uint8`): the same products, but on CPUs without VNNI
ONNX Runtime then avoids its saturating uint8 x int8 kernel. Prints, per model, the sha256
before and after and, on random inputs, the largest output difference between the two
graphs on *this* CPU (zero on a VNNI CPU, large on an AVX2-only one), written atomically.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import tempfile
from pathlib import Path

import numpy as np

from humomo._machine import cpu_description
from humomo.export import int8_weights_as_uint8


def _outputs(graph: bytes, feed: dict) -> list[np.ndarray]:
    import onnxruntime as ort

    return ort.InferenceSession(graph, providers=["CPUExecutionProvider"]).run(None, feed)


def _feed(graph: bytes) -> dict:
    import onnx

    m = onnx.load_from_string(graph)
    props = {p.key: p.value for p in m.metadata_props}
    k, h, layers = int(props["humomo.clusters"]), int(props["humomo.hidden"]), int(props["humomo.layers"])
    g = np.random.default_rng(0)
    return {"labels": g.dirichlet(np.ones(k), 16).astype(np.float32),
            "durations": g.dirichlet(np.ones(5), 16).astype(np.float32),
            "hidden": g.normal(0, 0.5, (layers, 16, h)).astype(np.float32)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs="+", type=Path)
    a = ap.parse_args()
    print(f"machine: {cpu_description()}")
    for path in a.models:
        old = path.read_bytes()
        new = int8_weights_as_uint8(old)
        if new == old:
            print(f"{path}: nothing to rewrite")
            continue
        feed = _feed(old)
        diffs = [float(np.abs(x - y).max()) for x, y in zip(_outputs(old, feed), _outputs(new, feed))]
        with tempfile.NamedTemporaryFile(dir=path.parent, delete=False) as f:
            f.write(new)
        os.replace(f.name, path)
        print(f"{path}: sha256 {hashlib.sha256(old).hexdigest()} -> {hashlib.sha256(new).hexdigest()}, "
              f"{len(new):,} bytes; largest output difference old vs new on this CPU: "
              + ", ".join(f"{d:.3g}" for d in diffs) + " (label logits, duration logits, hidden)")


if __name__ == "__main__":
    main()
