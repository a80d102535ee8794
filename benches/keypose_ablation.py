"""Thesis Table 5.6: how keyposes are obtained, on the keypose protocol's Human3.6M test windows.

    python benches/keypose_ablation.py --data ../shared/data/h36m --moac ../runs/longterm/moac-h36m/best.pt \\
        --run keyposes=../runs/ablate/kp-gru-keyposes --run naive=../runs/ablate/kp-gru-naive \\
        --run naive-pruned=../runs/ablate/kp-gru-naive-pruned --run every-pose=../runs/ablate/kp-gru-every-pose \\
        [--shipped keypose-h36m] [--samples 100 --temperature 0.3 --every 1] [--out T.md] [--eval-only]

Each ``--run LABEL=DIR`` is a ``humomo train kp-gru [--tokens SCHEME]`` run: its final epoch
(``last.pt``; every run gets the same number of optimiser steps, within one epoch) is exported
in float32 to ``DIR/model.onnx`` (the scheme and its centres go into the metadata, so the Rust
sampler tokenises the past the same way), then sampled through the Rust sampler and scored as
``humomo eval longterm`` scores (MOAC top-1/2/3/5 over every sample, PSKL, diversity, MPJPE).
``--shipped NAME`` adds a committed model as a reference row. Scores are cached per run as
``DIR/table-5.6-<samples>-<temperature>-<every>.json`` (the shipped row beside the first run folder), so runs can be scored by separate
processes (``--eval-only``) and the table printed once all are in. Each row also gives the
scheme's token statistics on the training sequences (tokens per second, mean duration in
frames, clusters used).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
#: Table 5.6 (THESIS_TABLES.md), MOAC top-1 / 2 / 3 / 5 (%).
THESIS = {"naive": (28, 38, 51, 67), "naive-pruned": (30, 42, 52, 63), "every-pose": (24, 37, 48, 66),
          "keyposes": (32, 44, 54, 69)}
DESCRIBE = {"keyposes": "keyposes (ours)", "naive": "naive sampling every 15 frames",
            "naive-pruned": "naive sampling, pruned", "every-pose": "clustering every pose"}


def _token_stats(c: np.ndarray, scheme: str, seqs: dict) -> dict:
    """Token statistics of ``scheme`` with centres ``c`` on the training sequences ``seqs``."""
    from humomo.data.keypose_tokens import token_statistics, tokenize

    toks = [tokenize(v, c, scheme=scheme) for v in seqs.values()]
    st = token_statistics(toks, fps=25.0, clusters=c.shape[0])
    n = sum(len(t) for t in toks)
    frames = sum(t.length for t in toks)
    return {"tokens": n, "tokens_per_s": 25.0 * n / frames, "mean_duration": float(np.mean(np.concatenate([t.durations[1:] for t in toks]))),
            "clusters_used": st.get("clusters_used"), "perplexity": st.get("cluster_perplexity")}


def _score(label: str, model: str, windows, classify, class_of, a) -> dict:
    from humomo.eval.longterm import evaluate_method, keypose_method

    fn, meta = keypose_method(model, samples=a.samples, temperature=a.temperature, seed=a.seed)
    t0 = time.perf_counter()
    r = evaluate_method(label, fn, windows, "h36m", meta=meta, classify=classify, class_of=class_of,
                        progress=not a.no_progress)
    ps = r.mean("pskl_min")
    ave, best = r.mean("mpjpe_ave"), r.mean("mpjpe_best")
    return {"label": label, "moac": [float(v) for v in r.mean("moac")], "pskl_min": 0.5 * (ps["gt_pred"] + ps["pred_gt"]),
            "diversity": float(r.mean("diversity")), "mpjpe_25": [float(ave[24]), float(best[24])],
            "mpjpe_125": [float(ave[124]), float(best[124])], "windows": len(windows), "seconds": time.perf_counter() - t0,
            "model": str(model)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", required=True, type=Path)
    ap.add_argument("--moac", required=True)
    ap.add_argument("--run", action="append", default=[], help="LABEL=DIR, LABEL a token scheme; repeatable")
    ap.add_argument("--shipped", default=None, help="a committed keypose model as a reference row")
    ap.add_argument("--samples", type=int, default=100)
    ap.add_argument("--temperature", type=float, default=0.3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--every", type=int, default=1)
    ap.add_argument("--eval-only", action="store_true", help="score the runs (cache), print no table")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--no-progress", action="store_true")
    a = ap.parse_args()
    torch.set_num_threads(1)
    from humomo._checkpoint import load_moac_checkpoint
    from humomo.data.keypose_tokens import TOKEN_SCHEMES, training_sequences
    from humomo.eval.longterm import _topk_hits, protocol_windows
    from humomo.models.hcn import classify as hcn_classify
    from humomo._checkpoint import read_torch_checkpoint
    from humomo.train.kp_gru import KP_GRU_LAST_FORMAT, export_kp_gru, kp_gru_centres

    runs = []
    for spec in a.run:
        label, _, d = spec.partition("=")
        if label not in TOKEN_SCHEMES or not d:
            sys.exit(f"error: --run: expected SCHEME=DIR with SCHEME in {list(TOKEN_SCHEMES)}, got {spec!r}")
        runs.append((label, Path(d)))
    windows = protocol_windows(a.data, "h36m")[:: a.every]
    clf, cmeta = load_moac_checkpoint(a.moac)
    class_of = {n: i for i, n in enumerate(cmeta["actions"])}
    from humomo.data.keypose_tokens import DATASETS

    used = list(DATASETS["h36m"].joints)

    def classify(x: np.ndarray) -> np.ndarray:
        return np.asarray(hcn_classify(clf, x))

    key = f"table-5.6-{a.samples}-{a.temperature:g}-{a.every}.json"
    rows = []
    seqs = None  # the training sequences, read once for the token statistics
    for label, d in runs:
        cache = d / key
        if cache.exists():
            rows.append(json.loads(cache.read_text()))
            continue
        ck = read_torch_checkpoint(d / "last.pt", (KP_GRU_LAST_FORMAT,), "last.pt of humomo train kp-gru")
        scheme = ck["config"].get("tokens", "keyposes")
        if scheme != label:
            sys.exit(f"error: --run {label}={d}: the run was trained with --tokens {scheme}")
        onnx = d / "model.onnx"
        export_kp_gru(d / "last.pt", onnx, name=f"kp-gru-{label}")
        row = _score(DESCRIBE[label], str(onnx), windows, classify, class_of, a)
        if seqs is None:
            seqs = training_sequences(a.data, "h36m")
        row.update(scheme=label, epochs=int(ck["epoch"]), steps=int(ck["epoch"]) * (ck["provenance"]["train_windows"] // ck["config"]["batch_size"]),
                   train_windows=int(ck["provenance"]["train_windows"]),
                   **_token_stats(kp_gru_centres(ck, d / "last.pt"), label, seqs))
        cache.write_text(json.dumps(row, indent=1))
        rows.append(row)
    if a.shipped:
        cache = (runs[0][1].parent if runs else Path(".")) / f"shipped-{a.shipped}-{key}"
        if cache.exists():
            r = json.loads(cache.read_text())
        else:
            r = _score(f"shipped {a.shipped} (reference)", a.shipped, windows, classify, class_of, a)
            r.update(scheme="keyposes", epochs=None, steps=None, train_windows=None, tokens_per_s=None,
                     mean_duration=None, clusters_used=None)
            cache.write_text(json.dumps(r, indent=1))
        rows.append(r)
    if a.eval_only:
        return
    hits = np.zeros(4, dtype=np.int64)
    for w in windows:
        hits += _topk_hits(classify(np.asarray(w.target[None][:, :, used], dtype=np.float32)), class_of[w.action], (1, 2, 3, 5))
    oracle = 100.0 * hits / len(windows)
    lines = [f"Human3.6M keypose protocol, {len(windows)} windows, {a.samples} futures each, T = {a.temperature:g}, "
             f"seed {a.seed}; MOAC accuracy % over every sample (oracle on the ground-truth futures: "
             + " / ".join(f"{v:.1f}" for v in oracle) + ").", "",
             "| how keyposes are obtained | top-1 | top-2 | top-3 | top-5 | thesis top-1 / 2 / 3 / 5 | PSKL (min) | "
             "diversity | 5 s MPJPE ave / best | tokens per s | mean duration | training windows | steps |",
             "|---|---:|---:|---:|---:|---|---:|---:|---|---:|---:|---:|---:|"]
    for r in rows:
        th = THESIS.get(r["scheme"]) if r.get("epochs") is not None else None
        lines.append(
            f"| {r['label']} | " + " | ".join(f"{v:.1f}" for v in r["moac"]) + " | "
            + (" / ".join(str(v) for v in th) if th else "-") + f" | {r['pskl_min']:.4f} | {r['diversity']:.0f} | "
            f"{r['mpjpe_125'][0]:.0f} / {r['mpjpe_125'][1]:.0f} | "
            + (f"{r['tokens_per_s']:.2f} | {r['mean_duration']:.1f} | {r['train_windows']:,} | {r['steps']:,} |"
               if r.get("tokens_per_s") is not None else "- | - | - | - |"))
    secs = ", ".join(f"{r['label']} {r['seconds']:.0f} s" for r in rows)
    text = "\n".join(lines) + f"\n\nScoring wall time: {secs}."
    print(text)
    if a.out:
        a.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
