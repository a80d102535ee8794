"""Latency of one exercise-feedback ``assess`` call (classify + correct + hints), served from
Rust through ONNX Runtime, against the same model in PyTorch eager, in one run on one thread.

    python benches/feedback_latency.py [--model uiprmd-kinect] [--checkpoint RUN/best.pt] [--reps 200]

Both paths do the same work per repetition: read nothing (the repetition is in memory, Kinect
layout, mm), preprocess it (``preprocess_repetition``), run the network (Rust: time DCT in Rust
+ ONNX graph; torch: ``FeedbackGCN.forward`` under ``no_grad``), and build the plain-words hints
(``humomo.measures.hints``). The repetitions are the 40 of UI-PRMD subject s05 movement m01 and
m07 (real lengths). Prints a markdown table: median, 10th and 90th percentile, ms.
With ``--checkpoint`` torch runs those weights; without it, the shipped ONNX model's card names
the checkpoint, which must then be given (only the ONNX file is shipped).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from humomo._machine import cpu_description

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", default="uiprmd-kinect", help="shipped feedback model name or .onnx path")
    ap.add_argument("--checkpoint", required=True, help="the torch checkpoint the ONNX model was exported from")
    ap.add_argument("--data", default=str(ROOT.parent / "shared" / "data" / "uiprmd"))
    ap.add_argument("--reps", type=int, default=200, help="timed calls per path (after 20 warm-up calls)")
    a = ap.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import torch

    torch.set_num_threads(1)
    from humomo import feedback
    from humomo.data.skeletons import preprocess_repetition
    from humomo.data.uiprmd import load_uiprmd
    from humomo.eval.feedback import load_feedback_checkpoint
    from humomo.measures import hints

    fm = feedback.load(a.model, intra_threads=1)
    model, _ = load_feedback_checkpoint(a.checkpoint)
    ds = load_uiprmd(a.data, movements=[1, 7], subjects=[5])
    reps = [r.positions for r in ds.values()]

    def torch_assess(rep: np.ndarray):
        pre = preprocess_repetition(rep, "kinect").astype(np.float32)
        with torch.no_grad():
            out = model(torch.from_numpy(pre)[None])
        corrected = out.corrected[0].numpy()
        return int(out.log_probs[0].argmax()), hints(pre, corrected)

    def rust_assess(rep: np.ndarray):
        r = fm.assess(rep)
        return r.movement, r.hints

    # the two agree on what they say
    agree = sum(int(fm.run(preprocess_repetition(r, "kinect").astype(np.float32))[1] == torch_assess(r)[0])
                for r in reps)
    def timed(fn, inputs) -> str:
        """Median, p10, p90 (ms) of ``a.reps`` calls after 20 warm-up calls."""
        with torch.no_grad():
            for i in range(20):
                fn(inputs[i % len(inputs)])
            times = []
            for i in range(a.reps):
                t0 = time.perf_counter()
                fn(inputs[i % len(inputs)])
                times.append((time.perf_counter() - t0) * 1e3)
        q = np.percentile(times, [50, 10, 90])
        return f"{q[0]:.2f} | {q[1]:.2f} | {q[2]:.2f}"

    rows = [f"| {name} | {timed(fn, reps)} |" for name, fn in (("Rust (ONNX Runtime), humomo.feedback", rust_assess),
                                                               ("PyTorch eager, same pipeline", torch_assess))]
    # the network alone
    pre = [preprocess_repetition(r, "kinect").astype(np.float32) for r in reps]
    net = [f"| {name} | {timed(fn, pre)} |" for name, fn in (("network only, Rust", lambda p: fm.run(p)),
                                                             ("network only, torch", lambda p: model(torch.from_numpy(p)[None])))]
    print(f"machine: {cpu_description()}; torch "
          f"{torch.__version__}, 1 thread; {len(reps)} real repetitions ({min(map(len, reps))}-{max(map(len, reps))} "
          f"frames), {a.reps} calls each; predicted classes equal on {agree}/{len(reps)}\n")
    print("| assess (preprocess + network + hints) | median ms | p10 | p90 |\n|---|---:|---:|---:|")
    print("\n".join(rows + net))


if __name__ == "__main__":
    main()
