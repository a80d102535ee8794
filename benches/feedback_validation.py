"""Score feedback runs on their **validation** subject, to choose a recipe without reading the
test subjects (docs/RESULTS.md, "Issue 10, second pass").

    python benches/feedback_validation.py [--runs ../runs/feedback] [--data ../shared/data/uiprmd] [NAME ...]

For every finished run (``RUNS/NAME/eval.md``; all runs without NAMEs) it evaluates ``best.pt`` on
the validation subject of its own fold (cross-subject: one subject, 200 repetitions) and prints
one row: 20-way accuracy, per-movement binary accuracy, correction success by the model's own
classifier and by the fold's independent judge (``RUNS/judge-f<fold>/judge.pt``), all classes
and incorrect inputs only (macro over classes, as the test tables). The judge never trained on
the validation subject either; it did select its own checkpoint on it, so this is a
development score, not a result.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _macro(ok: np.ndarray, labels: np.ndarray, which: np.ndarray | None = None) -> float:
    cls = np.unique(labels if which is None else labels[which])
    return float(np.mean([ok[labels == c].mean() for c in cls]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", default=str(ROOT.parent / "runs" / "feedback"))
    ap.add_argument("--data", default=str(ROOT.parent / "shared" / "data" / "uiprmd"))
    ap.add_argument("names", nargs="*")
    a = ap.parse_args()
    import torch

    from humomo.eval.feedback import binary_accuracy, class_correct, class_movement, correct_class, run_model
    from humomo.train.feedback import FeedbackConfig, load_feedback_checkpoint, prepare_uiprmd
    from humomo.train.judge import judge_log_probs, load_judge

    torch.set_num_threads(1)
    runs = [Path(a.runs) / n for n in a.names] if a.names else sorted(p.parent for p in Path(a.runs).glob("*/eval.md"))
    runs = [r for r in runs if (r / "best.pt").exists()]
    if not runs:
        sys.exit(f"no run with best.pt under {a.runs}")
    prep = prepare_uiprmd(a.data)
    print("| run (validation subject) | epoch | 20-way | binary | success: own | success: judge | own, incorrect | judge, incorrect |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for run in runs:
        model, meta = load_feedback_checkpoint(run / "best.pt")
        cfg = FeedbackConfig.from_dict(meta["config"])
        data = cfg.load_data(prep)
        val = data.val
        with torch.no_grad():
            pred = run_model(model, val.positions, val.lengths)
        y = val.labels
        inc = ~class_correct(y)
        target = correct_class(class_movement(y))
        cells = []
        lp = pred.get("log_probs")
        cells += [f"{100 * _macro(lp.argmax(1) == y, y):.1f}", f"{100 * binary_accuracy(lp, y)['mean']:.1f}"] \
            if lp is not None else ["-", "-"]
        cor = pred.get("corrected")
        jl = pred.get("judge_log_probs")
        own = jl.argmax(1) == target if jl is not None else None
        jp = Path(a.runs) / f"judge-f{cfg.fold}" / "judge.pt"
        judged = None
        if cor is not None and cfg.protocol == "cross-subject" and jp.exists():
            judged = judge_log_probs(load_judge(jp)[0], cor, val.lengths).argmax(1) == target
        cells += [f"{100 * _macro(own, y):.1f}" if own is not None else "-",
                  f"{100 * _macro(judged, y):.1f}" if judged is not None else "-",
                  f"{100 * _macro(own, y, inc):.1f}" if own is not None else "-",
                  f"{100 * _macro(judged, y, inc):.1f}" if judged is not None else "-"]
        print(f"| {run.name} (s{val.subjects[0]:02d}) | {meta.get('epoch')} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
