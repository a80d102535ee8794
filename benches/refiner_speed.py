"""Time 100 futures of 5 s from one past window with and without the GCN refiner (issue 11,
speed target < 50 ms through Rust on one thread, refiner included), and the refiner itself in
Rust against the same refiner in PyTorch eager on the same futures.

    python benches/refiner_speed.py --refiner-checkpoint ../runs/kp-refiner-h36m/best.pt [--repeats 10]

The sampler is the committed ``keypose-h36m`` (int8 weights stored as uint8); the refiner
checkpoint is exported to a temporary ONNX file. One thread each; the past is S5 walking_1 frames
0..300 of ``../shared/data/h36m``. Prints the median and minimum of ``--repeats`` calls after one
warm-up.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import torch

from humomo._machine import cpu_description


def _time(fn, repeats: int) -> tuple[float, float]:
    fn(0)
    ts = []
    for i in range(repeats):
        t0 = time.perf_counter()
        fn(i + 1)
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts)) * 1e3, float(np.min(ts)) * 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--refiner-checkpoint", required=True)
    ap.add_argument("--data", default="../shared/data/h36m")
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--samples", type=int, default=100)
    a = ap.parse_args()
    torch.set_num_threads(1)
    import humomo.longterm as lt
    from humomo import _core
    from humomo.data.h36m import load_h36m
    from humomo.train.kp_refiner import export_kp_refiner, load_kp_refiner

    model, _ = load_kp_refiner(a.refiner_checkpoint)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        past = load_h36m(a.data, subjects=("S5",))[("S5", "walking", 1)][:301]
    with tempfile.TemporaryDirectory() as d:
        path = export_kp_refiner(a.refiner_checkpoint, Path(d) / "refiner.onnx")
        plain = lt.load("keypose-h36m", threads=1)
        refined = lt.load("keypose-h36m", threads=1, refiner=path)
        r = _core.OnnxKeyposeRefiner(str(path), intra_threads=1)
        fut = plain.sample(past, n=a.samples, seconds=5, seed=0)
        flat = fut.poses.reshape(a.samples, fut.frames, -1)
        last = np.asarray(fut.observed["last_pose"], dtype=np.float64)
        win = torch.from_numpy(np.concatenate([np.broadcast_to(last.astype(np.float32), (a.samples, 1, flat.shape[2])),
                                               flat[:, :124]], axis=1))

        def eager(_seed: int):
            with torch.no_grad():
                model(win)

        rows = [
            ("sampler alone (Rust)", _time(lambda s: plain.sample(past, n=a.samples, seconds=5, seed=s), a.repeats)),
            ("sampler + refiner (Rust)", _time(lambda s: refined.sample(past, n=a.samples, seconds=5, seed=s), a.repeats)),
            ("refiner alone, Rust", _time(lambda s: r.refine(flat, last), a.repeats)),
            ("refiner alone, torch eager", _time(eager, a.repeats)),
        ]
    h = model.hparams
    print(f"{cpu_description()}; one thread; {a.samples} futures of 125 frames (5 s); refiner hidden {h['hidden']}, "
          f"{h['stages']} stages; {a.repeats} repeats\n")
    print("| path | median ms | min ms |\n|---|---:|---:|")
    for name, (med, mn) in rows:
        print(f"| {name} | {med:.1f} | {mn:.1f} |")


if __name__ == "__main__":
    main()
