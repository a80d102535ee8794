"""Long-term evaluation of the keypose chapter (thesis chapter 5, Tables 5.1-5.5) on the keypose
protocol's test windows.

    python -m humomo eval longterm --data ../shared/data/h36m [--moac RUN/best.pt] [--samples 100]
        [--temperature 0.3] [--methods keyposes,zero-velocity,tim-gcn,simlpe] [--out T.md]

Windows (``humomo.data.test_windows(..., "longterm" | "cmu_longterm")``; ``LONGTERM.md`` 1.5):
for each test point ``p`` a method observes the sequence up to and including frame ``p`` (the
keypose tokens are extracted from frames ``< p`` and the pose at ``p`` is appended,
``final_frame_kp``) and returns 125 frames whose first is frame ``p`` itself (the original's
prediction index 0): scored against frames ``p .. p + 124``. So "frame 25" (1 s) is 24 frames
after the last observed one, "frame 125" (5 s) 124. CMU windows that run past the end of a
sequence are scored against its time-reversed end, as the original pads them.

Methods: ``keyposes`` (an exported keypose model, ``n`` samples through the Rust sampler),
``zero-velocity`` (the last observed pose held), and the committed short-term predictors rolled
out autoregressively through the Rust runtime (``tim-gcn`` = ``tim-gcn-h36m-long`` /
``tim-gcn-cmu``, ``simlpe`` = ``simlpe-h36m-short``), each one sample.

Metrics per window, then per action, then the mean over actions (all actions have the same
number of windows in this protocol, so this is also the pooled mean the original reports):

- MPJPE (mm, 32 / 38-joint convention, :func:`humomo.eval.metrics.mpjpe_32`) at frames 14, 18,
  22, 25 and 125, "ave" (mean over samples) and "best" (the sample with the lowest mean over the
  125 frames, at each frame: ``diverse_mse_bestoverall_125``);
- PSKL (:func:`humomo.eval.longterm_metrics.pskl_samples`), both directions, for the sample
  minimising their mean ("min", Tables 5.3 / 5.4) and the sample average;
- diversity (:func:`humomo.eval.longterm_metrics.diversity`, mm, 125 x 32 x 3 values);
- MOAC top-1/2/3/5 (%): a motion-only classifier (``--moac``) on the 125 predicted frames of
  the used joints, accuracy over every sample of every window (not best-of-N), and its oracle
  accuracy on the ground-truth futures.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import _core
from ..data.keypose_tokens import DATASETS
from .longterm_metrics import diversity, pskl_samples
from .metrics import complete_pose

__all__ = ["LONGTERM_FRAMES", "REPORT_FRAMES", "ProtocolWindow", "MethodResult", "protocol_windows",
           "validation_windows", "evaluate_method",
           "keypose_method", "zero_velocity_method", "predictor_method", "results_table"]

#: Frames of a long-term future in the protocol (5 s at 25 fps), the last observed one first.
LONGTERM_FRAMES = 125
#: 1-based frames of the MPJPE columns: 560, 720, 880, 1000 ms and 5 s.
REPORT_FRAMES = (14, 18, 22, 25, 125)
_MODELS_DIR = Path(__file__).resolve().parents[1] / "models_onnx"


@dataclass(frozen=True)
class ProtocolWindow:
    """One test point: ``past (p + 1, J, 3)`` (frames 0..p of the sequence), ``target (125, J, 3)``
    (frames p..p+124, padded as the protocol does), full skeleton, mm."""

    key: tuple[str, str, int]
    point: int
    past: np.ndarray
    target: np.ndarray
    padded: int

    @property
    def action(self) -> str:
        return self.key[1]


def protocol_windows(root: str | Path, dataset: str = "h36m", *, actions: Sequence[str] | None = None) -> list[ProtocolWindow]:
    """The keypose protocol's test windows of ``dataset`` (module docstring)."""
    from ..data.protocols import test_windows

    if dataset == "h36m":
        from ..data.h36m import load_h36m

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ms = load_h36m(root, subjects=("S5",))
        proto = "longterm"
    elif dataset == "cmu":
        from ..data.cmu import load_cmu

        ms = load_cmu(root, step=2, warn=False)
        proto = "cmu_longterm"
    else:
        raise ValueError(f"dataset: expected 'h36m' or 'cmu', got {dataset!r}")
    # The protocol draws the first predicted frame p; here p is also the last observed frame.
    ws = test_windows(ms, proto, input_n=100, output_n=LONGTERM_FRAMES, actions=actions, warn=False)
    out = []
    for w in ws.windows:
        seq = ms[w.key]
        p = w.first_future
        out.append(ProtocolWindow(key=w.key, point=p, past=np.asarray(seq[:p + 1]), target=np.asarray(w.target),
                                  padded=w.padded))
    return out


def validation_windows(root: str | Path, dataset: str = "h36m") -> list[ProtocolWindow]:
    """Windows drawn as the protocol draws them (same seed and rule, :func:`humomo.data.protocols.
    longterm_windows`) from the validation sequences instead of the test ones: Human3.6M S11, CMU
    the ``_5`` files of the training split. For model selection (the original selects its KP-GRU
    by validation MOAC); no test data is read."""
    from ..data.keypose_tokens import CMU_VAL_FILES
    from ..data.protocols import longterm_windows

    if dataset == "h36m":
        from ..data.h36m import load_h36m

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ms = load_h36m(root, subjects=("S11",))
        seqs = {k: v for k, v in ms.items() if k[0] == "S11"}
        short = False
    elif dataset == "cmu":
        from ..data.cmu import load_cmu
        from ..data.protocols import CMU_KEYPOSE_ACTIONS

        ms = load_cmu(root, step=2, warn=False)
        seqs = {k: v for k, v in ms.items() if k[0] == "train" and k[1] in CMU_KEYPOSE_ACTIONS and k[2] in set(CMU_VAL_FILES)}
        short = True
    else:
        raise ValueError(f"dataset: expected 'h36m' or 'cmu', got {dataset!r}")
    out = []
    for key, seq in sorted(seqs.items()):
        seq = np.asarray(seq)
        T = seq.shape[0]
        try:
            starts = longterm_windows(T, input_n=100, output_n=LONGTERM_FRAMES, short_seq=short)
        except ValueError:
            continue  # too short for the protocol's draw range
        for st in starts:
            p = int(st) + 100
            tgt = seq[p:p + LONGTERM_FRAMES]
            pad = LONGTERM_FRAMES - tgt.shape[0]
            if pad > 0:  # as the CMU protocol pads: the time-reversed sequence
                tgt = np.concatenate([tgt, seq[::-1][:pad]])
            out.append(ProtocolWindow(key=key, point=p, past=seq[:p + 1], target=tgt, padded=max(pad, 0)))
    if not out:
        raise ValueError(f"root: no {dataset} validation sequence long enough for the protocol under {root}")
    return out


#: A method: ``past (T, J, 3)`` full skeleton mm -> futures ``(n, 125, J_used or J, 3)``, the
#: last observed pose first.
Method = Callable[[np.ndarray], np.ndarray]


def _keypose_file(name: str | Path) -> Path:
    """An ``.onnx`` path as given, else the committed ``models_onnx/keypose/<name>.onnx``."""
    p = Path(name)
    return p if p.suffix == ".onnx" else _MODELS_DIR / "keypose" / f"{name}.onnx"


def keypose_methods(model: str | Path, *, samples: int = 100, temperature: float = 0.3, seed: int = 0,
                    threads: int = 1, refiners: Sequence[str | Path] = ()) -> list[tuple[Method, dict[str, Any]]]:
    """The keypose sampler of an exported model (a path, or a committed name such as
    ``keypose-h36m``) as methods: first its interpolated futures, then the same futures refined by
    each of ``refiners`` (paths or committed names). ``samples`` futures per window; the i-th window
    a method sees is drawn with seed ``seed + i``. The methods share one draw per window: a refined
    method called right after the plain one on the same ``past`` (as :func:`evaluate_methods` does)
    refines that draw instead of sampling again; called alone, it samples the same draw itself."""
    s = _core.OnnxKeyposeSampler(str(_keypose_file(model)), intra_threads=threads)
    info = dict(s.info)
    refs = [_core.OnnxKeyposeRefiner(str(_keypose_file(r)), intra_threads=threads) for r in refiners]
    last_draw: dict[str, Any] = {"i": None, "past": None, "r": None}

    def draw(past: np.ndarray, i: int) -> dict[str, Any]:
        if last_draw["i"] == i and last_draw["past"] is past:
            return last_draw["r"]
        flat = np.ascontiguousarray(past.reshape(past.shape[0], -1), dtype=np.float64)
        r = s.sample(flat, n=samples, frames=LONGTERM_FRAMES - 1, temperature=temperature, seed=seed + i)
        last_draw.update(i=i, past=past, r=r)
        return r

    def method(ref: Any) -> Method:
        seen = {"i": 0}

        def run(past: np.ndarray) -> np.ndarray:
            r = draw(past, seen["i"])
            seen["i"] += 1
            last = np.asarray(r["observed"]["last_pose"], dtype=np.float32)
            poses = r["poses"]
            if ref is not None:
                poses = ref.refine(poses, np.asarray(r["observed"]["last_pose"], dtype=np.float64))
            out = np.concatenate([np.broadcast_to(last, (samples, 1, last.shape[0])), poses], axis=1)
            return out.reshape(samples, LONGTERM_FRAMES, -1, 3)

        return run

    base = {"method": "keyposes", "model": info["name"], "samples": samples, "temperature": temperature,
            "seed": seed, "synth_frames": info["synth_frames"]}
    return [(method(ref), {**base, "refiner": None if ref is None else str(ref.info["name"])}) for ref in [None, *refs]]


def keypose_method(model: str | Path, *, samples: int = 100, temperature: float = 0.3, seed: int = 0,
                   threads: int = 1, refiner: str | Path | None = None) -> tuple[Method, dict[str, Any]]:
    """One method of :func:`keypose_methods`: the interpolated futures, or with ``refiner`` (a
    path or committed name) the same draws refined."""
    ms = keypose_methods(model, samples=samples, temperature=temperature, seed=seed, threads=threads,
                         refiners=[] if refiner is None else [refiner])
    return ms[-1]


def zero_velocity_method() -> tuple[Method, dict[str, Any]]:
    """The last observed pose held for 125 frames."""
    def run(past: np.ndarray) -> np.ndarray:
        return np.repeat(past[-1:][None], LONGTERM_FRAMES, axis=1)

    return run, {"method": "zero-velocity", "samples": 1}


def predictor_method(model: str | Path, dataset: str, *, threads: int = 1) -> tuple[Method, dict[str, Any]]:
    """A committed short-term predictor rolled out to 124 frames after the last observed one."""
    p = Path(model)
    if p.suffix != ".onnx":
        p = _MODELS_DIR / f"{model}.onnx"
    pred = _core.OnnxPredictor(str(p), intra_threads=threads)
    used = list(DATASETS[dataset].joints)

    def run(past: np.ndarray) -> np.ndarray:
        x = np.ascontiguousarray(past[-pred.input_frames:, used], dtype=np.float32)
        fut = pred.predict(x, LONGTERM_FRAMES - 1)
        return np.concatenate([x[-1:], fut], axis=0)[None]

    return run, {"method": Path(p).stem, "samples": 1}


@dataclass
class MethodResult:
    """Per-action arrays of one method (module docstring): ``mpjpe_ave`` / ``mpjpe_best``
    ``(125,)`` curves, ``pskl`` dict of means, ``diversity``, ``moac`` top-k (%), windows."""

    name: str
    meta: dict[str, Any]
    per_action: dict[str, dict[str, Any]] = field(default_factory=dict)
    seconds: float = 0.0

    def mean(self, key: str) -> Any:
        vals = [v[key] for v in self.per_action.values() if v.get(key) is not None]
        if not vals:
            return None
        if isinstance(vals[0], dict):
            return {k: float(np.mean([v[k] for v in vals])) for k in vals[0]}
        return np.mean(np.stack([np.asarray(v, dtype=np.float64) for v in vals]), axis=0)


def _topk_hits(logits: np.ndarray, label: int, ks: Sequence[int]) -> np.ndarray:
    order = np.argsort(-logits, axis=1)
    return np.array([(order[:, :k] == label).any(axis=1).sum() for k in ks], dtype=np.int64)


def evaluate_method(name: str, method: Method, windows: Sequence[ProtocolWindow], dataset: str = "h36m", *,
                    meta: dict[str, Any] | None = None,
                    classify: Callable[[np.ndarray], np.ndarray] | None = None, class_of: dict[str, int] | None = None,
                    progress: bool = True) -> MethodResult:
    """Run ``method`` on every window and score it (module docstring). ``classify(futures (N,
    125, J_used, 3)) -> logits (N, C)`` and ``class_of[action]`` enable MOAC."""
    return evaluate_methods([(name, method, meta)], windows, dataset, classify=classify, class_of=class_of,
                            progress=progress)[0]


def evaluate_methods(methods: Sequence[tuple[str, Method, dict[str, Any] | None]], windows: Sequence[ProtocolWindow],
                     dataset: str = "h36m", *, classify: Callable[[np.ndarray], np.ndarray] | None = None,
                     class_of: dict[str, int] | None = None, progress: bool = True) -> list[MethodResult]:
    """:func:`evaluate_method` for several ``(name, method, meta)`` in one pass over the windows:
    each window's methods are called in the given order, so methods that share work per window
    (:func:`keypose_methods`: one draw, refined or not) do it once. Each result's ``seconds`` is its
    own method calls and scoring (a refined keypose row's excludes the shared draw)."""
    skeleton = "h36m" if dataset == "h36m" else "cmu"
    used = list(DATASETS[dataset].joints)
    ks = (1, 2, 3, 5)
    accs: list[dict[str, dict[str, list[Any]]]] = [{} for _ in methods]
    seconds = [0.0] * len(methods)
    it: Any = windows
    if progress:
        from tqdm import tqdm

        it = tqdm(windows, desc=" / ".join(m[0] for m in methods), unit="window", dynamic_ncols=True)
    for w in it:
        for k, (_, method, _) in enumerate(methods):
            t0 = time.perf_counter()
            fut = np.asarray(method(w.past), dtype=np.float64)
            n = fut.shape[0]
            tgt = np.broadcast_to(w.target, (n,) + w.target.shape)
            full = complete_pose(fut, tgt, skeleton)
            err = np.linalg.norm(full - tgt, axis=-1).mean(-1)  # (n, 125)
            best = int(np.argmin(err.mean(1)))
            a = accs[k].setdefault(w.action, {"ave": [], "best": [], "pskl": [], "div": [], "hits": [], "m": []})
            a["ave"].append(err.mean(0))
            a["best"].append(err[best])
            a["pskl"].append(pskl_samples(full, w.target, dataset=dataset))
            if n >= 2:
                a["div"].append(diversity(full))
            if classify is not None and class_of is not None:
                poses = full[:, :, used] if full.shape[2] != len(used) else full
                logits = np.asarray(classify(poses.astype(np.float32)))
                a["hits"].append(_topk_hits(logits, class_of[w.action], ks))
                a["m"].append(n)
            seconds[k] += time.perf_counter() - t0
    out = []
    for (name, _, meta), acc, sec in zip(methods, accs, seconds):
        res = MethodResult(name, dict(meta or {}))
        for action, a in acc.items():
            ps = a["pskl"]
            res.per_action[action] = {
                "windows": len(a["ave"]),
                "mpjpe_ave": np.mean(a["ave"], axis=0),
                "mpjpe_best": np.mean(a["best"], axis=0),
                "pskl_min": {"gt_pred": float(np.mean([p["kl_gt_pred_min"] for p in ps])),
                             "pred_gt": float(np.mean([p["kl_pred_gt_min"] for p in ps]))},
                "pskl_ave": {"gt_pred": float(np.mean([p["kl_gt_pred_ave"] for p in ps])),
                             "pred_gt": float(np.mean([p["kl_pred_gt_ave"] for p in ps]))},
                "diversity": float(np.mean(a["div"])) if a["div"] else None,
                "moac": (100.0 * np.sum(a["hits"], axis=0) / np.sum(a["m"])) if a["hits"] else None,
            }
        res.seconds = sec
        out.append(res)
    return out


def _fmt(v: Any, digits: int = 1) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def results_table(results: Sequence[MethodResult], *, oracle: np.ndarray | None = None, dataset: str = "h36m") -> str:
    """Markdown tables in the thesis' layouts: MOAC (Tables 5.1 / 5.2), PSKL (5.3 / 5.4),
    diversity, MOAC top-1 and MPJPE at 1 s / 5 s (5.5), then MPJPE per action at frames 14, 18,
    22, 25, 125 (ave / best)."""
    lines = []
    if any(r.mean("moac") is not None for r in results) or oracle is not None:
        lines += [f"MOAC ({'Table 5.1' if dataset == 'h36m' else 'Table 5.2'} layout), accuracy % over every sample:", "",
                  "| method | top-1 | top-2 | top-3 | top-5 |", "|---|---:|---:|---:|---:|"]
        if oracle is not None:
            lines.append("| oracle (ground-truth futures) | " + " | ".join(f"{v:.1f}" for v in oracle) + " |")
        for r in results:
            m = r.mean("moac")
            lines.append(f"| {r.name} | " + (" | ".join(f"{v:.1f}" for v in m) if m is not None else "- | - | - | -") + " |")
        lines.append("")
    lines += [f"PSKL ({'Table 5.3' if dataset == 'h36m' else 'Table 5.4'} layout; multi-sample methods: the sample "
              "minimising the mean of both directions):", "",
              "| method | gt-pred | pred-gt | average | \\|difference\\| |", "|---|---:|---:|---:|---:|"]
    for r in results:
        p = r.mean("pskl_min")
        avg = 0.5 * (p["gt_pred"] + p["pred_gt"])
        lines.append(f"| {r.name} | {p['gt_pred']:.4f} | {p['pred_gt']:.4f} | {avg:.4f} | {abs(p['gt_pred'] - p['pred_gt']):.4f} |")
    fps = 25.0 if dataset == "h36m" else 60.0
    s25, s125 = f"{24 / fps:.2g} s", f"{124 / fps:.3g} s"
    nj = 32 if dataset == "h36m" else 38
    lines += ["", f"Table 5.5 layout: diversity (mm, mean pairwise distance of the 125 x {nj} x 3 samples), MOAC "
              f"top-1 (%), MPJPE (mm) at frame 25 ({s25} after the last observed frame) and frame 125 ({s125}), "
              "average over samples and best sample:", "",
              "| method | diversity | top-1 | frame 25 ave | frame 25 best | frame 125 ave | frame 125 best |",
              "|---|---:|---:|---:|---:|---:|---:|"]
    for r in results:
        ave, best, m = r.mean("mpjpe_ave"), r.mean("mpjpe_best"), r.mean("moac")
        div = r.mean("diversity")
        lines.append(f"| {r.name} | {_fmt(None if div is None else float(div), 0)} | "
                     f"{_fmt(None if m is None else m[0])} | {ave[24]:.1f} | {best[24]:.1f} | {ave[124]:.1f} | {best[124]:.1f} |")
    lines += ["", "MPJPE (mm) per action at frames " + ", ".join(str(f) for f in REPORT_FRAMES)
              + f" ({', '.join(f'{1e3 * (f - 1) / fps:.0f}' for f in REPORT_FRAMES)} ms after the last observed frame; "
              "multi-sample methods: average / best sample):", ""]
    actions = list(results[0].per_action)
    head = "| action | " + " | ".join(r.name for r in results) + " |"
    lines += [head, "|---|" + "---|" * len(results)]
    for a in actions + ["average"]:
        cells = []
        for r in results:
            if a == "average":
                ave, best = r.mean("mpjpe_ave"), r.mean("mpjpe_best")
            else:
                ave, best = r.per_action[a]["mpjpe_ave"], r.per_action[a]["mpjpe_best"]
            if r.meta.get("samples", 1) > 1:
                cells.append(" ".join(f"{ave[f - 1]:.0f}/{best[f - 1]:.0f}" for f in REPORT_FRAMES))
            else:
                cells.append(" ".join(f"{ave[f - 1]:.0f}" for f in REPORT_FRAMES))
        lines.append(f"| {a} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def add_longterm_eval_arguments(p: Any) -> None:
    p.add_argument("--data", required=True, help="the release folder (../shared/data/h36m or ../shared/data/cmu)")
    p.add_argument("--dataset", default=None, choices=["h36m", "cmu"], help="default: from the data folder's name")
    p.add_argument("--model", default=None, help="keypose model: a committed name or an .onnx (default keypose-<dataset>)")
    p.add_argument("--methods", default="keyposes,zero-velocity,tim-gcn,simlpe",
                   help="comma-separated: keyposes, zero-velocity, tim-gcn, simlpe (Human3.6M only)")
    p.add_argument("--refiner", default=None,
                   help="also score the keypose futures refined by this refiner (.onnx or committed name, e.g. "
                        "keypose-h36m-refiner), on the same draws")
    p.add_argument("--samples", type=int, default=100)
    p.add_argument("--temperature", type=float, nargs="+", default=[0.3], help="one or more sampling temperatures")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--moac", default=None, help="a MOAC classifier checkpoint (humomo train moac) for the MOAC columns")
    p.add_argument("--actions", nargs="+", default=None)
    p.add_argument("--every", type=int, default=1, help="score every k-th window only (quick checks)")
    p.add_argument("--out", default=None, help="also write the tables here (markdown)")
    p.add_argument("--no-progress", action="store_true")


def run_longterm_eval(a: Any) -> str:
    """``humomo eval longterm``: the tables of the module docstring for the chosen methods."""
    root = Path(a.data)
    if not root.exists():
        raise FileNotFoundError(f"--data: {root} does not exist")
    dataset = a.dataset or ("cmu" if "cmu" in root.name.lower() else "h36m")
    if a.samples < 1:
        raise ValueError(f"--samples: must be >= 1, got {a.samples}")
    if a.every < 1:
        raise ValueError(f"--every: must be >= 1, got {a.every}")
    for t in a.temperature:
        if not t > 0:
            raise ValueError(f"--temperature: must be > 0, got {t}")
    methods = [m.strip() for m in a.methods.split(",") if m.strip()]
    known = {"keyposes", "zero-velocity", "tim-gcn", "simlpe"}
    bad = [m for m in methods if m not in known]
    if bad:
        raise ValueError(f"--methods: unknown {bad}; expected some of {sorted(known)}")
    if dataset == "cmu" and "simlpe" in methods:
        raise ValueError("--methods: no committed siMLPe model for CMU-Mocap")
    windows = protocol_windows(root, dataset, actions=a.actions)[:: a.every]
    classify = class_of = oracle = None
    if a.moac:
        from .._checkpoint import load_moac_checkpoint
        from ..models.hcn import classify as hcn_classify

        clf, cmeta = load_moac_checkpoint(a.moac)
        class_of = {n: i for i, n in enumerate(cmeta["actions"])}
        used = list(DATASETS[dataset].joints)

        def classify(x: np.ndarray) -> np.ndarray:
            return np.asarray(hcn_classify(clf, x))

        hits = np.zeros(4, dtype=np.int64)
        for w in windows:
            hits += _topk_hits(classify(np.asarray(w.target[None][:, :, used], dtype=np.float32)), class_of[w.action],
                               (1, 2, 3, 5))
        oracle = 100.0 * hits / len(windows)
    results = []
    for m in methods:
        if m == "keyposes":
            for t in a.temperature:
                label = "keyposes" if len(a.temperature) == 1 else f"keyposes (T = {t:g})"
                # With --refiner, both rows score the same draws, sampled once per window.
                ms = keypose_methods(a.model or f"keypose-{dataset}", samples=a.samples, temperature=t, seed=a.seed,
                                     refiners=[a.refiner] if a.refiner else [])
                names = [label, f"{label} + refiner"][: len(ms)]
                results.extend(evaluate_methods([(nm, fn, meta) for nm, (fn, meta) in zip(names, ms)], windows, dataset,
                                                classify=classify, class_of=class_of, progress=not a.no_progress))
        elif m == "zero-velocity":
            fn, meta = zero_velocity_method()
            results.append(evaluate_method(m, fn, windows, dataset, meta=meta, classify=classify, class_of=class_of,
                                           progress=not a.no_progress))
        else:
            name = {"tim-gcn": "tim-gcn-h36m-long" if dataset == "h36m" else "tim-gcn-cmu", "simlpe": "simlpe-h36m-short"}[m]
            fn, meta = predictor_method(name, dataset)
            results.append(evaluate_method(f"{m} rolled out", fn, windows, dataset, meta=meta, classify=classify,
                                           class_of=class_of, progress=not a.no_progress))
    counts: dict[str, int] = {}
    for w in windows:
        counts[w.action] = counts.get(w.action, 0) + 1
    head = (f"{dataset} keypose protocol: {len(windows)} windows over {len(counts)} actions ("
            + ", ".join(f"{k} {v}" for k, v in counts.items()) + ")\n\n")
    text = head + results_table(results, oracle=oracle, dataset=dataset)
    times = ", ".join(f"{r.name} {r.seconds:.0f} s" for r in results)
    text += f"\n\nWall time: {times}."
    if a.out:
        Path(a.out).write_text(text + "\n")
    return text
