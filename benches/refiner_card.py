"""Export a keypose-refiner run and write its model card (issue 11).

    python benches/refiner_card.py --run ../runs/kp-refiner-h36m \\
        --out python/humomo/models_onnx/keypose/keypose-h36m-refiner.onnx [--eval ../runs/eval-refiner-h36m.md]

The card holds the recipe and provenance from ``best.pt``, the validation curve from its history,
the ONNX file's sha256, and (``--eval``) the tables of ``humomo eval longterm --refiner`` verbatim.
"""

from __future__ import annotations

import argparse
import hashlib
from pathlib import Path

from humomo._atomic import save_atomic
from humomo._machine import cpu_description
from humomo.train.kp_refiner import export_kp_refiner, load_kp_refiner


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--run", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--eval", default=None)
    ap.add_argument("--pieces", type=int, default=1, help="how many sessions the training took")
    a = ap.parse_args()
    run = Path(a.run)
    model, meta = load_kp_refiner(run / "best.pt")
    out = export_kp_refiner(run / "best.pt", a.out)
    cfg, prov, hist = meta["config"], meta["provenance"], meta["history"]
    if (run / "last.pt").is_file():  # the whole run's curve, not only up to the selected epoch
        hist = load_kp_refiner(run / "last.pt")[1]["history"]
    h = model.hparams
    secs = sum(r["seconds"] for r in hist)
    lines = [
        f"# {out.stem}",
        "",
        f"GCN refiner of the `keypose-{cfg['dataset']}` futures (thesis chapter 5, the original's optional "
        "`KP_Interpolator`): the sampler's piecewise-linear interpolation of the sampled cluster centres is mapped to "
        "motion learnt from real windows. Served from Rust (`humomo_infer::refiner`): "
        f"`humomo.longterm.load('keypose-{cfg['dataset']}', refiner=True)`, "
        f"`humomo longterm --model keypose-{cfg['dataset']} --refiner {out.stem} ...`.",
        "",
        "| | |",
        "|---|---|",
        f"| Model | `humomo.models.kp_refiner.KPRefiner`: {h['dims']} pose values as graph nodes, {h['frames']} frames "
        f"as features, hidden {h['hidden']}, {h['stages']} GC blocks, dropout {h['dropout']}, "
        f"{'residual (correction added to the input)' if h['residual'] else 'no residual'}; "
        f"{sum(p.numel() for p in model.parameters()):,} parameters (the original: hidden 512, 10 blocks) |",
        f"| Data | {prov['train_pairs']} training windows of 125 frames (stride {cfg['stride']}) of "
        f"{prov['train_sequences']} training sequences; {prov['val_pairs']} validation windows of "
        f"{prov['val_sequences']} sequences (Human3.6M S11; CMU the `_5` files); each window's input is the centre "
        "interpolation of its own keyposes" + (" with the sampler's timing (durations quantised to the decoded "
        "3 / 6 / 12 / 16 / 16 frames, the target resampled to match: `--quantised`)" if cfg.get("quantised") else
        " at their true durations") + " (`humomo.data.keypose_refiner`) |",
        f"| Centres | `{prov['centres']}` (sha256 {prov['centres_sha256'][:16]}...) |",
        f"| Loss | 0.1 MSE + 100 velocity MSE + 1e-6 bone (mm; the original's) |",
        f"| Recipe | Adam lr {cfg['lr']:g}, x0.1 from epoch {int(round(cfg['decay_at'] * cfg['epochs'])) + 1}, batch "
        f"{cfg['batch_size']}, {cfg['epochs']} epochs, seed {cfg['seed']}, {'bf16 autocast' if cfg['bf16'] else 'fp32'} |",
        f"| Selected | epoch {meta['epoch']} by validation MPJPE: {meta['val']['val_mpjpe']:.1f} mm over frames 2-125 "
        f"(the interpolation it refines: {meta['val']['val_mpjpe_input']:.1f} mm) |",
        f"| Training | {len(hist)} epochs in {secs / 60:.0f} min, {a.pieces} piece(s), one thread beside other runs; "
        f"{cpu_description()} |",
        f"| Command | `humomo train kp-refiner --dataset {cfg['dataset']} --data ../shared/data/{cfg['dataset']} --out RUN "
        f"--threads 1{' --bf16' if cfg['bf16'] else ''}{' --quantised' if cfg.get('quantised') else ''}`, then `python benches/refiner_card.py --run RUN --out {out}` |",
        f"| File | `{out.name}`, {out.stat().st_size / 1e6:.1f} MB, sha256 `{hashlib.sha256(out.read_bytes()).hexdigest()}` |",
        "",
        "Validation by epoch (mm):",
        "",
        "| epoch | train loss | val loss | val loss of the interpolation | val MPJPE | interpolation MPJPE |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    for r in hist:
        vi = r.get("val_loss_input")
        lines.append(f"| {r['epoch']} | {r['train_loss']:.0f} | {r['val_loss']:.0f} | "
                     f"{'-' if vi is None else f'{vi:.0f}'} | {r['val_mpjpe']:.2f} | {r['val_mpjpe_input']:.2f} |")
    if a.eval:
        lines += ["", "## On the keypose protocol's test windows (`humomo eval longterm --refiner`)", "",
                  Path(a.eval).read_text().strip()]
    save_atomic(("\n".join(lines) + "\n").encode(), out.with_suffix(".md"), writer=lambda b, f: f.write(b))
    print(f"wrote {out} and {out.with_suffix('.md')}")


if __name__ == "__main__":
    main()
