"""Training of MOAC, the motion-only action classifier of the keypose long-term paper (thesis ch. 5).

``python -m humomo.train.moac --dataset h36m --data ROOT --out RUN [options]`` (or, once registered,
``python -m humomo.train moac ...`` through :func:`add_moac_arguments` / :func:`run_moac`)

MOAC (:class:`humomo.models.hcn.HCN`, motion stream only) scores a predicted 5-second future by
whether a classifier trained on real motion recognises its action. This module trains it as
``senakicir/keypose-prediction`` does (``main_action_recognition.py``,
``utils/action_recognition/run_ar.py``, ``utils/rng.py``, ``utils/h36motion3d.py`` /
``utils/cmu_motion_3d.py`` ``*_SeqOnly``; ``shared/research/LONGTERM.md`` section 1.2), with the
deviations listed below, and reports the "oracle" accuracy: the classifier on the ground-truth
futures of the keypose protocol's test windows.

Data (:func:`moac_data`, :func:`moac_test_data`)
------------------------------------------------
Windows of 125 frames of the pose vectors of :func:`humomo.data.keypose_tokens.pose_vectors`
(root-centred FK positions, mm, the 22 / 25 used joints) reshaped ``(125, J, 3)``, labelled with
their sequence's action (:data:`ACTIONS`: Human3.6M's 15 in ``humomo.data.h36m.ACTIONS`` order =
the original's ``actions_h36m``; CMU's 6 ``CMU_KEYPOSE_ACTIONS`` = ``actions_cmu``). As in
``load_h36m_fixed_sec`` a sequence of ``T`` frames gives the starts ``0, stride, ... < T - 125``
(the original's ``arange(T - 125)`` at stride 1: its last possible window is never used).

- Human3.6M (25 fps): train S1, S6, S7, S8, S9 (:func:`~humomo.data.keypose_tokens.training_sequences`,
  "as released" by default: the release's copies of S5 posing / smoking in S6 / S8 are kept, as
  the original trains; ``--mode clean`` drops them), validation S11, test S5.
- CMU-Mocap (60 fps): train = the ``train`` split minus the files ``<action>_5`` (the release has
  no ``val/`` folder; those files are the validation split, as everywhere in humomo), test = the
  ``test`` split. In the release here ``train/washwindow_*`` are missing, so the ``washwindow``
  class has **no training window** (its 6th output is never trained; the summary lists it under
  ``untrained_classes``), and ``directing_traffic`` has no ``_5`` file (no validation window).
  ``test/basketball_signal_1`` and ``test/directing_traffic_1`` are missing too. The classes are
  very unbalanced: at stride 1, 10,907 training windows of which 5,831 basketball_signal and 3,117
  directing_traffic; 1,785 validation windows of which 1,495 (84 %) basketball_signal, and no
  basketball_signal in the oracle windows, so validation top-1 mostly measures one class
  (``--select balanced`` selects by the mean per-action top-1 instead).
- Human3.6M at stride 5: 27,076 training windows (S1-S9, 15 actions), 5,119 validation (S11);
  S5 lacks discussion and waiting, and subaction 1 of directions and sittingdown, so the oracle
  set has 768 windows over 13 actions, and the "as released" S6 posing / S8 smoking training
  sequences are byte copies of the S5 test ones (their oracle scores are inflated).

Test sets reported at the end (with the selected weights):

- ``test_all``: every ``test_stride``-th window of the test sequences (the original's ``test``
  split, which used every window);
- ``oracle``: the futures of the keypose protocol's test windows
  (:func:`humomo.data.protocols.test_windows`, ``"longterm"`` for Human3.6M: S5, seed 12345, 32
  draws per subaction; ``"cmu_longterm"`` for CMU, whose targets past the end of a sequence are
  filled with the time-reversed sequence as the original does, 71 of its 128 windows here): the
  125 frames starting at the
  window's first future frame (input 100 frames, so ``start + 100``). This is the accuracy of
  the classifier on perfect predictions, the ceiling a predicted future is compared against.

Training (:func:`train_moac`)
-----------------------------
Adam (``betas`` 0.9 / 0.999, ``weight_decay`` 1e-4 added to the gradient, as ``optim.Adam``),
**summed** cross-entropy over the batch (``nn.CrossEntropyLoss(reduction="sum")``, as the
original; the logged ``train_loss`` / ``val_loss`` are per window), batch 64, the shuffled
windows split into ``ceil(N / 64)`` batches (the last one smaller, as a ``DataLoader`` without
``drop_last``). Augmentation, once **per batch** (``rng.generate_body_noise``): two uniform draws;
if the first is below 0.5 a constant offset ``N(0, 30 mm)`` per window, joint and axis is added to
every frame, if the second is below 0.5 per-frame noise ``N(0, 20 mm)``. (The offset cancels in the
frame differences of the motion-only model; it is drawn anyway, as in the original.) The epoch
with the best validation top-1 is selected (``select="top1"``, the original; ties: lower
validation loss); validation uses every ``val_stride``-th window of the validation split.

Deviations from the original, for a CPU budget of about 30 minutes per dataset (2 cores):

- windows every ``stride`` (default 5) frames instead of every frame, for training and (``val_stride``,
  ``test_stride``) evaluation: at 25 fps neighbouring windows differ by 40 ms of motion, so a
  stride of 5 keeps nearly all the diversity at a fifth of the cost;
- ``lr`` 1e-3 (HCN-pytorch's value) instead of the keypose repo's 1e-5, and about ten epochs
  instead of 500: 1e-5 is meant for about a million steps, a 30-minute run makes about 4,000.
  Measured on Human3.6M (stride 5, 250 steps, S11 every 25th window, chance = ln 15 = 2.708):
  validation CE 2.704 / 2.676 / 2.502 / 2.704 at lr 1e-4 / 3e-4 / 1e-3 / 3e-3 (top-5 0.40 /
  0.43 / 0.49 / 0.38): 1e-4 and below learn nothing in this budget, 3e-3 collapses. One epoch
  (424 steps) at 1e-3: validation top-1 0.143, top-5 0.577;
- ``fc7``'s dropout is element-wise (see :mod:`humomo.models.hcn`);
- the confusion matrix, TensorBoard figures and the full-stream "FAC" are not reproduced.

Determinism and resume
----------------------
Epoch ``e`` visits ``numpy.random.default_rng([seed, e]).permutation(N)``; dropout and the
augmentation draw from the torch generator and a ``torch.Generator`` both seeded by ``(seed, e)``
at the epoch start. ``last.pt`` (model, optimizer, both RNG states, epoch, step within the
epoch, running sums, best so far, history, config) is written atomically at every epoch end, every
``checkpoint_every`` steps and when ``max_minutes`` runs out (then the run stops cleanly, exit
code 0, and a rerun of the same command continues it). A resumed run is bit-identical to an
uninterrupted one at the same thread count (a different count may change float reduction order).

Cost on one thread of the 2-core AMD EPYC here (shared with another training run): 0.42 s a
training step of 64 windows (forward + backward), about 4.4 ms a window in evaluation; a
Human3.6M epoch at stride 5 (424 steps + 5,119 validation windows) took 192 s, the final
evaluation (validation, 6,162 test_all and 768 oracle windows) 46 s.

Output (``out_dir``): ``last.pt`` (:data:`MOAC_LAST_FORMAT`), ``best.pt`` (:data:`MOAC_FORMAT`:
``hparams``, ``state_dict`` of the selected epoch, ``epoch``, ``val``, ``config``, ``data``,
``actions``; read it with :func:`load_moac`), ``log.csv`` (one row per epoch), and at the end
``summary.json`` + ``summary.md`` (top-1/2/3/5 on validation, ``test_all`` and ``oracle``, per
action, the data and the command).

Using the classifier: ``model, meta = load_moac("RUN/best.pt")``, then
:func:`humomo.models.hcn.classify` on ``(N, 125, J, 3)`` mm windows
(:func:`humomo.models.hcn.moac_windows` converts full-skeleton FK windows) and
:func:`humomo.models.hcn.topk_accuracy`; the same names are re-exported here.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from .._atomic import save_atomic
from ..data.h36m import ACTIONS as H36M_ACTIONS
from ..data.protocols import CMU_KEYPOSE_ACTIONS
from .loop import _write_csv

__all__ = [
    "ACTIONS",
    "FRAMES",
    "INPUT_N",
    "MOAC_FORMAT",
    "MOAC_LAST_FORMAT",
    "MoacConfig",
    "MoacData",
    "MoacResult",
    "MoacTest",
    "WindowBank",
    "classify",
    "evaluate",
    "load_moac",
    "add_moac_arguments",
    "main",
    "make_bank",
    "moac_data",
    "moac_test_data",
    "moac_windows",
    "run_moac",
    "topk_accuracy",
    "train_moac",
]

#: Format tag of ``best.pt``.
MOAC_FORMAT = "humomo-moac-1"
#: Format tag of ``last.pt`` (resume state; :func:`load_moac` reads its weights too).
MOAC_LAST_FORMAT = "humomo-moac-1/last"
#: Frames of a classified window; observed frames of the keypose test windows (``input_seq_n``).
FRAMES, INPUT_N = 125, 100
#: Class order per dataset (label = index).
ACTIONS: dict[str, tuple[str, ...]] = {"h36m": tuple(H36M_ACTIONS), "cmu": tuple(CMU_KEYPOSE_ACTIONS)}
#: Test-window protocol per dataset (:data:`humomo.data.protocols.PROTOCOLS`).
PROTOCOL = {"h36m": "longterm", "cmu": "cmu_longterm"}
H36M_TRAIN, H36M_VAL, H36M_TEST = ("S1", "S6", "S7", "S8", "S9"), ("S11",), ("S5",)
CSV_HEADER = ["epoch", "train_loss", "train_acc", "val_loss", "val_top1", "val_top2", "val_top3", "val_top5",
              "val_balanced_top1", "lr", "steps", "seconds"]
_TOPK = (1, 2, 3, 5)
#: Model-selection scores: validation top-1 over all windows (the original), or the mean of the
#: per-action top-1 over the actions with validation windows ("balanced").
SELECT = ("top1", "balanced")


# --------------------------------------------------------------------------- re-exports


def classify(model, windows, *, batch_size: int = 256):
    """:func:`humomo.models.hcn.classify`: log-probs ``(N, classes)`` of ``(N, 125, J, 3)`` mm."""
    from ..models.hcn import classify as _classify

    return _classify(model, windows, batch_size=batch_size)


def topk_accuracy(scores, labels, ks=_TOPK) -> dict[int, float]:
    """:func:`humomo.models.hcn.topk_accuracy`: ``{k: accuracy}``."""
    from ..models.hcn import topk_accuracy as _topk

    return _topk(scores, labels, ks)


def moac_windows(positions, dataset: str) -> np.ndarray:
    """:func:`humomo.models.hcn.moac_windows`: full-skeleton FK windows -> ``(N, T, J, 3)``."""
    from ..models.hcn import moac_windows as _mw

    return _mw(positions, dataset)


# --------------------------------------------------------------------------- config


@dataclass
class MoacConfig:
    """Everything that determines a MOAC run (stored in ``last.pt`` / ``best.pt``).

    ``mode``: Human3.6M release mode ("as released" / "clean"). ``model_kwargs`` go to
    :class:`~humomo.models.hcn.HCN` (classes and joints come from the dataset). ``offset_sigma`` /
    ``noise_sigma``: mm; ``aug_prob``: probability of each of the two augmentations per batch."""

    dataset: str = "h36m"
    mode: str = "as released"
    epochs: int = 10
    batch_size: int = 64
    lr: float = 1e-3
    weight_decay: float = 1e-4
    stride: int = 5
    val_stride: int = 5
    test_stride: int = 5
    offset_sigma: float = 30.0
    noise_sigma: float = 20.0
    aug_prob: float = 0.5
    select: str = "top1"
    model_kwargs: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    threads: int | None = None
    checkpoint_every: int = 100
    progress: bool = True

    #: Fields that may differ between a run and its resumption (``epochs``: the learning rate is
    #: constant, so a finished run may be extended).
    RESUMABLE = ("epochs", "test_stride", "threads", "checkpoint_every", "progress")

    def __post_init__(self) -> None:
        if self.dataset not in ACTIONS:
            raise ValueError(f"dataset: expected one of {sorted(ACTIONS)}, got {self.dataset!r}")
        if self.mode not in ("as released", "clean"):
            raise ValueError(f"mode: expected 'as released' or 'clean', got {self.mode!r}")
        if self.dataset == "cmu" and self.mode != "as released":
            raise ValueError(f"mode: {self.mode!r} is a Human3.6M option; the CMU release has one mode")
        for name in ("epochs", "batch_size", "stride", "val_stride", "test_stride"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{name}: expected an integer >= 1, got {v!r}")
        for name in ("seed", "checkpoint_every"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ValueError(f"{name}: expected an integer >= 0, got {v!r}")
        if self.threads is not None and (isinstance(self.threads, bool) or not isinstance(self.threads, int)
                                         or self.threads < 1):
            raise ValueError(f"threads: expected an integer >= 1, got {self.threads!r}")
        if not (isinstance(self.lr, (int, float)) and not isinstance(self.lr, bool) and math.isfinite(self.lr)
                and self.lr > 0):
            raise ValueError(f"lr: expected a positive number, got {self.lr!r}")
        for name in ("weight_decay", "offset_sigma", "noise_sigma", "aug_prob"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: expected a finite number >= 0, got {v!r}")
        if self.select not in SELECT:
            raise ValueError(f"select: expected one of {SELECT}, got {self.select!r}")
        if self.aug_prob > 1:
            raise ValueError(f"aug_prob: expected a probability in [0, 1], got {self.aug_prob!r}")
        self.model_kwargs = dict(self.model_kwargs)
        for k in ("classes", "joints"):
            if k in self.model_kwargs:
                raise ValueError(f"model_kwargs: {k!r} is set by the dataset")

    @property
    def classes(self) -> int:
        return len(ACTIONS[self.dataset])

    @property
    def joints(self) -> int:
        return 22 if self.dataset == "h36m" else 25

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> MoacConfig:
        unknown = sorted(set(d) - {f.name for f in fields(cls)})
        if unknown:
            raise ValueError(f"config: unknown fields {unknown}")
        return cls(**dict(d))

    def build_model(self):
        from ..models.hcn import HCN

        return HCN(self.classes, self.joints, **self.model_kwargs)


# --------------------------------------------------------------------------- data


@dataclass
class WindowBank:
    """Labelled windows of ``length`` frames: ``frames (F, J, 3)`` float32 tensor of all sequences
    end to end, window ``starts (N,)``, ``labels (N,)`` int64, ``seq (N,)`` index into ``keys``."""

    frames: Any
    starts: Any
    labels: Any
    seq: np.ndarray
    keys: tuple
    length: int = FRAMES

    def __len__(self) -> int:
        return int(self.starts.shape[0])

    def batch(self, index) -> Any:
        """Windows ``index`` as one ``(B, length, J, 3)`` float32 tensor."""
        import torch

        idx = torch.as_tensor(index, dtype=torch.int64)
        return self.frames[self.starts[idx].unsqueeze(1) + torch.arange(self.length)]

    def counts(self, actions: Sequence[str]) -> dict[str, int]:
        n = np.bincount(np.asarray(self.labels), minlength=len(actions))
        return {a: int(c) for a, c in zip(actions, n)}


def make_bank(sequences: Mapping[tuple, np.ndarray], dataset: str, stride: int, length: int = FRAMES) -> WindowBank:
    """Windows (starts ``0, stride, ... < T - length``, as the original's ``arange(T - length)``)
    of ``sequences`` ``key -> (T, 32|38, 3)`` FK positions (or ``(T, J, 3)`` used joints), labelled
    by ``ACTIONS[dataset].index(key[1])``."""
    import torch

    from ..models.hcn import moac_windows as _mw

    acts = ACTIONS[dataset]
    chunks, starts, labels, seq, keys = [], [], [], [], []
    offset = 0
    for i, (key, pos) in enumerate(sorted(sequences.items())):
        if key[1] not in acts:
            raise ValueError(f"sequences: {key!r} is not an action of {dataset} ({acts})")
        a = _mw(np.asarray(pos)[None], dataset)[0]  # (T, J, 3) float32
        T = a.shape[0]
        st = np.arange(0, max(T - length, 0), stride, dtype=np.int64)
        chunks.append(a)
        starts.append(offset + st)
        labels.append(np.full(st.shape, acts.index(key[1]), np.int64))
        seq.append(np.full(st.shape, i, np.int64))
        keys.append(key)
        offset += T
    if not chunks:
        raise ValueError("sequences: none given")
    return WindowBank(torch.from_numpy(np.concatenate(chunks)), torch.from_numpy(np.concatenate(starts)),
                      torch.from_numpy(np.concatenate(labels)), np.concatenate(seq), tuple(keys), length)


@dataclass
class MoacData:
    """Training and validation windows, and what they were made from (``info``)."""

    train: WindowBank
    val: WindowBank
    info: dict[str, Any] = field(default_factory=dict)


def _root(root: str | os.PathLike[str], dataset: str) -> Path:
    """The dataset folder: ``root`` itself or ``root/<dataset>`` (the shared data folder)."""
    r = Path(root)
    if not r.exists():
        raise FileNotFoundError(f"--data: {r} does not exist")
    if r.is_dir() and r.name != dataset and (r / dataset).is_dir():
        r = r / dataset
    return r


def _cmu_all(root: Path):
    from ..data.cmu import load_cmu

    return load_cmu(root, step=2, warn=False)


def _key(k: tuple) -> str:
    return "/".join(str(v) for v in k)


def moac_data(root: str | os.PathLike[str], cfg: MoacConfig) -> MoacData:
    """Training and validation windows of ``cfg.dataset`` (module docstring); ``root``: the dataset
    folder (``shared/data/h36m`` / ``shared/data/cmu``) or the shared data folder above them."""
    from ..data.keypose_tokens import CMU_VAL_FILES, training_sequences

    r = _root(root, cfg.dataset)
    acts = ACTIONS[cfg.dataset]
    if cfg.dataset == "h36m":
        tr = training_sequences(r, "h36m", subjects=H36M_TRAIN, mode=cfg.mode)
        va = training_sequences(r, "h36m", subjects=H36M_VAL, mode=cfg.mode)
        split = dict(train_subjects=list(H36M_TRAIN), val_subjects=list(H36M_VAL), fps=25.0)
    else:
        tr = training_sequences(r, "cmu", val_files=CMU_VAL_FILES)
        ms = _cmu_all(r)
        va = {k: v for k, v in ms.items() if k[0] == "train" and k[1] in acts and k[2] in CMU_VAL_FILES}
        split = dict(train_files="train split minus files _" + "/_".join(map(str, CMU_VAL_FILES)),
                     val_files=[_key(k) for k in sorted(va)], fps=60.0)
    if not va:
        raise ValueError(f"root: no {cfg.dataset} validation sequence under {r}")
    train, val = make_bank(tr, cfg.dataset, cfg.stride), make_bank(va, cfg.dataset, cfg.val_stride)
    tc = train.counts(acts)
    info = dict(dataset=cfg.dataset, mode=cfg.mode, root=str(r), **split, stride=cfg.stride,
                val_stride=cfg.val_stride, train_windows=len(train), val_windows=len(val),
                train_sequences=[_key(k) for k in train.keys], val_sequences=[_key(k) for k in val.keys],
                train_windows_per_action=tc, val_windows_per_action=val.counts(acts),
                untrained_classes=[a for a in acts if tc[a] == 0])
    return MoacData(train, val, info)


@dataclass
class MoacTest:
    """Test windows: ``all`` (every ``test_stride``-th window of the test sequences) and the
    ``oracle`` futures of the protocol's test windows (``oracle_windows (N, 125, J, 3)`` float32,
    ``oracle_labels (N,)``, ``oracle_keys``, ``oracle_first_future``, ``oracle_padded``: target
    frames filled past the sequence end), with the protocol's ``report``."""

    all: WindowBank
    oracle_windows: np.ndarray
    oracle_labels: np.ndarray
    oracle_keys: list[tuple]
    oracle_first_future: np.ndarray
    oracle_padded: np.ndarray
    protocol: str
    report: str
    missing: dict[str, str]
    partial: dict[str, str]


def moac_test_data(root: str | os.PathLike[str], dataset: str, *, test_stride: int = 5,
                   mode: str = "as released") -> MoacTest:
    """The test windows of ``dataset`` (Human3.6M S5, loaded with ``load_h36m``; CMU ``test``
    split of ``load_cmu(root, step=2)``): see :class:`MoacTest` and the module docstring."""
    from ..data.h36m import load_h36m
    from ..data.protocols import test_windows
    from ..models.hcn import moac_windows as _mw

    r = _root(root, dataset)
    acts = ACTIONS[dataset]
    if dataset == "h36m":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the release's missing S5 files are known (MANIFEST.md)
            ms = load_h36m(r, mode=mode, subjects=H36M_TEST, warn=False)
        seqs = {k: v for k, v in ms.items() if k[0] in H36M_TEST}
    else:
        ms = _cmu_all(r)
        seqs = {k: v for k, v in ms.items() if k[0] == "test" and k[1] in acts}
    if not seqs:
        raise ValueError(f"root: no {dataset} test sequence under {r}")
    bank = make_bank(seqs, dataset, test_stride)
    protocol = PROTOCOL[dataset]
    ws = test_windows(ms, protocol, input_n=INPUT_N, output_n=FRAMES, warn=False)
    if len(ws):
        oracle = _mw(np.stack([w.target for w in ws.windows]), dataset)
    else:
        oracle = np.zeros((0, FRAMES, 22 if dataset == "h36m" else 25, 3), np.float32)
    return MoacTest(bank, oracle, np.array([acts.index(w.action) for w in ws.windows], np.int64),
                    [w.key for w in ws.windows], np.array([w.first_future for w in ws.windows], np.int64),
                    np.array([w.padded for w in ws.windows], np.int64), protocol, ws.report(), dict(ws.missing),
                    dict(ws.partial))


# --------------------------------------------------------------------------- evaluation


def evaluate(model, windows, labels, actions: Sequence[str], *, batch_size: int = 256) -> dict[str, Any]:
    """Mean cross-entropy (nats per window), ``top1`` .. ``top5`` accuracies, the window count,
    per-action top-1 / counts and ``balanced_top1`` (their mean over the actions present) of
    ``windows`` (a :class:`WindowBank` or an ``(N, 125, J, 3)`` array) with ``labels``; eval
    mode, no gradient."""
    import torch

    from ..models.hcn import classify as _classify
    from ..models.hcn import topk_accuracy as _topk

    if isinstance(windows, WindowBank):
        n = len(windows)
        parts = [_classify(model, windows.batch(np.arange(i, min(i + batch_size, n))), batch_size=batch_size)
                 for i in range(0, n, batch_size)]
        lp = torch.cat(parts) if parts else torch.zeros((0, len(actions)))
        y = torch.as_tensor(windows.labels)
    else:
        lp = _classify(model, windows, batch_size=batch_size)
        y = torch.as_tensor(np.asarray(labels), dtype=torch.int64)
    n = int(y.shape[0])
    ks = [k for k in _TOPK if k <= len(actions)]
    acc = _topk(lp, y, ks) if n else {k: math.nan for k in ks}
    out: dict[str, Any] = {"windows": n, "loss": float(torch.nn.functional.nll_loss(lp, y)) if n else math.nan}
    out.update({f"top{k}": acc[k] for k in ks})
    pred = lp.argmax(1) if n else torch.zeros(0, dtype=torch.int64)
    per = {}
    for c, a in enumerate(actions):
        m = y == c
        if bool(m.any()):
            per[a] = {"windows": int(m.sum()), "top1": float((pred[m] == c).float().mean())}
    out["per_action"] = per
    out["balanced_top1"] = float(np.mean([p["top1"] for p in per.values()])) if per else math.nan
    return out


# --------------------------------------------------------------------------- training


@dataclass
class MoacResult:
    """``status`` "finished" or "stopped" (``max_minutes`` / ``stop_after``: rerun to resume),
    ``best_epoch`` (1-based; 0 before any epoch), ``val`` (its validation scores), ``history``
    (log.csv rows), ``model`` (the selected weights when finished, eval mode), ``summary``
    (summary.json's content when finished), ``seconds`` (this session)."""

    out_dir: Path
    status: str
    best_epoch: int
    val: dict[str, Any]
    history: list[dict[str, float]]
    model: Any
    seconds: float
    summary: dict[str, Any] | None = None


def _epoch_seed(seed: int, epoch: int) -> int:
    return int(np.random.SeedSequence([seed, epoch, 11]).generate_state(1, np.uint64)[0] % (2**63 - 1))


def _order(seed: int, epoch: int, n: int) -> np.ndarray:
    return np.random.default_rng([seed, epoch]).permutation(n)


def _augment(x, cfg: MoacConfig, g):
    """``rng.generate_body_noise``: two uniform draws; constant offset, then per-frame noise."""
    import torch

    u = torch.rand(2, generator=g)
    if float(u[0]) < cfg.aug_prob:
        x = x + torch.randn((x.shape[0], 1, x.shape[2], 3), generator=g) * cfg.offset_sigma
    if float(u[1]) < cfg.aug_prob:
        x = x + torch.randn(x.shape, generator=g) * cfg.noise_sigma
    return x


def train_moac(
    cfg: MoacConfig,
    out_dir: str | os.PathLike[str],
    *,
    data: MoacData | None = None,
    data_root: str | os.PathLike[str] | None = None,
    test: MoacTest | None | bool = None,
    resume: bool = True,
    max_minutes: float | None = None,
    stop_after: int | None = None,
    log: Callable[[str], None] | None = None,
    command: str | None = None,
) -> MoacResult:
    """Train MOAC into ``out_dir`` (module docstring). Data: ``data`` or ``data_root``
    (:func:`moac_data`). ``test``: a :class:`MoacTest`, or None to load it from ``data_root``
    at the end, or False to skip the test sets. ``resume``: continue ``out_dir/last.pt`` when it
    exists (False: an existing run is an error). ``max_minutes``: stop cleanly, checkpointed,
    once this wall time (this session) is spent; ``stop_after``: the same after this many
    optimiser steps (tests). A finished run that is called again only writes the summary if it
    is missing."""
    import torch

    t_start = time.perf_counter()
    say = log if log is not None else (lambda s: print(s, file=sys.stderr))
    out = Path(out_dir)
    last_path, best_path, csv_path = out / "last.pt", out / "best.pt", out / "log.csv"
    summary_path = out / "summary.json"
    if not resume and last_path.exists():
        raise ValueError(f"out: {out} already holds a MOAC run ({last_path.name}); resume it (the default, "
                         "--resume) or choose another folder")
    if max_minutes is not None and not (isinstance(max_minutes, (int, float)) and math.isfinite(max_minutes)
                                        and max_minutes >= 0):
        raise ValueError(f"max_minutes: expected a number >= 0, got {max_minutes!r}")
    resuming = resume and last_path.exists()
    if resuming:
        for name in (last_path.name, best_path.name, csv_path.name, summary_path.name, "summary.md"):
            for stale in out.glob(f".{name}.*.tmp"):
                stale.unlink(missing_ok=True)

    if cfg.threads is not None:
        torch.set_num_threads(cfg.threads)
    torch.use_deterministic_algorithms(True, warn_only=True)
    torch.manual_seed(cfg.seed)
    model = cfg.build_model()
    model.train()
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr, betas=(0.9, 0.999), eps=1e-8,
                                 weight_decay=cfg.weight_decay)
    start_epoch, start_step = 0, 0
    sums = {"loss": 0.0, "hit": 0, "seen": 0}
    best: dict[str, Any] = {"epoch": 0, "score": -1.0, "top1": -1.0, "loss": math.inf, "val": {}}
    history: list[dict[str, float]] = []
    ckpt: dict[str, Any] = {}
    if resuming:
        from .._checkpoint import _read_checkpoint

        ckpt = _read_checkpoint(last_path, MOAC_LAST_FORMAT)
        now = cfg.to_dict()
        defaults = MoacConfig(dataset=cfg.dataset).to_dict()
        diff = [k for k in now if k not in MoacConfig.RESUMABLE and ckpt["config"].get(k, defaults[k]) != now[k]]
        if diff:
            raise ValueError("resume: the configuration differs from the checkpoint's ("
                             + ", ".join(f"{k}: checkpoint {ckpt['config'].get(k)!r} vs now {now[k]!r}" for k in diff)
                             + "); only " + ", ".join(MoacConfig.RESUMABLE) + " may change")
        model.load_state_dict(ckpt["state_dict"])
        optimizer.load_state_dict(ckpt["optimizer"])
        start_epoch, start_step = int(ckpt["epoch"]), int(ckpt["step"])
        sums, best, history = dict(ckpt["sums"]), dict(ckpt["best"]), list(ckpt["history"])
        say(f"resuming {out} at epoch {start_epoch + 1}, step {start_step}")

    finished_before = resuming and start_epoch >= cfg.epochs and start_step == 0
    if finished_before and summary_path.exists():
        say(f"{out}: the run has finished ({start_epoch} epochs); summary in {summary_path}")
        summary = json.loads(summary_path.read_text())
        model.load_state_dict(torch.load(best_path, map_location="cpu", weights_only=True)["state_dict"])
        model.eval()
        return MoacResult(out, "finished", int(best["epoch"]), dict(best["val"]), history, model,
                          time.perf_counter() - t_start, summary)

    if data is None:
        if data_root is None:
            raise ValueError("data: pass data= or data_root=")
        data = moac_data(data_root, cfg)
    if data.info.get("dataset", cfg.dataset) != cfg.dataset:
        raise ValueError(f"data: {data.info.get('dataset')} windows for a {cfg.dataset} configuration")
    if data.train.frames.shape[1] != cfg.joints:
        raise ValueError(f"data: windows of {data.train.frames.shape[1]} joints; {cfg.dataset} takes {cfg.joints}")
    if resuming:
        keys = ("dataset", "mode", "stride", "val_stride", "train_windows", "val_windows", "train_sequences")
        was = ckpt.get("data") or {}
        changed = [k for k in keys if k in was and k in data.info and was[k] != data.info[k]]
        if changed:
            raise ValueError("resume: the data differ from the checkpoint's ("
                             + ", ".join(f"{k}: {was[k]!r} vs {data.info[k]!r}" for k in changed) + ")")
    actions = ACTIONS[cfg.dataset]
    n_train = len(data.train)
    if n_train == 0:
        raise ValueError("data: no training window")
    steps = -(-n_train // cfg.batch_size)
    labels = data.train.labels
    deadline = None if max_minutes is None else t_start + 60.0 * float(max_minutes)
    crit = torch.nn.CrossEntropyLoss(reduction="sum")
    g = torch.Generator()

    def checkpoint(epoch: int, step: int) -> None:
        save_atomic({"format": MOAC_LAST_FORMAT, "hparams": model.hparams, "state_dict": model.state_dict(),
                     "optimizer": optimizer.state_dict(), "rng": {"torch": torch.get_rng_state(),
                                                                  "augment": g.get_state()},
                     "epoch": epoch, "step": step, "sums": dict(sums), "best": best, "history": history,
                     "config": cfg.to_dict(), "data": data.info, "actions": list(actions),
                     "torch": str(torch.__version__)}, last_path)

    if not resuming:
        out.mkdir(parents=True, exist_ok=True)
        checkpoint(0, 0)
    elif history:
        _write_csv(csv_path, CSV_HEADER, history)  # drop rows written after the checkpoint
    n_par = sum(p.numel() for p in model.parameters())
    say(f"MOAC (HCN motion-only, {n_par:,} parameters, FC input {model.fc_in}), {cfg.dataset}: {n_train:,} training "
        f"windows (stride {cfg.stride}), {len(data.val):,} validation (stride {cfg.val_stride}); {steps} steps x "
        f"{cfg.batch_size} per epoch, epochs {start_epoch + 1}..{cfg.epochs}, lr {cfg.lr:g}")
    if data.info.get("untrained_classes"):
        say(f"note: no training window for {data.info['untrained_classes']}")

    status = "finished"
    done_steps = 0
    for epoch in range(start_epoch, cfg.epochs):
        t0 = time.perf_counter()
        order = _order(cfg.seed, epoch, n_train)
        first = start_step if epoch == start_epoch else 0
        if first > 0:
            torch.set_rng_state(ckpt["rng"]["torch"])
            g.set_state(ckpt["rng"]["augment"])
        else:
            es = _epoch_seed(cfg.seed, epoch)
            torch.manual_seed(es)  # dropout
            g.manual_seed(es + 1)  # augmentation
            sums = {"loss": 0.0, "hit": 0, "seen": 0}
        bar = None
        if cfg.progress:
            from tqdm import tqdm

            bar = tqdm(total=steps, initial=first, desc=f"moac {cfg.dataset} epoch {epoch + 1}/{cfg.epochs}",
                       unit="step", leave=False, dynamic_ncols=True)
        stop = False
        try:
            for s in range(first, steps):
                idx = torch.from_numpy(order[s * cfg.batch_size:(s + 1) * cfg.batch_size])
                x = _augment(data.train.batch(idx), cfg, g)
                y = labels[idx]
                logits = model(x)
                loss = crit(logits, y)
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                optimizer.step()
                v = float(loss.detach())
                if not math.isfinite(v):
                    raise FloatingPointError(f"training loss is {v} at epoch {epoch + 1}, step {s + 1}")
                sums["loss"] += v
                sums["hit"] += int((logits.detach().argmax(1) == y).sum())
                sums["seen"] += int(y.shape[0])
                done_steps += 1
                if bar is not None:
                    bar.update(1)
                    if (s + 1) % 10 == 0 or s + 1 == steps:
                        bar.set_postfix(loss=f"{sums['loss'] / sums['seen']:.3f}",
                                        acc=f"{sums['hit'] / sums['seen']:.3f}")
                out_of_time = (deadline is not None and time.perf_counter() >= deadline) or (
                    stop_after is not None and done_steps >= stop_after)
                if s + 1 < steps and (out_of_time or (cfg.checkpoint_every and (s + 1) % cfg.checkpoint_every == 0)):
                    checkpoint(epoch, s + 1)
                if out_of_time and s + 1 < steps:
                    stop = True
                    break
        finally:
            if bar is not None:
                bar.close()
        if stop:
            status = "stopped"
            break
        val = evaluate(model, data.val, None, actions)
        model.train()
        row: dict[str, float] = {"epoch": epoch + 1, "train_loss": sums["loss"] / sums["seen"],
                                 "train_acc": sums["hit"] / sums["seen"], "val_loss": val["loss"]}
        row.update({f"val_top{k}": val.get(f"top{k}", math.nan) for k in _TOPK})
        row["val_balanced_top1"] = val["balanced_top1"]
        row.update(lr=optimizer.param_groups[0]["lr"], steps=steps, seconds=time.perf_counter() - t0)
        history.append(row)
        score = val["top1"] if cfg.select == "top1" else val["balanced_top1"]
        if score > best["score"] or (score == best["score"] and val["loss"] < best["loss"]):
            best = {"epoch": epoch + 1, "score": score, "top1": val["top1"], "loss": val["loss"], "val": val}
            save_atomic({"format": MOAC_FORMAT, "hparams": model.hparams, "state_dict": model.state_dict(),
                         "epoch": epoch + 1, "val": val, "config": cfg.to_dict(), "data": data.info,
                         "actions": list(actions), "torch": str(torch.__version__)}, best_path)
        sums = {"loss": 0.0, "hit": 0, "seen": 0}
        checkpoint(epoch + 1, 0)
        _write_csv(csv_path, CSV_HEADER, history)
        say(f"epoch {epoch + 1}/{cfg.epochs}: train loss {row['train_loss']:.3f} acc {row['train_acc']:.3f} | val "
            f"loss {val['loss']:.3f} top1 {val['top1']:.3f} top5 {val.get('top5', math.nan):.3f}"
            f"{' (best)' if best['epoch'] == epoch + 1 else ''} | {row['seconds']:.0f} s")
        if (deadline is not None and time.perf_counter() >= deadline and epoch + 1 < cfg.epochs) or (
                stop_after is not None and done_steps >= stop_after and epoch + 1 < cfg.epochs):
            status = "stopped"
            break

    seconds = time.perf_counter() - t_start
    if status == "stopped":
        ck = torch.load(last_path, map_location="cpu", weights_only=True)
        say(f"stopped after {seconds / 60:.1f} min at epoch {ck['epoch'] + 1}, step {ck['step']} "
            f"(checkpointed in {last_path}); rerun the same command to continue")
        return MoacResult(out, status, int(best["epoch"]), dict(best["val"]), history, model, seconds)

    # Finished: the selected weights on validation, the test windows and the oracle futures.
    model.load_state_dict(torch.load(best_path, map_location="cpu", weights_only=True)["state_dict"])
    model.eval()
    if test is None:
        if data_root is None:
            raise ValueError("test: pass test= (or test=False) when the data were given as data=")
        test = moac_test_data(data_root, cfg.dataset, test_stride=cfg.test_stride, mode=cfg.mode)
    summary = _summary(model, cfg, data, test if test is not False else None, best, history, command, n_par)
    save_atomic(summary, summary_path, writer=lambda o, f: f.write((json.dumps(o, indent=2) + "\n").encode()))
    save_atomic(summary, out / "summary.md", writer=lambda o, f: f.write(_markdown(o).encode()))
    o = summary.get("oracle") or {}
    say(f"wrote {summary_path}: best epoch {best['epoch']} (by {cfg.select}), val top1 {best['top1']:.3f}"
        + (f", oracle top1 {o['top1']:.3f} on {o['windows']} windows" if o.get("windows") else ""))
    return MoacResult(out, status, int(best["epoch"]), dict(best["val"]), history, model,
                      time.perf_counter() - t_start, summary)


def _summary(model, cfg: MoacConfig, data: MoacData, test: MoacTest | None, best, history, command, n_par):
    import torch

    actions = ACTIONS[cfg.dataset]
    val = evaluate(model, data.val, None, actions)
    s: dict[str, Any] = {
        "format": "humomo-moac-summary-1", "dataset": cfg.dataset, "classes": list(actions),
        "model": {"name": "HCN motion-only (MOAC / OMAC)", "hparams": model.hparams, "parameters": n_par,
                  "fc_in": model.fc_in},
        "best_epoch": int(best["epoch"]), "epochs": len(history), "val": val,
        "config": cfg.to_dict(),
        "data": {"stride": cfg.stride, "val_stride": cfg.val_stride, "train_windows": len(data.train),
                 "val_windows": len(data.val),
                 **{k: v for k, v in data.info.items() if k not in ("train_sequences", "val_sequences")}},
        "loss": "summed cross-entropy over each batch (logged per window)",
        "train_seconds": float(sum(r["seconds"] for r in history)), "torch": str(torch.__version__),
        "command": command,
    }
    if test is not None:
        s["test_all"] = evaluate(model, test.all, None, actions)
        s["test_all"]["stride"] = cfg.test_stride
        s["oracle"] = evaluate(model, test.oracle_windows, test.oracle_labels, actions)
        s["oracle"].update(protocol=test.protocol, padded_windows=int((test.oracle_padded > 0).sum()),
                           missing=test.missing, partial=test.partial, report=test.report)
    return s


def _fmt(v: Any) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{100 * v:.1f}"


def _markdown(s: Mapping[str, Any]) -> str:
    acts = s["classes"]
    ks = [k for k in _TOPK if k <= len(acts)]
    lines = [f"# MOAC ({s['dataset']}): {s['model']['name']}", "",
             f"{s['model']['parameters']:,} parameters, FC input {s['model']['fc_in']}; best epoch "
             f"{s['best_epoch']} of {s['epochs']} (validation {s['config'].get('select', 'top1')}); {s['loss']}; "
             f"{s['train_seconds'] / 60:.1f} min of training.", "",
             "| split | windows | " + " | ".join(f"top-{k} %" for k in ks) + " | balanced top-1 % | CE |",
             "|---|---|" + "---|" * len(ks) + "---|---|"]
    for name in ("val", "test_all", "oracle"):
        r = s.get(name)
        if r:
            lines.append(f"| {name} | {r['windows']} | " + " | ".join(_fmt(r.get(f'top{k}')) for k in ks)
                         + f" | {_fmt(r.get('balanced_top1'))} | {r['loss']:.3f} |")
    lines += ["", "Top-1 % per action:", "", "| action | " + " | ".join(n for n in ("val", "test_all", "oracle")
                                                                          if s.get(n)) + " |",
              "|---|" + "---|" * sum(1 for n in ("val", "test_all", "oracle") if s.get(n))]
    for a in acts:
        cells = []
        for n in ("val", "test_all", "oracle"):
            if s.get(n):
                p = s[n]["per_action"].get(a)
                cells.append(f"{_fmt(p['top1'])} ({p['windows']})" if p else "-")
        lines.append(f"| {a} | " + " | ".join(cells) + " |")
    d = s["data"]
    lines += ["", f"Training windows: {d['train_windows']:,} (stride {d['stride']}); validation "
              f"{d['val_windows']:,} (stride {d['val_stride']})."]
    if d.get("untrained_classes"):
        lines.append(f"Classes without a training window: {', '.join(d['untrained_classes'])}.")
    if s.get("oracle"):
        lines += ["", "Oracle windows (protocol `" + s["oracle"]["protocol"] + "`):", "", "```",
                  s["oracle"]["report"], "```"]
    if s.get("command"):
        lines += ["", "Command:", "", "```", s["command"], "```"]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- using a classifier


def load_moac(path: str | os.PathLike[str]):
    """``(model in eval mode, meta)`` from a ``best.pt`` (or a ``last.pt``); ``meta`` holds
    ``hparams``, ``config``, ``epoch``, ``actions``, ``data`` and (best.pt) ``val``.
    FileNotFoundError for a missing file, ValueError for a truncated or foreign one.
    (:func:`humomo._checkpoint.load_moac_checkpoint`, shared with the evaluation.)"""
    from .._checkpoint import load_moac_checkpoint

    return load_moac_checkpoint(path)


# --------------------------------------------------------------------------- command line


def add_moac_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``python -m humomo.train.moac``."""
    d = MoacConfig()
    p.add_argument("--dataset", choices=sorted(ACTIONS), default="h36m")
    p.add_argument("--data", required=True, help="the dataset folder (shared/data/h36m or shared/data/cmu) or "
                                                 "the shared data folder above them")
    p.add_argument("--out", required=True, help="run folder (last.pt, best.pt, log.csv, summary.json/.md); "
                                                "keep it outside the git tree")
    p.add_argument("--epochs", type=int, default=d.epochs)
    p.add_argument("--batch", type=int, default=d.batch_size, help="batch size (64, as the original)")
    p.add_argument("--lr", type=float, default=d.lr, help="Adam learning rate (default 1e-3; the original's "
                                                          "1e-5 is meant for 500 epochs of stride-1 windows)")
    p.add_argument("--weight-decay", type=float, default=d.weight_decay)
    p.add_argument("--stride", type=int, default=d.stride, help="frames between training windows (original: 1)")
    p.add_argument("--val-stride", type=int, default=d.val_stride, help="frames between validation windows")
    p.add_argument("--test-stride", type=int, default=d.test_stride,
                   help="frames between the windows of the test_all set (the oracle windows are the protocol's)")
    p.add_argument("--select", default=d.select, choices=SELECT,
                   help="best epoch by validation top-1 (the original) or by the mean per-action top-1 (balanced; "
                        "for CMU, whose validation windows are 84%% basketball_signal)")
    p.add_argument("--mode", default=d.mode, choices=("as released", "clean"), help="Human3.6M release mode")
    p.add_argument("--threads", type=int, default=None, help="torch threads (resume needs the same count to be "
                                                             "bit-identical)")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--checkpoint-every", type=int, default=d.checkpoint_every,
                   help="also write last.pt every this many steps (0: only at epoch ends)")
    p.add_argument("--max-minutes", type=float, default=None,
                   help="stop cleanly (checkpointed) after this wall time; rerun to continue")
    p.add_argument("--resume", action=argparse.BooleanOptionalAction, default=True,
                   help="continue OUT/last.pt when it exists (default); --no-resume refuses an existing run")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _command(a: argparse.Namespace) -> str:
    """The command line that reproduces ``a`` (for the summary)."""
    import shlex

    parts = ["python -m humomo.train.moac", f"--dataset {a.dataset}", f"--data {shlex.quote(str(a.data))}",
             f"--out {shlex.quote(str(a.out))}", f"--epochs {a.epochs}", f"--batch {a.batch}", f"--lr {a.lr:g}",
             f"--stride {a.stride}", f"--val-stride {a.val_stride}", f"--test-stride {a.test_stride}",
             f"--seed {a.seed}"]
    if a.weight_decay != MoacConfig.weight_decay:
        parts.append(f"--weight-decay {a.weight_decay:g}")
    if a.select != "top1":
        parts.append(f"--select {a.select}")
    if a.mode != "as released":
        parts.append(f"--mode {shlex.quote(a.mode)}")
    if a.threads is not None:
        parts.append(f"--threads {a.threads}")
    if a.max_minutes is not None:
        parts.append(f"--max-minutes {a.max_minutes:g}")
    return " ".join(parts)


def run_moac(a: argparse.Namespace) -> MoacResult:
    """Train from parsed :func:`add_moac_arguments` arguments (``python -m humomo.train moac``)."""
    cfg = MoacConfig(dataset=a.dataset, mode=a.mode, epochs=a.epochs, batch_size=a.batch, lr=a.lr,
                     weight_decay=a.weight_decay, stride=a.stride, val_stride=a.val_stride,
                     test_stride=a.test_stride, select=a.select, seed=a.seed, threads=a.threads,
                     checkpoint_every=a.checkpoint_every, progress=not a.no_progress)
    root = Path(a.data)
    if not root.exists():
        raise FileNotFoundError(f"--data: {root} does not exist")
    r = train_moac(cfg, a.out, data_root=root, resume=a.resume, max_minutes=a.max_minutes, command=_command(a))
    if r.status == "finished" and r.summary:
        print(json.dumps({k: r.summary[k] for k in ("dataset", "best_epoch") if k in r.summary}
                         | {n: {k: v for k, v in r.summary[n].items() if k.startswith("top") or k == "windows"}
                            for n in ("val", "test_all", "oracle") if n in r.summary}))
    return r


def main(argv: list[str] | None = None) -> int:
    """``python -m humomo.train.moac``: train MOAC (module docstring). Returns 0 when the run
    finished or stopped cleanly at ``--max-minutes`` (rerun to continue; ``last.pt`` then has
    ``step`` / ``epoch`` short of the end and there is no ``summary.json`` yet), 2 for bad
    arguments or data, 130 when interrupted."""
    p = argparse.ArgumentParser(prog="python -m humomo.train.moac",
                                description="Train MOAC, the motion-only HCN action classifier of the keypose "
                                            "long-term paper, and report its oracle accuracy.")
    add_moac_arguments(p)
    a = p.parse_args(argv)
    try:
        run_moac(a)
    except (ValueError, TypeError, FileNotFoundError, FloatingPointError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted (the last checkpoint in --out is whole; rerun to continue)", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
