"""Write the model card of a shipped keypose model (issue 11): how it was trained, what it
scored, how fast it samples.

    python benches/keypose_card.py --run ../runs/longterm/kp-gru-h36m --model python/humomo/models_onnx/keypose-h36m.onnx \\
        --eval ../runs/longterm/eval-h36m.md [--speed ../runs/longterm/speed-h36m.md] [--pieces 1]

Reads the run's ``best.pt`` / ``last.pt`` / ``log.csv`` (training history, recipe, provenance),
the exported model's metadata and size, and the evaluation and speed tables written by
``humomo eval longterm --out`` and ``benches/longterm_sampling.py``; writes ``<model>.md``.
"""

from __future__ import annotations

import argparse
import hashlib
from pathlib import Path

import torch

from humomo._machine import cpu_description
from humomo.export import onnx_metadata


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--run", required=True)
    ap.add_argument("--model", required=True)
    ap.add_argument("--eval", default=None)
    ap.add_argument("--speed", default=None)
    ap.add_argument("--pieces", type=int, default=1, help="sessions the training took (resumed runs)")
    ap.add_argument("--selection", default=None, help="the selection table of benches/ship_longterm.py")
    a = ap.parse_args()
    run, model = Path(a.run), Path(a.model)
    best = torch.load(run / "best.pt", map_location="cpu", weights_only=True)
    last = torch.load(run / "last.pt", map_location="cpu", weights_only=True)
    meta = onnx_metadata(model)
    cfg, prov, hist = best["config"], best["provenance"], last["history"]
    secs = sum(r["seconds"] for r in hist)
    ds = cfg["dataset"]
    name = {"h36m": "Human3.6M", "cmu": "CMU-Mocap"}[ds]
    raw = model.read_bytes()
    lines = [
        f"# Keypose long-term model: `{model.name}` ({name})",
        "",
        "Samples many 5-second futures of a pose stream (thesis chapter 5): the past's keyposes become "
        "tokens, a KP-GRU samples the labels and durations of the next keyposes, the cluster centres are "
        "interpolated back to frames. Served from Rust: `humomo.longterm.load(" + repr(model.stem) + ").sample(past, "
        "n=100, seconds=5, temperature=0.3, seed=0)`, `humomo longterm --model " + model.stem + " --input past.npy "
        "--out futures.npy`.",
        "",
        "| | |",
        "|---|---|",
        f"| File | {len(raw):,} bytes, sha256 `{hashlib.sha256(raw).hexdigest()}` |",
        f"| Graph | one KP-GRU step: `labels (B, {meta['humomo.clusters']})`, `durations (B, 5)`, `hidden (3, B, "
        f"{meta['humomo.hidden']})` -> `label_logits`, `duration_logits`, `hidden_out` (opset 17) |",
        f"| Tokens | {meta['humomo.clusters']} k-means centres of `{prov['centres']}` (sha256 `{prov['centres_sha256'][:16]}...`, "
        f"card beside it), keypose threshold {meta['humomo.threshold']} mm, {meta['humomo.fps']} fps, "
        f"{meta['humomo.observed']} observed keyposes, token temperature {meta['humomo.token_temperature']} |",
        f"| Joints | `{meta['humomo.joint_set']}` of the {meta['humomo.skeleton_joints']}-joint skeleton, mm, root-centred, "
        "humomo FK axes (x, z, y) |",
        f"| Durations | classes decode to {meta['humomo.duration_frames']} frames when fed back; the synthesis uses "
        f"{meta['humomo.synth_frames']} (the original's evaluation: class 4 is interpolated over 16 frames) |",
        "",
        "## Training",
        "",
        "```",
        f".venv/bin/python -m humomo train kp-gru --dataset {ds} --data ../shared/data/{ds} --epochs {cfg['epochs']} "
        f"--out {run} --threads 1",
        "```",
        "",
        f"Data: {prov['train_windows']:,} training windows (7 observed + 12 future keyposes) of {prov['train_sequences']} "
        f"training sequences, {prov['val_windows']:,} validation windows of {prov['val_sequences']} validation sequences "
        f"({'S11' if ds == 'h36m' else 'the _5 files of the train split'}). Recipe: Adam lr {cfg['lr']:g}, weight decay "
        f"{cfg['weight_decay']:g}, batch {cfg['batch_size']}, KL + {cfg['duration_weight']:g} x duration"
        + (f" + {cfg['hard_label_weight']:g} x hard label CE" if cfg["hard_label_weight"] else "")
        + f", logit noise {cfg['logit_noise']:g}, scheduled sampling of the original stretched from "
        f"{cfg['schedule_epochs']} to {cfg['epochs']} epochs (teacher forcing {hist[0]['teacher_forcing_p']:.2f} -> "
        f"{hist[-1]['teacher_forcing_p']:.4f}).",
        "",
        f"Epochs run: {len(hist)} of {cfg['epochs']}, {secs / 60:.0f} min of training on one thread of a 2-core CPU "
        f"({cpu_description()}), shared with other runs; {a.pieces} piece(s) (session(s)). Shipped: epoch "
        f"{meta.get('humomo.epoch', '?')}, with int8 weights (`humomo.weights` = {meta.get('humomo.weights', 'float32')}). "
        f"The run's `best.pt` is epoch {best['epoch']}, the best validation top-1 accuracy of the 12 future labels "
        f"running free ({best['val']['val_label_acc']:.3f}); between it and the final epoch the original's criterion, "
        "validation MOAC, chose (`python benches/ship_longterm.py`):",
        "",
    ]
    if a.selection:
        lines += [Path(a.selection).read_text().strip(), ""]
    if a.eval:
        lines += ["## Scores (keypose protocol, `humomo eval longterm`)", "",
                  f"The MOAC columns use the classifier of `humomo train moac --dataset {ds}` "
                  "(`bash benches/train_longterm_models.sh moac`; not shipped, it retrains in 15-30 min); its "
                  "oracle row is its accuracy on the ground-truth futures. The futures are the linear "
                  "interpolation of the sampled keyposes (no GCN refiner).", "",
                  Path(a.eval).read_text().strip(), ""]
    if a.speed:
        lines += ["## Speed (`benches/longterm_sampling.py`)", "", Path(a.speed).read_text().strip(), ""]
    out = model.with_suffix(".md")
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
