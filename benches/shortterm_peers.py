"""TIM-GCN against the peers trained here (DCT-GCN, siMLPe) and zero velocity, on the same test
windows and data, with each run's training budget. Prints Markdown tables (docs/RESULTS.md).

Usage::

    python benches/shortterm_peers.py [--runs runs] [--data ../shared/data]

Rows are the ``best.pt`` of the run folders made by ``benches/train_shortterm_models.sh``
(missing runs are skipped with a note): Human3.6M 10 -> 10 on the SRNN (8 windows per S5 action)
and 256-window protocols, CMU-Mocap 10 -> 25 on LTD's protocol. Averages are over the actions
with test data here (Human3.6M: 11 of 15; CMU: 6 of 8). siMLPe reads 50 frames, the others 10
(as published); the windows' predicted frames are the same.
"""

from __future__ import annotations

import argparse
import csv
import warnings
from pathlib import Path

import numpy as np

H36M_RUNS = [
    ("zero velocity", None),
    ("TIM-GCN", "tim-gcn-h36m-short-7ep"),
    ("DCT-GCN (LTD)", "dct-gcn-h36m-short"),
    ("TIM-GCN", "tim-gcn-h36m-short-30ep"),
    ("siMLPe (batch 256)", "simlpe-h36m-short"),
    ("TIM-GCN (shipped)", "tim-gcn-h36m-short"),
]
CMU_RUNS = [
    ("zero velocity", None),
    ("TIM-GCN", "tim-gcn-cmu-10ep"),
    ("DCT-GCN (LTD)", "dct-gcn-cmu"),
    ("TIM-GCN (shipped)", "tim-gcn-cmu"),
]


def budget(run: Path) -> tuple[int, float, int]:
    rows = list(csv.DictReader(open(run / "log.csv")))
    return sum(int(r["steps"]) for r in rows), sum(float(r["seconds"]) for r in rows), len(rows)


def table(title: str, runs, data: Path, protocol: str, output_n: int, root: Path) -> str:
    from humomo.eval.shortterm import evaluate, evaluate_checkpoint

    lines, horizons = [], None
    notes = []
    for label, name in runs:
        if name is None:
            res = evaluate(lambda p: np.repeat(p[:, -1:], output_n, axis=1), data, protocol=protocol, input_n=10,
                           output_n=output_n)
            extra = "– | –"
        else:
            run = root / name
            if not (run / "best.pt").exists():
                notes.append(f"{label}: no run {run} (skipped)")
                continue
            res = evaluate_checkpoint(run / "best.pt", data, protocol=protocol)
            steps, secs, epochs = budget(run)
            extra = f"{steps:,} | {secs / 60:.0f}"
            label = f"{label}, {epochs} epochs"
        if horizons is None:
            horizons = res.horizons
            lines += [f"**{title}** (average over {len(res.values)} actions, MPJPE mm)", "",
                      "| model | steps | train min | " + " | ".join(f"{h} ms" for h in horizons) + " |",
                      "|---|---:|---:|" + "---:|" * len(horizons)]
        lines.append(f"| {label} | {extra} | " + " | ".join(f"{res.average[h]:.1f}" for h in horizons) + " |")
    return "\n".join(lines + ([""] + [f"> {n}" for n in notes] if notes else []))


def cmu_validation(root: Path, data: Path) -> str:
    """Zero velocity and the shipped TIM-GCN on the CMU validation windows (train-split files _5,
    stride 2), to set the test numbers beside the motion the model was selected on."""
    from humomo.train import load_checkpoint, load_training_data, mpjpe_full_torch
    from humomo.train.loop import validate

    run = root / "tim-gcn-cmu"
    if not (run / "best.pt").exists():
        return f"> no run {run}: CMU validation rows skipped"
    d = load_training_data(data / "cmu", input_n=10, output_n=25, dataset="cmu", val_stride=2)
    w = d.val.batch(slice(0, len(d.val)))
    model, _ = load_checkpoint(run / "best.pt")
    idx = (1, 3, 7, 9, 13, 24)
    curves = [("zero velocity", mpjpe_full_torch(w[:, 9:10].expand(-1, 25, -1), w[:, 10:], "cmu")),
              ("TIM-GCN (shipped)", validate(model, d.val, 10, 25, dataset="cmu"))]
    lines = [f"**CMU-Mocap validation windows** (train-split files _5, every 2nd window: {len(d.val)}), MPJPE mm", "",
             "| model | 80 ms | 160 ms | 320 ms | 400 ms | 560 ms | 1000 ms |", "|---|" + "---:|" * 6]
    for label, c in curves:
        lines.append(f"| {label} | " + " | ".join(f"{float(c[i]):.1f}" for i in idx) + " |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=Path, default=Path("runs"))
    ap.add_argument("--data", type=Path, default=Path("../shared/data"))
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args()
    warnings.simplefilter("ignore")
    import torch

    torch.set_num_threads(a.threads)
    from humomo.data import load_cmu, load_h36m

    h36m = load_h36m(a.data / "h36m", subjects=["S5"], warn=False)
    cmu = load_cmu(a.data / "cmu", step=2, warn=False)
    print(table("Human3.6M S5, SRNN protocol (8 windows per action), 10 -> 10", H36M_RUNS, h36m, "srnn", 10, a.runs))
    print()
    print(table("Human3.6M S5, 256-window protocol, 10 -> 10", H36M_RUNS, h36m, "256", 10, a.runs))
    print()
    print(table("CMU-Mocap test split, LTD protocol (8 windows per action), 10 -> 25", CMU_RUNS, cmu, "cmu", 25, a.runs))
    print()
    print(cmu_validation(a.runs, a.data))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
