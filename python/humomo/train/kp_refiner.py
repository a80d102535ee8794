"""Train the GCN refiner of the keypose futures (thesis ch. 5; issue 11, step 3).

    python -m humomo train kp-refiner --dataset h36m --data ../shared/data/h36m --out ../runs/kp-refiner-h36m \\
        [--epochs 20 --batch-size 64 --lr 1e-3 --hidden 256 --stages 4 --threads 2 --bf16 --max-minutes 60 --resume]
    python -m humomo train kp-refiner-export --checkpoint ../runs/kp-refiner-h36m/best.pt \\
        --out python/humomo/models_onnx/keypose/keypose-h36m-refiner.onnx

Data (:func:`humomo.data.keypose_refiner.refiner_pairs`): 125-frame windows of the training
sequences (Human3.6M S1, S6, S7, S8, S9; CMU the training files but ``_5``), stride 10, each with
the centre interpolation of its own keyposes as input (``--quantised``: with the sampler's decoded
durations, the targets resampled to match); validation on S11 (CMU: the ``_5`` files),
stride 25. Model: :class:`humomo.models.kp_refiner.KPRefiner`. Loss: the original's
(:func:`humomo.models.kp_refiner.refiner_loss`: 0.1 MSE + 100 velocity + 1e-6 bone, mm).
Checkpoints are selected by the validation MPJPE (mm, frames 2-125 of the window, the used joints).

What differs from the original (``LONGTERM.md`` 1.1: hidden 512, 10 stages (5 on CMU), Adam lr
0.02, x 0.1 every 25 epochs, 50 epochs) and why: a 2-core CPU budget. The defaults are hidden 256,
4 stages, Adam lr 1e-3 x 0.1 after 2/3 of the epochs, 20 epochs, a residual connection and
inputs in metres (:mod:`humomo.models.kp_refiner`); every one of them is an option.

Checkpoints (outside the git tree): ``last.pt`` after every epoch (atomic; ``--resume`` continues
it exactly), ``best.pt``, ``log.csv``.
"""

from __future__ import annotations

import argparse
import hashlib
import math
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from .._atomic import save_atomic
from .._checkpoint import read_torch_checkpoint
from ..data.keypose_refiner import RefinerPairs, refiner_pairs
from ..data.keypose_tokens import (CMU_VAL_FILES, DATASETS, SYNTH_FRAMES, load_shipped_centres, shipped_centres_path,
                                   training_sequences)
from ..models.kp_refiner import KPRefiner, refiner_loss
from .loop import _write_csv

__all__ = ["KPRefinerTrainConfig", "KP_REFINER_FORMAT", "train_kp_refiner", "load_kp_refiner", "refiner_data",
           "refiner_bones", "export_kp_refiner", "add_kp_refiner_arguments", "run_kp_refiner"]

KP_REFINER_FORMAT = "humomo.kp_refiner/1"
KP_REFINER_LAST_FORMAT = "humomo.kp_refiner.last/1"
_CSV = ["epoch", "lr", "train_loss", "val_loss", "val_loss_input", "val_mpjpe", "val_mpjpe_input", "seconds"]


@dataclass
class KPRefinerTrainConfig:
    """The training recipe (module docstring)."""

    dataset: str = "h36m"
    epochs: int = 20
    batch_size: int = 64
    lr: float = 1e-3
    decay_at: float = 2.0 / 3.0
    hidden: int = 256
    stages: int = 4
    dropout: float = 0.2
    residual: bool = True
    frames: int = 125
    stride: int = 10
    val_stride: int = 25
    quantised: bool = False
    seed: int = 0
    threads: int | None = None
    progress: bool = True
    max_minutes: float | None = None
    bf16: bool = False

    RESUMABLE = ("threads", "progress", "max_minutes")

    def __post_init__(self) -> None:
        if self.dataset not in DATASETS:
            raise ValueError(f"dataset: expected 'h36m' or 'cmu', got {self.dataset!r}")
        for name in ("epochs", "batch_size", "hidden", "frames", "stride", "val_stride"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{name}: must be an integer >= 1, got {v!r}")
        if isinstance(self.stages, bool) or not isinstance(self.stages, int) or self.stages < 0:
            raise ValueError(f"stages: must be an integer >= 0, got {self.stages!r}")
        if not (isinstance(self.lr, (int, float)) and math.isfinite(self.lr) and self.lr > 0):
            raise ValueError(f"lr: must be a finite number > 0, got {self.lr!r}")
        if not 0.0 < self.decay_at <= 1.0:
            raise ValueError(f"decay_at: must be in (0, 1], got {self.decay_at!r}")
        if self.max_minutes is not None and not (self.max_minutes > 0):
            raise ValueError(f"max_minutes: must be > 0, got {self.max_minutes!r}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def lr_at(self, epoch: int) -> float:
        """Learning rate of 0-based ``epoch``: ``lr``, then ``lr / 10`` from ``decay_at x epochs``."""
        return self.lr * (0.1 if epoch >= int(round(self.decay_at * self.epochs)) else 1.0)


def refiner_bones(dataset: str) -> np.ndarray:
    """``(M, 2)`` pairs of pose-vector joints (indices into the used joints) joined by a bone of
    the original's body graph (``get_body_members``), both ends kept in the pose vector."""
    from ..eval.longterm_metrics import BODY_MEMBERS

    used = {j: i for i, j in enumerate(DATASETS[dataset].joints)}
    pairs = []
    for chain in BODY_MEMBERS[dataset].values():
        for a, b in zip(chain[:-1], chain[1:]):
            if a in used and b in used:
                pairs.append((used[a], used[b]))
    return np.asarray(sorted(set(pairs)), dtype=np.int64).reshape(-1, 2)


def refiner_data(root: str | Path, cfg: KPRefinerTrainConfig) -> tuple[RefinerPairs, RefinerPairs, dict[str, Any]]:
    """(training pairs, validation pairs, provenance) of ``cfg.dataset`` (module docstring)."""
    centres, _ = load_shipped_centres(cfg.dataset)
    if cfg.dataset == "h36m":
        train = training_sequences(root, "h36m")
        val = training_sequences(root, "h36m", subjects=("S11",))
    else:
        train = training_sequences(root, "cmu")
        allf = training_sequences(root, "cmu", val_files=())
        val = {k: v for k, v in allf.items() if k[2] in set(CMU_VAL_FILES)}
    sf = SYNTH_FRAMES if cfg.quantised else None
    tp = refiner_pairs(train, centres, cfg.dataset, frames=cfg.frames, stride=cfg.stride, synth_frames=sf)
    vp = refiner_pairs(val, centres, cfg.dataset, frames=cfg.frames, stride=cfg.val_stride, synth_frames=sf)
    prov = {"train_sequences": len(train), "val_sequences": len(val), "train_pairs": len(tp), "val_pairs": len(vp),
            "train_keys": [str(k) for k in train], "val_keys": [str(k) for k in val],
            "centres": shipped_centres_path(cfg.dataset).name,
            "centres_sha256": hashlib.sha256(shipped_centres_path(cfg.dataset).read_bytes()).hexdigest()}
    return tp, vp, prov


def _mpjpe(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Mean joint error (mm) over frames 2.. of ``(B, T, 3 J)`` windows (frame 1 is given)."""
    B, T, D = a.shape
    return torch.linalg.vector_norm((a - b)[:, 1:].reshape(B, T - 1, D // 3, 3), dim=-1).mean()


@torch.no_grad()
def _validate(model: KPRefiner, vp: RefinerPairs, bones: torch.Tensor, batch: int = 256) -> dict[str, float]:
    model.eval()
    tot = tot_in = err = err_in = 0.0
    for s in range(0, len(vp), batch):
        x = torch.from_numpy(vp.inputs[s:s + batch])
        t = torch.from_numpy(vp.targets[s:s + batch])
        y = model(x)
        n = x.shape[0]
        tot += float(refiner_loss(y, t, bones=bones)["loss"]) * n
        tot_in += float(refiner_loss(x, t, bones=bones)["loss"]) * n
        err += float(_mpjpe(y, t)) * n
        err_in += float(_mpjpe(x, t)) * n
    model.train()
    return {"val_loss": tot / len(vp), "val_loss_input": tot_in / len(vp), "val_mpjpe": err / len(vp),
            "val_mpjpe_input": err_in / len(vp)}


def _model(cfg: KPRefinerTrainConfig) -> KPRefiner:
    return KPRefiner(DATASETS[cfg.dataset].dims, cfg.frames, hidden=cfg.hidden, stages=cfg.stages, dropout=cfg.dropout,
                     residual=cfg.residual)


def train_kp_refiner(root: str | Path, out_dir: str | Path, cfg: KPRefinerTrainConfig, *, resume: bool = False,
                     log=None) -> dict[str, Any]:
    """Train into ``out_dir`` (module docstring); returns a summary dict."""
    say = log or (lambda s: print(s, file=sys.stderr))
    t_start = time.perf_counter()
    out = Path(out_dir)
    last, best_path, csv_path = out / "last.pt", out / "best.pt", out / "log.csv"
    if not resume and last.exists():
        raise ValueError(f"out: {out} already holds a kp-refiner run; pass --resume to continue it, or choose another folder")
    if resume and not last.exists():
        raise FileNotFoundError(f"resume: no checkpoint {last} to resume from")
    if cfg.threads is not None:
        torch.set_num_threads(cfg.threads)
    tp, vp, prov = refiner_data(root, cfg)
    bones = torch.from_numpy(refiner_bones(cfg.dataset))
    torch.manual_seed(cfg.seed)
    model = _model(cfg)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    start, history = 0, []
    best: dict[str, Any] = {"epoch": 0, "val_mpjpe": math.inf}  # best.pt holds its weights
    if resume:
        ck = read_torch_checkpoint(last, (KP_REFINER_LAST_FORMAT,), KP_REFINER_LAST_FORMAT)
        now = cfg.to_dict()
        diff = [k for k in now if k not in KPRefinerTrainConfig.RESUMABLE and ck["config"].get(k) != now[k]]
        if diff:
            raise ValueError("resume: the configuration differs from the checkpoint's ("
                             + ", ".join(f"{k}: {ck['config'].get(k)!r} vs {now[k]!r}" for k in diff) + ")")
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["optimizer"])
        start, history = int(ck["epoch"]), list(ck["history"])
        best = {k: v for k, v in ck["best"].items() if k != "state"}  # (older last.pt kept a copy of the weights)
        say(f"resuming {out} at epoch {start + 1}")
    else:
        out.mkdir(parents=True, exist_ok=True)

    def save_last(epoch: int) -> None:
        save_atomic({"format": KP_REFINER_LAST_FORMAT, "model": model.state_dict(), "optimizer": opt.state_dict(),
                     "epoch": epoch, "history": history, "best": best, "config": cfg.to_dict(), "provenance": prov,
                     "hparams": dict(model.hparams), "torch": str(torch.__version__)}, last)

    steps = len(tp) // cfg.batch_size
    if steps == 0:
        raise ValueError(f"batch_size: {cfg.batch_size} > {len(tp)} training pairs")
    if not resume:
        save_last(0)
    n_par = sum(p.numel() for p in model.parameters())
    say(f"KP refiner {cfg.dataset} ({n_par:,} parameters; hidden {cfg.hidden}, {cfg.stages} stages): {len(tp)} "
        f"training pairs of {prov['train_sequences']} sequences, {len(vp)} validation; {steps} steps x "
        f"{cfg.batch_size} per epoch, epochs {start + 1}..{cfg.epochs}, {torch.get_num_threads()} thread(s)")
    bar = None
    if cfg.progress:
        from tqdm import tqdm

        bar = tqdm(total=cfg.epochs, initial=start, desc=f"kp-refiner {cfg.dataset}", unit="epoch", dynamic_ncols=True)
    finished = True
    try:
        for epoch in range(start, cfg.epochs):
            if cfg.max_minutes is not None and (time.perf_counter() - t_start) / 60 > cfg.max_minutes:
                finished = False
                say(f"--max-minutes {cfg.max_minutes:g} reached after {epoch} epochs; rerun with --resume")
                break
            t0 = time.perf_counter()
            lr = cfg.lr_at(epoch)
            for g in opt.param_groups:
                g["lr"] = lr
            rng = np.random.default_rng([cfg.seed, epoch])
            torch.manual_seed(int(rng.integers(2**62)))  # dropout masks of this epoch
            order = rng.permutation(len(tp))[: steps * cfg.batch_size].reshape(steps, cfg.batch_size)
            model.train()
            tot = 0.0
            for s in range(steps):
                x = torch.from_numpy(tp.inputs[order[s]])
                t = torch.from_numpy(tp.targets[order[s]])
                with torch.autocast("cpu", dtype=torch.bfloat16, enabled=cfg.bf16):
                    y = model(x)
                loss = refiner_loss(y.float(), t, bones=bones)["loss"]
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                v = float(loss.detach())
                if not math.isfinite(v):
                    raise FloatingPointError(f"training loss is {v} at epoch {epoch + 1}, step {s + 1}")
                tot += v
            row = {"epoch": epoch + 1, "lr": lr, "train_loss": tot / steps, **_validate(model, vp, bones)}
            row["seconds"] = time.perf_counter() - t0
            history.append(row)
            if row["val_mpjpe"] < best["val_mpjpe"]:
                best = {"epoch": epoch + 1, "val_mpjpe": row["val_mpjpe"], "val_mpjpe_input": row["val_mpjpe_input"],
                        "val_loss": row["val_loss"]}
                save_atomic({"format": KP_REFINER_FORMAT, "hparams": dict(model.hparams), "model": model.state_dict(),
                             "epoch": best["epoch"], "val": {k: best[k] for k in ("val_loss", "val_mpjpe", "val_mpjpe_input")},
                             "config": cfg.to_dict(), "provenance": prov, "history": list(history),
                             "torch": str(torch.__version__)}, best_path)
            save_last(epoch + 1)
            _write_csv(csv_path, _CSV, history)
            msg = (f"epoch {epoch + 1}/{cfg.epochs}: lr {lr:.1e} train {row['train_loss']:.2f} val {row['val_loss']:.2f} "
                   f"(interpolation {row['val_loss_input']:.2f}) MPJPE {row['val_mpjpe']:.1f} mm (interpolation {row['val_mpjpe_input']:.1f}) | {row['seconds']:.0f} s")
            if bar is not None:
                bar.update(1)
                bar.set_postfix(mpjpe=f"{row['val_mpjpe']:.1f}", interp=f"{row['val_mpjpe_input']:.1f}")
            else:
                say(msg)
    finally:
        if bar is not None:
            bar.close()
    return {"out": str(out), "best_epoch": best["epoch"], "val_mpjpe": best["val_mpjpe"],
            "val_mpjpe_input": best.get("val_mpjpe_input"), "epochs_done": len(history), "finished": finished,
            "seconds_this_session": time.perf_counter() - t_start}


def load_kp_refiner(path: str | Path) -> tuple[KPRefiner, dict[str, Any]]:
    """The refiner (eval mode) and metadata of a ``best.pt`` (or ``last.pt``)."""
    p = Path(path)
    ck = read_torch_checkpoint(p, (KP_REFINER_FORMAT, KP_REFINER_LAST_FORMAT),
                               f"{KP_REFINER_FORMAT} (best.pt or last.pt of `humomo train kp-refiner`)")
    model = KPRefiner(**ck["hparams"])
    model.load_state_dict(ck["model"])
    model.eval()
    if ck["format"] == KP_REFINER_LAST_FORMAT:
        h = ck["history"][-1] if ck["history"] else {}
        ck = {**ck, "val": {k: h.get(k, float("nan")) for k in ("val_loss", "val_mpjpe", "val_mpjpe_input")}}
    return model, {k: v for k, v in ck.items() if k != "model"}


def export_kp_refiner(checkpoint: str | Path, out: str | Path, *, name: str | None = None) -> Path:
    """Export a refiner checkpoint to ONNX for the Rust sampler (:func:`humomo.export.export_kp_refiner_onnx`)."""
    from ..export import export_kp_refiner_onnx

    model, meta = load_kp_refiner(checkpoint)
    out = Path(out)
    return export_kp_refiner_onnx(model, out, dataset=meta["config"]["dataset"], name=name or out.stem,
                                  metadata={"humomo.epoch": str(meta["epoch"]),
                                            "humomo.val_mpjpe": f"{meta['val']['val_mpjpe']:.2f}",
                                            "humomo.val_mpjpe_interpolation": f"{meta['val']['val_mpjpe_input']:.2f}"})


def add_kp_refiner_arguments(p: argparse.ArgumentParser) -> None:
    d = KPRefinerTrainConfig()
    p.add_argument("--dataset", required=True, choices=["h36m", "cmu"])
    p.add_argument("--data", required=True, help="the release folder (../shared/data/h36m or ../shared/data/cmu)")
    p.add_argument("--out", required=True, help="run folder (keep it outside the git tree)")
    p.add_argument("--epochs", type=int, default=d.epochs)
    p.add_argument("--batch-size", type=int, default=d.batch_size)
    p.add_argument("--lr", type=float, default=d.lr)
    p.add_argument("--hidden", type=int, default=d.hidden)
    p.add_argument("--stages", type=int, default=d.stages)
    p.add_argument("--dropout", type=float, default=d.dropout)
    p.add_argument("--no-residual", action="store_true", help="return the network's output itself (the original)")
    p.add_argument("--stride", type=int, default=d.stride, help="frames between training windows")
    p.add_argument("--quantised", action="store_true",
                   help="pairs with the sampler's timing: durations decoded from their 5 classes, targets resampled "
                        "to match (humomo.data.keypose_refiner)")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--max-minutes", type=float, default=None, help="stop after the epoch passing this wall time")
    p.add_argument("--bf16", action="store_true", help="bf16 autocast for the training forward passes")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--resume", action="store_true", help="continue OUT/last.pt")


def run_kp_refiner(a: argparse.Namespace) -> dict[str, Any]:
    data = Path(a.data)
    if not data.exists():
        raise FileNotFoundError(f"--data: {data} does not exist")
    if a.bf16:
        from humomo._machine import warn_if_bf16_is_slow

        warn_if_bf16_is_slow()
    cfg = KPRefinerTrainConfig(dataset=a.dataset, epochs=a.epochs, batch_size=a.batch_size, lr=a.lr, hidden=a.hidden,
                               stages=a.stages, dropout=a.dropout, residual=not a.no_residual, stride=a.stride, quantised=a.quantised,
                               seed=a.seed, threads=a.threads, progress=not a.no_progress, max_minutes=a.max_minutes,
                               bf16=a.bf16)
    res = train_kp_refiner(data, a.out, cfg, resume=a.resume)
    print(f"kp-refiner {a.dataset}: best epoch {res['best_epoch']} (validation MPJPE {res['val_mpjpe']:.1f} mm, "
          f"interpolation alone {res['val_mpjpe_input']:.1f}); {res['epochs_done']} epochs done, finished: {res['finished']}")
    return res
