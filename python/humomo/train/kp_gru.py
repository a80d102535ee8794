"""Train the KP-GRU keypose model of the long-term predictor (thesis ch. 5; issue 11, step 2).

    python -m humomo train kp-gru --dataset h36m --data ../shared/data/h36m --out ../runs/kp-gru-h36m \\
        [--epochs 100 --batch-size 64 --lr 1e-4 --weight-decay 0.01 --seed 0 --threads 2 \\
         --max-minutes 100 --tokens keyposes --resume]

What follows the original (``senakicir/keypose-prediction`` ``main_3d.py``, ``utils/run_value.py``,
``pretrained/kp_model/*_args.txt``; ``shared/research/LONGTERM.md`` 1.1): windows of 7 observed +
12 future keyposes (:func:`humomo.data.keypose_windows.training_windows`) of the training sequences
tokenised with the shipped centres; Adam (``weight_decay`` as L2, 0.01), lr 1e-4, batch 64, no
learning-rate decay, no gradient clipping; loss KL + 0.1 x duration (+ 1.0 x hard label CE on CMU),
past steps down-weighted (:func:`humomo.models.kp_gru.supervision_weights`); logit noise 0.1;
scheduled sampling ``p = k / (k + exp(max(0, e - 5) / k))``, k = 10.

What differs, and why:

* **The schedule is stretched to the epochs run.** The original runs 100 epochs (about 13,000
  steps on Human3.6M); on 2 CPU cores that is over 3 hours (``benches/kp_gru_step.py``). With
  ``--epochs E`` the scheduled-sampling epoch is ``e * schedule_epochs / E``, so the teacher-forcing
  probability falls from 0.91 to 0.0008 over the run as it does over the original's 100 epochs.
* **Model selection by validation label accuracy**, not the original's summed validation MOAC
  top-1..5 (the MOAC classifier is trained separately, :mod:`humomo.train.moac`): the top-1
  accuracy of the 12 future labels when running free (teacher forcing 0, argmax fed back, no
  noise) on S11 (Human3.6M) or the ``_5`` files of the CMU training split, the validation subjects
  / files the rest of humomo uses. The free-running validation loss is logged too, but it rises
  from the second epoch on while the accuracy still improves (the argmax feedback drifts from
  the soft targets), so it selects a model that has barely learnt.
* Validation windows use the training rule (every keypose with 100 / 125 frames around it) on the
  validation sequences, not the original's 32 random points per subaction with the last frame
  inserted.

``--tokens naive | naive-pruned | every-pose`` (``--token-step 15``) trains the Table 5.6 ablations
on the same windows rule with other token frames
(:func:`humomo.data.keypose_tokens.candidate_frames`); such a run fits its own centres on the
training sequences' token frames (seed 0, 10 restarts) into ``OUT/centres.npz`` on first use and
stores them in its checkpoints, and its export carries the scheme (``humomo.tokens``), so the Rust
sampler reads a past the same way (``benches/keypose_ablation.py`` scores them).

``--bf16`` runs the training steps under bf16 autocast (the loss in float32, validation in
float32): 2.3x faster steps on a CPU with AVX-512 BF16 (``benches/kp_gru_step.py``), 14x slower
on one without (RESULTS).

Checkpoints (outside the git tree): ``last.pt`` after every epoch (model, optimiser, RNG,
history; atomic), ``best.pt`` (the weights of the best validation epoch, with the centres' sha256
and the configuration), ``log.csv``. ``--resume`` continues ``last.pt`` exactly; ``--max-minutes``
stops cleanly after the epoch that passes the limit (rerun with ``--resume``).
"""

from __future__ import annotations

import argparse
import copy
import csv
import hashlib
import math
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from .._atomic import save_atomic
from .._checkpoint import read_torch_checkpoint
from ..data.keypose_tokens import (
    CMU_VAL_FILES,
    H36M_TRAIN_SUBJECTS,
    NAIVE_STEP,
    TEMPERATURE,
    TOKEN_SCHEMES,
    duration_targets,
    fit_clusters,
    load_centres,
    load_shipped_centres,
    save_centres,
    shipped_centres_path,
    training_sequences,
)
from ..data.keypose_windows import TokenWindows, training_windows
from ..models.kp_gru import KPGRU, kp_gru_loss, supervision_weights, teacher_forcing_p

__all__ = ["KPGRUTrainConfig", "KP_GRU_FORMAT", "KP_GRU_LAST_FORMAT", "train_kp_gru", "load_kp_gru",
           "kp_gru_data", "add_kp_gru_arguments", "run_kp_gru"]

KP_GRU_FORMAT = "humomo.kp_gru/1"
KP_GRU_LAST_FORMAT = "humomo.kp_gru.last/1"
_CSV = ["epoch", "teacher_forcing_p", "train_loss", "val_loss", "val_label_acc", "val_duration_acc", "seconds"]


@dataclass
class KPGRUTrainConfig:
    """The training recipe (module docstring). ``schedule_epochs``: the epoch count the
    scheduled-sampling schedule is defined over (the original's 100)."""

    dataset: str = "h36m"
    epochs: int = 100
    batch_size: int = 64
    lr: float = 1e-4
    weight_decay: float = 0.01
    seed: int = 0
    hidden_size: int = 512
    logit_noise: float = 0.1
    duration_weight: float = 0.1
    hard_label_weight: float | None = None  # None: 0 for h36m, 1 for cmu (the pretrained args)
    ss_k: float = 10.0
    ss_offset: float = 5.0
    schedule_epochs: int = 100
    threads: int | None = None
    progress: bool = True
    max_minutes: float | None = None
    bf16: bool = False
    tokens: str = "keyposes"
    token_step: int = NAIVE_STEP
    extra: dict[str, Any] = field(default_factory=dict)

    RESUMABLE = ("threads", "progress", "max_minutes")

    def __post_init__(self) -> None:
        if self.dataset not in ("h36m", "cmu"):
            raise ValueError(f"dataset: expected 'h36m' or 'cmu', got {self.dataset!r}")
        for name in ("epochs", "batch_size", "hidden_size", "schedule_epochs"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{name}: must be an integer >= 1, got {v!r}")
        for name in ("lr", "weight_decay", "logit_noise", "duration_weight", "ss_k"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"{name}: must be a finite number >= 0, got {v!r}")
        if self.lr <= 0:
            raise ValueError(f"lr: must be > 0, got {self.lr!r}")
        if self.hard_label_weight is None:
            self.hard_label_weight = 1.0 if self.dataset == "cmu" else 0.0
        if self.tokens not in TOKEN_SCHEMES:
            raise ValueError(f"tokens: expected one of {list(TOKEN_SCHEMES)}, got {self.tokens!r}")
        if isinstance(self.token_step, bool) or not isinstance(self.token_step, int) or self.token_step < 1:
            raise ValueError(f"token_step: must be an integer >= 1, got {self.token_step!r}")
        if self.max_minutes is not None and not (self.max_minutes > 0):
            raise ValueError(f"max_minutes: must be > 0, got {self.max_minutes!r}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def teacher_forcing(self, epoch: int) -> float:
        """Teacher-forcing probability of 0-based ``epoch`` (the schedule stretched to ``epochs``)."""
        e = int(epoch * self.schedule_epochs / self.epochs)
        return teacher_forcing_p(e, self.ss_k, self.ss_offset)


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


#: File of a run's own centres (the Table 5.6 ablations fit theirs into the run folder).
RUN_CENTRES = "centres.npz"


def _scheme_centres(path: Path, train: dict[Any, np.ndarray], dataset: str, tokens: str, step: int,
                    say) -> tuple[np.ndarray, dict[str, Any]]:
    """The centres of an ablation scheme: ``path`` if it exists (checked against the scheme), else
    fitted on the training sequences' token frames as the shipped ones are (seed 0, 10 restarts)
    and written there."""
    if not path.exists():
        say(f"fitting the {tokens} centres of {dataset} into {path} (k-means, 10 restarts)")
        subjects = list(H36M_TRAIN_SUBJECTS) if dataset == "h36m" else ["train"]
        c, meta = fit_clusters(list(train.values()), dataset, seed=0, n_init=10, subjects=subjects, scheme=tokens,
                               step=step, extra_meta={"created_by": "humomo train kp-gru --tokens " + tokens,
                                                      "training_files": [str(k) for k in train]})
        save_centres(path, c, meta)
    c, meta = load_centres(path, dataset=dataset)
    held = meta.get("tokens", "keyposes")
    if held != tokens or (tokens.startswith("naive") and meta.get("step") != step):
        raise ValueError(f"centres: {path} holds {held} centres (step {meta.get('step')}), not {tokens} (step {step})")
    return c, meta


def kp_gru_data(root: str | Path, dataset: str, *, tokens: str = "keyposes", step: int = NAIVE_STEP,
                centres_path: str | Path | None = None,
                log=None) -> tuple[TokenWindows, TokenWindows, np.ndarray, dict[str, Any]]:
    """(train windows, validation windows, centres (K, D), provenance) of ``dataset``.

    ``tokens`` (:data:`~humomo.data.keypose_tokens.TOKEN_SCHEMES`): how token frames are chosen,
    Table 5.6's ablations; anything but ``"keyposes"`` needs ``centres_path``, the scheme's own
    centres (fitted there on first use, see :func:`_scheme_centres`)."""
    say = log or (lambda s: print(s, file=sys.stderr))
    if dataset == "h36m":
        train = training_sequences(root, "h36m")
        val = training_sequences(root, "h36m", subjects=("S11",))
    else:
        train = training_sequences(root, "cmu")
        allf = training_sequences(root, "cmu", val_files=())
        val = {k: v for k, v in allf.items() if k[2] in set(CMU_VAL_FILES)}
    if tokens == "keyposes" and centres_path is None:
        cpath = shipped_centres_path(dataset)
        centres, meta = load_shipped_centres(dataset)
    else:
        if centres_path is None:
            raise ValueError(f"tokens: the {tokens!r} scheme needs its own centres (centres_path)")
        cpath = Path(centres_path)
        centres, meta = _scheme_centres(cpath, train, dataset, tokens, step, say)
    tw = training_windows(train, centres, dataset=dataset, scheme=tokens, step=step)
    vw = training_windows(val, centres, dataset=dataset, scheme=tokens, step=step)
    prov = {"centres": cpath.name, "centres_sha256": _sha256(cpath),
            "train_sequences": len(train), "val_sequences": len(val), "train_windows": len(tw), "val_windows": len(vw),
            "train_keys": [str(k) for k in train], "val_keys": [str(k) for k in val],
            "clusters": int(meta["clusters"]), "tokens": tokens, "token_step": step}
    if cpath != shipped_centres_path(dataset):
        prov["centres_array"] = torch.from_numpy(np.asarray(centres, dtype=np.float32))
    return tw, vw, centres, prov


def _tensors(w: TokenWindows, rows: np.ndarray) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    d, f, lab = w.batch(rows)
    dur = np.asarray(duration_targets(f), dtype=np.float32)
    return torch.from_numpy(d), torch.from_numpy(dur), torch.from_numpy(lab)


def _loss(model: KPGRU, w: TokenWindows, rows: np.ndarray, cfg: KPGRUTrainConfig, p: float, noise: float,
          g: torch.Generator | None) -> tuple[torch.Tensor, Any]:
    dist, dur, lab = _tensors(w, rows)
    o = w.observed
    out = model((dist[:, :o], dur[:, :o]), (dist[:, o:], dur[:, o:]), teacher_forcing_p=p, logit_noise=noise,
                generator=g)
    S = out.label_logits.shape[1]
    loss = kp_gru_loss(out.label_logits, out.duration_logits, dist[:, 1:], dur[:, 1:],
                       step_weights=supervision_weights(S, o), duration_weight=cfg.duration_weight,
                       hard_label_weight=float(cfg.hard_label_weight))
    return loss, (out, lab, dur)


@torch.no_grad()
def _validate(model: KPGRU, w: TokenWindows, cfg: KPGRUTrainConfig, batch: int = 256) -> dict[str, float]:
    """Free-running validation (teacher forcing 0, no noise): loss per window, top-1 accuracy of
    the future labels and duration classes."""
    model.eval()
    tot, n, hit_l, hit_d, m = 0.0, 0, 0, 0, 0
    o = w.observed
    for s in range(0, len(w), batch):
        rows = np.arange(s, min(s + batch, len(w)))
        loss, (out, lab, dur) = _loss(model, w, rows, cfg, 0.0, 0.0, None)
        tot += float(loss) * rows.size
        n += rows.size
        fut = slice(o - 1, None)  # steps predicting the future keyposes
        hit_l += int((out.label_logits[:, fut].argmax(-1) == lab[:, o:]).sum())
        hit_d += int((out.duration_logits[:, fut].argmax(-1) == dur[:, o:].argmax(-1)).sum())
        m += lab[:, o:].numel()
    model.train()
    return {"val_loss": tot / n, "val_label_acc": hit_l / m, "val_duration_acc": hit_d / m}


def _write_csv(path: Path, rows: list[dict[str, float]]) -> None:
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=_CSV, extrasaction="ignore")
        wr.writeheader()
        wr.writerows(rows)
    tmp.replace(path)


def train_kp_gru(root: str | Path, out_dir: str | Path, cfg: KPGRUTrainConfig, *, resume: bool = False,
                 log=None) -> dict[str, Any]:
    """Train into ``out_dir`` (module docstring). Returns a summary dict (best epoch, validation
    scores, seconds, whether the run finished all epochs)."""
    say = log or (lambda s: print(s, file=sys.stderr))
    t_start = time.perf_counter()
    out = Path(out_dir)
    last, best_path, csv_path = out / "last.pt", out / "best.pt", out / "log.csv"
    if not resume and last.exists():
        raise ValueError(f"out: {out} already holds a kp-gru run; pass --resume to continue it, or choose another folder")
    if resume and not last.exists():
        raise FileNotFoundError(f"resume: no checkpoint {last} to resume from")
    if cfg.threads is not None:
        torch.set_num_threads(cfg.threads)
    out.mkdir(parents=True, exist_ok=True)
    own = cfg.tokens != "keyposes"
    tw, vw, centres, prov = kp_gru_data(root, cfg.dataset, tokens=cfg.tokens, step=cfg.token_step,
                                        centres_path=out / RUN_CENTRES if own else None, log=say)
    torch.manual_seed(cfg.seed)
    model = KPGRU(tw.clusters, cfg.hidden_size, centres=centres)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    start, history = 0, []
    best: dict[str, Any] = {"epoch": 0, "val_loss": math.inf, "state": None}
    if resume:
        ck = read_torch_checkpoint(last, (KP_GRU_LAST_FORMAT,), KP_GRU_LAST_FORMAT)
        now = cfg.to_dict()
        was = {**KPGRUTrainConfig(dataset=cfg.dataset).to_dict(), **ck["config"]}  # keys added later: defaults
        diff = [k for k in now if k not in KPGRUTrainConfig.RESUMABLE and was.get(k) != now[k]]
        if diff:
            raise ValueError("resume: the configuration differs from the checkpoint's ("
                             + ", ".join(f"{k}: {ck['config'].get(k)!r} vs {now[k]!r}" for k in diff) + ")")
        if ck["provenance"]["centres_sha256"] != prov["centres_sha256"]:
            raise ValueError(f"resume: the centres ({prov['centres']}) changed since the checkpoint was written")
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["optimizer"])
        start, history, best = int(ck["epoch"]), list(ck["history"]), dict(ck["best"])
        say(f"resuming {out} at epoch {start + 1}")
    def save_last(epoch: int) -> None:
        save_atomic({"format": KP_GRU_LAST_FORMAT, "model": model.state_dict(), "optimizer": opt.state_dict(),
                     "epoch": epoch, "history": history, "best": best, "config": cfg.to_dict(),
                     "provenance": prov, "torch": str(torch.__version__)}, last)

    steps = len(tw) // cfg.batch_size
    if steps == 0:
        raise ValueError(f"batch_size: {cfg.batch_size} > {len(tw)} training windows")
    if not resume:
        save_last(0)  # the initial weights: a run stopped before its first epoch resumes exactly
    n_par = sum(p.numel() for p in model.parameters())
    say(f"KP-GRU {cfg.dataset} ({n_par:,} parameters, K = {tw.clusters}): {len(tw)} training windows of "
        f"{prov['train_sequences']} sequences, {len(vw)} validation windows; {steps} steps x {cfg.batch_size} per "
        f"epoch, epochs {start + 1}..{cfg.epochs}, {torch.get_num_threads()} thread(s)")
    bar = None
    if cfg.progress:
        from tqdm import tqdm

        bar = tqdm(total=cfg.epochs, initial=start, desc=f"kp-gru {cfg.dataset}", unit="epoch", dynamic_ncols=True)
    finished = True
    try:
        for epoch in range(start, cfg.epochs):
            if cfg.max_minutes is not None and (time.perf_counter() - t_start) / 60 > cfg.max_minutes:
                finished = False
                say(f"--max-minutes {cfg.max_minutes:g} reached after {epoch} epochs; rerun with --resume")
                break
            t0 = time.perf_counter()
            p = cfg.teacher_forcing(epoch)
            rng = np.random.default_rng([cfg.seed, epoch])
            g = torch.Generator().manual_seed(int(rng.integers(2**62)))
            order = rng.permutation(len(tw))[: steps * cfg.batch_size].reshape(steps, cfg.batch_size)
            model.train()
            tot = 0.0
            for s in range(steps):
                with torch.autocast("cpu", dtype=torch.bfloat16, enabled=cfg.bf16):
                    loss, _ = _loss(model, tw, order[s], cfg, p, cfg.logit_noise, g)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                v = float(loss.detach())
                if not math.isfinite(v):
                    raise FloatingPointError(f"training loss is {v} at epoch {epoch + 1}, step {s + 1}")
                tot += v
            row = {"epoch": epoch + 1, "teacher_forcing_p": p, "train_loss": tot / steps, **_validate(model, vw, cfg)}
            row["seconds"] = time.perf_counter() - t0
            history.append(row)
            if row["val_label_acc"] > best.get("val_label_acc", -1.0):
                best = {"epoch": epoch + 1, "val_loss": row["val_loss"], "val_label_acc": row["val_label_acc"],
                        "val_duration_acc": row["val_duration_acc"], "state": copy.deepcopy(model.state_dict())}
                save_atomic(_best_dict(model, best, cfg, prov, history), best_path)
            save_last(epoch + 1)
            _write_csv(csv_path, history)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(loss=f"{row['train_loss']:.2f}", val=f"{row['val_loss']:.2f}",
                                acc=f"{row['val_label_acc']:.3f}", p=f"{p:.2f}")
            else:
                say(f"epoch {epoch + 1}/{cfg.epochs}: p {p:.3f} train {row['train_loss']:.3f} val {row['val_loss']:.3f} "
                    f"label acc {row['val_label_acc']:.3f} duration acc {row['val_duration_acc']:.3f} | "
                    f"{row['seconds']:.0f} s")
    finally:
        if bar is not None:
            bar.close()
    return {"out": str(out), "best_epoch": best["epoch"], "val_loss": best["val_loss"],
            "val_label_acc": best.get("val_label_acc"), "epochs_done": len(history), "finished": finished,
            "seconds_this_session": time.perf_counter() - t_start}


def _best_dict(model: KPGRU, best: dict[str, Any], cfg: KPGRUTrainConfig, prov: dict[str, Any],
               history: list[dict[str, float]]) -> dict[str, Any]:
    return {"format": KP_GRU_FORMAT, "hparams": dict(model.hparams), "model": best["state"], "epoch": best["epoch"],
            "val": {k: best[k] for k in ("val_loss", "val_label_acc", "val_duration_acc")},
            "config": cfg.to_dict(), "provenance": prov, "history": list(history), "torch": str(torch.__version__)}


def kp_gru_centres(ck: dict[str, Any], where: str | Path) -> np.ndarray:
    """The centres a KP-GRU checkpoint was trained with: the ones stored in it (a Table 5.6
    ablation's own), else the shipped ones of its dataset, checked by sha256."""
    prov = ck["provenance"]
    if "centres_array" in prov:
        c = np.asarray(prov["centres_array"], dtype=np.float64)
        if c.ndim != 2 or c.shape[0] != int(prov["clusters"]) or not np.isfinite(c).all():
            raise ValueError(f"checkpoint: {where} holds malformed centres of shape {c.shape}")
        return c
    dataset = ck["config"]["dataset"]
    if _sha256(shipped_centres_path(dataset)) != prov["centres_sha256"]:
        raise ValueError(f"checkpoint: {where} was trained with other centres than the shipped {dataset} ones")
    return load_shipped_centres(dataset)[0]


def load_kp_gru(path: str | Path) -> tuple[KPGRU, dict[str, Any]]:
    """The KP-GRU (eval mode, with the centres it was trained with) and metadata of ``best.pt`` (or
    of ``last.pt``: the latest epoch's weights, its validation scores from the history); the
    metadata's ``centres`` are those centres (K, D) mm."""
    p = Path(path)
    ck = read_torch_checkpoint(p, (KP_GRU_FORMAT, KP_GRU_LAST_FORMAT),
                               f"{KP_GRU_FORMAT} (best.pt or last.pt of `humomo train kp-gru`)")
    if ck["format"] == KP_GRU_LAST_FORMAT:  # the latest epoch's weights, as a best.pt would hold them
        h = ck["history"][-1] if ck["history"] else {}
        ck = {**ck, "format": KP_GRU_FORMAT, "hparams": {"clusters": ck["provenance"]["clusters"],
                                                          "hidden_size": ck["config"]["hidden_size"],
                                                          "temperature": TEMPERATURE},
              "val": {k: h.get(k, float("nan")) for k in ("val_loss", "val_label_acc", "val_duration_acc")}}
    centres = kp_gru_centres(ck, p)
    h = ck["hparams"]
    model = KPGRU(h["clusters"], h["hidden_size"], centres=centres, temperature=h["temperature"])
    model.load_state_dict(ck["model"])
    model.eval()
    return model, {**{k: v for k, v in ck.items() if k != "model"}, "centres": centres}


def add_kp_gru_arguments(p: argparse.ArgumentParser) -> None:
    d = KPGRUTrainConfig()
    p.add_argument("--dataset", required=True, choices=["h36m", "cmu"])
    p.add_argument("--data", required=True, help="the release folder (../shared/data/h36m or ../shared/data/cmu)")
    p.add_argument("--out", required=True, help="run folder (keep it outside the git tree)")
    p.add_argument("--epochs", type=int, default=d.epochs)
    p.add_argument("--batch-size", type=int, default=d.batch_size)
    p.add_argument("--lr", type=float, default=d.lr)
    p.add_argument("--weight-decay", type=float, default=d.weight_decay)
    p.add_argument("--hidden-size", type=int, default=d.hidden_size)
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--max-minutes", type=float, default=None, help="stop after the epoch passing this wall time")
    p.add_argument("--bf16", action="store_true", help="bf16 autocast for the training steps (validation in fp32)")
    p.add_argument("--tokens", default=d.tokens, choices=list(TOKEN_SCHEMES),
                   help="token frames (thesis Table 5.6): keyposes (the thesis' method, shipped centres), naive "
                        "(every --token-step frames), naive-pruned, every-pose; the ablations fit their own centres "
                        f"into OUT/{RUN_CENTRES}")
    p.add_argument("--token-step", type=int, default=d.token_step, help="frames between naive tokens (15)")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--resume", action="store_true", help="continue OUT/last.pt")


def run_kp_gru(a: argparse.Namespace) -> dict[str, Any]:
    data = Path(a.data)
    if not data.exists():
        raise FileNotFoundError(f"--data: {data} does not exist")
    if a.bf16:
        from humomo._machine import warn_if_bf16_is_slow

        warn_if_bf16_is_slow()
    cfg = KPGRUTrainConfig(dataset=a.dataset, epochs=a.epochs, batch_size=a.batch_size, lr=a.lr,
                           weight_decay=a.weight_decay, hidden_size=a.hidden_size, seed=a.seed, threads=a.threads,
                           progress=not a.no_progress, max_minutes=a.max_minutes, bf16=a.bf16, tokens=a.tokens,
                           token_step=a.token_step)
    res = train_kp_gru(data, a.out, cfg, resume=a.resume)
    print(f"kp-gru {a.dataset}: best epoch {res['best_epoch']} (val loss {res['val_loss']:.3f}, future label top-1 "
          f"{res['val_label_acc']}); {res['epochs_done']} epochs done, finished: {res['finished']}")
    return res


def export_kp_gru(checkpoint: str | Path, out: str | Path, *, name: str | None = None, quantize: bool = False) -> Path:
    """Export ``best.pt`` (or any ``humomo.kp_gru/1`` checkpoint) to the sampler's ONNX
    (:func:`humomo.export.export_kp_gru_onnx`), with the training epoch and validation scores in
    the metadata; ``quantize``: int8 weights (see :func:`humomo.export.export_kp_gru_onnx`)."""
    from ..export import export_kp_gru_onnx

    model, meta = load_kp_gru(checkpoint)
    dataset = meta["config"]["dataset"]
    centres = meta["centres"]
    out = Path(out)
    extra = {"humomo.epoch": str(meta["epoch"]), "humomo.val_label_acc": f"{meta['val']['val_label_acc']:.4f}",
             "humomo.centres_file": meta["provenance"]["centres"]}
    tokens = meta["config"].get("tokens", "keyposes")
    if tokens != "keyposes":  # older exports (and readers) know keyposes only: the key is written when it matters
        extra["humomo.tokens"] = tokens
        extra["humomo.token_step"] = str(meta["config"]["token_step"])
    return export_kp_gru_onnx(model, out, dataset=dataset, centres=centres, name=name or out.stem, quantize=quantize,
                              metadata=extra)
