"""Pair each incorrect repetition with its closest correct one (soft-DTW divergence, gamma 0.01).

As in the EC3D original (``dataset.py``), an incorrect repetition's correction target is the
correct repetition of the *same subject and movement* at the smallest soft-DTW divergence

    D(x, y) = sdtw(x, y) - (sdtw(x, x) + sdtw(y, y)) / 2,   gamma = 0.01,

with the squared-Euclidean frame cost of :func:`humomo.soft_dtw` and no band. All the cross
terms of every group and one self term per repetition go to the Rust kernel in **one**
``soft_dtw_batch`` call (multithreaded; arrays are borrowed, not copied).

Representation: :func:`pair_repetitions` pairs on :func:`~humomo.data.skeletons.preprocess_repetition`
output flattened to ``(T, 3J)`` in mm, the representation the corrector reads and is scored on.
Raw device coordinates would let where the subject stood and which way they faced (UI-PRMD's
inline lunge and shoulder extension are filmed at +-30-60 degrees) dominate the distance, and the
Kinect's frame-to-frame bone-length jitter add noise; after preprocessing only the posture and its
timing differ. In mm, frame costs are ~1e3-1e6, so gamma = 0.01 makes soft-DTW practically the hard
DTW cost; the choice still follows the original.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Hashable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field

import numpy as np

from .. import _core
from .skeletons import kinect_to_common, preprocess_repetition

GAMMA = 0.01


@dataclass(frozen=True)
class Pair:
    """An incorrect repetition, its paired correct one and the divergence between them;
    ``candidates`` holds every correct repetition of the group with its divergence."""

    incorrect: Hashable
    correct: Hashable
    divergence: float
    candidates: dict[Hashable, float]


@dataclass
class Pairing(Mapping[Hashable, Pair]):
    """Mapping incorrect key -> :class:`Pair`. ``unpaired``: incorrect keys whose group has no
    correct repetition. ``kernel_seconds``: wall time of the one batched call; ``seconds``: of the
    whole pairing including preprocessing (when :func:`pair_repetitions` did it)."""

    pairs: dict[Hashable, Pair]
    gamma: float
    representation: str
    batch_size: int
    kernel_seconds: float
    seconds: float
    unpaired: list[Hashable] = field(default_factory=list)

    def __getitem__(self, key: Hashable) -> Pair:
        return self.pairs[key]

    def __iter__(self) -> Iterator[Hashable]:
        return iter(self.pairs)

    def __len__(self) -> int:
        return len(self.pairs)

    def targets(self) -> dict[Hashable, Hashable]:
        """incorrect key -> correct key."""
        return {k: p.correct for k, p in self.pairs.items()}


def pair_sequences(
    sequences: Mapping[Hashable, np.ndarray],
    groups: Mapping[Hashable, Hashable],
    correct: Mapping[Hashable, bool],
    *,
    gamma: float = GAMMA,
    representation: str = "as given",
) -> Pairing:
    """The generic pairing: ``sequences[k]`` (T, d) or (T, J, 3) (flattened), ``groups[k]`` the
    group (e.g. (subject, movement)), ``correct[k]`` the label. Every incorrect sequence is paired
    with the correct sequence of its group at the smallest divergence (ties: the first in
    ``sequences`` order). One ``humomo.soft_dtw_batch`` call computes everything."""
    t0 = time.perf_counter()
    if not (gamma > 0 and np.isfinite(gamma)):
        raise ValueError(f"gamma: must be finite and > 0, got {gamma}")
    keys = list(sequences)
    for k in keys:
        if k not in groups or k not in correct:
            raise ValueError(f"groups, correct: no entry for {k!r}")
    flat: dict[Hashable, np.ndarray] = {}
    for k in keys:
        a = np.asarray(sequences[k], dtype=np.float64)
        a = np.ascontiguousarray(a.reshape(a.shape[0], -1)) if a.ndim == 3 else np.ascontiguousarray(a)
        if a.ndim != 2 or a.shape[0] < 1:
            raise ValueError(f"sequences[{k!r}]: expected (frames, features) or (frames, joints, 3), got {np.shape(sequences[k])}")
        flat[k] = a
    by_group: dict[Hashable, tuple[list, list]] = {}
    for k in keys:
        cor, inc = by_group.setdefault(groups[k], ([], []))
        (cor if correct[k] else inc).append(k)
    cross: list[tuple[Hashable, Hashable]] = []
    unpaired: list[Hashable] = []
    for cor, inc in by_group.values():
        if not cor:
            unpaired += inc
            continue
        cross += [(i, c) for i in inc for c in cor]
    involved = list(dict.fromkeys([k for pair in cross for k in pair]))
    xs = [flat[i] for i, _ in cross] + [flat[k] for k in involved]
    ys = [flat[c] for _, c in cross] + [flat[k] for k in involved]
    t1 = time.perf_counter()
    if xs:
        values, _, _ = _core.soft_dtw_batch(xs, ys, gamma=float(gamma), divergence=False, grad=False)
    else:
        values = np.zeros(0)
    t2 = time.perf_counter()
    self_term = dict(zip(involved, values[len(cross):]))
    cand: dict[Hashable, dict[Hashable, float]] = {}
    for (i, c), v in zip(cross, values[: len(cross)]):
        cand.setdefault(i, {})[c] = float(v - 0.5 * (self_term[i] + self_term[c]))
    pairs = {}
    for i, cs in cand.items():
        best = min(cs, key=cs.__getitem__)  # first minimum in insertion (= sequences) order
        pairs[i] = Pair(i, best, cs[best], cs)
    ordered = {k: pairs[k] for k in keys if k in pairs}
    return Pairing(ordered, float(gamma), representation, len(xs), t2 - t1, time.perf_counter() - t0, unpaired)


def pair_repetitions(
    repetitions: Mapping | Iterable,
    *,
    gamma: float = GAMMA,
    joints: str = "kinect",
    preprocess: Callable[[np.ndarray], np.ndarray] | None = None,
) -> Pairing:
    """Pair every incorrect UI-PRMD repetition with a correct one of the same subject and movement.

    ``repetitions``: a :class:`~humomo.data.uiprmd.UiprmdSet` (or any mapping / iterable of
    :class:`~humomo.data.uiprmd.Repetition`) of Kinect joints. Each is preprocessed by
    :func:`~humomo.data.skeletons.preprocess_repetition` on the ``joints`` set ("kinect": 22
    joints, "common": the 17 shared with EC3D), or by ``preprocess`` when given, flattened to
    (T, 3J) mm, and paired by :func:`pair_sequences` with groups (subject, movement). Keys are the
    repetitions' :class:`~humomo.data.uiprmd.RepKey`."""
    t0 = time.perf_counter()
    reps = list(repetitions.values()) if isinstance(repetitions, Mapping) else list(repetitions)
    if joints not in ("kinect", "common"):
        raise ValueError(f"joints: expected 'kinect' or 'common', got {joints!r}")
    if preprocess is None:
        if joints == "kinect":
            preprocess = preprocess_repetition
        else:
            def preprocess(p):
                return preprocess_repetition(kinect_to_common(p), "common")
        rep_name = f"preprocess_repetition ({joints}), (T, 3J) mm"
    else:
        rep_name = getattr(preprocess, "__name__", "custom preprocess")
    seqs, groups, correct = {}, {}, {}
    for r in reps:
        k = r.key
        if k in seqs:
            raise ValueError(f"repetitions: {k} appears twice")
        try:
            seqs[k] = preprocess(r.positions)
        except ValueError as e:
            raise ValueError(f"repetition {k} ({r.source}): {e}") from None
        groups[k] = (r.subject, r.movement)
        correct[k] = bool(r.correct)
    out = pair_sequences(seqs, groups, correct, gamma=gamma, representation=rep_name)
    out.seconds = time.perf_counter() - t0
    return out
