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

The original trains on the keyposes' own poses, not their centres ("NO CC" in
``pretrained/interpolator/h36m_args.txt``) and resamples windows of other lengths to 125 frames;
here the refiner sees centres, as it does at test time, and windows are always 125 real frames.
Keypose durations are the true ones, not the 5 sampled classes.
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


def refiner_pairs(sequences: Mapping[tuple[str, str, int], npt.ArrayLike], centres: npt.ArrayLike, dataset: str, *,
                  frames: int = 125, stride: int = 10, threshold: float | None = None) -> RefinerPairs:
    """The pairs of every window ``[s, s + frames)``, ``s = 0, stride, 2 stride, ...``, of each
    sequence (full FK positions ``(T, J, 3)`` or pose vectors, mm; module docstring)."""
    cfg = DATASETS[dataset] if dataset in DATASETS else None
    if cfg is None:
        raise ValueError(f"dataset: expected one of {sorted(DATASETS)}, got {dataset!r}")
    frames = _int(frames, "frames", 2)
    stride = _int(stride, "stride", 1)
    c = _centres(centres)
    if c.shape[1] != cfg.dims:
        raise ValueError(f"centres: {c.shape[1]} values per centre, expected {cfg.dims} for {dataset}")
    thr = cfg.threshold if threshold is None else float(threshold)
    wins, keys, starts = [], [], []
    for key, seq in sequences.items():
        x = pose_vectors(seq, dataset, arg=f"sequences[{key!r}]")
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
