"""Keypose token windows of the long-term predictor (thesis ch. 5): what the KP-GRU trains on and
what it reads at test time.

Training windows (``utils/h36motion3d.py::H36motion3D.__init__``, ``split == 0``, and
``utils/data_utils.py::find_keyposes_in_sequence`` of ``senakicir/keypose-prediction``): for a
tokenised training sequence (:func:`~humomo.data.keypose_tokens.tokenize` on the whole sequence)
every kept keypose ``i`` with ``observed - 1 <= i < n - future`` whose frame lies in
``[past_frames, T - future_frames]`` (100 and 125 frames) starts a window of the ``observed + future``
consecutive keyposes ``i - observed + 1 .. i + future`` (7 + 12 = 19): the first ``observed`` are
read from the ground truth, the ``future`` ones are the targets. The window's "test point" is the
keypose ``i`` itself (offset 0), so no last-frame keypose is inserted (the original's
``final_frame_kp`` only acts at validation / test).

Observed tokens of a past (:func:`observed_tokens`, the original's test windows with
``final_frame_kp = True``, ``LONGTERM.md`` 1.5): the keyposes of the frames before the last
observed frame ``t`` are extracted on their own, the pose at ``t`` is appended as the last
keypose (:func:`~humomo.data.keypose_tokens.tokenize` with ``split_at = T - 1``), the tokens are
pruned, and the last ``observed`` are kept (too few: the first is repeated in front, as
``find_keyposes_in_sequence`` pads with index 0). The original's test tokens also see the future
part when pruning the keypose at ``t`` (its per-test-point files are extracted from the whole
sequence split at ``t``); here only the past is read, so nothing of the future leaks. A padded
copy of keypose 0 keeps its duration :data:`~humomo.data.keypose_tokens.FIRST_DURATION`.

Arrays are kept once per keypose (``distributions (M, K)`` float32) and windows index into them,
so the Human3.6M set (about 10^4 windows x 19 x 1000 clusters) stays near 40 MB instead of 0.8 GB.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from .keypose_tokens import (
    DATASETS,
    NAIVE_STEP,
    KeyposeTokens,
    _int,
    duration_class,
    pose_vectors,
    soft_distribution,
    tokenize,
)

__all__ = [
    "OBSERVED_KEYPOSES",
    "FUTURE_KEYPOSES",
    "PAST_FRAMES",
    "FUTURE_FRAMES",
    "TokenWindows",
    "ObservedTokens",
    "training_windows",
    "observed_tokens",
]

#: Keyposes read from the ground truth (``input_kp``), the last observed frame included.
OBSERVED_KEYPOSES = 7
#: Future keyposes supervised in training (``output_kp``).
FUTURE_KEYPOSES = 12
#: Frames a training window's test point needs before it (``input_seq_n``).
PAST_FRAMES = 100
#: Frames a training window's test point needs after it (``output_seq_n``: 5 s at 25 fps).
FUTURE_FRAMES = 125


@dataclass(frozen=True)
class TokenWindows:
    """Training windows of the KP-GRU over a set of tokenised sequences.

    ``distributions (M, K)`` float32: soft cluster distribution (T = 0.03) of every kept keypose
    of every sequence; ``labels (M,)``, ``durations (M,)`` int64 (frames since the previous kept
    keypose, the first of a sequence :data:`~humomo.data.keypose_tokens.FIRST_DURATION`);
    ``index (N, observed + future)`` int64 rows into those arrays, one window per row;
    ``sequence (N,)`` which of ``keys`` a window comes from; ``frame (N,)`` the frame of its last
    observed keypose; ``observed``, ``future``: the split of a window."""

    dataset: str
    keys: tuple[Any, ...]
    distributions: np.ndarray
    labels: np.ndarray
    durations: np.ndarray
    index: np.ndarray
    sequence: np.ndarray
    frame: np.ndarray
    observed: int
    future: int

    def __len__(self) -> int:
        return int(self.index.shape[0])

    @property
    def clusters(self) -> int:
        return int(self.distributions.shape[1])

    def batch(self, rows: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(distributions (B, S, K) float32, durations (B, S) int64, labels (B, S) int64)`` of the
        windows ``rows`` (S = observed + future)."""
        r = np.asarray(rows, dtype=np.int64)
        if r.ndim != 1 or r.size == 0:
            raise ValueError(f"rows: expected a non-empty 1-D array of window indices, got shape {r.shape}")
        if r.min() < 0 or r.max() >= len(self):
            raise ValueError(f"rows: must be in [0, {len(self)}), got values in [{r.min()}, {r.max()}]")
        idx = self.index[r]
        return self.distributions[idx], self.durations[idx], self.labels[idx]


def training_windows(
    sequences: Mapping[Any, npt.ArrayLike],
    centres: npt.ArrayLike,
    *,
    dataset: str | None = None,
    observed: int = OBSERVED_KEYPOSES,
    future: int = FUTURE_KEYPOSES,
    past_frames: int = PAST_FRAMES,
    future_frames: int = FUTURE_FRAMES,
    scheme: str = "keyposes",
    step: int = NAIVE_STEP,
) -> TokenWindows:
    """All KP-GRU training windows of ``sequences`` (key -> positions (T, J, 3) or pose vectors
    (T, D), mm; e.g. :func:`~humomo.data.keypose_tokens.training_sequences`), tokenised with
    ``centres (K, D)``. See the module docstring for the window rule. A sequence too short for any
    window contributes none; no window at all is an error. ``scheme`` / ``step``: the token frames
    (:func:`~humomo.data.keypose_tokens.candidate_frames`; Table 5.6's ablations)."""
    if not isinstance(sequences, Mapping) or len(sequences) == 0:
        raise ValueError("sequences: expected a non-empty mapping key -> positions")
    obs = _int(observed, "observed", 1)
    fut = _int(future, "future", 1)
    pf = _int(past_frames, "past_frames", 0)
    ff = _int(future_frames, "future_frames", 0)
    c = np.asarray(centres, dtype=np.float64)
    keys, dists, labels, durs, index, seq_of, frame_of = [], [], [], [], [], [], []
    base = 0
    name = dataset
    for si, (key, pos) in enumerate(sequences.items()):
        a = np.asarray(pos, dtype=np.float64)
        x = pose_vectors(a, name, arg=f"sequences[{key!r}]") if a.ndim == 3 else a
        if name is None:
            name = "h36m" if x.shape[1] == DATASETS["h36m"].dims else "cmu"
        tok = tokenize(x, c, scheme=scheme, step=step)
        n, T = len(tok), tok.length
        keys.append(key)
        dists.append(soft_distribution(tok.poses, c).astype(np.float32))
        labels.append(tok.labels)
        durs.append(tok.durations)
        for i in range(obs - 1, n - fut):
            f = int(tok.frames[i])
            if pf <= f <= T - ff:
                index.append(base + np.arange(i - obs + 1, i + fut + 1))
                seq_of.append(si)
                frame_of.append(f)
        base += n
    if not index:
        raise ValueError(f"sequences: no window of {obs} + {fut} keyposes with {pf} frames before and {ff} after "
                         "its last observed keypose")
    return TokenWindows(
        dataset=str(name), keys=tuple(keys),
        distributions=np.concatenate(dists), labels=np.concatenate(labels).astype(np.int64),
        durations=np.concatenate(durs).astype(np.int64), index=np.stack(index).astype(np.int64),
        sequence=np.asarray(seq_of, dtype=np.int64), frame=np.asarray(frame_of, dtype=np.int64),
        observed=obs, future=fut,
    )


@dataclass(frozen=True)
class ObservedTokens:
    """The tokens the KP-GRU reads for one past (:func:`observed_tokens`).

    ``labels (n,)``, ``durations (n,)`` int64 (frames), ``classes (n,)`` duration classes,
    ``distributions (n, K)`` float64, ``poses (n, D)`` mm: the last ``n = observed`` keyposes,
    the last one the pose of the last observed frame; ``frames (n,)``: their frame indices in the
    past (repeated in front when the past has fewer keyposes); ``padded``: how many were repeated."""

    labels: np.ndarray
    durations: np.ndarray
    classes: np.ndarray
    distributions: np.ndarray
    poses: np.ndarray
    frames: np.ndarray
    padded: int


def observed_tokens(
    past: npt.ArrayLike,
    centres: npt.ArrayLike,
    *,
    observed: int = OBSERVED_KEYPOSES,
    threshold: float | None = None,
    arg: str = "past",
    scheme: str = "keyposes",
    step: int = NAIVE_STEP,
) -> ObservedTokens:
    """Tokens of a past motion whose last frame is "now" (module docstring: ``final_frame_kp``).

    ``past``: positions (T, J, 3) (full FK skeleton, 32 / 38 joints) or pose vectors (T, D), mm,
    T >= 2; ``centres (K, D)``. The keyposes of ``past[:-1]`` are extracted alone, the last frame
    is appended, labels / pruning / durations as :func:`~humomo.data.keypose_tokens.tokenize`
    (``scheme`` / ``step`` as there: a naive grid runs back from the last frame)."""
    a = np.asarray(past, dtype=np.float64) if not isinstance(past, np.ndarray) else past
    if not isinstance(a, np.ndarray) or a.ndim not in (2, 3):
        raise ValueError(f"{arg}: expected positions (T, J, 3) or pose vectors (T, D), got shape {np.shape(a)}")
    if a.shape[0] < 2:
        raise ValueError(f"{arg}: needs at least 2 frames (the keyposes before the last frame, and the last), "
                         f"got {a.shape[0]}")
    x = pose_vectors(a, arg=arg) if a.ndim == 3 else a
    obs = _int(observed, "observed", 1)
    c = np.asarray(centres, dtype=np.float64)
    tok: KeyposeTokens = tokenize(x, c, threshold=threshold, split_at=x.shape[0] - 1, scheme=scheme, step=step)
    n = len(tok)
    take = np.arange(max(0, n - obs), n)
    pad = obs - take.size
    rows = np.concatenate([np.zeros(pad, dtype=np.int64), take]) if pad > 0 else take
    dur = tok.durations[rows]  # a padded copy of keypose 0 keeps its FIRST_DURATION
    poses = tok.poses[rows]
    return ObservedTokens(
        labels=tok.labels[rows], durations=dur, classes=np.asarray(duration_class(dur), dtype=np.int64),
        distributions=soft_distribution(poses, c), poses=poses, frames=tok.frames[rows], padded=int(pad),
    )

