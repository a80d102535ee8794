"""Training of the independent judge of correction success (thesis chapter 6, Table 6.2 "correction").

The judge (:class:`humomo.models.judge.JudgeTCN`: a temporal CNN on joint angles and bone
directions, a different architecture from :class:`~humomo.models.feedback.FeedbackGCN`) is a
20-way classifier (:func:`humomo.eval.feedback.class_index`) trained **only on real
repetitions of a fold's training subjects**: never on corrector outputs, never on the test
subjects. It then judges the corrected repetitions of the feedback model of the same fold
(``evaluate_feedback(..., judge=...)`` or :func:`judge_log_probs` +
:func:`humomo.eval.feedback.correction_success`).

Data (:func:`train_judge`)
--------------------------
The repetitions come from :func:`humomo.train.feedback.prepare_uiprmd` (the feedback models'
preprocessing, :func:`humomo.data.skeletons.preprocess_repetition`) and the subjects from
:func:`humomo.train.feedback.split_subjects` (same folds as the feedback runs: fold 0 tests s05 and
s10 and validates on s01). From a data root only the training and validation subjects are read;
from a :class:`~humomo.train.feedback.PreparedUiprmd` the splits are built by
:func:`humomo.train.feedback.feedback_data` with **no test split** (``test_subjects=[]``). The
validation subject selects the epoch (best 20-way accuracy, ties: lower validation loss); it is
never trained on. The paired correction targets of the splits are not used.

Augmentation (training repetitions only; a function of ``(seed, epoch)``)
------------------------------------------------------------------------
Each batch repetition is (1) rotated about the vertical (y) by an angle uniform in ``+-rotate``
(20 degrees), (2) perturbed with gaussian noise of ``noise`` (10 mm) per coordinate and frame,
(3) time-cropped and stretched: resampled (:func:`humomo.models.judge.resample`) from a random
window that cuts up to ``crop`` (20 %) of its frames at each end, through a random monotone time
warp ``u -> u + a sin(pi u) / pi`` with ``|a| <= warp`` (0.4). Validation and judging see the
unchanged repetition. Tried on fold 0 (validation subject s01, and s09 with s01 and s09 left out
of training; never the test subjects): the centred feature channels and this augmentation were
worth about 5 points of 20-way accuracy over no centring and half as much augmentation; mixup,
dropout 0.4 and more epochs (80) were not better.

Optimisation: AdamW (``lr`` 3e-3, ``weight_decay`` 1e-2), cosine decay to 0 over the run (per
step), batch 32 (incomplete last batch dropped), cross-entropy with label smoothing 0.1, 50
epochs (:data:`JUDGE_RECIPE`), seed 0: about 1.5-2 s an epoch on one CPU thread for a fold's 1400
repetitions. Batch order (:func:`humomo.train.loop.epoch_order`), augmentation and dropout are
drawn from generators seeded by ``(seed, epoch)``, so a run is deterministic at a given thread
count and ``resume`` (from ``last.pt``, written atomically at every epoch end) continues it
bit-identically at epoch granularity.

Output (``out_dir``): ``judge.pt`` (:data:`JUDGE_FORMAT`; written once, atomically, at the end:
its presence means the run finished) with ``hparams``, ``state_dict`` (the selected epoch's
weights), ``config``, ``epoch``, ``val`` and ``provenance``: ``train_keys`` (``str(RepKey)`` of
every repetition it trained on), ``val_keys``, ``train_subjects``, ``val_subjects``, the fold's
``excluded_subjects`` (its test subjects), ``fold``, ``protocol``, and ``train_sha256`` (of the
training positions as float32, to check that they are the real preprocessed repetitions);
``last.pt`` (resume state); ``log.csv`` (one row per epoch).
"""

from __future__ import annotations

import argparse
import copy
import hashlib
import math
import os
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from .._atomic import save_atomic
from ..eval.feedback import CLASSES, class_accuracy
from .feedback import PROTOCOLS, FeedbackData, PreparedUiprmd, feedback_data, prepare_uiprmd, split_subjects
from .loop import _write_csv, epoch_order

__all__ = [
    "JUDGE_FORMAT",
    "JUDGE_RECIPE",
    "JudgeConfig",
    "JudgeResult",
    "add_judge_arguments",
    "judge_data",
    "judge_log_probs",
    "load_judge",
    "run_judge",
    "train_judge",
]

#: Format tag of ``judge.pt``.
JUDGE_FORMAT = "humomo-feedback-judge-1"
#: Format tag of the judge's ``last.pt`` (resume state; :func:`load_judge` refuses it).
JUDGE_LAST_FORMAT = "humomo-feedback-judge-1/last"
#: Defaults of a judge run (see the module docstring); about 1.5 minutes a fold on one CPU thread.
JUDGE_RECIPE: dict[str, Any] = dict(epochs=50, batch_size=32, lr=3e-3, weight_decay=1e-2, label_smoothing=0.1,
                                    crop=0.2, rotate=20.0, noise=10.0, warp=0.4)
CSV_HEADER = ["epoch", "train_loss", "train_acc", "val_loss", "val_acc", "lr", "seconds"]


@dataclass
class JudgeConfig:
    """Everything that determines a judge run (stored in ``judge.pt`` and ``last.pt``).

    ``train_subjects`` / ``val_subjects`` override the fold's (they must avoid its test subjects);
    ``movements`` restricts the data (None: all 10); ``model_kwargs`` go to
    :class:`~humomo.models.judge.JudgeTCN`. ``crop``: the largest fraction cut at each end;
    ``rotate``: degrees; ``noise``: mm."""

    protocol: str = "cross-subject"
    fold: int = 0
    movements: list[int] | None = None
    train_subjects: list[int] | None = None
    val_subjects: list[int] | None = None
    model_kwargs: dict[str, Any] = field(default_factory=dict)
    epochs: int = JUDGE_RECIPE["epochs"]
    batch_size: int = JUDGE_RECIPE["batch_size"]
    lr: float = JUDGE_RECIPE["lr"]
    weight_decay: float = JUDGE_RECIPE["weight_decay"]
    label_smoothing: float = JUDGE_RECIPE["label_smoothing"]
    crop: float = JUDGE_RECIPE["crop"]
    rotate: float = JUDGE_RECIPE["rotate"]
    noise: float = JUDGE_RECIPE["noise"]
    warp: float = JUDGE_RECIPE["warp"]
    seed: int = 0
    threads: int | None = None
    progress: bool = True

    #: Fields that may differ between a run and its resumption.
    RESUMABLE = ("threads", "progress")

    def __post_init__(self) -> None:
        if self.protocol not in PROTOCOLS:
            raise ValueError(f"protocol: expected one of {PROTOCOLS}, got {self.protocol!r}")
        split_subjects(self.protocol, self.fold)  # checks the fold
        for name in ("epochs", "batch_size"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{name}: expected an integer >= 1, got {v!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed: expected an integer >= 0, got {self.seed!r}")
        if self.threads is not None and (isinstance(self.threads, bool) or not isinstance(self.threads, int)
                                         or self.threads < 1):
            raise ValueError(f"threads: expected an integer >= 1, got {self.threads!r}")
        if not (isinstance(self.lr, (int, float)) and math.isfinite(self.lr) and self.lr > 0):
            raise ValueError(f"lr: expected a positive number, got {self.lr!r}")
        for name, hi in (("weight_decay", math.inf), ("label_smoothing", 1.0), ("crop", 0.5), ("rotate", 180.0),
                         ("noise", math.inf), ("warp", 1.0)):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and 0 <= v < hi):
                raise ValueError(f"{name}: expected a number in [0, {hi}), got {v!r}")
        self.model_kwargs = dict(self.model_kwargs)
        for name in ("movements", "train_subjects", "val_subjects"):
            v = getattr(self, name)
            if v is not None:
                setattr(self, name, sorted(int(s) for s in v))

    def subjects(self) -> tuple[tuple[int, ...], tuple[int, ...], tuple[int, ...]]:
        """``(train, validation, excluded)`` subjects: the fold's, with the overrides; the fold's
        test subjects are excluded and may not be trained or validated on."""
        tr, va, te = split_subjects(self.protocol, self.fold)
        tr = tuple(self.train_subjects) if self.train_subjects is not None else tr
        va = tuple(self.val_subjects) if self.val_subjects is not None else va
        for name, s in (("train_subjects", tr), ("val_subjects", va)):
            if set(s) & set(te):
                raise ValueError(f"{name}: {sorted(set(s) & set(te))} are test subjects of {self.protocol} fold "
                                 f"{self.fold}; the judge never sees them")
        return tr, va, te

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> JudgeConfig:
        unknown = sorted(set(d) - {f.name for f in fields(cls)})
        if unknown:
            raise ValueError(f"config: unknown fields {unknown}")
        return cls(**dict(d))

    def build_model(self):
        from ..models.judge import JudgeTCN

        return JudgeTCN(CLASSES, **self.model_kwargs)


def judge_data(root: str | os.PathLike[str] | PreparedUiprmd, cfg: JudgeConfig) -> FeedbackData:
    """The training and validation splits of ``cfg`` (the test split is empty: never built).
    From a data root only the training and validation subjects are read."""
    tr, va, _ = cfg.subjects()
    prep = root if isinstance(root, PreparedUiprmd) else prepare_uiprmd(
        root, movements=cfg.movements, subjects=sorted(set(tr) | set(va)))
    if isinstance(root, PreparedUiprmd) and cfg.movements is not None:
        keep = set(cfg.movements)
        prep = PreparedUiprmd({k: v for k, v in prep.sequences.items() if k.movement in keep},
                              {k: v for k, v in prep.targets.items() if k.movement in keep}, dict(prep.info))
    if prep.sequences and next(iter(prep.sequences.values())).shape[1] != 22:
        raise ValueError("data: the judge takes the 22 Kinect joints (prepare_uiprmd(..., joints='kinect'))")
    return feedback_data(prep, protocol=cfg.protocol, fold=cfg.fold, train_subjects=tr, val_subjects=va,
                         test_subjects=[])


def _sha256(positions: np.ndarray, lengths: np.ndarray) -> str:
    """Hash of the repetitions' frames (float32, each cut to its length), in split order."""
    h = hashlib.sha256()
    for p, n in zip(positions, lengths):
        h.update(np.ascontiguousarray(p[: int(n)], dtype=np.float32).tobytes())
    return h.hexdigest()


@dataclass
class JudgeResult:
    """``path`` (judge.pt), ``best_epoch`` (1-based), ``val_acc`` (20-way, micro, on the validation
    subject), ``history`` (log.csv rows), ``model`` (the selected weights, eval mode), ``seconds``."""

    out_dir: Path
    path: Path
    best_epoch: int
    val_acc: float
    history: list[dict[str, float]]
    model: Any
    seconds: float
    provenance: dict[str, Any] = field(default_factory=dict)


def _epoch_seed(seed: int, epoch: int) -> int:
    return int(np.random.SeedSequence([seed, epoch, 7]).generate_state(1, np.uint64)[0] % (2**63 - 1))


def _augment(x, L, cfg: JudgeConfig, g):
    """Random crop window ``(start, stop)`` and rotated, noisy positions of a batch (torch)."""
    import torch

    B = x.shape[0]
    last = (L.to(x.dtype) - 1.0)
    start = torch.rand(B, generator=g, dtype=x.dtype) * cfg.crop * last
    stop = last - torch.rand(B, generator=g, dtype=x.dtype) * cfg.crop * last
    a = (torch.rand(B, generator=g, dtype=x.dtype) * 2.0 - 1.0) * math.radians(cfg.rotate)
    c, s = torch.cos(a)[:, None, None], torch.sin(a)[:, None, None]
    X, Y, Z = x[..., 0], x[..., 1], x[..., 2]
    x = torch.stack([c * X + s * Z, Y, -s * X + c * Z], dim=-1)
    if cfg.noise > 0:
        x = x + torch.randn(x.shape, generator=g, dtype=x.dtype) * cfg.noise
    warp = (torch.rand(B, generator=g, dtype=x.dtype) * 2.0 - 1.0) * cfg.warp
    return x, start, stop, warp


def _evaluate(model, feats, labels) -> tuple[float, float]:
    """(mean NLL, 20-way accuracy) of precomputed validation features."""
    import torch

    was = model.training
    model.eval()
    try:
        with torch.no_grad():
            lp = torch.cat([model.classify(feats[i:i + 256]) for i in range(0, len(feats), 256)])
    finally:
        model.train(was)
    nll = float(torch.nn.functional.nll_loss(lp, labels))
    return nll, class_accuracy(labels.numpy(), lp.argmax(1).numpy()).micro


def train_judge(
    data_root_or_prepared: str | os.PathLike[str] | PreparedUiprmd,
    fold: int,
    out_dir: str | os.PathLike[str],
    *,
    protocol: str = "cross-subject",
    epochs: int = JUDGE_RECIPE["epochs"],
    seed: int = 0,
    threads: int | None = None,
    progress: bool = True,
    resume: bool = False,
    config: JudgeConfig | None = None,
    log: Callable[[str], None] | None = None,
    on_epoch: Callable[[int, dict[str, float]], None] | None = None,
) -> JudgeResult:
    """Train the judge of ``protocol`` / ``fold`` into ``out_dir`` (``judge.pt``, ``last.pt``,
    ``log.csv``; see the module docstring). ``config``: a full :class:`JudgeConfig` (then
    ``fold``, ``protocol``, ``epochs``, ``seed``, ``threads``, ``progress`` must agree with it or
    be left at their defaults); ``resume`` continues ``out_dir/last.pt`` (an existing run without
    it is an error); ``on_epoch(epoch, row)`` after every epoch (1-based)."""
    import torch

    t_start = time.perf_counter()
    say = log if log is not None else (lambda s: print(s, file=sys.stderr))
    if config is None:
        cfg = JudgeConfig(protocol=protocol, fold=fold, epochs=epochs, seed=seed, threads=threads, progress=progress)
    else:
        cfg = JudgeConfig.from_dict(config.to_dict())
        if cfg.fold != fold or cfg.protocol != protocol:
            raise ValueError(f"config: fold {cfg.fold} / protocol {cfg.protocol!r} differ from the arguments "
                             f"({fold} / {protocol!r})")
        for name, given, default in (("epochs", epochs, JUDGE_RECIPE["epochs"]), ("seed", seed, 0)):
            if given != default and given != getattr(cfg, name):
                raise ValueError(f"{name}: {given!r} differs from config.{name} ({getattr(cfg, name)!r})")
        cfg.threads = threads if threads is not None else cfg.threads
        cfg.progress = progress and cfg.progress
    train_s, val_s, excluded = cfg.subjects()
    out = Path(out_dir)
    judge_path, last_path, csv_path = out / "judge.pt", out / "last.pt", out / "log.csv"
    if not resume and (last_path.exists() or judge_path.exists()):
        raise ValueError(f"out: {out} already holds a judge run ({'judge.pt' if judge_path.exists() else 'last.pt'}); "
                         "pass resume=True (--resume) to continue it, or choose another folder")
    if resume and not last_path.exists():
        raise FileNotFoundError(f"resume: no checkpoint {last_path} to resume from")
    if cfg.threads is not None:
        torch.set_num_threads(cfg.threads)
    torch.use_deterministic_algorithms(True, warn_only=True)
    torch.manual_seed(cfg.seed)
    model = cfg.build_model()
    model.train()
    optimizer = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    start_epoch = 0
    best: dict[str, Any] = {"epoch": 0, "acc": -1.0, "loss": math.inf, "state": None}
    history: list[dict[str, float]] = []
    ckpt: dict[str, Any] = {}
    if resume:
        try:
            ckpt = torch.load(last_path, map_location="cpu", weights_only=True)
        except Exception as e:
            raise ValueError(f"checkpoint: {last_path} is not a readable torch checkpoint ({type(e).__name__}: {e})") from None
        if not isinstance(ckpt, dict) or ckpt.get("format") != JUDGE_LAST_FORMAT:
            raise ValueError(f"checkpoint: {last_path} is not a {JUDGE_LAST_FORMAT} checkpoint")
        now = cfg.to_dict()
        diff = [k for k in now if k not in JudgeConfig.RESUMABLE and ckpt["config"].get(k) != now[k]]
        if diff:
            raise ValueError("resume: the configuration differs from the checkpoint's ("
                             + ", ".join(f"{k}: checkpoint {ckpt['config'].get(k)!r} vs now {now[k]!r}" for k in diff)
                             + ")")
        model.load_state_dict(ckpt["state_dict"])
        start_epoch, best, history = int(ckpt["epoch"]), dict(ckpt["best"]), list(ckpt["history"])
        for stale in out.glob(".*.tmp"):
            stale.unlink(missing_ok=True)
        say(f"resuming {out} at epoch {start_epoch + 1}")

    data = judge_data(data_root_or_prepared, cfg)
    assert len(data.test) == 0
    tr, va = data.train, data.val
    provenance = dict(train_keys=[str(k) for k in tr.keys], val_keys=[str(k) for k in va.keys],
                      train_subjects=list(tr.subjects), val_subjects=list(va.subjects),
                      excluded_subjects=list(excluded), fold=cfg.fold if cfg.protocol == "cross-subject" else None,
                      protocol=cfg.protocol, train_repetitions=len(tr), val_repetitions=len(va),
                      train_sha256=_sha256(tr.positions, tr.lengths), data_root=str(data.info.get("root")),
                      movements=data.info.get("movements"))
    if resume and ckpt.get("provenance", {}).get("train_sha256") != provenance["train_sha256"]:
        raise ValueError("resume: the training repetitions differ from the checkpoint's")
    if cfg.batch_size > len(tr):
        raise ValueError(f"batch_size: {cfg.batch_size} > {len(tr)} training repetitions")
    steps = len(tr) // cfg.batch_size
    total = cfg.epochs * steps
    sched = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda s: 0.5 * (1.0 + math.cos(math.pi * min(s, total) / total)))
    if resume:  # after the scheduler's constructor, which sets the learning rate
        optimizer.load_state_dict(ckpt["optimizer"])
        sched.load_state_dict(ckpt["scheduler"])
    pos = torch.from_numpy(tr.positions)
    lengths = torch.from_numpy(tr.lengths)
    labels = torch.from_numpy(tr.labels)
    with torch.no_grad():
        vfeats = model.features(torch.from_numpy(va.positions), torch.from_numpy(va.lengths))
    vlabels = torch.from_numpy(va.labels)
    crit = torch.nn.CrossEntropyLoss(label_smoothing=cfg.label_smoothing)

    def checkpoint(epoch: int) -> None:
        save_atomic({"format": JUDGE_LAST_FORMAT, "hparams": model.hparams, "state_dict": model.state_dict(),
                     "optimizer": optimizer.state_dict(), "scheduler": sched.state_dict(), "epoch": epoch,
                     "best": best, "history": history, "config": cfg.to_dict(), "provenance": provenance,
                     "torch": str(torch.__version__)}, last_path)

    if not resume:
        out.mkdir(parents=True, exist_ok=True)
        checkpoint(0)
    n_par = sum(p.numel() for p in model.parameters())
    say(f"feedback judge (JudgeTCN, {n_par:,} parameters), {cfg.protocol} fold {cfg.fold}: {len(tr)} training "
        f"repetitions of subjects {list(tr.subjects)}, {len(va)} validation of {list(va.subjects)} (excluded: "
        f"{list(excluded)}); {steps} steps x {cfg.batch_size}, epochs {start_epoch + 1}..{cfg.epochs}")
    bar = None
    if cfg.progress:
        from tqdm import tqdm

        bar = tqdm(total=cfg.epochs, initial=start_epoch, desc="judge", unit="epoch", dynamic_ncols=True)
    try:
        for epoch in range(start_epoch, cfg.epochs):
            t0 = time.perf_counter()
            es = _epoch_seed(cfg.seed, epoch)
            torch.manual_seed(es)  # dropout
            g = torch.Generator().manual_seed(es + 1)  # augmentation
            order = epoch_order(cfg.seed, epoch, len(tr), steps, cfg.batch_size)
            lr = optimizer.param_groups[0]["lr"]
            loss_sum, hit = 0.0, 0
            for s in range(steps):
                idx = torch.from_numpy(order[s])
                L = lengths[idx]
                x = pos[idx, : int(L.max())]
                x, start, stop, warp = _augment(x, L, cfg, g)
                feats = _features(x, L, model.frames, start, stop, warp)
                lp = model.classify(feats)
                loss = crit(lp, labels[idx])
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                optimizer.step()
                sched.step()
                v = float(loss.detach())
                if not math.isfinite(v):
                    raise FloatingPointError(f"training loss is {v} at epoch {epoch + 1}, step {s + 1}")
                loss_sum += v
                hit += int((lp.detach().argmax(1) == labels[idx]).sum())
            val_loss, val_acc = _evaluate(model, vfeats, vlabels)
            row = {"epoch": epoch + 1, "train_loss": loss_sum / steps, "train_acc": hit / (steps * cfg.batch_size),
                   "val_loss": val_loss, "val_acc": val_acc, "lr": lr, "seconds": time.perf_counter() - t0}
            history.append(row)
            if val_acc > best["acc"] or (val_acc == best["acc"] and val_loss < best["loss"]):
                best = {"epoch": epoch + 1, "acc": val_acc, "loss": val_loss,
                        "state": copy.deepcopy(model.state_dict())}
            checkpoint(epoch + 1)
            _write_csv(csv_path, CSV_HEADER, history)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(loss=f"{row['train_loss']:.3f}", val_acc=f"{val_acc:.3f}", best=f"{best['acc']:.3f}")
            elif (epoch + 1) % 10 == 0 or epoch + 1 == cfg.epochs:
                say(f"epoch {epoch + 1}/{cfg.epochs}: train_loss {row['train_loss']:.3f} train_acc {row['train_acc']:.3f} "
                    f"val_loss {val_loss:.3f} val_acc {val_acc:.3f} (best {best['acc']:.3f} at {best['epoch']}) | "
                    f"{row['seconds']:.1f} s")
            if on_epoch is not None:
                on_epoch(epoch + 1, row)
    finally:
        if bar is not None:
            bar.close()
    if best["state"] is not None:
        model.load_state_dict(best["state"])
    model.eval()
    seconds = time.perf_counter() - t_start
    save_atomic({"format": JUDGE_FORMAT, "hparams": model.hparams, "state_dict": model.state_dict(),
                 "config": cfg.to_dict(), "epoch": int(best["epoch"]),
                 "val": {"acc": float(best["acc"]), "loss": float(best["loss"])}, "provenance": provenance,
                 "history": history, "torch": str(torch.__version__)}, judge_path)
    say(f"wrote {judge_path}: epoch {best['epoch']}, validation 20-way accuracy {best['acc']:.3f} "
        f"({seconds:.0f} s this session)")
    return JudgeResult(out, judge_path, int(best["epoch"]), float(best["acc"]), history, model, seconds, provenance)


def _features(x, L, frames, start, stop, warp):
    from ..models.judge import judge_features

    return judge_features(x, L, frames, start=start, stop=stop, warp=warp)


# --------------------------------------------------------------------------- using a judge


def load_judge(path: str | os.PathLike[str]):
    """``(model in eval mode, meta)`` from a ``judge.pt``; ``meta`` holds everything but the
    weights (``hparams``, ``config``, ``epoch``, ``val``, ``provenance``, ``history``).
    FileNotFoundError for a missing file, ValueError for a truncated or foreign one."""
    from .._checkpoint import _read_checkpoint
    from ..models.judge import JudgeTCN

    ckpt = _read_checkpoint(path, JUDGE_FORMAT)
    try:
        model = JudgeTCN(**ckpt["hparams"])
        model.load_state_dict(ckpt["state_dict"])
    except (KeyError, TypeError, RuntimeError) as e:
        raise ValueError(f"checkpoint: {path} is a damaged {JUDGE_FORMAT} checkpoint ({type(e).__name__}: {e})") from None
    model.eval()
    meta = {k: v for k, v in ckpt.items() if k != "state_dict"}
    return model, meta


def judge_log_probs(judge, positions: np.ndarray, lengths: np.ndarray, batch_size: int = 256) -> np.ndarray:
    """The judge's log-probs ``(N, 20)`` float32 of zero-padded ``positions (N, T, 22, 3)`` mm with
    ``lengths (N,)`` (numpy in, numpy out; eval mode, no gradient; each batch cut to its longest)."""
    import torch

    P = np.asarray(positions)
    Ls = np.asarray(lengths)
    if P.ndim != 4:
        raise ValueError(f"positions: expected (N, frames, 22, 3), got {P.shape}")
    if Ls.shape != (P.shape[0],):
        raise ValueError(f"lengths: expected ({P.shape[0]},), got {Ls.shape}")
    if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
        raise ValueError(f"batch_size: expected an integer >= 1, got {batch_size!r}")
    was = judge.training
    judge.eval()
    out = []
    try:
        with torch.no_grad():
            for i in range(0, len(P), batch_size):
                L = torch.as_tensor(Ls[i:i + batch_size], dtype=torch.int64)
                T = min(int(L.max()), P.shape[1]) if len(L) else P.shape[1]
                x = torch.as_tensor(np.ascontiguousarray(P[i:i + batch_size, :T]), dtype=torch.float32)
                out.append(judge(x, L).numpy())
    finally:
        judge.train(was)
    return np.concatenate(out) if out else np.zeros((0, CLASSES), np.float32)


# --------------------------------------------------------------------------- command line


def add_judge_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``python -m humomo.train feedback-judge``."""
    p.add_argument("--data", required=True, help="the UI-PRMD folder (shared/data/uiprmd) or its Kinect npz")
    p.add_argument("--fold", type=int, default=0, help="cross-subject fold 0-4 (its test subjects s %% 5 == fold "
                                                       "are never read)")
    p.add_argument("--protocol", default="cross-subject", choices=PROTOCOLS)
    p.add_argument("--out", required=True, help="run folder (judge.pt, last.pt, log.csv)")
    p.add_argument("--epochs", type=int, default=JUDGE_RECIPE["epochs"])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--resume", action="store_true", help="continue OUT/last.pt")


def run_judge(a: argparse.Namespace) -> JudgeResult:
    root = Path(a.data)
    if not root.exists():
        raise FileNotFoundError(f"--data: {root} does not exist")
    return train_judge(root, a.fold, a.out, protocol=a.protocol, epochs=a.epochs, seed=a.seed, threads=a.threads,
                       progress=not a.no_progress, resume=a.resume)
