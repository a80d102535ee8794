"""Latency of ONNX motion prediction from Rust (humomo.predict) vs PyTorch eager and
onnxruntime-python, in one run, on one thread each. Prints a Markdown table.

Usage::

    python benches/infer_latency.py [--model M.onnx [--torch pkg.module:factory | --checkpoint best.pt]]
                                    [--threads 1] [--repeats 200] [--horizon H]

Without ``--model`` the small predictor of ``tests/test_infer.py`` (T_in 50, T_out 25, 22
joints; joint mixing + Conv1d + linear head) is built with a fixed seed and exported to a
temporary ONNX file, so all three runtimes run the same weights. With ``--model`` (an export
of :mod:`humomo.models`, named by its ``humomo.model`` metadata) PyTorch eager runs the same
architecture: with the checkpoint's weights when ``--checkpoint`` is given, else with seeded
random weights (the cost does not depend on the values, but then its ``max |diff|`` is not
comparable and is left out); ``--torch`` names any other factory. The model's floating-point
operations per window are counted with ``torch.utils.flop_counter.FlopCounterMode`` (a
multiply-add is 2), and each runtime's rate follows (GFLOP/s).

Cases: one window (batch 1) and batch 256, ``horizon`` frames (default T_out: one model call;
larger values roll out autoregressively in every runtime). Times are wall-clock per call,
median and 90th percentile over ``--repeats`` calls after warm-up; the Rust column includes
the Python -> Rust call (argument checks, copies, GIL release). Inputs are synthetic smooth
motions in mm (latency does not depend on the values). ``max |diff|`` is against torch (or
against onnxruntime-python without torch).
"""

from __future__ import annotations

import argparse
import importlib
import os
import platform
import statistics
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def timeit(fn, repeats: int, warmup: int = 10) -> tuple[float, float]:
    """(median, p90) wall-clock seconds per call."""
    for _ in range(warmup):
        fn()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    ts.sort()
    return statistics.median(ts), ts[min(len(ts) - 1, int(0.9 * len(ts)))]


def smooth_motion(b: int, t: int, j: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    base = rng.normal(0, 300, size=(b, 1, j, 3))
    vel = np.cumsum(rng.normal(0, 2, size=(b, t, j, 3)), axis=1)
    return (base + np.cumsum(vel, axis=1) * 0.1).astype(np.float32)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", type=Path, help="an exported predictor (.onnx); default: the small test model")
    ap.add_argument("--torch", metavar="MODULE:CALLABLE", help="with --model: build the same model in torch")
    ap.add_argument("--checkpoint", type=Path, help="with --model: the humomo.train checkpoint it was exported from")
    ap.add_argument("--threads", type=int, default=1, help="threads per runtime (default 1)")
    ap.add_argument("--repeats", type=int, default=200, help="timed calls for batch 1 (batch 256: a fifth)")
    ap.add_argument("--horizon", type=int, help="frames to predict (default: the model's T_out)")
    args = ap.parse_args()

    warnings.simplefilter("ignore")
    import onnxruntime as ort
    from humomo import predict

    torch = None
    model = None
    tmp = None
    same_weights = True
    try:
        import torch

        torch.set_num_threads(args.threads)
    except ImportError:
        torch = None
    rust = None
    if args.model is None:
        sys.path.insert(0, str(ROOT / "tests"))
        from test_infer import TinyPredictor, export_onnx

        model = TinyPredictor().eval()
        tmp = tempfile.TemporaryDirectory()
        path = export_onnx(model, Path(tmp.name) / "tiny.onnx")
    else:
        path = args.model
        if args.torch:
            mod, _, fn = args.torch.partition(":")
            model = getattr(importlib.import_module(mod), fn)().eval()
        elif args.checkpoint is not None:
            from humomo.train import load_checkpoint

            model, _ = load_checkpoint(args.checkpoint)
        elif torch is not None:
            from humomo.models import build_model

            rust = predict.load(path, intra_threads=args.threads)
            meta = rust.metadata
            arch = meta.get("humomo.model")
            if arch is not None:
                torch.manual_seed(0)
                size = {"dim" if arch == "simlpe" else "nodes": 3 * int(meta["humomo.joints"])}
                model = build_model(arch, input_n=int(meta["humomo.input_frames"]),
                                    output_n=int(meta["humomo.output_frames"]), **size).eval()
                same_weights = False

    if rust is None:
        rust = predict.load(path, intra_threads=args.threads)
    t_in, t_out, j = rust.input_frames, rust.output_frames, rust.joints
    horizon = args.horizon or t_out
    so = ort.SessionOptions()
    so.intra_op_num_threads = args.threads
    so.inter_op_num_threads = 1
    sess = ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])

    def ort_predict(past: np.ndarray) -> np.ndarray:
        b = past.shape[0]
        window = np.ascontiguousarray(past[:, -t_in:]).reshape(b, t_in, j * 3)
        out, n = [], 0
        while n < horizon:
            pred = sess.run(["future"], {"past": window})[0]
            out.append(pred)
            n += pred.shape[1]
            window = np.concatenate([window, pred], axis=1)[:, -t_in:]
        return np.concatenate(out, axis=1)[:, :horizon].reshape(b, horizon, j, 3)

    if model is not None:
        from humomo.models import predict_future

    def torch_predict(past: np.ndarray) -> np.ndarray:
        b = past.shape[0]
        window = torch.from_numpy(np.ascontiguousarray(past[:, -t_in:])).reshape(b, t_in, j * 3)
        out, n = [], 0
        with torch.inference_mode():
            while n < horizon:
                # humomo.models may also return the reconstructed input frames: keep the future only.
                pred = predict_future(model, window) if hasattr(model, "returns_input") else model(window)
                out.append(pred)
                n += pred.shape[1]
                window = torch.cat([window, pred], dim=1)[:, -t_in:]
        return torch.cat(out, dim=1)[:, :horizon].reshape(b, horizon, j, 3).numpy()

    rows = []
    for batch in (1, 256):
        past = smooth_motion(batch, t_in, j, seed=batch)
        reps = args.repeats if batch == 1 else max(10, args.repeats // 5)
        runs = {"humomo (Rust, ort)": lambda: rust.predict(past, horizon), "onnxruntime-python": lambda: ort_predict(past)}
        if model is not None:
            runs["PyTorch eager"] = lambda: torch_predict(past)
        ref_name = "PyTorch eager" if model is not None and same_weights else "onnxruntime-python"
        ref = runs[ref_name]()
        for name, fn in runs.items():
            med, p90 = timeit(fn, reps)
            diff = float(np.abs(fn() - ref).max()) if (name != "PyTorch eager" or same_weights) else float("nan")
            rows.append((batch, name, med * 1e3, p90 * 1e3, diff))
    flops = None
    if model is not None:
        from torch.utils.flop_counter import FlopCounterMode

        calls = -(-horizon // t_out)
        x = torch.from_numpy(smooth_motion(1, t_in, j)).reshape(1, t_in, j * 3)
        with torch.inference_mode(), FlopCounterMode(display=False) as fc:
            model(x)
        flops = fc.get_total_flops() * calls

    lib = predict.onnxruntime_library()
    print(f"Model: {rust.name} ({path.name}): T_in {t_in}, T_out {t_out}, J {j}; horizon {horizon}; threads {args.threads}")
    versions = f"onnxruntime {ort.__version__} ({Path(lib).name} for Rust)" + (f", torch {torch.__version__}" if torch else "")
    print(f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}; {versions}")
    if model is not None and not same_weights:
        print(f"PyTorch eager runs {type(model).__name__} with seeded random weights (same architecture and cost; "
              "its diff is not comparable, so it is left out); the diffs are against onnxruntime-python")
    if flops is not None:
        print(f"Work: {flops / 1e6:.1f} MFLOP per window (torch FlopCounterMode, multiply-add = 2"
              f"{f', {-(-horizon // t_out)} calls' if horizon > t_out else ''})")
    print()
    print("| batch | runtime | median [ms] | p90 [ms] | GFLOP/s | max abs diff [mm] |")
    print("|---:|---|---:|---:|---:|---:|")
    for batch, name, med, p90, diff in rows:
        rate = f"{flops * batch / (med * 1e-3) / 1e9:.1f}" if flops is not None else "–"
        d = "–" if diff != diff else f"{diff:.1e}"
        print(f"| {batch} | {name} | {med:.3f} | {p90:.3f} | {rate} | {d} |")
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
