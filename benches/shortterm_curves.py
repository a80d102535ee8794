"""Learning curves of training runs side by side (issue 12, steps 1 and 2).

    python benches/shortterm_curves.py RUN [RUN ...] [--runs-dir DIR] [--png docs/pictures/NAME.png]

Each RUN is a run folder name under ``--runs-dir`` (default: $HUMOMO_RUNS, else
~/.cache/humomo/runs) or a path. Prints a markdown table of the validation mean MPJPE (mm, S11
512 windows, 32-joint convention) at every epoch of each run, with the optimiser steps, the
wall time summed over the epochs and each run's final per-horizon validation errors; ``--png``
also draws the curves (validation mean against optimiser steps) into one picture.
"""

from __future__ import annotations

import argparse
import csv
import os
from pathlib import Path


def _runs_dir(a: argparse.Namespace) -> Path:
    return Path(os.path.expanduser(a.runs_dir or os.environ.get("HUMOMO_RUNS") or "~/.cache/humomo/runs"))


def _read(run: Path) -> list[dict[str, float]]:
    path = run / "log.csv"
    if not path.exists():
        raise SystemExit(f"error: {path} does not exist")
    return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(open(path))]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--runs-dir", default=None)
    ap.add_argument("--png", default=None, help="also write the curves to this picture")
    ap.add_argument("--every", type=int, default=1, help="show every k-th epoch in the table")
    a = ap.parse_args()
    root = _runs_dir(a)
    runs = {r: _read(Path(r) if os.sep in r else root / r) for r in a.runs}
    names = list(runs)
    n = max(len(h) for h in runs.values())
    print("| epoch | steps | " + " | ".join(names) + " |")
    print("|---:|---:|" + "---:|" * len(names))
    for i in range(n):
        if (i + 1) % a.every and i != n - 1:
            continue
        steps = next(int(sum(r["steps"] for r in h[: i + 1])) for h in runs.values() if len(h) > i)
        cells = [f"{h[i]['val_mean']:.2f}" if len(h) > i else "" for h in runs.values()]
        print(f"| {i + 1} | {steps:,} | " + " | ".join(cells) + " |")
    print("\n| run | epochs | steps | minutes | best val mean | last epoch: " + " / ".join(
        k[4:] for k in next(iter(runs.values()))[0] if k.startswith("val_") and k.endswith("ms")) + " |")
    print("|---|---:|---:|---:|---:|---|")
    for name, h in runs.items():
        hz = [k for k in h[-1] if k.startswith("val_") and k.endswith("ms")]
        print(f"| {name} | {len(h)} | {int(sum(r['steps'] for r in h)):,} | {sum(r['seconds'] for r in h) / 60:.1f} | "
              f"{min(r['val_mean'] for r in h):.2f} | " + " / ".join(f"{h[-1][k]:.1f}" for k in hz) + " |")
    if a.png:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 4), dpi=120)
        for name, h in runs.items():
            steps, acc = [], 0.0
            for r in h:
                acc += r["steps"]
                steps.append(acc)
            ax.plot(steps, [r["val_mean"] for r in h], label=name, lw=1.5)
        ax.set_xlabel("optimiser steps (batch 16)")
        ax.set_ylabel("validation MPJPE, mean over 10 frames [mm]")
        ax.grid(alpha=0.3)
        ax.legend()
        fig.tight_layout()
        Path(a.png).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(a.png)
        print(f"\n![curves]({a.png})")


if __name__ == "__main__":
    main()
