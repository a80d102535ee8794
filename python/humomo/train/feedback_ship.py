"""Ship an exercise-feedback run: export it to ONNX and write its model card, measured.

``python -m humomo.train feedback-ship --run RUN --data ../shared/data/uiprmd --out DIR/NAME.onnx
[--tables RUN/tables.json] [--note TEXT]``

The card's scores come from the **exported file through the Rust runtime**
(``humomo._core.OnnxFeedback``, the path :mod:`humomo.feedback` serves) on the test subjects of
the run's own fold, never seen in training (the checkpoint was selected on the validation
subject): 20-way accuracy, the per-movement binary accuracy, and correction success by the
model's own classifier (the corrected output classified again, through Rust). The parity line
compares torch (``best.pt``) with the file on every test repetition. ``--tables`` adds the
independent judge's and the held-out 1-NN judge's numbers computed by
``benches/feedback_tables.py`` for the same run.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["ship_feedback", "training_command"]


def training_command(config: dict[str, Any], data_root: str, out: str) -> str:
    """The ``humomo train feedback`` command that reproduces a run's configuration."""
    mk = config.get("model_kwargs") or {}
    parts = ["humomo train feedback", f"--data {data_root}", f"--out {out}", f"--variant {config['variant']}",
             f"--dct {mk.get('dct', 'time')}", f"--protocol {config['protocol']}"]
    if config["protocol"] == "cross-subject":
        parts.append(f"--fold {config['fold']}")
    parts += [f"--epochs {config['epochs']}", f"--batch-size {config['batch_size']}", f"--lr {config['lr']:g}",
              f"--seed {config['seed']}"]
    if config.get("augment_yaw"):
        parts.append(f"--augment-yaw {config['augment_yaw']:g}")
    if config.get("augment_speed"):
        parts.append(f"--augment-speed {config['augment_speed']:g}")
    if config.get("guide_weight"):
        parts.append(f"--guide-weight {config['guide_weight']:g}")
    if config.get("guide_dropout"):
        parts.append("--guide-dropout")
    if config.get("threads") is not None:
        parts.append(f"--threads {config['threads']}")
    return " ".join(parts)


def ship_feedback(run: str | os.PathLike[str], data: str | os.PathLike[str], out: str | os.PathLike[str], *,
                  name: str | None = None, tables: str | os.PathLike[str] | None = None, note: str = "") -> Path:
    """Export ``run/best.pt`` to ``out`` (.onnx) and write the card ``out`` with ``.md``; returns
    the card's path. See the module docstring."""
    import torch

    from .. import _core
    from ..eval.feedback import CLASS_NAMES, binary_accuracy, class_accuracy, correct_class, class_movement
    from ..export import export_feedback_onnx
    from .._machine import cpu_description
    from .card import _sha256
    from .feedback import FeedbackConfig, load_feedback_checkpoint

    run, out = Path(run), Path(out)
    model, meta = load_feedback_checkpoint(run / "best.pt")
    cfg = FeedbackConfig.from_dict(meta["config"])
    name = name or out.stem
    export_feedback_onnx(model, out, name=name, metadata={
        "humomo.dataset": "UI-PRMD Kinect", "humomo.protocol": cfg.protocol,
        "humomo.train_subjects": ",".join(map(str, meta["data"]["train_subjects"])),
        "humomo.epoch": str(meta.get("epoch"))})
    t0 = time.perf_counter()
    data_ = cfg.load_data(data)
    test = data_.test
    fm = _core.OnnxFeedback(os.fspath(out))
    lps, succ, worst_lp, worst_mm = [], [], 0.0, 0.0
    torch.set_num_threads(1)
    for i in range(len(test)):
        L = int(test.lengths[i])
        x = np.ascontiguousarray(test.positions[i, :L], dtype=np.float32)
        lp, _, _, corrected = fm.assess(x)
        lps.append(lp)
        lp2, _, _, _ = fm.assess(corrected)
        succ.append(int(np.argmax(lp2)) == correct_class(class_movement(int(test.labels[i]))))
        with torch.no_grad():
            o = model(torch.from_numpy(x)[None])
        worst_lp = max(worst_lp, float(np.abs(lp - o.log_probs[0].numpy()).max()))
        worst_mm = max(worst_mm, float(np.abs(corrected - o.corrected[0].numpy()).max()))
    lps = np.stack(lps)
    y = np.asarray(test.labels)
    acc = class_accuracy(y, lps.argmax(1))
    binary = binary_accuracy(lps, y)
    ok = np.asarray(succ)
    success = float(np.mean([ok[y == c].mean() for c in np.unique(y)]))
    inc = y % 2 == 1
    success_inc = float(np.mean([ok[y == c].mean() for c in np.unique(y[inc])]))
    seconds = time.perf_counter() - t0
    hist = list(csv.DictReader(open(run / "log.csv")))
    train_s = sum(float(r["seconds"]) for r in hist)
    extra = json.loads(Path(tables).read_text()) if tables else {}

    def pct(v: float) -> str:
        return f"{100 * v:.1f} %"

    lines = [
        f"# {name}: exercise feedback on UI-PRMD Kinect (thesis chapter 6)",
        "",
        "The classifier + corrector GCN with the feedback module (`humomo.models.feedback.FeedbackGCN`, "
        f"variant `{cfg.variant}`, {model.hparams['dct']} DCT, {sum(p.numel() for p in model.parameters()):,} "
        "parameters), exported with `humomo.export.export_feedback_onnx` and served by `humomo.feedback` "
        "(ONNX Runtime from Rust; the time DCT in Rust)."
        + (f" Trained with classifier guidance of the corrector (weight {cfg.guide_weight:g}"
           + (", dropout on" if cfg.guide_dropout else "") + "; `humomo.train.feedback.guidance_loss`, not in "
           "the thesis): its own classifier's success is then the quantity trained for, so read the "
           "independent judge's." if cfg.guide_weight else ""),
        "",
        "## Data and split",
        "",
        "UI-PRMD, Kinect joints (22, mm, 30 fps), 10 movements x correct / incorrect = 20 classes, each "
        "repetition preprocessed by `humomo.data.skeletons.preprocess_repetition` (root at 0, template bones, "
        "facing +z, 5-frame median); each incorrect repetition paired with the same subject's correct "
        "repetition of the same movement at the smallest soft-DTW divergence (gamma 0.01).",
        "",
        f"- protocol: {cfg.protocol}" + (f", fold {cfg.fold}" if cfg.protocol == "cross-subject" else ""),
        f"- trained on subjects {meta['data']['train_subjects']} ({meta['data']['train_repetitions']} repetitions)",
        f"- checkpoint selected on subject(s) {meta['data']['val_subjects']} (validation loss): epoch "
        f"{meta.get('epoch')} of {cfg.epochs}",
        f"- scored on subjects {data_.info['test_subjects']} ({len(test)} repetitions), never read in training",
        "",
        "## Training",
        "",
        "```bash",
        training_command(cfg.to_dict(), "../shared/data/uiprmd", f"../runs/feedback/{run.name}"),
        "```",
        "",
        f"One piece (not resumed), {train_s / 60:.1f} min (summed epoch times of `log.csv`) on 1 CPU thread of the "
        "2-core training machine while other runs shared it; no GPU was lent to this task. Card written on: "
        f"{cpu_description()}.",
        "",
        "## Scores on the held-out test subjects (this file, through the Rust runtime)",
        "",
        "| metric | value | thesis (EC3D, Table 6.2) |",
        "|---|---:|---:|",
        f"| 20-way accuracy (macro over classes) | {pct(acc.macro)} | 90.9 % (11 classes) |",
        f"| per-movement correct / incorrect accuracy | {pct(binary['mean'])} | |",
        f"| correction success, own classifier, all repetitions | {pct(success)} | 94.2 % |",
        f"| correction success, own classifier, incorrect inputs only | {pct(success_inc)} | |",
    ]
    for key, label in (("judge_success_network", "correction success, independent judge (temporal CNN on real training repetitions)"),
                       ("judge_success_network_incorrect", "correction success, independent judge, incorrect inputs only"),
                       ("heldout_nn_network", "correction success, nearest real held-out repetition is correct"),
                       ("dtw_input_to_output", "soft-DTW divergence input -> output (m^2)"),
                       ("dtw_input_to_retrieval", "soft-DTW divergence input -> retrieval baseline (m^2)")):
        if key in extra:
            v = extra[key]
            lines.append(f"| {label} | {pct(v) if 'dtw' not in key else f'{v:.2f}'} | |")
    lines += [
        "",
        f"Per class (20-way accuracy): " + ", ".join(f"{CLASS_NAMES[c]} {100 * acc.per_class[c]:.0f}"
                                                      for c in range(len(CLASS_NAMES))) + ".",
        "",
        f"Parity, torch `best.pt` vs this file through Rust on the {len(test)} test repetitions: log-probabilities "
        f"within {worst_lp:.1e}, corrected joints within {worst_mm:.1e} mm. Scoring took {seconds:.0f} s.",
        "",
        "## Limits",
        "",
        "- UI-PRMD has one unnamed mistake per movement (performed on purpose by healthy people), so the "
        "classes are 'movement, correct or not', not EC3D's mistake types; the plain-words hints of "
        "`humomo.feedback` name what the correction changes most (`humomo.measures`), not a label.",
        "- Cross-subject accuracy varies much between folds (docs/RESULTS.md, issue 10, has all five folds "
        "and the ablations); this file is one fold's model.",
        "- Input must be the Kinect layout (22 joints, y up, mm); other skeletons need a joint map "
        "(`humomo.data.skeletons`).",
    ]
    if note:
        lines += ["", note]
    lines += ["", f"File: `{out.name}`, sha256 `{_sha256(out)}`, {out.stat().st_size / 1e6:.2f} MB."]
    card = out.with_suffix(".md")
    from .._atomic import save_atomic

    save_atomic(("\n".join(lines) + "\n").encode(), card, writer=lambda b, f: f.write(b))
    return card


def add_ship_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--run", required=True, help="a feedback run folder (best.pt, log.csv)")
    p.add_argument("--data", required=True, help="the UI-PRMD folder (shared/data/uiprmd)")
    p.add_argument("--out", required=True, help="the .onnx file to write (the card goes beside it, .md)")
    p.add_argument("--name", default=None, help="model name (default: the file stem)")
    p.add_argument("--tables", default=None, help="RUN/tables.json of benches/feedback_tables.py (judge numbers)")
    p.add_argument("--note", default="", help="a paragraph for the card")


def run_ship(a: argparse.Namespace) -> Path:
    card = ship_feedback(a.run, a.data, a.out, name=a.name, tables=a.tables, note=a.note)
    print(card.read_text())
    return card
