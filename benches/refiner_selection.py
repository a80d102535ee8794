"""Choose between refiners of the keypose futures (issue 11) on the **validation** windows only:
no refiner, and each refiner run given.

    python benches/refiner_selection.py --moac ../runs/longterm/moac-h36m/best.pt \\
        --run ../runs/kp-refiner-h36m --run ../runs/kp-refiner-h36m-q [--onnx FILE.onnx] [--every 4 --samples 20]

Windows: :func:`humomo.eval.longterm.validation_windows` (Human3.6M S11, drawn as the protocol draws
its test windows), every ``--every``-th; ``--samples`` futures each from the committed
``keypose-h36m`` (the same draws for every candidate). Scores, as ``humomo eval longterm``
computes them: MOAC top-1..5 (the original selects by their sum), PSKL (sample minimising both
directions, and the average), diversity, MPJPE at 1 s and 5 s (average over samples, best of N).
Prints a markdown table; no test data is read.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--moac", required=True)
    ap.add_argument("--run", action="append", default=[], help="a kp-refiner run folder (best.pt); repeatable")
    ap.add_argument("--onnx", action="append", default=[], help="an exported refiner .onnx (e.g. the committed one); repeatable")
    ap.add_argument("--dataset", default="h36m", choices=["h36m", "cmu"])
    ap.add_argument("--every", type=int, default=4)
    ap.add_argument("--samples", type=int, default=20)
    a = ap.parse_args()
    torch.set_num_threads(1)
    from humomo._checkpoint import load_moac_checkpoint
    from humomo.eval.longterm import evaluate_methods, keypose_methods, validation_windows
    from humomo.models.hcn import classify
    from humomo.train.kp_refiner import export_kp_refiner

    data = ROOT.parent / "shared" / "data" / a.dataset
    clf, cmeta = load_moac_checkpoint(a.moac)
    class_of = {n: i for i, n in enumerate(cmeta["actions"])}
    val = [w for w in validation_windows(data, a.dataset)[:: a.every] if w.action in class_of]
    rows = []
    with tempfile.TemporaryDirectory() as d:
        cands: dict[str, Path | None] = {"interpolation alone": None}
        for r in a.run:
            cands[f"+ refiner {Path(r).name}"] = export_kp_refiner(Path(r) / "best.pt", Path(d) / f"{Path(r).name}.onnx")
        for o in a.onnx:
            if not Path(o).is_file():
                raise SystemExit(f"--onnx {o}: no such file")
            cands[f"+ refiner {Path(o).name}"] = Path(o)
        # Every candidate scores the same draws, sampled once per window.
        names = list(cands)
        ms = keypose_methods(f"keypose-{a.dataset}", samples=a.samples, temperature=0.3, seed=0,
                             refiners=[cands[n] for n in names[1:]])
        results = evaluate_methods([(n, fn, meta) for n, (fn, meta) in zip(names, ms)], val, a.dataset,
                                   classify=lambda x: np.asarray(classify(clf, x)), class_of=class_of, progress=False)
        for name, res in zip(names, results):
            m, pmin, pave = res.mean("moac"), res.mean("pskl_min"), res.mean("pskl_ave")
            ave, best = res.mean("mpjpe_ave"), res.mean("mpjpe_best")
            rows.append((name, m, (pmin["gt_pred"] + pmin["pred_gt"]) / 2, (pave["gt_pred"] + pave["pred_gt"]) / 2,
                         res.mean("diversity"), ave[24], ave[124], best[124]))
            print(f"{name}: done in {res.seconds:.0f} s", flush=True)
    print(f"\nValidation ({len(val)} windows of {a.dataset} validation sequences, {a.samples} futures each, T = 0.3):\n")
    print("| candidate | MOAC top-1 | top-2 | top-3 | top-5 | sum | PSKL min | PSKL ave | diversity | MPJPE 1 s ave | "
          "5 s ave | 5 s best |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name, m, pm, pa, dv, a1, a5, b5 in rows:
        print(f"| {name} | " + " | ".join(f"{v:.1f}" for v in m) + f" | {np.sum(m):.1f} | {pm:.4f} | {pa:.4f} | "
              f"{dv:.0f} | {a1:.1f} | {a5:.1f} | {b5:.1f} |")


if __name__ == "__main__":
    main()
