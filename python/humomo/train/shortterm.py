"""Short-term Human3.6M prediction experiments: the published recipes, and the CLI glue.

:data:`RECIPES` holds each model's training recipe from its original code; the shared loop
(:mod:`humomo.train.loop`) runs them. ``python -m humomo.train shortterm ...`` starts from the
recipe and applies the command-line overrides (``--epochs``, ``--batch-size``,
``--steps-per-epoch``, ...), which is how a run is made to fit a small CPU machine; see
``docs/SHORTTERM.md`` for the schedule used here and every deviation from the recipes.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

from ..models import DEFAULT_INPUT_N, KERNEL_PRESETS, MODELS
from .loop import SCHEDULES, TrainConfig, TrainResult, load_training_data, train

__all__ = ["DEFAULT_RUNS_DIR", "RECIPES", "recipe", "add_shortterm_arguments", "config_from_args", "run_folder",
           "run_shortterm"]

#: Per-model training recipes of the originals (50 epochs of every stride-1 window).
RECIPES: dict[str, dict[str, Any]] = {
    # tileb1/motion-prediction-tim main_3d.py + utils/opt.py (inherited from LearnTrajDep):
    # Adam 5e-4, x0.96 every 2 epochs, 50 epochs, batch 16, clip 1, loss over all 20/35 frames.
    "tim-gcn": dict(epochs=50, batch_size=16, lr=5e-4, lr_gamma=0.96, lr_every=2, max_norm=1.0),
    # wei-mao-2019/LearnTrajDep main_3d.py: the same optimiser and schedule.
    "dct-gcn": dict(epochs=50, batch_size=16, lr=5e-4, lr_gamma=0.96, lr_every=2, max_norm=1.0),
    # dulucas/siMLPe exps/baseline_h36m: Adam 3e-4 (weight decay 1e-4), batch 256, no clipping,
    # position + velocity loss, random time reversal; lr 1e-5 after 30k of ~35k iterations.
    # Here: 60 epochs of ~570 steps, lr / 30 from epoch 51 on (StepDecay(1/30, every=51)).
    "simlpe": dict(epochs=60, batch_size=256, lr=3e-4, lr_gamma=1.0 / 30.0, lr_every=51, weight_decay=1e-4,
                   max_norm=None, velocity_weight=1.0, reverse_prob=0.5),
}


def recipe(model: str) -> dict[str, Any]:
    if model not in RECIPES:
        raise ValueError(f"model: unknown model {model!r}; expected one of {sorted(RECIPES)}")
    return dict(RECIPES[model])


def add_shortterm_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", required=True, choices=sorted(MODELS), help="model to train")
    p.add_argument("--data", required=True,
                   help="the release: npz file or folder (e.g. ../shared/data/h36m or ../shared/data/cmu)")
    p.add_argument("--dataset", default="h36m", choices=["h36m", "cmu"],
                   help="h36m: train S1,S6,S7,S8,S9, validate S11; cmu: train split at 60 fps, files _5 validate")
    p.add_argument("--out", default=None,
                   help="run folder (last.pt, best.pt, log.csv, srnn.md / cmu.md); an existing one needs --resume. "
                        "Default: RUNS-DIR/NAME, which is continued when it holds a run")
    p.add_argument("--name", default=None,
                   help="run name under --runs-dir when --out is not given (default: MODEL-DATASET-oOUTPUT_N[-SCHEDULE][-bf16])")
    p.add_argument("--runs-dir", default=None,
                   help=f"where named runs live (default: $HUMOMO_RUNS, else {DEFAULT_RUNS_DIR}); outside the work tree, "
                        "so that a run survives a checkout and is continued by the same command")
    p.add_argument("--output-n", type=int, default=10, help="predicted frames at 25 fps (10: 400 ms, 25: 1 s)")
    p.add_argument("--input-n", type=int, default=None, help="observed frames (default: 10, siMLPe 50)")
    p.add_argument("--epochs", type=int, default=None, help="epochs (recipe: 50, siMLPe 60)")
    p.add_argument("--batch-size", type=int, default=None, help="windows per step (recipe: 16, siMLPe 256)")
    p.add_argument("--steps-per-epoch", type=int, default=None,
                   help="optimiser steps per epoch, a fresh random subset of windows each epoch (default: a full pass)")
    p.add_argument("--lr", type=float, default=None, help="initial learning rate (recipe: 5e-4, siMLPe 3e-4)")
    p.add_argument("--schedule", default="step", choices=list(SCHEDULES),
                   help="learning rate: step (the recipe, x0.96 every 2 epochs), or annealed within the run's "
                        "epochs x steps: step-compressed (the recipe's 50-epoch decay squeezed into the run), cosine, "
                        "linear (both to zero)")
    p.add_argument("--warmup-steps", type=int, default=0, help="linear warm-up steps (annealed schedules only)")
    p.add_argument("--bf16", action="store_true", help="bf16 autocast of the forward pass (fp32 weights and Adam)")
    p.add_argument("--max-minutes", type=float, default=None,
                   help="end this piece of the run after this many minutes (checkpointed); the same command continues it")
    p.add_argument("--seed", type=int, default=0, help="seed of initialisation, dropout and batch order")
    p.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's choice)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last.pt")
    p.add_argument("--checkpoint-every", type=int, default=0,
                   help="also checkpoint every N steps inside an epoch (0: at epoch ends only)")
    p.add_argument("--val-stride", type=int, default=10, help="validation window stride")
    p.add_argument("--max-val-windows", type=int, default=None, help="cap on validation windows (evenly spaced)")
    p.add_argument("--data-mode", default="as released", choices=["as released", "clean"],
                   help="'clean' drops the training copies of S5 test sequences")
    p.add_argument("--actions", default=None, help="comma-separated actions (default: all of the dataset)")
    p.add_argument("--kernels", default=None, choices=sorted(KERNEL_PRESETS),
                   help="TIM-GCN bank preset (ablations of thesis Table 4.5)")
    p.add_argument("--num-stage", type=int, default=None, help="GC blocks (TIM-GCN, DCT-GCN; default 12)")
    p.add_argument("--no-eval", action="store_true",
                   help="skip the test evaluation of best.pt after training (SRNN protocol, or LTD's CMU protocol)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def config_from_args(a: argparse.Namespace) -> TrainConfig:
    r = recipe(a.model)
    for k in ("epochs", "batch_size", "lr"):
        v = getattr(a, k)
        if v is not None:
            r[k] = v
    kw: dict[str, Any] = {}
    if a.kernels is not None:
        if a.model != "tim-gcn":
            raise ValueError(f"--kernels: only for tim-gcn, not {a.model}")
        kw["kernels"] = a.kernels
    if a.num_stage is not None:
        if a.model == "simlpe":
            raise ValueError("--num-stage: not a siMLPe option")
        kw["num_stage"] = a.num_stage
    if a.bf16:
        from humomo._machine import warn_if_bf16_is_slow

        warn_if_bf16_is_slow()
    return TrainConfig(
        model=a.model, model_kwargs=kw, dataset=a.dataset, input_n=a.input_n if a.input_n is not None else DEFAULT_INPUT_N[a.model],
        output_n=a.output_n, steps_per_epoch=a.steps_per_epoch, seed=a.seed, threads=a.threads,
        checkpoint_every=a.checkpoint_every, val_stride=a.val_stride, max_val_windows=a.max_val_windows,
        progress=not a.no_progress, schedule=a.schedule, warmup_steps=a.warmup_steps, bf16=a.bf16, **r,
    )


#: Where named runs live unless ``$HUMOMO_RUNS`` or ``--runs-dir`` says otherwise.
DEFAULT_RUNS_DIR = "~/.cache/humomo/runs"


def run_folder(a: argparse.Namespace, cfg: TrainConfig) -> tuple[Path, bool]:
    """The run folder and whether to resume it: ``--out`` as given (resumed only with
    ``--resume``), else ``RUNS-DIR/NAME``, resumed when it holds a run."""
    if a.out is not None:
        if a.name is not None or a.runs_dir is not None:
            raise ValueError("--out: give either --out or --name / --runs-dir, not both")
        return Path(a.out), bool(a.resume)
    name = a.name
    if name is None:
        name = f"{cfg.model}-{cfg.dataset}-o{cfg.output_n}"
        if cfg.schedule != "step":
            name += f"-{cfg.schedule}"
        if cfg.bf16:
            name += "-bf16"
    if not name or "/" in name or "\\" in name or name in (".", ".."):
        raise ValueError(f"--name: expected a plain folder name, got {name!r}")
    root = Path(os.path.expanduser(a.runs_dir or os.environ.get("HUMOMO_RUNS") or DEFAULT_RUNS_DIR))
    out = root / name
    return out, (out / "last.pt").exists()


def run_shortterm(a: argparse.Namespace) -> TrainResult:
    """Train (or resume) as the CLI asks; then evaluate ``best.pt`` on the test protocol
    (Human3.6M: SRNN, ``srnn.md``; CMU: LTD's, ``cmu.md``, in the run folder) unless ``--no-eval``."""
    cfg = config_from_args(a)
    data_root = Path(a.data)
    if not data_root.exists():
        raise FileNotFoundError(f"--data: {data_root} does not exist")
    if a.max_minutes is not None and not a.max_minutes > 0:
        raise ValueError(f"--max-minutes: expected a positive number, got {a.max_minutes!r}")
    out, resume = run_folder(a, cfg)
    last = out / "last.pt"
    if resume and not last.exists():
        raise FileNotFoundError(f"--resume: no checkpoint {last} to resume from")
    if not resume and last.exists():
        raise ValueError(f"--out: {out} already holds a run ({last.name}); pass --resume to continue it, "
                         "or choose another folder")
    print(f"run folder: {out}" + (" (continuing it)" if resume and a.out is None else ""), flush=True)
    actions = [s.strip() for s in a.actions.split(",") if s.strip()] if a.actions else None
    data = load_training_data(data_root, input_n=cfg.input_n, output_n=cfg.output_n, dataset=cfg.dataset, mode=a.data_mode,
                              actions=actions, val_stride=cfg.val_stride, max_val_windows=cfg.max_val_windows)
    result = train(cfg, out, data=data, resume=resume, max_minutes=a.max_minutes)
    total = sum(float(p.get("seconds", 0.0)) for p in result.pieces)
    print(f"best epoch {result.best_epoch} (validation mean {result.best_val:.2f} mm); "
          f"{result.seconds:.0f} s this piece, {total / 60:.1f} min over {len(result.pieces)} piece(s); "
          f"checkpoints in {result.out_dir}")
    if not result.finished:
        print(f"not finished: run the same command again to continue {out}")
        return result
    if not a.no_eval and result.best.exists():
        from ..eval.shortterm import evaluate_checkpoint

        protocol = "srnn" if cfg.dataset == "h36m" else "cmu"
        res = evaluate_checkpoint(result.best, data_root, protocol=protocol)
        text = res.table()
        Path(os.fspath(result.out_dir), f"{protocol}.md").write_text(text + "\n")
        print(text)
    return result
