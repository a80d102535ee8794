"""A classical peer for issue 10's classification targets: hand-made kinematic features of each
UI-PRMD Kinect repetition and off-the-shelf classifiers, on the same cross-subject folds.

    python benches/feedback_feature_baseline.py --data ../shared/data/uiprmd

Each repetition goes through the feedback pipeline's own preprocessing
(:func:`humomo.data.skeletons.preprocess_repetition`: hip at 0, template bones, y up, facing +z)
and becomes one vector: for every bone its elevation against the vertical (degrees) and its
horizontal direction, for every joint the angle between its bone and the parent bone (degrees),
and every joint's position (m); each of these per-frame series reduced to min / max / mean / std
/ 10th / 90th percentile and resampled to 8 time points, plus the duration (s): 2,059 numbers.

Folds: cross-subject, fold k tests subjects with ``subject % 5 == k`` (as ``humomo eval feedback``
and EGCN's ``cv_cs``), the other 8 subjects train. Tasks: the per-movement binary correct /
incorrect task (one classifier per movement) and the 20-way task (movement x correct). The
hyper-parameters are fixed here, not tuned on any fold, and there is no checkpoint to select.
Prints mean ± std over the 5 folds and each fold, in %.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from sklearn.ensemble import ExtraTreesClassifier
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from humomo.data import load_uiprmd
from humomo.data.skeletons import KINECT_PARENTS, preprocess_repetition

RESAMPLED = 8


def series(p: np.ndarray) -> np.ndarray:
    """Per-frame features of a preprocessed repetition ``(T, 22, 3)`` mm -> ``(T, F)``."""
    child = [j for j, par in enumerate(KINECT_PARENTS) if par >= 0]
    unit = {}
    for j in child:
        b = p[:, j] - p[:, KINECT_PARENTS[j]]
        unit[j] = b / (np.linalg.norm(b, axis=1, keepdims=True) + 1e-9)
    out = []
    for j in child:
        out += [np.degrees(np.arccos(np.clip(unit[j][:, 1], -1.0, 1.0))), unit[j][:, 0], unit[j][:, 2]]
    for j in child:
        if KINECT_PARENTS[j] in unit:
            c = np.sum(unit[j] * unit[KINECT_PARENTS[j]], axis=1)
            out.append(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))
    out += [p[:, j, a] / 1000.0 for j in range(p.shape[1]) for a in range(3)]
    return np.stack(out, axis=1)


def features(p: np.ndarray, fps: float) -> np.ndarray:
    s = series(p)
    T = s.shape[0]
    t = np.linspace(0, T - 1, RESAMPLED)
    resampled = np.stack([np.interp(t, np.arange(T), s[:, f]) for f in range(s.shape[1])], axis=1).ravel()
    return np.concatenate([s.min(0), s.max(0), s.mean(0), s.std(0), np.percentile(s, 10, axis=0),
                           np.percentile(s, 90, axis=0), resampled, [T / fps]])


def classifiers() -> dict:
    return {
        "logistic regression (C = 0.1, standardised)":
            lambda: make_pipeline(StandardScaler(), LogisticRegression(C=0.1, max_iter=2000)),
        "extra trees (300)": lambda: ExtraTreesClassifier(n_estimators=300, random_state=0, n_jobs=1),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path("../shared/data/uiprmd"))
    a = ap.parse_args()
    t0 = time.perf_counter()
    ds = load_uiprmd(a.data, "kinect", warn=False)
    rows = [(k, features(preprocess_repetition(r.positions, "kinect"), r.fps)) for k, r in ds.items()]
    X = np.stack([f for _, f in rows])
    M = np.array([k.movement for k, _ in rows])
    S = np.array([k.subject for k, _ in rows])
    Y = np.array([int(k.correct) for k, _ in rows])
    print(f"UI-PRMD Kinect: {len(rows)} repetitions, {X.shape[1]} features ({time.perf_counter() - t0:.0f} s)\n")
    print("| classifier | binary (per movement) | 20-way | binary per fold | 20-way per fold |")
    print("|---|---:|---:|---|---|")
    for name, make in classifiers().items():
        fb, f20 = [], []
        for k in range(5):
            te = (S % 5) == k
            tr = ~te
            hits = 0
            for m in range(1, 11):
                a_, b_ = tr & (M == m), te & (M == m)
                hits += int((make().fit(X[a_], Y[a_]).predict(X[b_]) == Y[b_]).sum())
            fb.append(100.0 * hits / te.sum())
            lab = (M - 1) * 2 + Y
            f20.append(100.0 * float((make().fit(X[tr], lab[tr]).predict(X[te]) == lab[te]).mean()))
        print(f"| {name} | {np.mean(fb):.1f} ± {np.std(fb):.1f} | {np.mean(f20):.1f} ± {np.std(f20):.1f} | "
              f"{' / '.join(f'{v:.1f}' for v in fb)} | {' / '.join(f'{v:.1f}' for v in f20)} |", flush=True)
    print(f"\n({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
