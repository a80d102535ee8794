"""One training loop for every model in :mod:`humomo.models`.

- **Data.** Training windows are every stride-1 window of ``input_n + output_n`` frames of the
  training sequences. The frames of all sequences are held once, as one float32 tensor
  ``(frames, 66)``, with the start index of every valid window; a batch is one gather
  ``frames[start + arange(L)]``. (Materialising the windows themselves would take
  ``windows x L x 66 x 4`` bytes: 0.8 GB for 10 -> 10 and 2.4 GB for siMLPe's 50 -> 10 on the
  training split; the gather gives the same tensors.) No DataLoader, no worker processes.
- **Order.** Epoch ``e`` visits a random permutation of the windows drawn from
  ``numpy.random.default_rng([seed, e])``, cut to ``steps_per_epoch * batch_size`` windows when
  ``steps_per_epoch`` is set (a different random subset every epoch). The order therefore
  depends only on ``(seed, e)``, never on how often the run was interrupted.
- **Optimisation.** Adam; gradient-norm clipping (``max_norm``, 1). The learning rate follows
  ``schedule`` (:class:`LRSchedule`): ``"step"`` (the recipe) is ``lr * lr_gamma ** ((e + 1) //
  lr_every)`` in epoch ``e`` (TIM-GCN/LTD: ``lr_decay`` applied when ``(epoch + 1) % 2 == 0``,
  before the epoch); the annealed schedules are set at every optimiser step ``t`` of the run's
  ``T = epochs x steps`` and fit the budget: ``"step-compressed"`` is the recipe's decay over its
  50 epochs squeezed into ``T`` (``lr_gamma ** (50 t / (T lr_every))``), ``"cosine"`` and
  ``"linear"`` go to zero at ``T``; all after ``warmup_steps`` of linear warm-up. ``bf16``
  runs the forward pass under ``torch.autocast("cpu", torch.bfloat16)`` (weights, loss,
  gradients and Adam in fp32).
- **Loss.** Mean per-joint Euclidean distance (mm) over the frames the model estimates
  (:func:`humomo.models.training_output`: the whole window for TIM-GCN/DCT-GCN, the future
  for siMLPe), plus ``velocity_weight`` x the same on frame differences (siMLPe).
- **Validation.** After every epoch: MPJPE (32-joint convention, see :func:`mpjpe32_torch`) of
  the predicted future frames on the validation windows (S11, every ``val_stride``-th window,
  at most ``max_val_windows``), per horizon and averaged over all predicted frames; the epoch
  with the lowest average is the best checkpoint.
- **Checkpoints** are written atomically (:func:`save_atomic`): ``last.pt`` (model, optimizer,
  scheduler, torch RNG state, epoch, step within the epoch, running loss, best so far, log
  history, config) at every epoch end and every ``checkpoint_every`` steps; ``best.pt``
  (weights and hyper-parameters of the best epoch). ``log.csv``: one row per epoch.
- **Resume.** ``train(..., resume=True)`` continues from ``last.pt``; because the batch order
  is a function of ``(seed, epoch)`` and every other random state is restored, the result is
  bit-identical to an uninterrupted run (same thread count assumed: a different number of
  threads may change float reduction order). ``max_minutes`` ends a *piece* of a run cleanly
  (checkpoint, then return) so that a long run is trained in sittings; the checkpoint's
  ``pieces`` list records each piece's span, wall time, CPU and threads (model cards print it).
"""

from __future__ import annotations

import csv
import io
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from .._atomic import save_atomic
from .._checkpoint import CHECKPOINT_FORMAT, _read_checkpoint, load_checkpoint
from ..kinematics import CMU_FILL_IN, CMU_USED_25, H36M_FILL_IN, H36M_USED_22
from ..models import DEFAULT_INPUT_N, MODELS, build_model, model_name, predict_future, training_output

__all__ = [
    "CHECKPOINT_FORMAT",
    "HORIZONS_MS",
    "TrainConfig",
    "TrainData",
    "TrainResult",
    "Windows",
    "epoch_order",
    "joint_l2",
    "load_checkpoint",
    "load_training_data",
    "make_windows",
    "mpjpe32_torch",
    "mpjpe_full_torch",
    "save_atomic",
    "train",
]

#: Candidate validation horizons (ms at 25 fps); those within output_n are logged.
HORIZONS_MS: tuple[int, ...] = (80, 160, 320, 400, 560, 1000)
TRAIN_SUBJECTS: tuple[str, ...] = ("S1", "S6", "S7", "S8", "S9")
VAL_SUBJECTS: tuple[str, ...] = ("S11",)
#: CMU-Mocap: the release has train/test splits only; these training files (``<action>_<k>``) are
#: held out for validation (LTD's CMU script has no validation split).
CMU_VAL_FILES: tuple[int, ...] = (5,)
#: Datasets the loop trains on: name -> (full skeleton joints, used joints, fill-in of dropped joints).
DATASETS: dict[str, tuple[int, tuple[int, ...], dict[int, int]]] = {
    "h36m": (32, H36M_USED_22, H36M_FILL_IN),
    "cmu": (38, CMU_USED_25, CMU_FILL_IN),
}


# --------------------------------------------------------------------------- config


@dataclass
class TrainConfig:
    """Everything that determines a training run (stored in every checkpoint).

    ``input_n`` defaults to the model's published input length (10, or 50 for siMLPe);
    ``steps_per_epoch=None`` is a full pass over the training windows."""

    model: str = "tim-gcn"
    model_kwargs: dict[str, Any] = field(default_factory=dict)
    dataset: str = "h36m"
    input_n: int | None = None
    output_n: int = 10
    epochs: int = 50
    batch_size: int = 16
    lr: float = 5e-4
    lr_gamma: float = 0.96
    lr_every: int = 2
    weight_decay: float = 0.0
    max_norm: float | None = 1.0
    velocity_weight: float = 0.0
    reverse_prob: float = 0.0
    steps_per_epoch: int | None = None
    val_stride: int = 10
    max_val_windows: int | None = None
    val_batch_size: int = 256
    seed: int = 0
    threads: int | None = None
    checkpoint_every: int = 0
    progress: bool = True
    schedule: str = "step"
    warmup_steps: int = 0
    bf16: bool = False

    #: Fields that may differ between a run and its resumption (``epochs`` only for the
    #: ``"step"`` schedule: the annealed ones are fixed by the run's length).
    RESUMABLE = ("epochs", "threads", "progress", "checkpoint_every", "val_batch_size")

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ValueError(f"model: unknown model {self.model!r}; expected one of {sorted(MODELS)}")
        if self.dataset not in DATASETS:
            raise ValueError(f"dataset: expected one of {sorted(DATASETS)}, got {self.dataset!r}")
        if self.input_n is None:
            self.input_n = int(self.model_kwargs.get("input_n", DEFAULT_INPUT_N[self.model]))
        _pos_int("input_n", self.input_n)
        _pos_int("output_n", self.output_n)
        _pos_int("epochs", self.epochs)
        _pos_int("batch_size", self.batch_size)
        _pos_int("lr_every", self.lr_every)
        _pos_int("val_stride", self.val_stride)
        _pos_int("val_batch_size", self.val_batch_size)
        if self.steps_per_epoch is not None:
            _pos_int("steps_per_epoch", self.steps_per_epoch)
        if self.max_val_windows is not None:
            _pos_int("max_val_windows", self.max_val_windows)
        if self.threads is not None:
            _pos_int("threads", self.threads)
        if isinstance(self.checkpoint_every, bool) or not isinstance(self.checkpoint_every, int) or self.checkpoint_every < 0:
            raise ValueError(f"checkpoint_every: expected an integer >= 0 (0: at epoch ends only), got {self.checkpoint_every!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed: expected an integer >= 0, got {self.seed!r}")
        for name in ("lr", "lr_gamma"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: expected a positive number, got {v!r}")
        for name in ("weight_decay", "velocity_weight"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: expected a number >= 0, got {v!r}")
        if self.max_norm is not None and not (math.isfinite(self.max_norm) and self.max_norm > 0):
            raise ValueError(f"max_norm: expected a positive number or None, got {self.max_norm!r}")
        if self.schedule not in SCHEDULES:
            raise ValueError(f"schedule: expected one of {list(SCHEDULES)}, got {self.schedule!r}")
        if isinstance(self.warmup_steps, bool) or not isinstance(self.warmup_steps, int) or self.warmup_steps < 0:
            raise ValueError(f"warmup_steps: expected an integer >= 0, got {self.warmup_steps!r}")
        if self.schedule == "step" and self.warmup_steps:
            raise ValueError("warmup_steps: only with an annealed schedule (step-compressed, cosine, linear)")
        if not isinstance(self.bf16, bool):
            raise ValueError(f"bf16: expected True or False, got {self.bf16!r}")
        if not 0.0 <= self.reverse_prob <= 1.0:
            raise ValueError(f"reverse_prob: expected a probability in [0, 1], got {self.reverse_prob!r}")
        self.model_kwargs = dict(self.model_kwargs)
        for k in ("input_n", "output_n"):
            if k in self.model_kwargs and self.model_kwargs[k] != getattr(self, k):
                raise ValueError(f"model_kwargs[{k!r}] = {self.model_kwargs[k]!r} contradicts {k} = {getattr(self, k)!r}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> TrainConfig:
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"config: unknown fields {unknown}")
        return cls(**dict(d))

    @property
    def nodes(self) -> int:
        """Input/output values per frame: used joints x 3 (66 for H3.6M, 75 for CMU)."""
        return 3 * len(DATASETS[self.dataset][1])

    def build_model(self) -> nn.Module:
        size = {"dim" if self.model == "simlpe" else "nodes": self.nodes}
        return build_model(self.model, **{**size, **self.model_kwargs, "input_n": self.input_n, "output_n": self.output_n})


def _pos_int(name: str, v: object) -> None:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
        raise ValueError(f"{name}: expected an integer >= 1, got {v!r}")


# --------------------------------------------------------------------------- data


@dataclass
class Windows:
    """All windows of ``length`` frames: ``frames (F, D)`` float32 plus valid ``starts (N,)``."""

    frames: torch.Tensor
    starts: torch.Tensor
    length: int
    keys: tuple[tuple[str, str, int], ...] = ()

    def __len__(self) -> int:
        return int(self.starts.shape[0])

    def batch(self, index: np.ndarray | torch.Tensor | slice) -> torch.Tensor:
        """Windows ``index`` as one ``(B, length, D)`` float32 tensor."""
        s = self.starts[index] if not isinstance(index, np.ndarray) else self.starts[torch.from_numpy(index)]
        return self.frames[s.unsqueeze(1) + torch.arange(self.length)]


def make_windows(sequences: Mapping[Any, np.ndarray] | Iterable[np.ndarray], length: int, stride: int = 1) -> Windows:
    """Windows of ``length`` frames, every ``stride`` frames, of each sequence.

    Sequences are ``(T, 32, 3)`` H3.6M or ``(T, 38, 3)`` CMU positions (the 22 / 25 used joints
    are taken) or already ``(T, D)`` frames."""
    _pos_int("length", length)
    _pos_int("stride", stride)
    items = list(sequences.items()) if isinstance(sequences, Mapping) else list(enumerate(sequences))
    chunks, starts, keys = [], [], []
    offset = 0
    for key, seq in items:
        a = np.asarray(seq)
        full = {n: used for n, used, _ in DATASETS.values()}
        if a.ndim == 3 and a.shape[2] == 3 and a.shape[1] in full:
            a = a[:, list(full[a.shape[1]])].reshape(a.shape[0], -1)
        elif a.ndim != 2:
            raise ValueError(f"sequences[{key!r}]: expected (T, 32, 3) H3.6M or (T, 38, 3) CMU positions or (T, D) "
                             f"frames, got {a.shape}")
        T = a.shape[0]
        if T >= length:
            starts.append(offset + np.arange(0, T - length + 1, stride, dtype=np.int64))
        chunks.append(a.astype(np.float32))
        keys.append(key)
        offset += T
    if not chunks:
        raise ValueError("sequences: none given")
    dims = {c.shape[1] for c in chunks}
    if len(dims) != 1:
        raise ValueError(f"sequences: frames have different sizes {sorted(dims)}")
    st = np.concatenate(starts) if starts else np.empty(0, np.int64)
    return Windows(torch.from_numpy(np.concatenate(chunks)), torch.from_numpy(st), length, tuple(keys))


@dataclass
class TrainData:
    """Training and validation windows, and what they were made from."""

    train: Windows
    val: Windows
    info: dict[str, Any] = field(default_factory=dict)


def load_training_data(
    root: str | os.PathLike[str],
    *,
    input_n: int,
    output_n: int,
    dataset: str = "h36m",
    mode: str = "as released",
    train_subjects: Sequence[str] = TRAIN_SUBJECTS,
    val_subjects: Sequence[str] = VAL_SUBJECTS,
    val_files: Sequence[int] = CMU_VAL_FILES,
    actions: Sequence[str] | None = None,
    val_stride: int = 10,
    max_val_windows: int | None = None,
) -> TrainData:
    """Training (stride 1) and validation (stride ``val_stride``) windows of ``dataset``.

    ``"h36m"`` (default): train S1, S6, S7, S8, S9; validation S11; all 15 actions; the release
    "as released" (as the originals train; ``mode="clean"`` drops the byte-identical copies of S5
    test sequences that the release ships as S6/posing, S8/smoking, S11/sittingdown).
    ``"cmu"``: the CMU-Mocap release's ``train`` split at 60 fps (``load_cmu(root, step=2)``, as
    LTD reads it), the 8 actions; the training files ``<action>_<k>`` with ``k`` in ``val_files``
    (5) are held out for validation. The ``test`` split is never read."""
    from ..data import load_cmu, load_h36m
    from ..data.cmu import ACTIONS as CMU_ACTIONS

    if dataset not in DATASETS:
        raise ValueError(f"dataset: expected one of {sorted(DATASETS)}, got {dataset!r}")
    length = input_n + output_n
    import warnings

    duplicates: list[str] = []
    if dataset == "h36m":
        overlap = set(train_subjects) & set(val_subjects)
        if overlap:
            raise ValueError(f"val_subjects: {sorted(overlap)} also in train_subjects")
        for name, subs in (("train_subjects", train_subjects), ("val_subjects", val_subjects)):
            if "S5" in subs:
                raise ValueError(f"{name}: S5 is the test subject")
            if not subs:
                raise ValueError(f"{name}: is empty")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the integrity report goes into info instead
            tr = load_h36m(root, mode=mode, subjects=train_subjects, actions=actions)
            va = load_h36m(root, mode=mode, subjects=val_subjects, actions=actions)
        tr_seqs = {k: v for k, v in tr.items() if k[0] in set(train_subjects)}
        va_seqs = {k: v for k, v in va.items() if k[0] in set(val_subjects)}
        duplicates = sorted(f"{k[0]}/{k[1]}_{k[2]}" for k in {**tr.duplicates, **va.duplicates})
        what_train, what_val = f"of {list(train_subjects)}", f"of {list(val_subjects)}"
        split = dict(train_subjects=list(train_subjects), val_subjects=list(val_subjects))
    else:
        if mode != "as released":
            raise ValueError(f"mode: {mode!r} is a Human3.6M option; the CMU release has one mode")
        held = sorted({int(k) for k in val_files})
        if not held:
            raise ValueError("val_files: is empty")
        cmu = load_cmu(root, step=2, warn=False)
        if actions is not None:
            unknown = sorted(set(actions) - set(CMU_ACTIONS))
            if unknown:
                raise ValueError(f"actions: unknown CMU actions {unknown}; expected some of {list(CMU_ACTIONS)}")
        keep = (lambda a: True) if actions is None else (lambda a: a in set(actions))
        train_split = {k: v for k, v in cmu.items() if k[0] == "train" and keep(k[1])}
        tr_seqs = {k: v for k, v in train_split.items() if k[2] not in held}
        va_seqs = {k: v for k, v in train_split.items() if k[2] in held}
        what_train = "in the train split (files other than " + ", ".join(f"_{k}" for k in held) + ")"
        what_val = "held out (train-split files " + ", ".join(f"_{k}" for k in held) + ")"
        split = dict(train_subjects=["train"], val_subjects=[f"train/*_{k}" for k in held])
    if not tr_seqs:
        raise ValueError(f"data: no training sequence {what_train} under {root}")
    if not va_seqs:
        raise ValueError(f"data: no validation sequence {what_val} under {root}")
    train_w = make_windows(tr_seqs, length)
    val_w = make_windows(va_seqs, length, stride=val_stride)
    if len(train_w) == 0:
        raise ValueError(f"data: no training sequence has {length} frames")
    if len(val_w) == 0:
        raise ValueError(f"data: no validation sequence has {length} frames")
    if max_val_windows is not None and len(val_w) > max_val_windows:
        pick = np.linspace(0, len(val_w) - 1, max_val_windows).round().astype(np.int64)
        val_w = Windows(val_w.frames, val_w.starts[torch.from_numpy(pick)], length, val_w.keys)
    info = dict(
        root=str(root), mode=mode, **split,
        actions=list(actions) if actions is not None else "all", train_sequences=len(tr_seqs),
        train_frames=int(train_w.frames.shape[0]), train_windows=len(train_w), val_sequences=len(va_seqs),
        val_windows=len(val_w), val_stride=val_stride, duplicates_of_test=duplicates,
    )
    if dataset != "h36m":  # absent key = Human3.6M, as in checkpoints written before CMU support
        info["dataset"] = dataset
    return TrainData(train_w, val_w, info)


# --------------------------------------------------------------------------- losses, metrics


def joint_l2(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean per-joint Euclidean distance between ``(..., J*3)`` tensors."""
    return torch.linalg.vector_norm((pred - target).unflatten(-1, (-1, 3)), dim=-1).mean()


def _full_skeleton_weights(dataset: str) -> torch.Tensor:
    """Weight of each used joint in the full-skeleton MPJPE: 1 + the number of dropped joints
    filled in from it, over the full joint count (static joints add 0)."""
    n_full, used, fill = DATASETS[dataset]
    w = np.ones(len(used))
    pos = {j: i for i, j in enumerate(used)}
    for src in fill.values():
        w[pos[src]] += 1
    return torch.tensor(w / float(n_full), dtype=torch.float64)


_WEIGHTS = {name: _full_skeleton_weights(name) for name in DATASETS}


def mpjpe_full_torch(pred: torch.Tensor, target: torch.Tensor, dataset: str = "h36m") -> torch.Tensor:
    """Per-frame MPJPE ``(T,)`` of ``(N, T, U*3)`` predictions of the used joints in the
    full-skeleton convention of ``dataset`` (H3.6M: 32 joints, CMU: 38).

    Equal to :func:`humomo.eval.mpjpe_32` / :func:`humomo.eval.mpjpe_38` when the ground truth's
    dropped duplicates coincide with their twins (true of both FKs: zero bone offsets): the static
    joints add 0, each filled-in duplicate adds its twin's error, and the sum is divided by the
    full joint count."""
    w = _WEIGHTS[dataset]
    err = torch.linalg.vector_norm((pred.double() - target.double()).unflatten(-1, (-1, 3)), dim=-1)  # (N, T, U)
    if err.shape[-1] != w.shape[0]:
        raise ValueError(f"pred: {err.shape[-1]} joints per frame; {dataset} predictions have {w.shape[0]}")
    return (err @ w).mean(dim=0)


def mpjpe32_torch(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Per-frame H3.6M MPJPE ``(T,)`` of ``(N, T, 66)`` predictions in the 32-joint convention
    (:func:`mpjpe_full_torch` with ``"h36m"``)."""
    return mpjpe_full_torch(pred, target, "h36m")


# --------------------------------------------------------------------------- checkpoints
# Writing: :func:`save_atomic` (humomo._atomic); reading: :func:`load_checkpoint`
# (humomo._checkpoint, shared with humomo.eval). Both are re-exported here.


class StepDecay:
    """``gamma ** ((epoch + 1) // every)``: a picklable LambdaLR factor."""

    def __init__(self, gamma: float, every: int):
        self.gamma, self.every = float(gamma), int(every)

    def __call__(self, epoch: int) -> float:
        return self.gamma ** ((epoch + 1) // self.every)


#: Learning-rate schedules: "step" is stepped once per epoch, the others once per optimiser step.
SCHEDULES: tuple[str, ...] = ("step", "step-compressed", "cosine", "linear")
#: Epochs of the published TIM-GCN / LTD recipe, whose decay "step-compressed" squeezes into a run.
RECIPE_EPOCHS = 50


class LRSchedule:
    """The learning-rate factor at optimiser step ``t`` of ``total`` (a picklable LambdaLR factor
    for the annealed schedules; see the module doc). ``t < warmup``: ``(t + 1) / warmup``."""

    def __init__(self, kind: str, total: int, warmup: int = 0, gamma: float = 0.96, every: int = 2,
                 recipe_epochs: int = RECIPE_EPOCHS):
        if kind not in SCHEDULES[1:]:
            raise ValueError(f"schedule: expected one of {list(SCHEDULES[1:])}, got {kind!r}")
        self.kind, self.total, self.warmup = kind, int(total), int(warmup)
        self.gamma, self.every, self.recipe_epochs = float(gamma), int(every), int(recipe_epochs)

    def __call__(self, t: int) -> float:
        ramp = min(1.0, (t + 1) / self.warmup) if self.warmup > 0 else 1.0
        x = min(1.0, t / max(1, self.total))  # fraction of the run done
        if self.kind == "cosine":
            f = 0.5 * (1.0 + math.cos(math.pi * x))
        elif self.kind == "linear":
            f = 1.0 - x
        else:
            f = self.gamma ** (self.recipe_epochs * x / self.every)
        return ramp * f


# --------------------------------------------------------------------------- the loop


@dataclass
class TrainResult:
    out_dir: Path
    last: Path
    best: Path
    best_epoch: int
    best_val: float
    history: list[dict[str, float]]
    model: nn.Module
    seconds: float
    #: False when ``max_minutes`` ended this piece before ``epochs``.
    finished: bool = True
    #: Every piece of the run so far: ``from`` / ``to`` ``[epoch, step]``, ``seconds``, ``cpu``, ``threads``.
    pieces: list[dict[str, Any]] = field(default_factory=list)


def epoch_order(seed: int, epoch: int, n: int, steps: int, batch_size: int) -> np.ndarray:
    """Window indices ``(steps, batch_size)`` of epoch ``epoch``: consecutive permutations of
    ``range(n)`` from ``numpy.random.default_rng([seed, epoch])``, cut to size."""
    rng = np.random.default_rng([seed, epoch])
    need = steps * batch_size
    perms = [rng.permutation(n) for _ in range(-(-need // n))]
    return np.concatenate(perms)[:need].reshape(steps, batch_size)


def _reverse_mask(seed: int, epoch: int, steps: int, batch_size: int, p: float) -> np.ndarray | None:
    if p <= 0:
        return None
    return np.random.default_rng([seed, epoch, 1]).random((steps, batch_size)) < p


def _steps(cfg: TrainConfig, n: int) -> int:
    full = max(1, n // cfg.batch_size)
    return full if cfg.steps_per_epoch is None else cfg.steps_per_epoch


def _horizons(output_n: int) -> list[int]:
    return [h for h in HORIZONS_MS if h * 25 // 1000 <= output_n]


@torch.no_grad()
def validate(model: nn.Module, val: Windows, input_n: int, output_n: int, batch_size: int = 256,
             dataset: str = "h36m") -> torch.Tensor:
    """Per-frame full-skeleton MPJPE ``(output_n,)`` (H3.6M 32, CMU 38 joints) of the predicted
    future on ``val``."""
    was = model.training
    model.eval()
    total = torch.zeros(output_n, dtype=torch.float64)
    n = len(val)
    for i in range(0, n, batch_size):
        w = val.batch(slice(i, min(i + batch_size, n)))
        pred = predict_future(model, w[:, :input_n])
        total += mpjpe_full_torch(pred, w[:, input_n:input_n + output_n], dataset) * w.shape[0]
    model.train(was)
    return total / n


def _csv_header(output_n: int) -> list[str]:
    return ["epoch", "train_loss"] + [f"val_{h}ms" for h in _horizons(output_n)] + ["val_mean", "lr", "steps", "seconds"]


def _write_csv(path: Path, header: list[str], rows: list[dict[str, float]]) -> None:
    def writer(rs: list[dict[str, float]], f: io.BufferedWriter) -> None:
        text = io.StringIO()
        w = csv.DictWriter(text, fieldnames=header, lineterminator="\n")
        w.writeheader()
        for r in rs:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
        f.write(text.getvalue().encode())

    save_atomic(rows, path, writer=writer)


def _rng_state() -> dict[str, Any]:
    return {"torch": torch.get_rng_state()}


def _check_resume(saved: Mapping[str, Any], cfg: TrainConfig) -> None:
    now = cfg.to_dict()
    defaults = TrainConfig(model=cfg.model).to_dict()  # fields added later are absent from older checkpoints
    resumable = set(TrainConfig.RESUMABLE) - ({"epochs"} if now["schedule"] != "step" else set())
    diff = [k for k in now if k not in resumable and saved.get(k, defaults[k]) != now[k]]
    if diff:
        details = ", ".join(f"{k}: checkpoint {saved.get(k)!r} vs now {now[k]!r}" for k in diff)
        raise ValueError(f"resume: the configuration differs from the checkpoint's ({details}); "
                         "only " + ", ".join(TrainConfig.RESUMABLE) + " may change")


def train(
    cfg: TrainConfig,
    out_dir: str | os.PathLike[str],
    *,
    data: TrainData | None = None,
    data_root: str | os.PathLike[str] | None = None,
    data_kwargs: Mapping[str, Any] | None = None,
    resume: bool = False,
    on_step: Callable[[int, int, float], None] | None = None,
    log: Callable[[str], None] | None = None,
    max_minutes: float | None = None,
) -> TrainResult:
    """Train ``cfg.model`` into ``out_dir`` (``last.pt``, ``best.pt``, ``log.csv``).

    Data: ``data`` (prebuilt) or ``data_root`` (+ ``data_kwargs`` for
    :func:`load_training_data`). ``resume`` continues ``out_dir/last.pt``; without it an existing
    run in ``out_dir`` is an error. ``on_step(epoch, step, loss)`` is called after every
    optimiser step (tests use it to interrupt a run). ``max_minutes``: end this piece of the run
    after that much wall time (checkpointed; ``TrainResult.finished`` is then False and calling
    again with ``resume=True`` continues)."""
    if max_minutes is not None and not (math.isfinite(max_minutes) and max_minutes > 0):
        raise ValueError(f"max_minutes: expected a positive number, got {max_minutes!r}")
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
        # A run killed while writing a checkpoint leaves its temporary file (the checkpoint
        # itself is whole: written atomically); it is of no use, so it goes.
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

    start_epoch, start_step, loss_sum = 0, 0, 0.0
    best = {"epoch": -1, "val": math.inf}
    history: list[dict[str, float]] = []
    if resume:
        ckpt = _read_checkpoint(last_path)
        _check_resume(ckpt["config"], cfg)
        model.load_state_dict(ckpt["model"])
        torch.set_rng_state(ckpt["rng"]["torch"])
        start_epoch, start_step, loss_sum = ckpt["epoch"], ckpt["step"], float(ckpt["loss_sum"])
        best, history = dict(ckpt["best"]), list(ckpt["history"])
        pieces = [dict(p) for p in ckpt.get("pieces", [])]
        say(f"resuming {out} at epoch {start_epoch + 1}, step {start_step}")
    else:
        pieces = []

    if data is None:
        if data_root is None:
            raise ValueError("data: pass data= or data_root=")
        data = load_training_data(data_root, input_n=cfg.input_n, output_n=cfg.output_n, dataset=cfg.dataset,
                                  val_stride=cfg.val_stride, max_val_windows=cfg.max_val_windows,
                                  **dict(data_kwargs or {}))
    if resume:
        keys = ("dataset", "mode", "train_subjects", "val_subjects", "actions", "train_windows", "val_windows")
        was = ckpt.get("data") or {}
        changed = [k for k in keys if k in was and k in data.info and was[k] != data.info[k]]
        if changed:
            raise ValueError("resume: the data differ from the checkpoint's ("
                             + ", ".join(f"{k}: {was[k]!r} vs {data.info[k]!r}" for k in changed) + ")")
    L = cfg.input_n + cfg.output_n
    if data.train.length != L or data.val.length != L:
        raise ValueError(f"data: windows of {data.train.length}/{data.val.length} frames, the model needs {L}")
    if data.info.get("dataset", "h36m") != cfg.dataset:
        raise ValueError(f"data: {data.info.get('dataset', 'h36m')} windows for a {cfg.dataset} configuration")
    if data.train.frames.shape[1] != cfg.nodes:
        raise ValueError(f"data: {data.train.frames.shape[1]} values per frame; {cfg.dataset} models take {cfg.nodes}")
    name = model_name(model)
    horizons = _horizons(cfg.output_n)
    header = _csv_header(cfg.output_n)
    if resume or history:
        _write_csv(csv_path, header, history)  # drop rows written after the checkpoint
    n_train = len(data.train)
    steps = _steps(cfg, n_train)
    per_step = cfg.schedule != "step"
    factor = (LRSchedule(cfg.schedule, cfg.epochs * steps, cfg.warmup_steps, cfg.lr_gamma, cfg.lr_every) if per_step
              else StepDecay(cfg.lr_gamma, cfg.lr_every))
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, factor)
    if resume:  # after the scheduler's construction, which sets the learning rate of step 0
        optimizer.load_state_dict(ckpt["optimizer"])
        scheduler.load_state_dict(ckpt["scheduler"])
    from .._machine import cpu_description

    pieces.append({"from": [start_epoch, start_step], "to": [start_epoch, start_step], "seconds": 0.0,
                   "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "cpu": cpu_description(),
                   "threads": torch.get_num_threads()})

    def checkpoint(epoch: int, step: int, loss_sum: float) -> None:
        pieces[-1].update(to=[epoch, step], seconds=time.perf_counter() - t_start)
        save_atomic({
            "format": CHECKPOINT_FORMAT, "kind": "last", "model_name": name, "hparams": model.hparams,
            "model": model.state_dict(), "optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict(),
            "rng": _rng_state(), "epoch": epoch, "step": step, "loss_sum": loss_sum, "best": best,
            "history": history, "config": cfg.to_dict(), "data": data.info, "torch": str(torch.__version__),
            "pieces": pieces,
        }, last_path)

    if not resume:
        out.mkdir(parents=True, exist_ok=True)
        checkpoint(0, 0, 0.0)
    say(f"{name}: {sum(p.numel() for p in model.parameters()):,} parameters; {n_train:,} training windows, "
        f"{len(data.val):,} validation windows; {steps} steps x {cfg.batch_size} per epoch, epochs "
        f"{start_epoch + 1}..{cfg.epochs}")

    for epoch in range(start_epoch, cfg.epochs):
        t0 = time.perf_counter()
        order = epoch_order(cfg.seed, epoch, n_train, steps, cfg.batch_size)
        flips = _reverse_mask(cfg.seed, epoch, steps, cfg.batch_size, cfg.reverse_prob)
        # The learning rate of the epoch's first step (the same after a mid-epoch resume).
        lr = cfg.lr * factor(epoch * steps) if per_step else optimizer.param_groups[0]["lr"]
        first = start_step if epoch == start_epoch else 0
        if epoch != start_epoch:
            loss_sum = 0.0
        bar = None
        if cfg.progress:
            from tqdm import tqdm

            bar = tqdm(total=steps, initial=first, desc=f"epoch {epoch + 1}/{cfg.epochs}", unit="step",
                       leave=False, dynamic_ncols=True)
        for s in range(first, steps):
            w = data.train.batch(order[s])
            if flips is not None and flips[s].any():
                m = torch.from_numpy(flips[s])
                w = torch.where(m[:, None, None], w.flip(1), w)
            with torch.autocast("cpu", dtype=torch.bfloat16, enabled=cfg.bf16):
                pred, a, b = training_output(model, w[:, : cfg.input_n])
            pred, target = pred.float(), w[:, a:b]
            loss = joint_l2(pred, target)
            if cfg.velocity_weight:
                loss = loss + cfg.velocity_weight * joint_l2(pred.diff(dim=1), target.diff(dim=1))
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            if cfg.max_norm is not None:
                nn.utils.clip_grad_norm_(model.parameters(), max_norm=cfg.max_norm)
            optimizer.step()
            if per_step:
                scheduler.step()
            value = float(loss.detach())
            if not math.isfinite(value):
                raise FloatingPointError(f"training loss is {value} at epoch {epoch + 1}, step {s + 1}")
            loss_sum += value
            if bar is not None:
                bar.update(1)
                if (s + 1) % 10 == 0 or s + 1 == steps:
                    bar.set_postfix(loss=f"{loss_sum / (s + 1):.2f}")
            if cfg.checkpoint_every and (s + 1) % cfg.checkpoint_every == 0 and s + 1 < steps:
                checkpoint(epoch, s + 1, loss_sum)
            if on_step is not None:
                on_step(epoch, s, value)
            if max_minutes is not None and s + 1 < steps and time.perf_counter() - t_start > 60.0 * max_minutes:
                checkpoint(epoch, s + 1, loss_sum)
                if bar is not None:
                    bar.close()
                say(f"stopping this piece after {max_minutes:g} min at epoch {epoch + 1}, step {s + 1}; "
                    "run the same command again to continue")
                return TrainResult(out, last_path, best_path, int(best["epoch"]), float(best["val"]), history, model,
                                   time.perf_counter() - t_start, finished=False, pieces=pieces)
        if bar is not None:
            bar.close()
        curve = validate(model, data.val, cfg.input_n, cfg.output_n, cfg.val_batch_size, cfg.dataset)
        val_mean = float(curve.mean())
        row: dict[str, float] = {"epoch": epoch + 1, "train_loss": loss_sum / steps}
        for h in horizons:
            row[f"val_{h}ms"] = float(curve[h * 25 // 1000 - 1])
        row.update(val_mean=val_mean, lr=lr, steps=steps, seconds=time.perf_counter() - t0)
        history.append(row)
        if not per_step:
            scheduler.step()
        if val_mean < best["val"]:
            best = {"epoch": epoch + 1, "val": val_mean}
            save_atomic({
                "format": CHECKPOINT_FORMAT, "kind": "best", "model_name": name, "hparams": model.hparams,
                "model": model.state_dict(), "epoch": epoch + 1, "val": val_mean,
                "val_curve": [float(v) for v in curve], "config": cfg.to_dict(), "data": data.info,
                "torch": str(torch.__version__),
            }, best_path)
        checkpoint(epoch + 1, 0, 0.0)
        _write_csv(csv_path, header, history)
        hz = " ".join(f"{h}ms {row[f'val_{h}ms']:.1f}" for h in horizons)
        say(f"epoch {epoch + 1}/{cfg.epochs}: train {row['train_loss']:.2f} mm | val {hz} | mean {val_mean:.2f}"
            f"{' (best)' if best['epoch'] == epoch + 1 else ''} | lr {lr:.2e} | {row['seconds']:.0f} s")
        if max_minutes is not None and epoch + 1 < cfg.epochs and time.perf_counter() - t_start > 60.0 * max_minutes:
            say(f"stopping this piece after {max_minutes:g} min at the end of epoch {epoch + 1}; "
                "run the same command again to continue")
            return TrainResult(out, last_path, best_path, int(best["epoch"]), float(best["val"]), history, model,
                               time.perf_counter() - t_start, finished=False, pieces=pieces)
    return TrainResult(out, last_path, best_path, int(best["epoch"]), float(best["val"]), history, model,
                       time.perf_counter() - t_start, finished=True, pieces=pieces)
