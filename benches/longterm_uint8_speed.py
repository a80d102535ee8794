"""Sampling speed of a keypose model's int8 graph with int8 weights against the same graph with
the weights stored as uint8 + 128 (``benches/int8_to_uint8.py``), through the Rust sampler.

    git show 7736a6c:python/humomo/models_onnx/keypose/keypose-h36m.onnx > /tmp/keypose-h36m-old.onnx
    python benches/longterm_uint8_speed.py --old /tmp/keypose-h36m-old.onnx \\
        --new python/humomo/models_onnx/keypose/keypose-h36m.onnx [--repeats 15]

100 futures of 5 s from S5 walking_1 frames 0..300 of ``../shared/data/h36m``, T = 0.3, one
thread; the two graphs take turns (round-robin), median and minimum per graph.
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

from humomo._machine import cpu_description


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--old", required=True, help="the int8-weight graph")
    ap.add_argument("--new", required=True, help="the uint8-weight graph")
    ap.add_argument("--data", default="../shared/data/h36m")
    ap.add_argument("--repeats", type=int, default=15)
    a = ap.parse_args()
    import humomo.longterm as lt
    from humomo.data.h36m import load_h36m

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        past = load_h36m(a.data, subjects=("S5",))[("S5", "walking", 1)][:301]
    models = {"int8 weights (u8 x s8 kernels)": lt.load(a.old, threads=1),
              "uint8 weights (u8 x u8 kernels)": lt.load(a.new, threads=1)}
    times: dict[str, list[float]] = {k: [] for k in models}
    for m in models.values():
        m.sample(past, n=100, seconds=5, temperature=0.3, seed=0)
    for r in range(a.repeats):
        for k, m in models.items():
            t0 = time.perf_counter()
            m.sample(past, n=100, seconds=5, temperature=0.3, seed=r + 1)
            times[k].append(time.perf_counter() - t0)
    print(f"{cpu_description()}; 100 futures x 125 frames, T = 0.3, 1 thread, {a.repeats} calls each\n")
    print("| graph | median ms | min ms |\n|---|---:|---:|")
    for k, ts in times.items():
        print(f"| {k} | {1e3 * statistics.median(ts):.1f} | {1e3 * min(ts):.1f} |")


if __name__ == "__main__":
    main()
