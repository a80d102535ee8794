"""KP-GRU training in fp32 against bf16 autocast at equal steps (issue 11, item 9): wall time and
validation accuracy of two CMU runs of the same recipe.

    python benches/kp_gru_precision.py [--epochs 30] [--data ../shared/data/cmu]

Runs ``humomo.train.kp_gru.train_kp_gru`` twice, one after the other, one thread each, into
temporary folders (nothing kept), and prints the summed epoch time, the best and final
validation label accuracy and the final validation / training loss of each.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import torch

from humomo._machine import cpu_description
from humomo.train.kp_gru import KPGRUTrainConfig, train_kp_gru


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--epochs", type=int, default=30)
    ap.add_argument("--data", default="../shared/data/cmu")
    a = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for name, bf16 in (("fp32", False), ("bf16 autocast", True)):
            cfg = KPGRUTrainConfig(dataset="cmu", epochs=a.epochs, threads=1, progress=False, bf16=bf16)
            train_kp_gru(a.data, Path(d) / name.split()[0], cfg, log=lambda s: None)
            h = torch.load(Path(d) / name.split()[0] / "last.pt", weights_only=True)["history"]
            rows.append((name, sum(r["seconds"] for r in h), max(r["val_label_acc"] for r in h),
                         h[-1]["val_label_acc"], h[-1]["val_loss"], h[-1]["train_loss"]))
    print(f"{cpu_description()}; torch {torch.__version__}, 1 thread; CMU KP-GRU, {a.epochs} epochs each, one after "
          "the other\n")
    print("| precision | seconds | best val label acc | final val label acc | final val loss | final train loss |")
    print("|---|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r[0]} | {r[1]:.0f} | {r[2]:.4f} | {r[3]:.4f} | {r[4]:.3f} | {r[5]:.3f} |")


if __name__ == "__main__":
    main()
