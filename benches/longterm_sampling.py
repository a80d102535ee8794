"""Time 100 futures of 5 s from one past window: the Rust sampler against the same loop in
PyTorch eager (issue 11, speed target < 50 ms through Rust on one thread).

    python benches/longterm_sampling.py --checkpoint ../runs/longterm/kp-gru-h36m/best.pt [--repeats 10]

All run the trained KP-GRU (the checkpoint is exported to temporary ONNX files for Rust, with
float32 and with int8 weights), one thread each, on the same past: S5 walking_1 frames 0..300 of ``../shared/data/h36m``. The Rust
timing is ``humomo.longterm.LongtermModel.sample`` (tokens of the past + sampling + synthesis);
the torch timing is :func:`humomo.models.kp_sampler.sample_futures` given the same tokens
(tokenisation not counted). Prints the median and minimum of ``--repeats`` calls after one
warm-up, and how many keyposes were sampled per future.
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--data", default="../shared/data/h36m")
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--samples", type=int, default=100)
    a = ap.parse_args()
    torch.set_num_threads(1)
    import humomo.longterm as lt
    from humomo.data.h36m import load_h36m
    from humomo.models.kp_sampler import sample_futures
    from humomo.train.kp_gru import export_kp_gru, load_kp_gru

    model, meta = load_kp_gru(a.checkpoint)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        past = load_h36m(a.data, subjects=("S5",))[("S5", "walking", 1)][:301]
    with tempfile.TemporaryDirectory() as d:
        m = lt.load(export_kp_gru(a.checkpoint, Path(d) / "kp.onnx"), threads=1)
        mq = lt.load(export_kp_gru(a.checkpoint, Path(d) / "kp-int8.onnx", quantize=True), threads=1)
        tok = m.tokens(past)
        centres = m.centres

        def rust(seed: int):
            return m.sample(past, n=a.samples, seconds=5, temperature=0.3, seed=seed)

        def rust_int8(seed: int):
            return mq.sample(past, n=a.samples, seconds=5, temperature=0.3, seed=seed)

        def eager(seed: int):
            return sample_futures(model, tok["distributions"], tok["durations"], tok["last_pose"], centres,
                                  n=a.samples, frames=125, temperature=0.3, rng=np.random.default_rng(seed))

        rows = []
        for name, fn in (("Rust (humomo.longterm, ONNX Runtime), float32 weights", rust),
                         ("Rust, int8 weights (export quantize=True)", rust_int8),
                         ("PyTorch eager (same loop), float32", eager)):
            fn(0)
            ts, kps = [], []
            for r in range(a.repeats):
                t0 = time.perf_counter()
                out = fn(r + 1)
                ts.append(time.perf_counter() - t0)
                kps.append(np.mean([len(x) for x in out.labels]))
            rows.append((name, 1e3 * np.median(ts), 1e3 * min(ts), float(np.mean(kps))))
    print(f"{cpu_description()}; torch {torch.__version__}, 1 thread; KP-GRU epoch {meta['epoch']} of "
          f"{Path(a.checkpoint).parent.name} (K = {model.clusters}, H = {model.hidden_size}); {a.samples} futures x 125 "
          f"frames, T = 0.3, {a.repeats} calls\n")
    print("| sampler | median ms | min ms | future keyposes per sample |\n|---|---:|---:|---:|")
    for name, med, mn, k in rows:
        print(f"| {name} | {med:.1f} | {mn:.1f} | {k:.1f} |")
    print(f"\nRust float32 is {rows[2][1] / rows[0][1]:.1f}x faster than eager, int8 {rows[2][1] / rows[1][1]:.1f}x (median).")


if __name__ == "__main__":
    main()
