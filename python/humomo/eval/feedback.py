"""Evaluation of the exercise-feedback models (thesis chapter 6) on UI-PRMD: labels, metrics, checkpoints.

Classes (:func:`class_index`): UI-PRMD's 10 movements x {correct, incorrect} = 20 classes,
``2 (movement - 1) + (0 if correct else 1)``; the correct class of movement ``m`` is ``2 (m - 1)``.

Metrics (numpy in, numpy / floats out; torch only inside :func:`run_model` and
:func:`load_feedback_checkpoint`):

- :func:`class_accuracy`: per-class accuracy (recall), its mean over the classes present
  ("macro", the thesis' headline, Table 6.2) and over repetitions ("micro"): the 20-way task.
- :func:`binary_accuracy`: the per-movement correct / incorrect task of the UI-PRMD papers
  (FEEDBACK.md 1.3): the movement is known, the prediction is the likelier of its two classes
  (``rule="movement"``; ``"argmax"`` reads the correctness of the 20-way argmax instead). Per
  movement, their mean, and pooled.
- :func:`correction_success`: the share of corrected repetitions that a classifier (the model's
  own: the thesis' metric, Table 6.2 "correction") puts in the correct class of the repetition's
  movement, per input class; correct inputs count too, as in the original ``evaluation.py``.
- :func:`soft_dtw_divergences` / :func:`retrieval_baseline`: the soft-DTW divergence (gamma 0.01,
  positions in **metres**, flattened ``(T, 3J)``) used by Table 6.3, in one batched Rust call;
  the retrieval baseline replaces each input by the closest (smallest divergence) correct
  repetition of the same movement in a pool (the training subjects' correct repetitions).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import _core

__all__ = [
    "CLASSES",
    "CLASS_NAMES",
    "FEEDBACK_FORMAT",
    "GAMMA",
    "ClassAccuracy",
    "FeedbackReport",
    "binary_accuracy",
    "class_accuracy",
    "class_correct",
    "class_index",
    "class_movement",
    "correct_class",
    "correction_success",
    "evaluate_feedback",
    "heldout_reference",
    "load_feedback_checkpoint",
    "retrieval_baseline",
    "run_model",
    "soft_dtw_divergences",
]

MOVEMENTS = 10
CLASSES = 2 * MOVEMENTS
CLASS_NAMES: tuple[str, ...] = tuple(f"m{m:02d} {'correct' if c else 'incorrect'}"
                                     for m in range(1, MOVEMENTS + 1) for c in (True, False))
#: Soft-DTW smoothing of the pairing, the loss and Table 6.3's metric (ORIGINALS.md section 4).
GAMMA = 0.01
#: The checkpoint format written by :func:`humomo.train.feedback.train_feedback`.
FEEDBACK_FORMAT = "humomo.train.feedback/1"


def class_index(movement: int, correct: bool) -> int:
    """The 20-way class of (movement 1-10, correct)."""
    if not 1 <= int(movement) <= MOVEMENTS:
        raise ValueError(f"movement: expected 1..{MOVEMENTS}, got {movement!r}")
    return 2 * (int(movement) - 1) + (0 if correct else 1)


def class_movement(c: int | np.ndarray) -> int | np.ndarray:
    """Movement 1-10 of class(es) ``c``."""
    return np.asarray(c) // 2 + 1 if isinstance(c, np.ndarray) else int(c) // 2 + 1


def class_correct(c: int | np.ndarray) -> bool | np.ndarray:
    """Whether class(es) ``c`` is a movement's correct class."""
    return np.asarray(c) % 2 == 0 if isinstance(c, np.ndarray) else int(c) % 2 == 0


def correct_class(movement: int | np.ndarray) -> int | np.ndarray:
    """The correct class of movement(s) 1-10."""
    return 2 * (np.asarray(movement) - 1) if isinstance(movement, np.ndarray) else 2 * (int(movement) - 1)


@dataclass
class ClassAccuracy:
    """``per_class[c]`` accuracy (NaN where class ``c`` has no sample), ``counts[c]``, ``macro``
    (mean over the classes present), ``micro`` (over samples)."""

    per_class: np.ndarray
    counts: np.ndarray
    macro: float
    micro: float
    names: tuple[str, ...] = field(default=CLASS_NAMES)


def _labels(labels: Sequence[int] | np.ndarray, n: int | None, what: str = "labels") -> np.ndarray:
    y = np.asarray(labels)
    if y.ndim != 1 or y.dtype.kind not in "iu":
        raise ValueError(f"{what}: expected a 1-D integer array, got {y.dtype} {y.shape}")
    if n is not None and len(y) != n:
        raise ValueError(f"{what}: {len(y)} labels for {n} predictions")
    return y.astype(np.int64)


def _scores(log_probs: np.ndarray, what: str) -> np.ndarray:
    p = np.asarray(log_probs, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != CLASSES:
        raise ValueError(f"{what}: expected (N, {CLASSES}) class scores, got {p.shape}")
    if not np.isfinite(p).all():
        raise ValueError(f"{what}: NaN or infinite scores")
    return p


def class_accuracy(labels, predicted, classes: int = CLASSES) -> ClassAccuracy:
    """Per-class accuracy of ``predicted`` against ``labels`` (both ``(N,)`` classes)."""
    y = _labels(labels, None)
    p = _labels(predicted, len(y), "predicted")
    if len(y) == 0:
        raise ValueError("labels: empty")
    if y.min() < 0 or y.max() >= classes:
        raise ValueError(f"labels: expected classes 0..{classes - 1}")
    counts = np.bincount(y, minlength=classes)
    hits = np.bincount(y, weights=(p == y).astype(np.float64), minlength=classes)
    with np.errstate(invalid="ignore", divide="ignore"):
        per = np.where(counts > 0, hits / np.maximum(counts, 1), np.nan)
    names = CLASS_NAMES if classes == CLASSES else tuple(str(c) for c in range(classes))
    return ClassAccuracy(per, counts, float(np.nanmean(per)), float((p == y).mean()), names)


def binary_accuracy(log_probs, labels, *, rule: str = "movement") -> dict[str, Any]:
    """The per-movement correct / incorrect task from 20-way scores ``(N, 20)``.

    ``rule="movement"``: the movement is given (as in the UI-PRMD papers, which train one binary
    model per movement): predicted correct iff its correct class scores above its incorrect one.
    ``"argmax"``: the correctness bit of the 20-way argmax. Returns ``per_movement`` {m: acc},
    ``mean`` (over the movements present), ``pooled`` (over repetitions), ``counts`` {m: n}."""
    if rule not in ("movement", "argmax"):
        raise ValueError(f"rule: expected 'movement' or 'argmax', got {rule!r}")
    p = _scores(log_probs, "log_probs")
    y = _labels(labels, len(p))
    mv = class_movement(y)
    truth = class_correct(y)
    if rule == "movement":
        rows = np.arange(len(y))
        guess = p[rows, correct_class(mv)] >= p[rows, correct_class(mv) + 1]
    else:
        guess = class_correct(p.argmax(axis=1))
    hit = guess == truth
    per = {int(m): float(hit[mv == m].mean()) for m in np.unique(mv)}
    return dict(per_movement=per, mean=float(np.mean(list(per.values()))), pooled=float(hit.mean()),
                counts={int(m): int((mv == m).sum()) for m in np.unique(mv)})


def correction_success(judge_log_probs, labels, *, rule: str = "argmax") -> ClassAccuracy:
    """Share of corrected repetitions judged correct, per input class (``labels``, the true
    classes of the inputs).

    ``judge_log_probs (N, 20)``: the judging classifier's scores on the *corrected* repetitions
    (the model's own classifier: the thesis' metric). ``rule="argmax"``: success iff the argmax
    is the correct class of the input's movement (the original ``evaluation.py``);
    ``"movement"``: iff that class scores above the movement's incorrect class."""
    if rule not in ("movement", "argmax"):
        raise ValueError(f"rule: expected 'movement' or 'argmax', got {rule!r}")
    p = _scores(judge_log_probs, "judge_log_probs")
    y = _labels(labels, len(p))
    target = correct_class(class_movement(y))
    if rule == "argmax":
        ok = p.argmax(axis=1) == target
    else:
        rows = np.arange(len(y))
        ok = p[rows, target] >= p[rows, target + 1]
    # class_accuracy of "predicted == label" where a success reads as a hit
    return class_accuracy(y, np.where(ok, y, -1))


def _flat_m(seqs, lengths, what: str) -> list[np.ndarray]:
    out = []
    arr = None if isinstance(seqs, (list, tuple)) else np.asarray(seqs)
    n = len(seqs) if arr is None else arr.shape[0]
    if lengths is not None and len(lengths) != n:
        raise ValueError(f"{what}_lengths: {len(lengths)} lengths for {n} sequences")
    for k in range(n):
        a = np.asarray(seqs[k] if arr is None else arr[k], dtype=np.float64)
        if lengths is not None:
            a = a[: int(lengths[k])]
        a = a.reshape(a.shape[0], -1)
        if a.shape[0] < 1 or not np.isfinite(a).all():
            raise ValueError(f"{what}[{k}]: empty or not finite")
        out.append(np.ascontiguousarray(a * 1e-3))
    return out


def soft_dtw_divergences(xs, ys, *, x_lengths=None, y_lengths=None, gamma: float = GAMMA) -> np.ndarray:
    """Soft-DTW divergence ``D(x, y) - (D(x, x) + D(y, y)) / 2`` of each pair, ``(N,)``.

    ``xs``/``ys``: lists of ``(T, J, 3)`` (or ``(T, 3J)``) positions in **mm**, or zero-padded
    arrays with ``*_lengths``; compared in metres (Table 6.3's scale, see the module docstring).
    One ``soft_dtw_batch`` call."""
    a, b = _flat_m(xs, x_lengths, "xs"), _flat_m(ys, y_lengths, "ys")
    if len(a) != len(b):
        raise ValueError(f"ys: {len(b)} sequences for {len(a)} in xs")
    if not a:
        return np.zeros(0)
    v, _, _ = _core.soft_dtw_batch(a + a + b, b + a + b, gamma=float(gamma), divergence=False, grad=False)
    n = len(a)
    return v[:n] - 0.5 * (v[n:2 * n] + v[2 * n:])


def retrieval_baseline(inputs, input_labels, pool, pool_labels, *, input_lengths=None, pool_lengths=None,
                       gamma: float = GAMMA) -> tuple[np.ndarray, np.ndarray]:
    """For each input, the index of the closest **correct** repetition of the same movement in
    ``pool`` (smallest soft-DTW divergence, metres), and that divergence: Table 6.3's retrieval
    baseline when ``pool`` holds the training subjects' repetitions. Cross and self terms go to
    the Rust kernel in one call."""
    a = _flat_m(inputs, input_lengths, "inputs")
    b = _flat_m(pool, pool_lengths, "pool")
    yi = _labels(input_labels, len(a), "input_labels")
    yp = _labels(pool_labels, len(b), "pool_labels")
    cand = [np.flatnonzero((class_movement(yp) == class_movement(c)) & class_correct(yp)) for c in yi]
    for k, c in enumerate(cand):
        if len(c) == 0:
            raise ValueError(f"pool: no correct repetition of movement {class_movement(yi[k])} for inputs[{k}]")
    used = sorted({int(j) for c in cand for j in c})
    cross = [(i, int(j)) for i, c in enumerate(cand) for j in c]
    xs = [a[i] for i, _ in cross] + a + [b[j] for j in used]
    ys = [b[j] for _, j in cross] + a + [b[j] for j in used]
    v, _, _ = _core.soft_dtw_batch(xs, ys, gamma=float(gamma), divergence=False, grad=False)
    n = len(cross)
    self_a = v[n:n + len(a)]
    self_b = dict(zip(used, v[n + len(a):]))
    best = np.full(len(a), -1, dtype=np.int64)
    best_d = np.full(len(a), np.inf)
    for (i, j), val in zip(cross, v[:n]):
        d = val - 0.5 * (self_a[i] + self_b[j])
        if d < best_d[i]:
            best[i], best_d[i] = j, d
    return best, best_d


def heldout_reference(xs, x_lengths, split, *, gamma: float = GAMMA) -> dict[str, np.ndarray]:
    """Correction judged by distance to real data of the **held-out** subject: for each
    ``xs[i]`` (a corrected version of ``split``'s repetition ``i``, mm, zero-padded with
    ``x_lengths``), compared with the real repetitions of the same subject and movement in
    ``split`` other than repetition ``i`` itself (soft-DTW divergence, metres, one batched call):

    - ``dist_correct (N,)``: the divergence to the closest *correct* one;
    - ``nn_correct (N,)`` bool: the closest of all of them (correct or incorrect) is correct, a
      1-nearest-neighbour judge built from real held-out repetitions only."""
    a = _flat_m(xs, x_lengths, "xs")
    b = _flat_m(split.positions, split.lengths, "split")
    if len(a) != len(b):
        raise ValueError(f"xs: {len(a)} sequences for the split's {len(b)}")
    keys = split.keys
    cell = [(k.subject, k.movement) for k in keys]
    cands = [[j for j in range(len(b)) if j != i and cell[j] == cell[i]] for i in range(len(a))]
    for i, c in enumerate(cands):
        if not any(keys[j].correct for j in c):
            raise ValueError(f"split: no other correct repetition of subject {cell[i][0]}, movement {cell[i][1]}")
    cross = [(i, j) for i, c in enumerate(cands) for j in c]
    used = sorted({j for _, j in cross})
    v, _, _ = _core.soft_dtw_batch([a[i] for i, _ in cross] + a + [b[j] for j in used],
                                   [b[j] for _, j in cross] + a + [b[j] for j in used],
                                   gamma=float(gamma), divergence=False, grad=False)
    n = len(cross)
    self_a, self_b = v[n:n + len(a)], dict(zip(used, v[n + len(a):]))
    dist_correct = np.full(len(a), np.inf)
    nearest = np.full(len(a), np.inf)
    nn_correct = np.zeros(len(a), dtype=bool)
    for (i, j), val in zip(cross, v[:n]):
        d = val - 0.5 * (self_a[i] + self_b[j])
        if keys[j].correct and d < dist_correct[i]:
            dist_correct[i] = d
        if d < nearest[i]:
            nearest[i], nn_correct[i] = d, bool(keys[j].correct)
    return dict(dist_correct=dist_correct, nn_correct=nn_correct)


def run_model(model, positions: np.ndarray, lengths: np.ndarray, *, batch_size: int = 128,
              judge: bool = True) -> dict[str, np.ndarray | None]:
    """The model (eval mode, no teacher forcing) on zero-padded ``positions (N, T, J, 3)`` mm:
    ``log_probs (N, C)``, ``corrected (N, T, J, 3)`` float32 mm, ``feedback (N,)`` and, with
    ``judge`` and both branches, ``judge_log_probs``: the model's own classifier on the corrected
    repetitions (the thesis' correction-success judge)."""
    import torch

    was = model.training
    model.eval()
    lp, cor, fb, jl = [], [], [], []
    try:
        with torch.no_grad():
            for i in range(0, len(positions), batch_size):
                L = torch.as_tensor(np.asarray(lengths[i:i + batch_size]), dtype=torch.int64)
                T = int(L.max())
                x = torch.as_tensor(np.asarray(positions[i:i + batch_size, :T]), dtype=torch.float32)
                out = model(x, L)
                if out.log_probs is not None:
                    lp.append(out.log_probs.numpy())
                if out.corrected is not None:
                    c = np.zeros((len(L), positions.shape[1]) + tuple(positions.shape[2:]), np.float32)
                    c[:, :T] = out.corrected.numpy()
                    cor.append(c)
                    if judge and out.log_probs is not None:
                        jl.append(model(out.corrected, L).log_probs.numpy())
                if out.feedback is not None:
                    fb.append(out.feedback.numpy())
    finally:
        model.train(was)

    def cat(xs):
        return np.concatenate(xs) if xs else None

    return dict(log_probs=cat(lp), corrected=cat(cor), feedback=cat(fb), judge_log_probs=cat(jl))


def load_feedback_checkpoint(path: str | os.PathLike[str]):
    """(model in eval mode, metadata) from a feedback run's ``best.pt`` / ``last.pt``."""
    from .._checkpoint import _read_checkpoint
    from ..models.feedback import FeedbackGCN

    ckpt = _read_checkpoint(path, FEEDBACK_FORMAT)
    model = FeedbackGCN(**ckpt["hparams"])
    model.load_state_dict(ckpt["model"])
    model.eval()
    meta = {k: v for k, v in ckpt.items() if k not in ("model", "optimizer", "scheduler", "rng")}
    return model, meta


# --------------------------------------------------------------------------- a whole evaluation


@dataclass
class FeedbackReport:
    """Everything measured on one test split (see :func:`evaluate_feedback`). Arrays are per test
    repetition, in the split's order; DTW values are soft-DTW divergences (gamma 0.01, metres)."""

    labels: np.ndarray
    twenty_way: ClassAccuracy | None
    binary: dict[str, Any] | None
    success: ClassAccuracy | None
    retrieval_success: ClassAccuracy | None
    dtw: dict[str, np.ndarray]
    predictions: dict[str, np.ndarray | None]
    info: dict[str, Any] = field(default_factory=dict)

    def table_6_2(self) -> str:
        """Thesis Table 6.2's layout: per (movement, label) classification % and correction %."""
        rows = ["| movement | label | n | classification | correction (own classifier) |", "|---|---|---|---|---|"]
        for c in np.unique(self.labels):
            cls = "-" if self.twenty_way is None else f"{100 * self.twenty_way.per_class[c]:.1f}"
            cor = "-" if self.success is None else f"{100 * self.success.per_class[c]:.1f}"
            m, ok = CLASS_NAMES[c].split(" ")
            rows.append(f"| {m} | {ok} | {int((self.labels == c).sum())} | {cls} | {cor} |")
        cls = "-" if self.twenty_way is None else f"{100 * self.twenty_way.macro:.1f}"
        cor = "-" if self.success is None else f"{100 * self.success.macro:.1f}"
        rows.append(f"| average (macro) | | {len(self.labels)} | {cls} | {cor} |")
        return "\n".join(rows)

    def table_6_3(self) -> str:
        """Thesis Table 6.3's layout: DTW between the input and the output, retrieval baseline vs
        the network, per (movement, label), plus the distances to the paired target."""
        d = self.dtw
        cols = [("input_to_retrieval", "input-retrieval"), ("input_to_output", "input-network"),
                ("input_to_target", "target-input (unchanged)"), ("retrieval_to_target", "target-retrieval"),
                ("output_to_target", "target-network")]
        cols = [(k, name) for k, name in cols if k in d]
        rows = ["| movement | label | " + " | ".join(n for _, n in cols) + " |", "|---|---|" + "---|" * len(cols)]
        for c in np.unique(self.labels):
            sel = self.labels == c
            m, ok = CLASS_NAMES[c].split(" ")
            rows.append(f"| {m} | {ok} | " + " | ".join(f"{d[k][sel].mean():.2f}" for k, _ in cols) + " |")
        per = {k: np.mean([d[k][self.labels == c].mean() for c in np.unique(self.labels)]) for k, _ in cols}
        rows.append("| average (macro) | | " + " | ".join(f"{per[k]:.2f}" for k, _ in cols) + " |")
        return "\n".join(rows)

    def summary(self) -> dict[str, float]:
        out: dict[str, float] = {}
        if self.twenty_way is not None:
            out.update(acc20_macro=self.twenty_way.macro, acc20_micro=self.twenty_way.micro)
        if self.binary is not None:
            out.update(binary_mean=self.binary["mean"], binary_pooled=self.binary["pooled"])
        if self.success is not None:
            inc = ~class_correct(self.labels)
            out.update(success_macro=self.success.macro, success_micro=self.success.micro,
                       success_incorrect=float(np.nanmean(self.success.per_class[np.unique(self.labels[inc])]))
                       if inc.any() else float("nan"))
        if self.retrieval_success is not None:
            out.update(retrieval_success_macro=self.retrieval_success.macro)
        for k, v in self.dtw.items():
            out[f"dtw_{k}"] = float(v.mean())
        return out


def evaluate_feedback(model, test, pool=None, *, judge=None, batch_size: int = 128, gamma: float = GAMMA) -> FeedbackReport:
    """Evaluate ``model`` on ``test`` (a split: ``positions``, ``lengths``, ``labels``,
    ``targets``, ``target_lengths``, as :class:`humomo.train.feedback.Split`), with the retrieval
    baseline drawn from ``pool`` (the training split: its correct repetitions) when given.

    Classification: the 20-way task (:func:`class_accuracy`) and the per-movement binary task
    (:func:`binary_accuracy`). Correction success: the model's own classifier on its corrected
    output (:func:`correction_success`); for the retrieval baseline, the same classifier on the
    retrieved repetition. ``judge``: another model with a classifier to judge both instead (the
    separated corrector has none; the original judged it with a sibling model). DTW
    (:func:`soft_dtw_divergences`): input-output (Table 6.3), input-retrieval, and each of input
    (unchanged), output and retrieval against the paired target."""
    pred = run_model(model, test.positions, test.lengths, batch_size=batch_size, judge=judge is None)
    y = np.asarray(test.labels, dtype=np.int64)
    lp, cor, jl = pred["log_probs"], pred["corrected"], pred["judge_log_probs"]
    if judge is not None and cor is not None:
        jl = run_model(judge, cor, test.lengths, batch_size=batch_size, judge=False)["log_probs"]
        pred["judge_log_probs"] = jl
    judge_model = model if judge is None else judge
    dtw: dict[str, np.ndarray] = {}
    P, L = test.positions, test.lengths
    dtw["input_to_target"] = soft_dtw_divergences(P, test.targets, x_lengths=L, y_lengths=test.target_lengths, gamma=gamma)
    if cor is not None:
        dtw["input_to_output"] = soft_dtw_divergences(P, cor, x_lengths=L, y_lengths=L, gamma=gamma)
        dtw["output_to_target"] = soft_dtw_divergences(cor, test.targets, x_lengths=L, y_lengths=test.target_lengths,
                                                       gamma=gamma)
    retrieval_success = None
    info: dict[str, Any] = {}
    if pool is not None:
        idx, d = retrieval_baseline(P, y, pool.positions, pool.labels, input_lengths=L, pool_lengths=pool.lengths,
                                    gamma=gamma)
        dtw["input_to_retrieval"] = d
        R, RL = pool.positions[idx], pool.lengths[idx]
        dtw["retrieval_to_target"] = soft_dtw_divergences(R, test.targets, x_lengths=RL, y_lengths=test.target_lengths,
                                                          gamma=gamma)
        if judge_model.has_classifier:
            rj = run_model(judge_model, R, RL, batch_size=batch_size, judge=False)["log_probs"]
            retrieval_success = correction_success(rj, y)
        info["retrieved"] = idx
    return FeedbackReport(
        labels=y,
        twenty_way=None if lp is None else class_accuracy(y, lp.argmax(1)),
        binary=None if lp is None else binary_accuracy(lp, y),
        success=None if jl is None else correction_success(jl, y),
        retrieval_success=retrieval_success, dtw=dtw, predictions=pred, info=info)
