"""Training pairs of the keypose refiner (thesis ch. 5, the long-term predictor's optional GCN
"interpolator"; :class:`humomo.models.kp_refiner.KPRefiner`).

A pair is one window of ``frames`` (125) consecutive frames of a training sequence, as pose vectors
(``(frames, D)``, mm; :func:`~humomo.data.keypose_tokens.pose_vectors`):

* **target**: the window itself;
* **input**: what the sampler would synthesise for it if it drew the right keyposes
  (:func:`synthesise`, the same rule as ``humomo_infer::longterm``'s synthesis): frame 0 is the
  real pose (the last observed one at test time); the window's keyposes
  (:func:`~humomo.data.keypose_tokens.extract_keyposes` on the window, at the dataset's threshold)
  after frame 0 are replaced by their nearest cluster centre, and each keypose ``i`` with
  duration ``d`` (frames since the previous one) adds ``d`` frames
  ``prev + s (c_i - prev) / (d + 1)``, ``s = 1..d``, ``prev`` the previous centre (the real pose
  for the first), so the window's 124 later frames are covered exactly.

With ``synth_frames`` (the sampler's decoding of the 5 duration classes, ``(3, 6, 12, 16, 16)``)
the pairs have the sampler's timing instead: each keypose's true duration ``d`` becomes
``q = synth_frames[duration_class(d)]`` frames in the input, and the target is the real segment
resampled in time to the same ``q`` frames (frame ``j`` of the segment at ``j d / q``, linear), so
input and target stay aligned; the keyposes are read from a span of up to ``4 x frames`` real
frames until ``frames - 1`` quantised frames are covered (windows whose span runs out first are
dropped). This is what the sampler's futures look like (only the labels are the true ones).

The original trains on the keyposes' own poses, not their centres ("NO CC" in
``pretrained/interpolator/h36m_args.txt``) and resamples windows of other lengths to 125 frames;
here the refiner sees centres, as it does at test time.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .. import _core
from .keypose_tokens import DATASETS, _centres, _int, pose_vectors

__all__ = ["RefinerPairs", "synthesise", "refiner_pairs"]


def synthesise(first: npt.ArrayLike, centres: npt.ArrayLike, durations: npt.ArrayLike) -> np.ndarray:
    """Piecewise-linear frames of keyposes: ``first (D,)`` the start pose, ``centres (m, D)`` the
    poses of the next ``m`` keyposes, ``durations (m,)`` (>= 1 frames each). Returns
    ``(1 + sum(durations), D)`` float64: ``first``, then per keypose ``d`` frames
    ``prev + s (c - prev) / (d + 1)``, ``s = 1..d`` (the next keypose is never reached exactly: the
    original's ``linearly_interpolate_values``)."""
    f = np.asarray(first, dtype=np.float64).reshape(-1)
    c = np.asarray(centres, dtype=np.float64).reshape(-1, f.size)
    d = np.asarray(durations).reshape(-1)
    if d.size != c.shape[0]:
        raise ValueError(f"durations: {d.size} values for {c.shape[0]} keyposes")
    if d.size and (not np.issubdtype(d.dtype, np.integer) or d.min() < 1):
        raise ValueError("durations: expected integers >= 1")
    out = np.empty((1 + int(d.sum()), f.size))
    out[0] = f
    prev, t = f, 1
    for ci, di in zip(c, d.astype(np.int64)):
        w = (np.arange(1, di + 1, dtype=np.float64) / (di + 1))[:, None]
        out[t:t + di] = prev + w * (ci - prev)
        prev, t = ci, t + di
    return out


@dataclass
class RefinerPairs:
    """``inputs`` / ``targets`` ``(N, frames, D)`` float32 mm; ``keys[i]``, ``starts[i]``: the
    sequence and first frame of pair ``i``."""

    inputs: np.ndarray
    targets: np.ndarray
    keys: list[tuple[str, str, int]]
    starts: np.ndarray

    def __len__(self) -> int:
        return int(self.inputs.shape[0])


def _vectors_of(seq: npt.ArrayLike, dataset: str, arg: str) -> np.ndarray:
    """Pose vectors ``(T, D)`` of full FK positions ``(T, J, 3)``, or pose vectors already."""
    a = np.asarray(seq)
    if a.ndim == 2 and a.shape[1] == DATASETS[dataset].dims:
        a = np.ascontiguousarray(a, dtype=np.float64)
        if not np.isfinite(a).all():
            raise ValueError(f"{arg}: holds NaN or infinite values")
        return a
    return pose_vectors(a, dataset, arg=arg)


def _quantised_pair(span: np.ndarray, kp: np.ndarray, centres: np.ndarray, frames: int,
                    synth_frames: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray] | None:
    """(input, target) ``(frames, D)`` with the sampler's timing (module docstring), or None when
    the span's keyposes cover fewer than ``frames - 1`` quantised frames."""
    from .keypose_tokens import duration_class

    d = np.diff(kp)
    q = np.asarray([synth_frames[duration_class(int(v))] for v in d], dtype=np.int64)
    cover = np.cumsum(q)
    m = int(np.searchsorted(cover, frames - 1, side="left")) + 1  # keyposes needed
    if m > d.size:
        return None
    lab, _ = _core.assign(np.ascontiguousarray(span[kp[1:m + 1]]), centres)
    inp = synthesise(span[0], centres[np.asarray(lab)], q[:m])[:frames]
    tgt = np.empty_like(inp)
    tgt[0] = span[0]
    t = 1
    for i in range(m):
        a, di, qi = int(kp[i]), int(d[i]), int(q[i])
        pos = a + np.arange(1, qi + 1) * (di / qi)  # real frames (fractional) of the q output frames
        lo = np.floor(pos).astype(np.int64)
        hi = np.minimum(lo + 1, span.shape[0] - 1)
        w = (pos - lo)[:, None]
        seg = (1 - w) * span[lo] + w * span[hi]
        n = min(qi, frames - t)
        tgt[t:t + n] = seg[:n]
        t += n
        if t == frames:
            break
    return inp, tgt


def refiner_pairs(sequences: Mapping[tuple[str, str, int], npt.ArrayLike], centres: npt.ArrayLike, dataset: str, *,
                  frames: int = 125, stride: int = 10, threshold: float | None = None,
                  synth_frames: tuple[int, ...] | None = None) -> RefinerPairs:
    """The pairs of every window ``[s, s + frames)``, ``s = 0, stride, 2 stride, ...``, of each
    sequence (full FK positions ``(T, J, 3)`` or pose vectors, mm; module docstring); with
    ``synth_frames``, the sampler's quantised timing."""
    cfg = DATASETS[dataset] if dataset in DATASETS else None
    if cfg is None:
        raise ValueError(f"dataset: expected one of {sorted(DATASETS)}, got {dataset!r}")
    frames = _int(frames, "frames", 2)
    stride = _int(stride, "stride", 1)
    c = _centres(centres)
    if c.shape[1] != cfg.dims:
        raise ValueError(f"centres: {c.shape[1]} values per centre, expected {cfg.dims} for {dataset}")
    thr = cfg.threshold if threshold is None else float(threshold)
    if synth_frames is not None:
        sf = tuple(int(v) for v in synth_frames)
        if len(sf) != 5 or min(sf) < 1:
            raise ValueError(f"synth_frames: expected 5 positive frame counts, got {synth_frames!r}")
        spans, keys, starts = [], [], []
        for key, seq in sequences.items():
            x = _vectors_of(seq, dataset, f"sequences[{key!r}]")
            for s0 in range(0, x.shape[0] - frames + 1, stride):
                spans.append(x[s0:s0 + 4 * frames])
                keys.append(key)
                starts.append(s0)
        if not spans:
            raise ValueError(f"sequences: no sequence has {frames} frames")
        kps = _core.keyposes_batch(spans, threshold=thr)
        ins, tgs, kk, ss = [], [], [], []
        for span, kp, key, s0 in zip(spans, kps, keys, starts):
            pair = _quantised_pair(span, np.asarray(kp, dtype=np.int64), c, frames, sf)
            if pair is not None:
                ins.append(pair[0])
                tgs.append(pair[1])
                kk.append(key)
                ss.append(s0)
        if not ins:
            raise ValueError(f"sequences: no span covers {frames} frames of quantised keyposes")
        return RefinerPairs(inputs=np.stack(ins).astype(np.float32), targets=np.stack(tgs).astype(np.float32), keys=kk,
                            starts=np.asarray(ss, dtype=np.int64))
    wins, keys, starts = [], [], []
    for key, seq in sequences.items():
        x = _vectors_of(seq, dataset, f"sequences[{key!r}]")
        for s in range(0, x.shape[0] - frames + 1, stride):
            wins.append(x[s:s + frames])
            keys.append(key)
            starts.append(s)
    if not wins:
        raise ValueError(f"sequences: no sequence has {frames} frames")
    kps = _core.keyposes_batch(wins, threshold=thr)
    inputs = np.empty((len(wins), frames, cfg.dims), dtype=np.float32)
    for i, (w, kp) in enumerate(zip(wins, kps)):
        kp = np.asarray(kp, dtype=np.int64)
        lab, _ = _core.assign(np.ascontiguousarray(w[kp[1:]]), c)
        inputs[i] = synthesise(w[0], c[np.asarray(lab)], np.diff(kp))
    targets = np.stack(wins).astype(np.float32)
    return RefinerPairs(inputs=inputs, targets=targets, keys=keys, starts=np.asarray(starts, dtype=np.int64))
