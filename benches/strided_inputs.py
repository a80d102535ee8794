"""Strided and float32 inputs against contiguous float64 ones, one case per kernel family.

    python benches/strided_inputs.py [--repeats 7] [--markdown]

Each kernel family runs on the same values in four memory layouts: C-contiguous float64 (the
baseline, borrowed without a copy), Fortran order, a column slice of a wider array (inner
stride 2) and C-contiguous float32, taking turns (round-robin). The table gives the median wall
time of each, its ratio to the baseline and the spread of its timings (target: within 1.2x,
with one contiguous copy at most). Human3.6M cases use
the real data in ../shared/data when present, else synthetic data of the same shape. numpy's
own ``np.ascontiguousarray`` copy of the same input is shown for scale.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from humomo._machine import cpu_description

import humomo

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "h36m"


def layouts(a: np.ndarray) -> dict[str, np.ndarray]:
    """The same values of a (rows, cols) or (batch, rows, cols) array in four layouts."""
    wide = np.zeros(a.shape[:-1] + (2 * a.shape[-1],), dtype=a.dtype)
    wide[..., ::2] = a
    return {"C float64": np.ascontiguousarray(a, dtype=np.float64), "F order": np.asfortranarray(a),
            "column slice": wide[..., ::2], "float32": np.ascontiguousarray(a, dtype=np.float32)}


def timeit(fn, repeats: int) -> float:
    fn()
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def h36m_sequences() -> tuple[list[np.ndarray], list[np.ndarray], str]:
    """(exp-map rows (T, 99), positions of the 22 used joints (T, 66)) of every sequence."""
    if (DATA / "h36m_expmap_25fps.npz").exists():
        from humomo.data import load_h36m
        from humomo.kinematics import H36M_USED_22

        z = np.load(DATA / "h36m_expmap_25fps.npz")
        exp = [z[k].astype(np.float64) for k in sorted(z.files)]
        ms = load_h36m(DATA, warn=False)
        pos = [ms[k][:, H36M_USED_22].reshape(ms[k].shape[0], -1) for k in ms]
        return exp, pos, "Human3.6M (real, 189 sequences, 215,011 frames)"
    rng = np.random.default_rng(0)
    exp = [rng.normal(scale=0.3, size=(1138, 99)) for _ in range(189)]
    pos = [np.cumsum(rng.normal(size=(1138, 66)), axis=0) for _ in range(189)]
    return exp, pos, "synthetic, Human3.6M-sized (189 x 1138 frames)"


def cases(repeats: int, only: str | None = None):
    rng = np.random.default_rng(1)
    exp, pos, src = h36m_sequences()
    pairs_x = rng.normal(size=(256, 100, 66))
    pairs_y = rng.normal(size=(256, 100, 66))
    one_x, one_y = rng.normal(size=(1000, 66)), rng.normal(size=(1000, 66))
    points = np.concatenate(pos)[::10]
    centres = points[rng.choice(len(points), 200, replace=False)]
    out = []

    def family(name, make, run):
        if only is not None and not name.startswith(only):
            return
        # The layouts take turns (round-robin, each round starting one layout later), so a
        # drift in the machine's speed (this VM's shared cores) hits every layout alike.
        args = make()
        lays = list(args)
        times: dict[str, list[float]] = {lay: [] for lay in lays}
        for lay in lays:
            run(args[lay])  # warm-up
        for r in range(repeats):
            for lay in lays[r % len(lays):] + lays[:r % len(lays)]:
                t0 = time.perf_counter()
                run(args[lay])
                times[lay].append(time.perf_counter() - t0)
        base = statistics.median(times[lays[0]])
        for lay in lays:
            t = statistics.median(times[lay])
            q = statistics.quantiles(times[lay], n=4) if repeats >= 4 else [t, t, t]
            out.append((name, lay, t, t / base, (q[2] - q[0]) / t))

    family("dtw (1000 x 1000 frames, 66-D)", lambda: layouts(one_x), lambda x: humomo.dtw(x, one_y))
    family("dtw_batch (256 pairs of 100 x 100)", lambda: layouts(pairs_x), lambda x: humomo.dtw_batch(x, pairs_y))
    family("soft_dtw_batch + gradients (64 pairs)", lambda: layouts(pairs_x[:64]),
           lambda x: humomo.soft_dtw_batch(x, pairs_y[:64], gamma=0.1))
    family("soft_dtw_batch_padded (64 x 100 x 66)",
           lambda: {k: v for k, v in layouts(pairs_x[:64]).items() if k != "float32"},
           lambda x: humomo.soft_dtw_batch_padded(x, pairs_y[:64], [100] * 64, [100] * 64, gamma=0.1))
    family(f"keyposes_batch ({src})", lambda: {k: [layouts(p)[k] for p in pos] for k in layouts(pos[0])},
           lambda xs: humomo.keyposes_batch(xs, threshold=500.0))
    family(f"assign ({len(points)} points, 200 centres)", lambda: layouts(points), lambda x: humomo.assign(x, centres))
    family(f"kmeans ({len(points) // 4} points, k = 50, 1 init)", lambda: layouts(points[::4]),
           lambda x: humomo.kmeans(x, 50, seed=0, n_init=1))
    allexp = np.concatenate(exp)
    family(f"forward_kinematics ({len(allexp)} frames)", lambda: layouts(allexp),
           lambda x: humomo._core.forward_kinematics(x, skeleton="h36m"))
    try:
        if only is not None and not "predict".startswith(only):
            raise LookupError
        from humomo import predict

        p = predict.load("tim-gcn-h36m-short")
        past = np.concatenate(pos)[: 64 * 10].reshape(64, 10, 22, 3)
        family("predict (tim-gcn-h36m-short, 64 windows)",
               lambda: {"C float32": np.ascontiguousarray(past, dtype=np.float32),
                        "F order": np.asfortranarray(past.astype(np.float32)), "float64": past.astype(np.float64)},
               lambda x: p.predict(x, 10))
    except ImportError as e:  # no onnxruntime
        out.append(("predict", f"skipped: {e}", float("nan"), float("nan"), float("nan")))
    except LookupError:  # not asked for (--only)
        pass
    if only is not None:
        return out
    copy = layouts(allexp)["F order"]
    out.append(("(numpy ascontiguousarray of the F-order FK input)", "F order", timeit(lambda: np.ascontiguousarray(copy), repeats),
                float("nan"), float("nan")))
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--markdown", action="store_true")
    p.add_argument("--only", default=None, metavar="KERNEL",
                   help="measure only the kernel families whose name starts with this (e.g. keyposes_batch)")
    a = p.parse_args()
    rows = cases(a.repeats, a.only)
    print(f"humomo {humomo.__version__}, {cpu_description()}, median of {a.repeats} (layouts interleaved)")
    print("| kernel | input | time [ms] | vs C float64 | spread (IQR / median) |\n|:---|:---|---:|---:|---:|")
    for name, lay, t, r, sp in rows:
        print(f"| {name} | {lay} | {t * 1e3:.2f} | {'' if r != r else f'{r:.2f}x'} | {'' if sp != sp else f'{sp:.0%}'} |")


if __name__ == "__main__":
    main()
