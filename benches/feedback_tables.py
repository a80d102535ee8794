"""Gather the exercise-feedback runs of benches/train_feedback_models.sh into the tables of
docs/RESULTS.md ("Issue 10"): cross-subject mean +- std over folds, the thesis' Table 6.2 / 6.3
/ 6.4 layouts, correction success judged three ways.

    python benches/feedback_tables.py [--runs ../runs/feedback] [--data ../shared/data/uiprmd] [--out T.md]

Every run is evaluated on the test subjects of its own fold (never read in training; its
checkpoint was selected on the validation subject). Correction success is judged by

- **own**: the model's own classifier on its corrected output (the thesis' metric);
- **judge**: the fold's independent judge (``humomo.train.judge``: a temporal CNN on bone
  directions and joint angles, trained on the real repetitions of the fold's training subjects
  only, never on corrector output), when ``RUNS/judge-f<fold>/judge.pt`` exists;
- **held-out 1-NN**: the closest real repetition of the same held-out subject and movement
  (other than the input) is a correct one (:func:`humomo.eval.feedback.heldout_reference`);
  with the soft-DTW divergence to the closest correct one beside it.

The same three judge the retrieval baseline (closest correct training repetition by soft-DTW)
and the input left unchanged. Success is over all test repetitions, per class then averaged
(macro), as the thesis' Table 6.2; "incorrect only" averages the 10 incorrect classes.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from humomo._machine import cpu_description

ROOT = Path(__file__).resolve().parents[1]


def _macro(ok: np.ndarray, labels: np.ndarray, which: np.ndarray | None = None) -> float:
    cls = np.unique(labels if which is None else labels[which])
    return float(np.mean([ok[labels == c].mean() for c in cls]))


def evaluate_run(run: Path, prep, judges: dict[int, object]) -> dict:
    """Every number of one run (cached in RUN/tables.json next to best.pt)."""
    import torch

    from humomo.eval.feedback import (
        binary_accuracy,
        class_correct,
        class_movement,
        correct_class,
        evaluate_feedback,
        heldout_reference,
    )
    from humomo.train.feedback import FeedbackConfig, load_feedback_checkpoint

    cache = run / "tables.json"
    best = run / "best.pt"
    if cache.exists() and cache.stat().st_mtime >= best.stat().st_mtime:
        cached = json.loads(cache.read_text())
        if cached.get("judge") or cached["fold"] not in judges:
            return cached
    model, meta = load_feedback_checkpoint(best)
    cfg = FeedbackConfig.from_dict(meta["config"])
    data = cfg.load_data(prep)
    test = data.test
    with torch.no_grad():
        rep = evaluate_feedback(model, test, data.train)
    y = rep.labels
    inc = ~class_correct(y)
    out: dict = dict(run=run.name, variant=cfg.variant, dct=model.hparams["dct"], fold=cfg.fold, protocol=cfg.protocol,
                     seed=cfg.seed, epoch=meta.get("epoch"), augment=[cfg.augment_yaw, cfg.augment_speed],
                     test_subjects=data.info["test_subjects"], n=int(len(y)))
    out.update(rep.summary())
    if rep.twenty_way is not None:
        out["acc20_per_class"] = [float(v) for v in rep.twenty_way.per_class]
    if rep.success is not None:
        out["success_per_class"] = [float(v) for v in rep.success.per_class]
    lp_in = rep.predictions.get("log_probs")
    if lp_in is not None:  # the model's own classifier on the inputs left unchanged
        out["own_success_input"] = _macro(lp_in.argmax(1) == correct_class(class_movement(y)), y)
    cor = rep.predictions.get("corrected")
    idx = rep.info.get("retrieved")
    systems = {"input": (test.positions, test.lengths)}
    if cor is not None:
        systems["network"] = (cor, test.lengths)
    if idx is not None:
        systems["retrieval"] = (data.train.positions[idx], data.train.lengths[idx])
    for name, (xs, ls) in systems.items():
        h = heldout_reference(xs, ls, test, gamma=cfg.gamma)
        out[f"heldout_nn_{name}"] = _macro(h["nn_correct"], y)
        out[f"heldout_nn_{name}_incorrect"] = _macro(h["nn_correct"], y, inc)
        out[f"heldout_dist_{name}"] = float(np.mean([h["dist_correct"][y == c].mean() for c in np.unique(y)]))
    judge = judges.get(cfg.fold) if cfg.protocol == "cross-subject" else None
    out["judge"] = judge is not None
    if judge is not None:
        from humomo.train.judge import judge_log_probs

        target = correct_class(class_movement(y))
        for name, (xs, ls) in systems.items():
            lp = judge_log_probs(judge, xs, ls)
            ok = lp.argmax(1) == target
            out[f"judge_success_{name}"] = _macro(ok, y)
            out[f"judge_success_{name}_incorrect"] = _macro(ok, y, inc)
            if name == "input":
                out["judge_acc20"] = _macro(lp.argmax(1) == y, y)
                out["judge_binary"] = binary_accuracy(lp, y)["mean"]
            if name == "network":
                out["judge_success_per_class"] = [float(ok[y == c].mean()) for c in range(20)]
    cache.write_text(json.dumps(out, indent=1) + "\n")
    return out


def _ms(values: list[float], pct: bool = True) -> str:
    v = np.asarray(values, dtype=float) * (100.0 if pct else 1.0)
    if len(v) == 1:
        return f"{v[0]:.1f}" if pct else f"{v[0]:.2f}"
    return f"{v.mean():.1f} ± {v.std(ddof=1):.1f}" if pct else f"{v.mean():.2f} ± {v.std(ddof=1):.2f}"


def _row(name: str, rs: list[dict], keys: list[tuple[str, bool]]) -> str:
    cells = []
    for k, pct in keys:
        vals = [r[k] for r in rs if k in r]
        cells.append(_ms(vals, pct) if len(vals) == len(rs) and vals else "-")
    return f"| {name} | {len(rs)} | " + " | ".join(cells) + " |"


MAIN = [("acc20_macro", True), ("binary_mean", True), ("success_macro", True), ("judge_success_network", True),
        ("heldout_nn_network", True), ("success_incorrect", True), ("judge_success_network_incorrect", True),
        ("heldout_nn_network_incorrect", True)]
DTW = [("dtw_input_to_output", False), ("dtw_input_to_retrieval", False), ("heldout_dist_input", False),
       ("heldout_dist_network", False), ("heldout_dist_retrieval", False)]


def _group(r: dict) -> str:
    """A run's configuration: its name without ``-f<fold>`` and ``-s<seed>``."""
    return r["run"].rsplit("-f", 1)[0] if r["protocol"] == "cross-subject" else r["run"].rsplit("-s", 1)[0]


def paired(results: list[dict], a: str, b: str) -> str:
    """Configuration ``b`` minus configuration ``a`` on the same (fold, seed) pairs: mean ± std of
    the differences (points), and on how many pairs ``b`` is higher. Training on a CPU is chaotic
    (one seed's fold can move by 7 points with the torch version), so only paired runs compare."""
    ra = {(r["fold"], r["seed"]): r for r in results if _group(r) == a and r["protocol"] == "cross-subject"}
    rb = {(r["fold"], r["seed"]): r for r in results if _group(r) == b and r["protocol"] == "cross-subject"}
    pairs = sorted(set(ra) & set(rb))
    if not pairs:
        return ""
    names = ["20-way", "binary", "success: own", "success: judge", "success: held-out 1-NN", "own, incorrect only",
             "judge, incorrect only", "1-NN, incorrect only"]
    lines = [f"### Paired: {b} minus {a}, {len(pairs)} (fold, seed) pairs {pairs} (points)", "",
             "| metric | mean difference | std | pairs where higher |", "|---|---:|---:|---:|"]
    for (k, _), name in zip(MAIN, names):
        d = np.array([rb[p][k] - ra[p][k] for p in pairs if k in ra[p] and k in rb[p]]) * 100
        if len(d) == 0:
            continue
        sd = f"{d.std(ddof=1):.1f}" if len(d) > 1 else "-"
        lines.append(f"| {name} | {d.mean():+.1f} | {sd} | {(d > 0).sum()} of {len(d)} |")
    return "\n".join(lines)


def tables(results: list[dict]) -> str:
    from humomo.eval.feedback import CLASS_NAMES

    lines: list[str] = []
    groups: dict[str, list[dict]] = {}
    for r in results:
        groups.setdefault(_group(r), []).append(r)
    head = ("| runs | runs (folds x seeds) | 20-way | binary (per movement) | success: own | success: judge | success: held-out 1-NN "
            "| own, incorrect only | judge, incorrect only | 1-NN, incorrect only |\n|---|---:|" + "---:|" * 8)
    lines += ["### Cross-subject (5 folds of 2 test subjects), % (mean ± std over the runs: folds, and seeds where "
              "there are several)", "", head]
    for key, rs in sorted(groups.items()):
        if rs[0]["protocol"] == "cross-subject":
            lines.append(_row(key, rs, MAIN))
    lines += ["", "Per fold:", "", head.replace("| runs | runs (folds x seeds) |", "| run | n |")]
    for r in sorted(results, key=lambda r: r["run"]):
        lines.append(_row(f"{r['run']} (test {r['test_subjects']})", [r], MAIN).replace(" | 1 | ", f" | {r['n']} | ", 1))
    # baselines judged the same way
    lines += ["", "### The same judges on the baselines (cross-subject, % macro over the 20 classes)", "",
              "| runs | folds | input unchanged: own | retrieval: own | input unchanged: judge | retrieval: judge | network: judge "
              "| input: 1-NN | retrieval: 1-NN | network: 1-NN | judge's own 20-way on real inputs | judge's binary |",
              "|---|---:|" + "---:|" * 10]
    for key, rs in sorted(groups.items()):
        if rs[0]["protocol"] == "cross-subject":
            lines.append(_row(key, rs, [("own_success_input", True), ("retrieval_success_macro", True),
                                        ("judge_success_input", True), ("judge_success_retrieval", True),
                                        ("judge_success_network", True), ("heldout_nn_input", True),
                                        ("heldout_nn_retrieval", True), ("heldout_nn_network", True),
                                        ("judge_acc20", True), ("judge_binary", True)]))
    lines += ["", "### DTW (soft-DTW divergence, m^2; Table 6.3's metric), mean ± std over folds", "",
              "| runs | folds | input -> network | input -> retrieval | held-out correct -> input | held-out correct -> network "
              "| held-out correct -> retrieval |", "|---|---:|" + "---:|" * 5]
    for key, rs in sorted(groups.items()):
        lines.append(_row(key, rs, DTW))
    # Table 6.4 layout: the ablations, fold 0, seed 0
    f0 = {r["run"].rsplit("-f0", 1)[0]: r for r in results if r["protocol"] == "cross-subject" and r["fold"] == 0}
    order = [("full-time", "combined, with feedback (full)"), ("separated-classifier-simple-time", "separated classifier (simple)"),
             ("separated-classifier-time", "separated classifier (pooled)"), ("separated-corrector-time", "separated corrector"),
             ("combined-no-feedback-time", "combined, without feedback"),
             ("combined-random-feedback-time", "combined, random incorrect feedback"),
             ("combined-no-smoothness-time", "combined, without smoothness"),
             ("full-time+joints", "combined, with feedback, time+joints DCT (the original's)"),
             ("aug-time", "combined, with feedback, + yaw/speed augmentation")]
    lines += ["", "### Table 6.4 layout: the ablations, cross-subject fold 0 (test s05, s10), seed 0 (%; DTW m^2)", "",
              "| model | 20-way | binary | correction: own | correction: judge | correction: 1-NN | DTW input -> output |",
              "|---|---:|---:|---:|---:|---:|---:|"]
    for key, label in order:
        r = f0.get(key)
        if r is None:
            lines.append(f"| {label} | not run | | | | | |")
            continue
        cell = lambda k, pct=True: "-" if k not in r else (f"{100 * r[k]:.1f}" if pct else f"{r[k]:.2f}")  # noqa: E731
        lines.append(f"| {label} | {cell('acc20_macro')} | {cell('binary_mean')} | {cell('success_macro')} | "
                     f"{cell('judge_success_network')} | {cell('heldout_nn_network')} | {cell('dtw_input_to_output', False)} |")
    single = [r for r in results if r["protocol"] == "single"]
    if single:
        lines += ["", "### The thesis' single-split style (s01-s08 train, s09 validates, s10 tests), seed 0 (%)", "",
                  "| run | 20-way | binary | correction: own | correction: 1-NN | DTW input -> output / -> retrieval |",
                  "|---|---:|---:|---:|---:|---:|"]
        for r in single:
            lines.append(f"| {r['run']} | {100 * r['acc20_macro']:.1f} | {100 * r['binary_mean']:.1f} | "
                         f"{100 * r['success_macro']:.1f} | {100 * r['heldout_nn_network']:.1f} | "
                         f"{r['dtw_input_to_output']:.2f} / {r['dtw_input_to_retrieval']:.2f} |")
    # Table 6.2 layout, mean over the folds of the main runs
    main = groups.get("full-time")
    if main:
        lines += ["", "### Table 6.2 layout: full model, time DCT, cross-subject, mean over folds (%)", "",
                  "| movement | label | classification | correction (own) | correction (judge) |", "|---|---|---:|---:|---:|"]
        for c, name in enumerate(CLASS_NAMES):
            m, ok = name.split(" ")
            a = np.mean([r["acc20_per_class"][c] for r in main]) * 100
            s = np.mean([r["success_per_class"][c] for r in main]) * 100
            js = [r["judge_success_per_class"][c] for r in main if "judge_success_per_class" in r]
            j = f"{np.mean(js) * 100:.1f}" if len(js) == len(main) else "-"
            lines.append(f"| {m} | {ok} | {a:.1f} | {s:.1f} | {j} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", default=str(ROOT.parent / "runs" / "feedback"))
    ap.add_argument("--data", default=str(ROOT.parent / "shared" / "data" / "uiprmd"))
    ap.add_argument("--out", default=None)
    ap.add_argument("--compare", nargs=2, action="append", default=[], metavar=("A", "B"),
                    help="also print configuration B minus A on their common (fold, seed) pairs (repeatable)")
    a = ap.parse_args()
    import torch

    torch.set_num_threads(1)
    from humomo.train.feedback import prepare_uiprmd

    runs = sorted(p.parent for p in Path(a.runs).glob("*/eval.md"))
    if not runs:
        sys.exit(f"no finished run (eval.md) under {a.runs}")
    t0 = time.perf_counter()
    prep = prepare_uiprmd(a.data)
    judges = {}
    for f in range(5):
        jp = Path(a.runs) / f"judge-f{f}" / "judge.pt"
        if jp.exists():
            from humomo.train.judge import load_judge

            judges[f] = load_judge(jp)[0]
    results = [evaluate_run(r, prep, judges) for r in runs]
    text = (f"{len(results)} runs, judges for folds {sorted(judges)}; {cpu_description()}; "
            f"{time.perf_counter() - t0:.0f} s\n\n" + tables(results))
    for x, y in a.compare:
        text += "\n\n" + paired(results, x, y)
    print(text)
    if a.out:
        Path(a.out).write_text(text + "\n")


if __name__ == "__main__":
    main()
