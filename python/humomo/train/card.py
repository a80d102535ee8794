"""Model cards for exported prediction models: what the model is, what it was trained on, how,
and how well it does, all computed from the ONNX file, its run folder and the data.

``python -m humomo.train card --model M.onnx --run runs/NAME --data ROOT [--out M.md]``

The card is measured, not written by hand: the scores come from running the exported file
through the Rust runtime (:func:`humomo.eval.shortterm.evaluate_onnx`) on the test protocol(s)
of its dataset (Human3.6M: SRNN 8-window and 256-window; CMU-Mocap: LTD's), with the
zero-velocity baseline on the same windows; the parity line compares the run's ``best.pt`` in
torch with the file on those windows; the learning curve is the run's ``log.csv``.
"""

from __future__ import annotations

import csv
import hashlib
import os
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["model_card", "training_command"]

_DATA_NAMES = {"h36m": "Human3.6M", "cmu": "CMU-Mocap"}


def training_command(config: dict[str, Any], data_root: str, out: str) -> str:
    """The ``python -m humomo train shortterm`` command that reproduces a run's configuration."""
    kw = config.get("model_kwargs") or {}
    parts = ["python -m humomo train shortterm", f"--model {config['model']}"]
    if config.get("dataset", "h36m") != "h36m":
        parts.append(f"--dataset {config['dataset']}")
    parts += [f"--data {data_root}", f"--output-n {config['output_n']}", f"--out {out}",
              f"--epochs {config['epochs']}"]
    if config.get("steps_per_epoch") is not None:
        parts.append(f"--steps-per-epoch {config['steps_per_epoch']}")
    parts += [f"--batch-size {config['batch_size']}", f"--lr {config['lr']:g}", f"--seed {config['seed']}"]
    if config.get("threads") is not None:
        parts.append(f"--threads {config['threads']}")
    if config.get("val_stride", 10) != 10:
        parts.append(f"--val-stride {config['val_stride']}")
    if config.get("max_val_windows") is not None:
        parts.append(f"--max-val-windows {config['max_val_windows']}")
    if "kernels" in kw and kw["kernels"] != "tim":
        parts.append(f"--kernels {kw['kernels']}")
    if "num_stage" in kw:
        parts.append(f"--num-stage {kw['num_stage']}")
    if config.get("checkpoint_every"):
        parts.append(f"--checkpoint-every {config['checkpoint_every']}")
    if config.get("schedule", "step") != "step":
        parts.append(f"--schedule {config['schedule']}")
    if config.get("warmup_steps"):
        parts.append(f"--warmup-steps {config['warmup_steps']}")
    if config.get("bf16"):
        parts.append("--bf16")
    lines, line = [], ""
    for p in parts:
        if len(line) + len(p) + 1 > 100:
            lines.append(line)
            line = "    " + p
        else:
            line = f"{line} {p}" if line else p
    lines.append(line)
    return " \\\n".join(lines)


def _schedule_text(cfg: dict[str, Any]) -> str:
    kind = cfg.get("schedule", "step")
    warm = f", {cfg['warmup_steps']} warm-up steps" if cfg.get("warmup_steps") else ""
    if kind == "step":
        return f"x{cfg['lr_gamma']:g} every {cfg['lr_every']} epochs"
    if kind == "step-compressed":
        return f"x{cfg['lr_gamma']:g} every {cfg['lr_every']} recipe epochs, the recipe's decay compressed into the run{warm}"
    return f"{kind} to zero over the run{warm}"


def _pieces(last: Path) -> list[dict[str, Any]]:
    """The pieces a run was trained in (its ``last.pt``; empty for runs written before pieces were kept)."""
    if not last.exists():
        return []
    from .._checkpoint import _read_checkpoint

    return [dict(p) for p in _read_checkpoint(last).get("pieces", [])]


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _zero_velocity(output_n: int):
    return lambda past: np.repeat(past[:, -1:], output_n, axis=1)


def model_card(model: str | os.PathLike[str], run: str | os.PathLike[str], data: str | os.PathLike[str],
               *, note: str | None = None) -> str:
    """The Markdown card of the exported ``model`` trained in the run folder ``run``."""
    import torch

    from ..eval.shortterm import evaluate, evaluate_onnx, test_motionset
    from ..export import onnx_metadata
    from ..models import count_parameters, predict_future
    from .loop import load_checkpoint
    from .shortterm import RECIPES

    model, run, data = Path(model), Path(run), Path(data)
    meta = onnx_metadata(model)
    torch_model, ck = load_checkpoint(run / "best.pt")
    cfg, info = ck["config"], ck.get("data") or {}
    dataset = cfg.get("dataset", "h36m")
    name = meta.get("humomo.name", model.stem)
    t_in, t_out, joints = int(meta["humomo.input_frames"]), int(meta["humomo.output_frames"]), int(meta["humomo.joints"])
    history = list(csv.DictReader(open(run / "log.csv")))
    steps_done = sum(int(r["steps"]) for r in history)
    recipe_epochs = RECIPES.get(cfg["model"], {}).get("epochs", 50)
    recipe_steps = recipe_epochs * (int(info.get("train_windows", 0)) // int(cfg["batch_size"]))
    seconds = sum(float(r["seconds"]) for r in history)
    pieces = _pieces(run / "last.pt")
    protocols = ["srnn", "256"] if dataset == "h36m" else ["cmu"]

    tests = test_motionset(data, protocols[0])  # every protocol of a dataset draws from the same sequences
    results = {p: evaluate_onnx(model, tests, protocol=p, name=f"{name} (this file)") for p in protocols}
    zero = {p: evaluate(_zero_velocity(t_out), tests, protocol=p, input_n=t_in, output_n=t_out, name="zero velocity")
            for p in protocols}
    first = results[protocols[0]]
    ws = first.windowset
    with torch.no_grad():
        ref = predict_future(torch_model, torch.from_numpy(first.inputs)).numpy()
    parity = float(np.abs(first.predictions - ref).max())
    reach = float(np.abs(first.inputs).max())  # float32 step at that magnitude: 2 ** (exponent - 23)
    ulp = float(np.spacing(np.float32(reach)))

    frac = steps_done / recipe_steps if recipe_steps else float("nan")
    L: list[str] = [f"# Model card: `{model.name}`", ""]
    if frac < 0.5:
        L += [f"> **Under-trained CPU model.** {steps_done:,} optimiser steps of batch {cfg['batch_size']} "
              f"({100 * frac:.1f} % of the published {recipe_epochs}-epoch recipe's {recipe_steps:,}), "
              f"{seconds / 60:.0f} minutes of training on a 2-core CPU. Compare its scores below with the published "
              "ones before relying on it.", ""]
    if note:
        L += [note, ""]
    L += ["| | |", "|---|---|",
          f"| Model | `humomo.models` {ck['model_name']} {ck['hparams']}: {count_parameters(torch_model):,} parameters |",
          f"| Task | {_DATA_NAMES[dataset]} prediction: {t_in} observed frames -> {t_out} future frames"
          f"{' (60 fps, labelled in 25 fps ms as LTD)' if dataset == 'cmu' else ' at 25 fps'} |",
          f"| ONNX | {model.stat().st_size / 1e6:.1f} MB, sha256 `{_sha256(model)}` |",
          f"| Input `past` | `(batch, {t_in}, {3 * joints})` float32: the {joints} joints of "
          f"`{meta.get('humomo.joint_set', 'humomo.kinematics.H36M_USED_22')}` x (x, y, z), mm, root-centred |",
          f"| Output `future` | `(batch, {t_out}, {3 * joints})` float32, mm |",
          "| Metadata | " + ", ".join(f"`{k}={v}`" for k, v in sorted(meta.items())) + " |",
          f"| Parity | Rust runtime vs torch (`best.pt`) on the {len(ws)} test windows of protocol "
          f"'{protocols[0]}': max difference {parity:.1e} mm (the inputs reach {reach:,.0f} mm from the root, where "
          f"one float32 step is {ulp:.1e} mm) |", ""]
    L += ["## Data", ""]
    if dataset == "h36m":
        L += [f"Human3.6M exp-map release at `{info.get('root')}`, mode \"{info.get('mode')}\". Training: "
              f"{', '.join(info.get('train_subjects', []))} ({info.get('train_sequences')} sequences, "
              f"{info.get('train_frames'):,} frames, {info.get('train_windows'):,} stride-1 windows). Validation: "
              f"{', '.join(info.get('val_subjects', []))}, every {info.get('val_stride')}th window, "
              f"{info.get('val_windows')} of them. Test: S5. Copies of S5 test sequences in the release, kept as the "
              f"originals train: {', '.join(info.get('duplicates_of_test', [])) or 'none'}.", ""]
    else:
        L += [f"CMU-Mocap exp-map release at `{info.get('root')}`, read at 60 fps (every other row, as LTD). Training: "
              f"the train split without files _5 ({info.get('train_sequences')} sequences, {info.get('train_frames'):,} "
              f"frames, {info.get('train_windows'):,} stride-1 windows); validation: the files _5 "
              f"({info.get('val_sequences')} sequences, every {info.get('val_stride')}th window, {info.get('val_windows')} "
              "of them). Test: the test split (LTD's 8 windows per file). The release here has no training file for "
              "washwindow (its test score is out-of-distribution) and no test file for basketball_signal and "
              "directing_traffic.", ""]
    L += ["## Training", "", "```", training_command(cfg, str(info.get("root", data)), str(run)),
          f"python -m humomo.train export --checkpoint {run}/best.pt --out {model} --name {name} --max-mb 20", "```", "",
          f"Adam lr {cfg['lr']:g} {_schedule_text(cfg)}, batch {cfg['batch_size']}, "
          f"{'bf16 autocast, ' if cfg.get('bf16') else ''}clip {cfg['max_norm']}, {cfg['epochs']} epochs of {cfg.get('steps_per_epoch') or 'all'} steps, seed "
          f"{cfg['seed']}, {cfg.get('threads')} thread(s), torch {ck.get('torch')}. Best epoch {ck.get('epoch')} "
          f"(validation mean {ck.get('val', float('nan')):.2f} mm). Training and validation time: {seconds:.0f} s "
          f"({seconds / 60:.1f} min; data loading excluded). {steps_done:,} optimiser steps in total.", ""]
    if pieces:
        total = sum(float(p.get("seconds", 0.0)) for p in pieces)
        L += [f"Trained in {len(pieces)} piece(s), {total / 60:.1f} min of wall time summed over them (data loading "
              "included; the longest piece " + f"{max(float(p.get('seconds', 0.0)) for p in pieces) / 60:.1f} min):", "",
              "| piece | started (UTC) | from epoch.step | to epoch.step | minutes | threads | CPU |",
              "|---:|---|---:|---:|---:|---:|---|"]
        for i, p in enumerate(pieces, 1):
            a, b = p.get("from", [0, 0]), p.get("to", [0, 0])
            L.append(f"| {i} | {p.get('started', '?')} | {a[0]}.{a[1]} | {b[0]}.{b[1]} | "
                     f"{float(p.get('seconds', 0.0)) / 60:.1f} | {p.get('threads', '?')} | {p.get('cpu', '?')} |")
        L.append("")
    hz = [k for k in history[0] if k.startswith("val_") and k.endswith("ms")]
    L += ["| epoch | train loss | " + " | ".join(h[4:] for h in hz) + " | val mean | lr |",
          "|---:|---:|" + "---:|" * len(hz) + "---:|---:|"]
    shown = history if len(history) <= 20 else [r for i, r in enumerate(history)
                                                 if i % max(1, len(history) // 15) == 0 or i == len(history) - 1]
    for r in shown:
        L.append(f"| {r['epoch']} | {float(r['train_loss']):.2f} | " + " | ".join(f"{float(r[h]):.1f}" for h in hz)
                 + f" | {float(r['val_mean']):.2f} | {float(r['lr']):.2e} |")
    if len(shown) < len(history):
        L.append(f"\n(every {max(1, len(history) // 15)}th epoch shown; all in `{run}/log.csv`)")
    L += ["", "## Scores", ""]
    for p in protocols:
        res, zv = results[p], zero[p]
        L += [f"`python -m humomo eval shortterm --model {model} --data {data} --protocol {p} --layout rows`", "",
              res.table(layout="rows"), "",
              "Zero velocity (last observed frame repeated) on the same windows, average over the same actions: "
              + " / ".join(f"{zv.average[h]:.1f}" for h in zv.horizons) + f" mm at {' / '.join(map(str, zv.horizons))} ms.",
              ""]
        if dataset == "h36m" and p == "srnn" and 1000 in res.horizons:
            four = [a for a in ("walking", "eating", "smoking", "discussion") if a in res.values]
            m = {h: float(np.mean([res.values[a][h] for a in four])) for h in (560, 1000)}
            L += [f"The thesis' long-term numbers are over walking, eating, smoking and discussion: 49.6 / 68.6 mm at "
                  f"560 / 1000 ms. Here, over {', '.join(four)} ({len(four)} of the 4; the others have no S5 data): "
                  f"**{m[560]:.1f} / {m[1000]:.1f} mm**.", ""]
    return "\n".join(L)
