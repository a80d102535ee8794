"""Ship a keypose model (issue 11): choose the checkpoint by validation MOAC, export it, score it
on the keypose protocol, time it, write its card.

    python benches/ship_longterm.py --dataset h36m --run ../runs/longterm/kp-gru-h36m \\
        --moac ../runs/longterm/moac-h36m/best.pt [--every 1 --samples 100 --temperatures 0.3]

1. Candidates: the run's ``best.pt`` (best validation label accuracy) and its final epoch
   (``last.pt``), each exported with int8 weights.
2. Selection as the original's (``main_3d.py``: the summed validation MOAC top-1 + 2 + 3 + 5):
   20 futures on every 4th window of :func:`humomo.eval.longterm.validation_windows` (S11, or
   the CMU ``_5`` files); no test data is read.
3. The winner goes to ``python/humomo/models_onnx/keypose/keypose-<dataset>.onnx``; the
   evaluation (``humomo eval longterm`` with every baseline and the MOAC columns) to
   ``<runs>/eval-<dataset>.md``; the speed bench (H3.6M) to ``<runs>/speed-<dataset>.md``; the
   card via ``benches/keypose_card.py``.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dataset", required=True, choices=["h36m", "cmu"])
    ap.add_argument("--run", required=True)
    ap.add_argument("--moac", required=True)
    ap.add_argument("--every", type=int, default=1)
    ap.add_argument("--samples", type=int, default=100)
    ap.add_argument("--temperatures", default="0.3")
    ap.add_argument("--skip-eval", action="store_true")
    a = ap.parse_args()
    torch.set_num_threads(1)
    from humomo._checkpoint import load_moac_checkpoint
    from humomo.eval.longterm import evaluate_method, keypose_method, validation_windows
    from humomo.models.hcn import classify
    from humomo.train.kp_gru import export_kp_gru

    run = Path(a.run)
    data = ROOT.parent / "shared" / "data" / a.dataset
    clf, cmeta = load_moac_checkpoint(a.moac)
    class_of = {n: i for i, n in enumerate(cmeta["actions"])}
    val = validation_windows(data, a.dataset)[::4]
    val = [w for w in val if w.action in class_of]
    out_dir = ROOT / "python" / "humomo" / "models_onnx" / "keypose"
    best = torch.load(run / "best.pt", map_location="cpu", weights_only=True)
    last = torch.load(run / "last.pt", map_location="cpu", weights_only=True)
    with tempfile.TemporaryDirectory() as d:
        cands = {f"best.pt (epoch {best['epoch']})": run / "best.pt"}
        cands[f"last.pt (epoch {last['epoch']})"] = run / "last.pt"
        scores = {}
        for name, ck in cands.items():
            onnx = export_kp_gru(ck, Path(d) / f"{Path(ck).stem}.onnx", name=f"keypose-{a.dataset}", quantize=True)
            fn, meta = keypose_method(onnx, samples=20, temperature=0.3, seed=0)
            r = evaluate_method(name, fn, val, a.dataset, meta=meta, classify=lambda x: np.asarray(classify(clf, x)),
                                class_of=class_of, progress=False)
            m = r.mean("moac")
            scores[name] = (float(np.sum(m)), m, onnx)
            print(f"validation MOAC of {name}: top-1/2/3/5 {np.round(m, 1).tolist()} (sum {np.sum(m):.1f}) on {len(val)} "
                  f"validation windows x 20 futures", flush=True)
        pick = max(scores, key=lambda k: scores[k][0])
        target = out_dir / f"keypose-{a.dataset}.onnx"
        shutil.copyfile(scores[pick][2], target)
        print(f"selected {pick} -> {target}")
    sel = ROOT.parent / "runs" / "longterm" / f"selection-{a.dataset}.md"
    sel.write_text("Checkpoint selection by validation MOAC (the original's criterion: summed top-1/2/3/5), 20 "
                   f"futures on {len(val)} validation windows, T = 0.3, int8 export:\n\n| candidate | top-1 | top-2 | top-3 | "
                   "top-5 | sum |\n|---|---:|---:|---:|---:|---:|\n"
                   + "".join(f"| {k}{' (selected)' if k == pick else ''} | " + " | ".join(f"{v:.1f}" for v in s[1])
                             + f" | {s[0]:.1f} |\n" for k, s in scores.items()))
    if a.skip_eval:
        return
    ev = ROOT.parent / "runs" / "longterm" / f"eval-{a.dataset}.md"
    methods = "keyposes,zero-velocity,tim-gcn" + (",simlpe" if a.dataset == "h36m" else "")
    cmd = [sys.executable, "-m", "humomo", "eval", "longterm", "--data", str(data), "--methods", methods,
           "--samples", str(a.samples), "--temperature", *a.temperatures.split(","), "--moac", a.moac,
           "--every", str(a.every), "--out", str(ev), "--no-progress"]
    print(" ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)


if __name__ == "__main__":
    main()
