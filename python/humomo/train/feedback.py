"""Training of the exercise-feedback models (thesis chapter 6) on UI-PRMD Kinect repetitions.

Data (:func:`prepare_uiprmd`, :func:`feedback_data`)
----------------------------------------------------
Every repetition is preprocessed once by :func:`humomo.data.skeletons.preprocess_repetition`
(22 Kinect joints, mm, root at 0, facing +z, template bones, 5-frame median). Each incorrect
repetition's target is the correct repetition of the same subject and movement at the smallest
soft-DTW divergence (gamma 0.01, :func:`humomo.data.pairing.pair_sequences`, the pairing module's
representation); a correct repetition's target is itself (the original pairs it with itself:
divergence 0). Classes: 20 (:func:`humomo.eval.feedback.class_index`).

**Lengths.** Nothing is resampled: a split holds its repetitions zero-padded to its longest,
with ``lengths``; a batch is cut to its own longest. The model takes the DCT of each repetition at
its own length (:mod:`humomo.models.feedback`); the soft-DTW loss and the smoothness term use
each repetition's and target's true lengths.

**Splits** (:func:`split_subjects`). ``"cross-subject"`` (default): 5 folds, fold ``k`` tests
the 2 subjects with ``subject % 5 == k`` (EGCN's ``cv_cs``, FEEDBACK.md 1.3: fold 0 = s05, s10;
1 = s01, s06; ...); of the 8 others, the lowest-numbered with ``subject % 5 == (k + 1) % 5`` is
held out for validation (checkpoint selection) and 7 train. ``"single"``: the thesis' single
split (EC3D: 3 subjects train, the 4th tests, no validation): here s10 tests, s09 validates,
s01-s08 train. Test subjects are never read during training.

Loss (:func:`feedback_loss`; ORIGINALS.md section 4, ``utils.dtw_loss`` / ``train_corr_class_v4``)
-------------------------------------------------------------------------------------------------
``NLL(log_probs, label) + beta * mean_b[ sdtw_div(corrected_b, target_b) + smooth_weight *
mean((corrected_b[t+1] - corrected_b[t])^2) ]`` with soft-DTW divergence ``D(x, y) - (D(x, x) +
D(y, y)) / 2`` (:class:`humomo.losses.SoftDTW`, Rust kernel, squared-Euclidean frame cost) at
``gamma = 0.01``, ``beta = 1``, ``smooth_weight = 1e-3``; positions in **metres** for both terms
(see :mod:`humomo.models.feedback`). A separated classifier trains on the NLL alone, a separated
corrector on the bracket alone; "combined without smoothness" sets ``smooth_weight = 0``.
Not in the thesis, off by default: ``guide_weight`` (``--guide-weight``) adds that weight times
:func:`guidance_loss`, the NLL of the model's own *frozen* classifier reading the corrected
repetition as the correct class of its movement (the gradient trains the corrector only).

Optimisation (the original's ``opt.py``): Adam lr 0.01, x0.9 every 5 epochs (applied when
``(epoch + 1) % 5 == 0``, before the epoch: :class:`humomo.train.loop.StepDecay`), batch 32
(incomplete last batch dropped, ``drop_last=True``), gradient-norm clip 1, 50 epochs, seed 0.
**Curriculum** (the feedback module's teacher forcing): in epoch ``e`` the corrector receives the
ground-truth label with probability ``1 - e / epochs``, else the classifier's prediction; the
original draws once per epoch (``curriculum="epoch"``); ``"batch"`` draws per batch.

Loop (:func:`train_feedback`): the guarantees of :mod:`humomo.train.loop`, whose pieces it
reuses (:func:`~humomo.train.loop.epoch_order`, :class:`~humomo.train.loop.StepDecay`, its CSV
writer, :func:`humomo._atomic.save_atomic`): batch order and curriculum draws are functions of
``(seed, epoch)``; ``last.pt`` (model, optimizer, scheduler, torch RNG, epoch, step, running sums,
best, history, config, data description) is written atomically at every epoch end and every
``checkpoint_every`` steps; ``best.pt`` holds the weights of the epoch with the best validation
score (``select="loss"``: the training loss on the validation subject with predicted-label
feedback; ``"accuracy"``: its 20-way accuracy); ``log.csv`` has one row per epoch; a tqdm bar
shows the steps. ``resume=True`` continues ``last.pt`` bit-identically (same thread count).
The generic loop is not reused directly: its data are fixed-length windows and its validation
is MPJPE on future frames.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from .._atomic import save_atomic
from ..eval.feedback import (
    CLASSES,
    FEEDBACK_FORMAT,
    GAMMA,
    class_accuracy,
    class_index,
    correction_success,
    load_feedback_checkpoint,
)
from ..models.feedback import VARIANTS, build_feedback_model
from .loop import StepDecay, _write_csv, epoch_order

__all__ = [
    "FEEDBACK_FORMAT",
    "PROTOCOLS",
    "RECIPE",
    "FeedbackConfig",
    "FeedbackData",
    "FeedbackResult",
    "PreparedUiprmd",
    "Split",
    "add_feedback_arguments",
    "add_feedback_eval_arguments",
    "evaluate_checkpoint",
    "run_feedback_eval",
    "build_splits",
    "feedback_data",
    "feedback_loss",
    "guidance_loss",
    "load_feedback_checkpoint",
    "prepare_uiprmd",
    "run_feedback",
    "run_loss",
    "split_subjects",
    "train_feedback",
]

PROTOCOLS = ("cross-subject", "single")
FOLDS = 5
SUBJECTS: tuple[int, ...] = tuple(range(1, 11))
#: The original's recipe (``opt.py`` defaults; README runs 200 epochs).
RECIPE: dict[str, Any] = dict(epochs=50, batch_size=32, lr=0.01, lr_gamma=0.9, lr_every=5, max_norm=1.0, beta=1.0,
                              smooth_weight=1e-3, gamma=GAMMA)


# --------------------------------------------------------------------------- data


@dataclass
class PreparedUiprmd:
    """Preprocessed repetitions ``sequences[key]`` (T, J, 3) float64 mm and the correction
    ``targets[key]`` (a correct key; itself for a correct repetition)."""

    sequences: dict[Any, np.ndarray]
    targets: dict[Any, Any]
    info: dict[str, Any] = field(default_factory=dict)


def prepare_uiprmd(root: str | os.PathLike[str], *, movements: Sequence[int] | None = None,
                   subjects: Sequence[int] | None = None, joints: str = "kinect") -> PreparedUiprmd:
    """Load UI-PRMD Kinect (:func:`humomo.data.load_uiprmd`), preprocess, and pair (see the module
    docstring). ``joints``: "kinect" (22) or "common" (the 17 shared with EC3D)."""
    from ..data.pairing import pair_sequences
    from ..data.skeletons import kinect_to_common, preprocess_repetition
    from ..data.uiprmd import load_uiprmd

    if joints not in ("kinect", "common"):
        raise ValueError(f"joints: expected 'kinect' or 'common', got {joints!r}")
    t0 = time.perf_counter()
    reps = load_uiprmd(root, "kinect", movements=movements, subjects=subjects, warn=False)
    if len(reps) == 0:
        raise ValueError(f"data: no UI-PRMD Kinect repetition under {root} for movements {movements}, subjects {subjects}")
    seqs: dict[Any, np.ndarray] = {}
    for k, r in reps.items():
        p = r.positions if joints == "kinect" else kinect_to_common(r.positions)
        try:
            seqs[k] = preprocess_repetition(p, joints)
        except ValueError as e:
            raise ValueError(f"repetition {k}: {e}") from None
    pairing = pair_sequences(seqs, {k: (k.subject, k.movement) for k in seqs}, {k: bool(k.correct) for k in seqs},
                             gamma=GAMMA, representation=f"preprocess_repetition ({joints}), (T, 3J) mm")
    targets = {k: (k if k.correct else pairing[k].correct) for k in seqs if k.correct or k in pairing}
    unpaired = sorted(str(k) for k in seqs if k not in targets)
    info = dict(root=str(root), joints=joints, movements=sorted({k.movement for k in seqs}),
                subjects=sorted({k.subject for k in seqs}), repetitions=len(seqs), unpaired=unpaired,
                seconds=round(time.perf_counter() - t0, 2))
    return PreparedUiprmd(seqs, targets, info)


@dataclass
class Split:
    """Repetitions of some subjects: ``positions (N, T, J, 3)`` float32 mm zero-padded,
    ``lengths (N,)``, ``labels (N,)`` (20 classes), ``targets``/``target_lengths`` likewise,
    ``keys`` and ``target_keys``."""

    positions: np.ndarray
    lengths: np.ndarray
    labels: np.ndarray
    targets: np.ndarray
    target_lengths: np.ndarray
    keys: list[Any]
    target_keys: list[Any]
    subjects: tuple[int, ...]

    def __len__(self) -> int:
        return len(self.keys)

    def batch(self, index: np.ndarray) -> dict[str, Any]:
        """Torch tensors of repetitions ``index``, cut to the batch's longest."""
        import torch

        idx = np.asarray(index)
        T, U = int(self.lengths[idx].max()), int(self.target_lengths[idx].max())
        return dict(positions=torch.from_numpy(self.positions[idx, :T]), lengths=torch.from_numpy(self.lengths[idx]),
                    labels=torch.from_numpy(self.labels[idx]), targets=torch.from_numpy(self.targets[idx, :U]),
                    target_lengths=torch.from_numpy(self.target_lengths[idx]))


def _pad(seqs: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    if not seqs:
        return np.zeros((0, 1, 1, 3), np.float32), np.zeros(0, np.int64)
    L = np.array([len(s) for s in seqs], np.int64)
    out = np.zeros((len(seqs), int(L.max())) + seqs[0].shape[1:], np.float32)
    for i, s in enumerate(seqs):
        out[i, : len(s)] = s
    return out, L


def _split(prep: PreparedUiprmd, subjects: Sequence[int]) -> Split:
    keys = sorted(k for k in prep.targets if k.subject in set(subjects))
    pos, L = _pad([prep.sequences[k] for k in keys])
    tk = [prep.targets[k] for k in keys]
    tgt, TL = _pad([prep.sequences[k] for k in tk])
    labels = np.array([class_index(k.movement, k.correct) for k in keys], np.int64)
    return Split(pos, L, labels, tgt, TL, keys, tk, tuple(sorted(subjects)))


def split_subjects(protocol: str = "cross-subject", fold: int = 0) -> tuple[tuple[int, ...], tuple[int, ...], tuple[int, ...]]:
    """``(train, validation, test)`` subjects of a protocol (see the module docstring)."""
    if protocol == "single":
        return tuple(range(1, 9)), (9,), (10,)
    if protocol != "cross-subject":
        raise ValueError(f"protocol: expected one of {PROTOCOLS}, got {protocol!r}")
    if isinstance(fold, bool) or not isinstance(fold, int) or not 0 <= fold < FOLDS:
        raise ValueError(f"fold: expected an integer 0..{FOLDS - 1}, got {fold!r}")
    test = tuple(s for s in SUBJECTS if s % FOLDS == fold)
    val = (min(s for s in SUBJECTS if s % FOLDS == (fold + 1) % FOLDS),)
    train = tuple(s for s in SUBJECTS if s not in test and s not in val)
    return train, val, test


@dataclass
class FeedbackData:
    """``train`` / ``val`` / ``test`` splits (the test split may be empty) and their description."""

    train: Split
    val: Split
    test: Split
    info: dict[str, Any] = field(default_factory=dict)


def build_splits(prep: PreparedUiprmd, train_subjects: Sequence[int], val_subjects: Sequence[int],
                 test_subjects: Sequence[int] = ()) -> FeedbackData:
    """Splits of ``prep`` by subject; the three subject sets must be disjoint."""
    sets = {"train_subjects": set(train_subjects), "val_subjects": set(val_subjects), "test_subjects": set(test_subjects)}
    names = list(sets)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            if sets[a] & sets[b]:
                raise ValueError(f"{b}: {sorted(sets[a] & sets[b])} also in {a}")
    tr, va, te = _split(prep, train_subjects), _split(prep, val_subjects), _split(prep, test_subjects)
    if len(tr) == 0:
        raise ValueError(f"train_subjects: no repetition of subjects {sorted(train_subjects)}")
    if len(va) == 0:
        raise ValueError(f"val_subjects: no repetition of subjects {sorted(val_subjects)}")
    info = dict(prep.info, train_subjects=list(tr.subjects), val_subjects=list(va.subjects),
                test_subjects=list(te.subjects), train_repetitions=len(tr), val_repetitions=len(va),
                test_repetitions=len(te))
    info.pop("seconds", None)
    return FeedbackData(tr, va, te, info)


def feedback_data(root: str | os.PathLike[str] | PreparedUiprmd, *, protocol: str = "cross-subject", fold: int = 0,
                  movements: Sequence[int] | None = None, joints: str = "kinect",
                  train_subjects: Sequence[int] | None = None, val_subjects: Sequence[int] | None = None,
                  test_subjects: Sequence[int] | None = None) -> FeedbackData:
    """The splits of ``protocol``/``fold`` (explicit ``*_subjects`` override them) from a data
    root or a :class:`PreparedUiprmd`."""
    tr, va, te = split_subjects(protocol, fold)
    tr = tuple(train_subjects) if train_subjects is not None else tr
    va = tuple(val_subjects) if val_subjects is not None else va
    te = tuple(test_subjects) if test_subjects is not None else te
    prep = root if isinstance(root, PreparedUiprmd) else prepare_uiprmd(
        root, movements=movements, subjects=sorted(set(tr) | set(va) | set(te)), joints=joints)
    data = build_splits(prep, tr, va, te)
    data.info.update(protocol=protocol, fold=fold if protocol == "cross-subject" else None)
    return data


# --------------------------------------------------------------------------- loss


def feedback_loss(out, batch: Mapping[str, Any], *, beta: float = 1.0, smooth_weight: float = 1e-3,
                  gamma: float = GAMMA, classify: bool = True, correct: bool = True) -> tuple[Any, dict[str, float]]:
    """The chapter-6 loss (module docstring) of a model output on ``batch`` (:meth:`Split.batch`):
    ``(loss, parts)`` with ``parts`` = nll, dtw (mean divergence, m^2), smooth (mean squared frame
    step, m^2), and the batch's accuracy."""
    import torch

    from ..losses import SoftDTW

    parts: dict[str, float] = {}
    loss = torch.zeros(())
    if classify and out.log_probs is not None:
        nll = torch.nn.functional.nll_loss(out.log_probs, batch["labels"])
        loss = loss + nll
        parts["nll"] = float(nll.detach())
        parts["acc"] = float((out.log_probs.detach().argmax(1) == batch["labels"]).double().mean())
    if correct and out.corrected is not None:
        L, TL = batch["lengths"], batch["target_lengths"]
        x = out.corrected.flatten(2) * 1e-3
        y = batch["targets"].flatten(2).to(x.dtype) * 1e-3
        dtw = SoftDTW(gamma=gamma, divergence=True, reduction="none")(x, y, L, TL)
        step = (x[:, 1:] - x[:, :-1]).pow(2)  # (B, T-1, D)
        valid = (torch.arange(x.shape[1] - 1)[None, :] < (L - 1)[:, None]).to(x.dtype)
        smooth = (step.sum(2) * valid).sum(1) / ((L - 1).clamp(min=1).to(x.dtype) * x.shape[2])
        corr = (dtw + smooth_weight * smooth).mean()
        loss = loss + beta * corr
        parts["dtw"] = float(dtw.detach().mean())
        parts["smooth"] = float(smooth.detach().mean())
    parts["loss"] = float(loss.detach())
    return loss, parts


def guidance_loss(model, corrected, lengths, labels, *, dropout: bool = False):
    """Classifier guidance of the corrector (not in the thesis; ``guide_weight`` > 0 turns it on):
    the NLL of the model's own classifier, **frozen** (eval mode, no parameter gradients), on
    the corrected repetitions ``corrected (B, T, J, 3)`` mm, against the *correct* class of each
    input's movement (``labels - labels % 2``, :func:`humomo.eval.feedback.class_index`). Its
    gradient reaches the weights only through the corrected output (the corrector and the trunk
    below it), never through the classifier's reading: the corrector is asked for outputs its
    own classifier reads as correct, and the classifier is not taught to read them so.
    ``dropout=True`` keeps the classifier's dropout on while it reads (BatchNorm stays in eval
    mode): a correction must then convince many thinned classifiers, not one.

    The thesis' own metric (success by the model's classifier) is then the quantity optimised,
    so a guided model's own success flatters it even more; the independent judge
    (:mod:`humomo.models.judge`, never trained on corrector outputs) is the one to read."""
    import torch

    target = labels - labels % 2
    was = model.training
    params = list(model.parameters())
    flags = [p.requires_grad for p in params]
    model.eval()
    if dropout:
        from ..models.gcn import Dropout

        for m in model.modules():
            if isinstance(m, Dropout):
                m.train()
    try:
        for p in params:
            p.requires_grad_(False)
        lp = model.classify_positions(corrected, lengths)
    finally:
        for p, f in zip(params, flags):
            p.requires_grad_(f)
        model.train(was)
    return torch.nn.functional.nll_loss(lp, target)


def run_loss(model, out, batch: Mapping[str, Any], cfg: FeedbackConfig) -> tuple[Any, dict[str, float]]:
    """:func:`feedback_loss` of ``cfg``, plus ``cfg.guide_weight`` x :func:`guidance_loss` when
    that weight is positive and the model has both branches (parts gain ``guide``)."""
    loss, parts = feedback_loss(out, batch, beta=cfg.beta, smooth_weight=cfg.smooth_weight, gamma=cfg.gamma,
                                **_parts_of(cfg, model))
    if cfg.guide_weight > 0 and out.corrected is not None and model.has_classifier:
        g = guidance_loss(model, out.corrected, batch["lengths"], batch["labels"],
                          dropout=cfg.guide_dropout and model.training)
        loss = loss + cfg.guide_weight * g
        parts["guide"] = float(g.detach())
        parts["loss"] = float(loss.detach())
    return loss, parts


# --------------------------------------------------------------------------- config


@dataclass
class FeedbackConfig:
    """Everything that determines a feedback training run (stored in every checkpoint).

    ``variant``: a Table 6.4 row (:data:`humomo.models.feedback.VARIANTS`); ``model_kwargs``
    override the model's (``dct="time+joints"``, ``hidden``, ...). ``smooth_weight=None``: the
    variant's (1e-3; 0 for "combined-no-smoothness")."""

    variant: str = "full"
    model_kwargs: dict[str, Any] = field(default_factory=dict)
    protocol: str = "cross-subject"
    fold: int = 0
    movements: list[int] | None = None
    train_subjects: list[int] | None = None
    val_subjects: list[int] | None = None
    test_subjects: list[int] | None = None
    joints: str = "kinect"
    epochs: int = 50
    batch_size: int = 32
    lr: float = 0.01
    lr_gamma: float = 0.9
    lr_every: int = 5
    weight_decay: float = 0.0
    max_norm: float | None = 1.0
    beta: float = 1.0
    smooth_weight: float | None = None
    gamma: float = GAMMA
    curriculum: str = "epoch"
    select: str = "loss"
    augment_yaw: float = 0.0
    augment_speed: float = 0.0
    guide_weight: float = 0.0
    guide_dropout: bool = False
    seed: int = 0
    threads: int | None = None
    checkpoint_every: int = 0
    eval_batch_size: int = 128
    progress: bool = True

    #: Fields that may differ between a run and its resumption.
    RESUMABLE = ("threads", "progress", "checkpoint_every", "eval_batch_size")

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f"variant: expected one of {sorted(VARIANTS)}, got {self.variant!r}")
        if self.protocol not in PROTOCOLS:
            raise ValueError(f"protocol: expected one of {PROTOCOLS}, got {self.protocol!r}")
        split_subjects(self.protocol, self.fold)  # checks the fold
        for name in ("epochs", "batch_size", "lr_every", "eval_batch_size"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{name}: expected an integer >= 1, got {v!r}")
        if self.threads is not None and (isinstance(self.threads, bool) or not isinstance(self.threads, int) or self.threads < 1):
            raise ValueError(f"threads: expected an integer >= 1, got {self.threads!r}")
        if isinstance(self.checkpoint_every, bool) or not isinstance(self.checkpoint_every, int) or self.checkpoint_every < 0:
            raise ValueError(f"checkpoint_every: expected an integer >= 0, got {self.checkpoint_every!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed: expected an integer >= 0, got {self.seed!r}")
        for name in ("lr", "lr_gamma", "gamma"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: expected a positive number, got {v!r}")
        for name in ("weight_decay", "beta", "guide_weight"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: expected a number >= 0, got {v!r}")
        if self.smooth_weight is None:
            self.smooth_weight = float(VARIANTS[self.variant][1].get("smooth_weight", 1e-3))
        if not (math.isfinite(self.smooth_weight) and self.smooth_weight >= 0):
            raise ValueError(f"smooth_weight: expected a number >= 0, got {self.smooth_weight!r}")
        if self.max_norm is not None and not (math.isfinite(self.max_norm) and self.max_norm > 0):
            raise ValueError(f"max_norm: expected a positive number or None, got {self.max_norm!r}")
        if not (isinstance(self.augment_yaw, (int, float)) and 0 <= self.augment_yaw <= 180):
            raise ValueError(f"augment_yaw: expected degrees in [0, 180], got {self.augment_yaw!r}")
        if not (isinstance(self.augment_speed, (int, float)) and 0 <= self.augment_speed < 1):
            raise ValueError(f"augment_speed: expected a fraction in [0, 1), got {self.augment_speed!r}")
        if self.curriculum not in ("epoch", "batch"):
            raise ValueError(f"curriculum: expected 'epoch' or 'batch', got {self.curriculum!r}")
        if self.select not in ("loss", "accuracy"):
            raise ValueError(f"select: expected 'loss' or 'accuracy', got {self.select!r}")
        if self.joints not in ("kinect", "common"):
            raise ValueError(f"joints: expected 'kinect' or 'common', got {self.joints!r}")
        self.model_kwargs = dict(self.model_kwargs)
        for name in ("movements", "train_subjects", "val_subjects", "test_subjects"):
            v = getattr(self, name)
            if v is not None:
                setattr(self, name, sorted(int(s) for s in v))

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> FeedbackConfig:
        unknown = sorted(set(d) - {f.name for f in fields(cls)})
        if unknown:
            raise ValueError(f"config: unknown fields {unknown}")
        return cls(**dict(d))

    def build_model(self):
        joints = 22 if self.joints == "kinect" else 17
        return build_feedback_model(self.variant, **{"joints": joints, "classes": CLASSES, **self.model_kwargs})

    def load_data(self, root: str | os.PathLike[str] | PreparedUiprmd) -> FeedbackData:
        return feedback_data(root, protocol=self.protocol, fold=self.fold, movements=self.movements, joints=self.joints,
                             train_subjects=self.train_subjects, val_subjects=self.val_subjects,
                             test_subjects=self.test_subjects)


# --------------------------------------------------------------------------- augmentation


def augment_batch(b: dict[str, Any], cfg: FeedbackConfig, epoch: int, step: int) -> dict[str, Any]:
    """Random changes to a training batch that keep its labels (not in the original recipe; off
    by default): each repetition and its target turned together about the vertical by up to
    ``augment_yaw`` degrees, and the input (not the target: the soft-DTW loss aligns them)
    replayed faster or slower by up to ``augment_speed`` (linear resampling to ``L * f`` frames,
    ``f`` uniform in ``1 +- augment_speed``). Draws depend only on ``(seed, epoch, step)``, so a
    resumed run repeats them."""
    import torch

    if not cfg.augment_yaw and not cfg.augment_speed:
        return b
    rng = np.random.default_rng([cfg.seed, epoch, step, 0xA06])
    P, L, Q = b["positions"].numpy(), b["lengths"].numpy(), b["targets"].numpy()
    n = len(L)
    if cfg.augment_yaw:
        a = np.radians(rng.uniform(-cfg.augment_yaw, cfg.augment_yaw, n))
        c, s_ = np.cos(a), np.sin(a)
        R = np.zeros((n, 3, 3), np.float32)
        R[:, 0, 0], R[:, 0, 2], R[:, 1, 1], R[:, 2, 0], R[:, 2, 2] = c, s_, 1.0, -s_, c
        P = np.einsum("bij,btkj->btki", R, P)
        Q = np.einsum("bij,btkj->btki", R, Q)
    if cfg.augment_speed:
        f = rng.uniform(1 - cfg.augment_speed, 1 + cfg.augment_speed, n)
        newL = np.maximum(np.round(L * f).astype(np.int64), min(int(L.min()), 10))
        out = np.zeros((n, int(newL.max())) + P.shape[2:], np.float32)
        for i in range(n):
            src = np.linspace(0.0, L[i] - 1.0, newL[i])
            lo = np.floor(src).astype(np.int64)
            hi = np.minimum(lo + 1, L[i] - 1)
            w = (src - lo).astype(np.float32)[:, None, None]
            out[i, : newL[i]] = P[i, lo] * (1 - w) + P[i, hi] * w
        P, L = out, newL
    return dict(b, positions=torch.from_numpy(np.ascontiguousarray(P, np.float32)), lengths=torch.from_numpy(L),
                targets=torch.from_numpy(np.ascontiguousarray(Q, np.float32)))


# --------------------------------------------------------------------------- the loop


@dataclass
class FeedbackResult:
    out_dir: Path
    last: Path
    best: Path
    best_epoch: int
    best_score: float
    history: list[dict[str, float]]
    model: Any
    seconds: float


CSV_HEADER = ["epoch", "train_loss", "train_nll", "train_dtw", "train_acc", "val_loss", "val_nll", "val_dtw",
              "val_acc", "val_success", "teacher", "lr", "steps", "seconds"]


def teacher_schedule(cfg: FeedbackConfig, epoch: int, steps: int) -> np.ndarray:
    """``(steps,)`` bool: whether step ``s`` of ``epoch`` feeds the ground-truth label (probability
    ``1 - epoch / epochs``; one draw per epoch or per batch, from ``default_rng([seed, epoch, 2])``)."""
    p = 1.0 - epoch / cfg.epochs
    rng = np.random.default_rng([cfg.seed, epoch, 2])
    if cfg.curriculum == "epoch":
        return np.full(steps, rng.random() < p)
    return rng.random(steps) < p


def _parts_of(cfg: FeedbackConfig, model) -> dict[str, bool]:
    return dict(classify=model.has_classifier, correct=model.has_corrector)


def validate_feedback(model, split: Split, cfg: FeedbackConfig) -> dict[str, float]:
    """Loss parts, 20-way accuracy and correction success (own classifier) on ``split``, in eval
    mode with predicted-label feedback."""
    import torch

    was = model.training
    model.eval()
    sums: dict[str, float] = {}
    lp, jl = [], []
    try:
        with torch.no_grad():
            for i in range(0, len(split), cfg.eval_batch_size):
                b = split.batch(np.arange(i, min(i + cfg.eval_batch_size, len(split))))
                out = model(b["positions"], b["lengths"])
                _, parts = run_loss(model, out, b, cfg)
                n = len(b["lengths"])
                for k, v in parts.items():
                    sums[k] = sums.get(k, 0.0) + v * n
                if out.log_probs is not None:
                    lp.append(out.log_probs.numpy())
                    if out.corrected is not None:
                        jl.append(model(out.corrected, b["lengths"]).log_probs.numpy())
    finally:
        model.train(was)
    res = {k: v / len(split) for k, v in sums.items()}
    if lp:
        res["acc"] = class_accuracy(split.labels, np.concatenate(lp).argmax(1)).micro
    if jl:
        res["success"] = correction_success(np.concatenate(jl), split.labels).micro
    return res


def _check_resume(saved: Mapping[str, Any], cfg: FeedbackConfig) -> None:
    now = cfg.to_dict()
    diff = [k for k in now if k not in FeedbackConfig.RESUMABLE and saved.get(k) != now[k]]
    if diff:
        details = ", ".join(f"{k}: checkpoint {saved.get(k)!r} vs now {now[k]!r}" for k in diff)
        raise ValueError(f"resume: the configuration differs from the checkpoint's ({details}); "
                         "only " + ", ".join(FeedbackConfig.RESUMABLE) + " may change")


def train_feedback(
    cfg: FeedbackConfig,
    out_dir: str | os.PathLike[str],
    *,
    data: FeedbackData | None = None,
    data_root: str | os.PathLike[str] | PreparedUiprmd | None = None,
    resume: bool = False,
    on_step: Callable[[int, int, float], None] | None = None,
    log: Callable[[str], None] | None = None,
) -> FeedbackResult:
    """Train ``cfg`` into ``out_dir`` (``last.pt``, ``best.pt``, ``log.csv``); see the module
    docstring. ``data`` (prebuilt) or ``data_root``; ``resume`` continues ``out_dir/last.pt``
    (an existing run without it is an error); ``on_step(epoch, step, loss)`` after every step."""
    import torch
    from torch import nn

    t_start = time.perf_counter()
    say = log if log is not None else (lambda s: print(s, file=sys.stderr))
    out = Path(out_dir)
    last_path, best_path, csv_path = out / "last.pt", out / "best.pt", out / "log.csv"
    if not resume and last_path.exists():
        raise ValueError(f"out: {out} already holds a run ({last_path.name}); pass resume=True (--resume) "
                         "to continue it, or choose another folder")
    if resume and not last_path.exists():
        raise FileNotFoundError(f"resume: no checkpoint {last_path} to resume from")
    if resume:
        for name in (last_path.name, best_path.name, csv_path.name):
            for stale in out.glob(f".{name}.*.tmp"):
                stale.unlink(missing_ok=True)
    if cfg.threads is not None:
        torch.set_num_threads(cfg.threads)
    torch.use_deterministic_algorithms(True, warn_only=True)
    torch.manual_seed(cfg.seed)
    model = cfg.build_model()
    model.train()
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, StepDecay(cfg.lr_gamma, cfg.lr_every))
    start_epoch, start_step = 0, 0
    sums: dict[str, float] = {}
    best: dict[str, float] = {"epoch": -1, "score": math.inf}
    history: list[dict[str, float]] = []
    if resume:
        try:
            ckpt = torch.load(last_path, map_location="cpu", weights_only=True)
        except Exception as e:
            raise ValueError(f"checkpoint: {last_path} is not a readable torch checkpoint ({type(e).__name__}: {e})") from None
        if not isinstance(ckpt, dict) or ckpt.get("format") != FEEDBACK_FORMAT:
            raise ValueError(f"checkpoint: {last_path} is not a {FEEDBACK_FORMAT} checkpoint")
        _check_resume(ckpt["config"], cfg)
        model.load_state_dict(ckpt["model"])
        optimizer.load_state_dict(ckpt["optimizer"])
        scheduler.load_state_dict(ckpt["scheduler"])
        torch.set_rng_state(ckpt["rng"]["torch"])
        start_epoch, start_step = int(ckpt["epoch"]), int(ckpt["step"])
        sums, best, history = dict(ckpt["sums"]), dict(ckpt["best"]), list(ckpt["history"])
        say(f"resuming {out} at epoch {start_epoch + 1}, step {start_step}")
    if data is None:
        if data_root is None:
            raise ValueError("data: pass data= or data_root=")
        data = cfg.load_data(data_root)
    if resume:
        keys = ("joints", "movements", "train_subjects", "val_subjects", "train_repetitions", "val_repetitions")
        was = ckpt.get("data") or {}
        changed = [k for k in keys if k in was and k in data.info and was[k] != data.info[k]]
        if changed:
            raise ValueError("resume: the data differ from the checkpoint's ("
                             + ", ".join(f"{k}: {was[k]!r} vs {data.info[k]!r}" for k in changed) + ")")
    if data.train.positions.shape[2] != model.joints:
        raise ValueError(f"data: {data.train.positions.shape[2]} joints; the model takes {model.joints}")
    n_train = len(data.train)
    steps = max(1, n_train // cfg.batch_size)
    batch = min(cfg.batch_size, n_train)
    info = {k: v for k, v in data.info.items()}
    if resume or history:
        _write_csv(csv_path, CSV_HEADER, history)

    def checkpoint(epoch: int, step: int, sums: dict[str, float]) -> None:
        save_atomic({
            "format": FEEDBACK_FORMAT, "kind": "last", "hparams": model.hparams, "model": model.state_dict(),
            "optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict(),
            "rng": {"torch": torch.get_rng_state()}, "epoch": epoch, "step": step, "sums": dict(sums), "best": best,
            "history": history, "config": cfg.to_dict(), "data": info, "torch": str(torch.__version__),
        }, last_path)

    if not resume:
        out.mkdir(parents=True, exist_ok=True)
        checkpoint(0, 0, {})
    n_par = sum(p.numel() for p in model.parameters())
    say(f"feedback {cfg.variant} ({model.hparams['dct']} DCT): {n_par:,} parameters; {n_train} training, "
        f"{len(data.val)} validation repetitions (subjects {info.get('train_subjects')} / {info.get('val_subjects')}); "
        f"{steps} steps x {batch} per epoch, epochs {start_epoch + 1}..{cfg.epochs}")

    for epoch in range(start_epoch, cfg.epochs):
        t0 = time.perf_counter()
        order = epoch_order(cfg.seed, epoch, n_train, steps, batch)
        teacher = teacher_schedule(cfg, epoch, steps)
        lr = optimizer.param_groups[0]["lr"]
        first = start_step if epoch == start_epoch else 0
        if epoch != start_epoch:
            sums = {}
        bar = None
        if cfg.progress:
            from tqdm import tqdm

            bar = tqdm(total=steps, initial=first, desc=f"epoch {epoch + 1}/{cfg.epochs}", unit="step", leave=False,
                       dynamic_ncols=True)
        for s in range(first, steps):
            b = augment_batch(data.train.batch(order[s]), cfg, epoch, s)
            fed = b["labels"] if teacher[s] else None
            o = model(b["positions"], b["lengths"], fed)
            loss, parts = run_loss(model, o, b, cfg)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            if cfg.max_norm is not None:
                nn.utils.clip_grad_norm_(model.parameters(), max_norm=cfg.max_norm)
            optimizer.step()
            if not math.isfinite(parts["loss"]):
                raise FloatingPointError(f"training loss is {parts['loss']} at epoch {epoch + 1}, step {s + 1}")
            for k, v in parts.items():
                sums[k] = sums.get(k, 0.0) + v
            if bar is not None:
                bar.update(1)
                if (s + 1) % 10 == 0 or s + 1 == steps:
                    bar.set_postfix(loss=f"{sums['loss'] / (s + 1):.3f}")
            if cfg.checkpoint_every and (s + 1) % cfg.checkpoint_every == 0 and s + 1 < steps:
                checkpoint(epoch, s + 1, sums)
            if on_step is not None:
                on_step(epoch, s, parts["loss"])
        if bar is not None:
            bar.close()
        val = validate_feedback(model, data.val, cfg)
        row: dict[str, float] = {"epoch": epoch + 1}
        for k in ("loss", "nll", "dtw", "acc"):
            if k in sums:
                row[f"train_{k}"] = sums[k] / steps
        for k in ("loss", "nll", "dtw", "acc", "success"):
            if k in val:
                row[f"val_{k}"] = val[k]
        row.update(teacher=float(teacher.mean()), lr=lr, steps=steps, seconds=time.perf_counter() - t0)
        history.append(row)
        scheduler.step()
        score = val["loss"] if cfg.select == "loss" or "acc" not in val else -val["acc"]
        if score < best["score"]:
            best = {"epoch": epoch + 1, "score": float(score)}
            save_atomic({
                "format": FEEDBACK_FORMAT, "kind": "best", "hparams": model.hparams, "model": model.state_dict(),
                "epoch": epoch + 1, "val": {k: float(v) for k, v in val.items()}, "select": cfg.select,
                "config": cfg.to_dict(), "data": info, "torch": str(torch.__version__),
            }, best_path)
        checkpoint(epoch + 1, 0, {})
        _write_csv(csv_path, CSV_HEADER, history)
        shown = " ".join(f"{k} {row[k]:.3f}" for k in ("train_loss", "val_loss", "val_acc", "val_success") if k in row)
        say(f"epoch {epoch + 1}/{cfg.epochs}: {shown}{' (best)' if best['epoch'] == epoch + 1 else ''} | "
            f"lr {lr:.2e} | {row['seconds']:.1f} s")
    return FeedbackResult(out, last_path, best_path, int(best["epoch"]), float(best["score"]), history, model,
                          time.perf_counter() - t_start)


# --------------------------------------------------------------------------- command line


def add_feedback_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``python -m humomo.train feedback``."""
    p.add_argument("--data", required=True, help="the UI-PRMD folder (shared/data/uiprmd) or its Kinect npz")
    p.add_argument("--out", required=True, help="run folder (last.pt, best.pt, log.csv)")
    p.add_argument("--variant", default="full", choices=sorted(VARIANTS), help="Table 6.4 row (default: full)")
    p.add_argument("--dct", default=None, choices=["time", "time+joints"], help="DCT axes (default: time)")
    p.add_argument("--protocol", default="cross-subject", choices=PROTOCOLS)
    p.add_argument("--fold", type=int, default=0, help="cross-subject fold 0-4 (tests subjects s %% 5 == fold)")
    p.add_argument("--movements", type=int, nargs="+", default=None, help="movements 1-10 (default: all)")
    p.add_argument("--hidden", type=int, default=None)
    for name, typ in (("epochs", int), ("batch-size", int), ("lr", float), ("seed", int), ("threads", int),
                      ("checkpoint-every", int), ("smooth-weight", float), ("beta", float)):
        p.add_argument(f"--{name}", type=typ, default=None)
    p.add_argument("--augment-yaw", type=float, default=None, help="turn each training pair about the vertical by "
                   "up to this many degrees (default 0: off, as the original)")
    p.add_argument("--augment-speed", type=float, default=None, help="replay each training input up to this fraction "
                   "faster or slower (default 0: off)")
    p.add_argument("--guide-weight", type=float, default=None, help="weight of the classifier guidance of the "
                   "corrector (its own frozen classifier must read the output as correct; default 0: off, as the "
                   "original)")
    p.add_argument("--guide-dropout", action="store_true", default=None,
                   help="keep the classifier's dropout on while it guides the corrector")
    p.add_argument("--curriculum", default=None, choices=["epoch", "batch"])
    p.add_argument("--select", default=None, choices=["loss", "accuracy"])
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--resume", action="store_true")


def config_from_args(a: argparse.Namespace) -> FeedbackConfig:
    kw: dict[str, Any] = {}
    for name in ("epochs", "batch_size", "lr", "seed", "threads", "checkpoint_every", "smooth_weight", "beta",
                 "curriculum", "select", "movements", "augment_yaw", "augment_speed", "guide_weight", "guide_dropout"):
        v = getattr(a, name)
        if v is not None:
            kw[name] = v
    mk: dict[str, Any] = {}
    if a.dct is not None:
        mk["dct"] = a.dct
    if a.hidden is not None:
        mk["hidden"] = a.hidden
    return FeedbackConfig(variant=a.variant, model_kwargs=mk, protocol=a.protocol, fold=a.fold,
                          progress=not a.no_progress, **kw)


def run_feedback(a: argparse.Namespace) -> FeedbackResult:
    cfg = config_from_args(a)
    root = Path(a.data)
    if not root.exists():
        raise FileNotFoundError(f"--data: {root} does not exist")
    return train_feedback(cfg, a.out, data_root=root, resume=a.resume)


# --------------------------------------------------------------------------- evaluation of a run


def evaluate_checkpoint(checkpoint: str | os.PathLike[str], data_root: str | os.PathLike[str] | PreparedUiprmd, *,
                        batch_size: int = 128):
    """:func:`humomo.eval.feedback.evaluate_feedback` of a run's checkpoint on the **test**
    subjects of its own protocol and fold (from the stored configuration), with the retrieval
    pool drawn from its training subjects. Returns ``(report, meta)``."""
    from ..eval.feedback import evaluate_feedback

    model, meta = load_feedback_checkpoint(checkpoint)
    cfg = FeedbackConfig.from_dict(meta["config"])
    data = cfg.load_data(data_root)
    if len(data.test) == 0:
        raise ValueError(f"checkpoint: its configuration has no test subjects ({data.info.get('test_subjects')})")
    report = evaluate_feedback(model, data.test, data.train, batch_size=batch_size, gamma=cfg.gamma)
    report.info.update(test_subjects=data.info["test_subjects"], train_subjects=data.info["train_subjects"],
                       variant=cfg.variant, dct=model.hparams["dct"], epoch=meta.get("epoch"))
    return report, meta


def add_feedback_eval_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``python -m humomo.train feedback-eval``."""
    p.add_argument("--checkpoint", required=True, help="best.pt of a feedback run")
    p.add_argument("--data", required=True, help="the UI-PRMD folder (shared/data/uiprmd)")
    p.add_argument("--out", default=None, help="also write the tables (markdown) to this file")


def run_feedback_eval(a: argparse.Namespace) -> str:
    root = Path(a.data)
    if not root.exists():
        raise FileNotFoundError(f"--data: {root} does not exist")
    report, meta = evaluate_checkpoint(a.checkpoint, root)
    i = report.info
    head = (f"feedback {i['variant']} ({i['dct']} DCT), epoch {i['epoch']}; test subjects {i['test_subjects']}, "
            f"retrieval pool: correct repetitions of {i['train_subjects']}")
    summ = "\n".join(f"- {k}: {v:.4f}" for k, v in report.summary().items())
    text = f"{head}\n\nTable 6.2 layout\n\n{report.table_6_2()}\n\nTable 6.3 layout (soft-DTW divergence, m^2)\n\n" \
           f"{report.table_6_3()}\n\n{summ}"
    print(text)
    if a.out:
        Path(a.out).write_text(text + "\n")
    return text
