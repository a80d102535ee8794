"""The independent judge of exercise-feedback correction success (thesis chapter 6, Table 6.2).

The thesis judges a corrected repetition with the feedback model's *own* classifier
(:func:`humomo.eval.feedback.correction_success`); a corrector can then learn to please its
classifier. This judge is a second 20-way classifier (:func:`humomo.eval.feedback.class_index`:
10 movements x correct / incorrect) of a **different architecture**: a temporal CNN on joint-angle
and bone-direction trajectories at a fixed length, where :class:`~humomo.models.feedback.FeedbackGCN`
is a GCN on DCT coefficients of positions. It is trained (:mod:`humomo.train.judge`) only on the
real repetitions of a fold's training subjects, never on corrector outputs or test subjects.

Features (:func:`judge_features`)
---------------------------------
Input: ``positions (B, T, 22, 3)`` **mm**, the output of
:func:`humomo.data.skeletons.preprocess_repetition` on UI-PRMD's Kinect skeleton (root at 0,
y up, facing +z), zero-padded to a common ``T``, with ``lengths (B,)``. Each repetition is first
resampled **linearly in time** (:func:`resample`) from its own ``lengths[b]`` frames to
``frames`` (64) frames: sample ``i`` is the interpolation at frame ``i (lengths[b] - 1) /
(frames - 1)``, so the first and last frames are kept exactly and the padding is never read.
Then, per resampled frame, 72 pose channels (:data:`POSE_CHANNELS`):

- channels 0-62: the unit direction of each of the 21 bones, parent -> child, with the parents of
  :func:`humomo.data.skeletons.get_skeleton` ``("kinect")`` (bone ``b`` ends at joint ``b + 1``;
  x y z per bone; dimensionless);
- channels 63-71 (:data:`ANGLES`), radians in ``[0, pi]``, each the angle between two directions
  built from unit bone directions: knee flexion (thigh vs shank, 0 = straight), hip flexion
  (thigh vs the trunk's downward axis; flexion and abduction together), elbow flexion (upper arm
  vs forearm), shoulder flexion (upper arm vs the trunk's downward axis: the arm's elevation in
  any plane), left then right; and the trunk inclination (trunk axis vs the vertical +y). The
  trunk axis is the sum of the unit directions of Waist -> Spine and Spine -> Chest.

The output ``(B, CHANNELS, frames)`` float (:data:`CHANNELS` = 144) holds the 72 pose channels,
then the same channels minus their mean over the repetition's resampled frames: the motion about
the repetition's mean pose, which varies less from subject to subject than the posture itself (on
fold 0's validation subject s01 the centred channels raised the 20-way accuracy from about 0.78
to 0.82).

Everything is built from unit bone directions, so the features do not change when the repetition
is translated (even frame by frame) or when any bone is scaled; a rotation about the vertical
turns the directions and leaves the angles. Nothing depends on the padding. The training
augmentation (:mod:`humomo.train.judge`) reaches :func:`resample` through ``start`` / ``stop``
(a time crop) and ``warp`` (a monotone time warp).

Network (:class:`JudgeTCN`)
---------------------------
``BatchNorm1d(144)`` on the input channels, then ``len(widths)`` (3) blocks ``Conv1d(k=5, padding
2, no bias) -> BatchNorm1d -> ReLU -> Dropout(0.2)``, the second with stride 2, widths (64, 96,
128); global average and max pooling over time (concatenated, ``2 x 128``), dropout, ``Linear ->
20``, log-softmax. 144,244 parameters with the defaults. In eval mode it is deterministic and each
repetition's scores are independent of the others in the batch.
"""

from __future__ import annotations

import math
from typing import Any

import torch
from torch import nn

from ..data.skeletons import get_skeleton
from ._checks import check_repetitions
from .gcn import check_int

__all__ = ["ANGLES", "CHANNELS", "FRAMES", "JOINTS", "MIN_FRAMES", "POSE_CHANNELS", "JudgeTCN", "judge_features",
           "resample"]

_SK = get_skeleton("kinect")
#: Joints of the input (UI-PRMD Kinect).
JOINTS = len(_SK.joints)
#: Shortest repetition accepted (frames); equal to ``humomo.data.skeletons.MIN_FRAMES``.
MIN_FRAMES = 10
#: Resampled length of every repetition (frames).
FRAMES = 64
_CHILD = tuple(j for j, p in enumerate(_SK.parents) if p >= 0)
_PARENT = tuple(_SK.parents[j] for j in _CHILD)

_J = {n: i for i, n in enumerate(_SK.joints)}


def _bone(child: str, sign: float = 1.0) -> tuple[int, float]:
    """The bone ending at joint ``child`` (as its index in the bone channels) and a sign."""
    return _CHILD.index(_J[child]), sign


#: The trunk's axis, waist -> chest: the sum of the unit directions of its two bones (Waist ->
#: Spine, Spine -> Chest), so that it does not depend on their lengths. Downward: negated.
_TRUNK = (_bone("Spine"), _bone("Chest"))
_DOWN = tuple((b, -s) for b, s in _TRUNK)

#: The angle channels: name -> (vector 1, vector 2), each a sum of signed unit bone directions
#: ``((bone, sign), ...)`` (bone ``b``: the ``b``-th bone channel); ``None`` is the vertical +y.
#: Joint names are BVH-style: "Left upper leg" is the hip, "Left lower leg" the knee, "Left foot"
#: the ankle, "Left upper arm" the shoulder, "Left forearm" the elbow, "Left hand" the wrist; so
#: the bone ending at "Left lower leg" is the thigh, at "Left foot" the shank, at "Left forearm"
#: the upper arm, at "Left hand" the forearm.
ANGLES: dict[str, tuple[tuple[tuple[int, float], ...], tuple[tuple[int, float], ...] | None]] = {
    "left knee flexion": ((_bone("Left lower leg"),), (_bone("Left foot"),)),
    "right knee flexion": ((_bone("Right lower leg"),), (_bone("Right foot"),)),
    "left hip flexion": ((_bone("Left lower leg"),), _DOWN),
    "right hip flexion": ((_bone("Right lower leg"),), _DOWN),
    "left elbow flexion": ((_bone("Left forearm"),), (_bone("Left hand"),)),
    "right elbow flexion": ((_bone("Right forearm"),), (_bone("Right hand"),)),
    "left shoulder flexion": ((_bone("Left forearm"),), _DOWN),
    "right shoulder flexion": ((_bone("Right forearm"),), _DOWN),
    "trunk inclination": (_TRUNK, None),
}
#: Pose channels: 3 per bone, then one per angle (72).
POSE_CHANNELS = 3 * len(_CHILD) + len(ANGLES)
#: Feature channels: the pose channels, then the same centred on their mean over the repetition (144).
CHANNELS = 2 * POSE_CHANNELS


def resample(positions: torch.Tensor, lengths: torch.Tensor, frames: int = FRAMES, *,
             start: torch.Tensor | None = None, stop: torch.Tensor | None = None,
             warp: torch.Tensor | None = None) -> torch.Tensor:
    """Linear resampling in time: ``(B, T, ...)`` zero-padded, ``lengths (B,)`` -> ``(B, frames, ...)``.

    Sample ``i`` of repetition ``b`` is the linear interpolation at (fractional) frame
    ``start[b] + u_i (stop[b] - start[b])`` with ``u_i = i / (frames - 1)``; by default ``start = 0``
    and ``stop = lengths[b] - 1``. Positions are clamped to ``[0, lengths[b] - 1]``, so frames at
    or beyond a length are never read. ``start``/``stop``: ``(B,)`` floats (a time crop);
    ``warp``: ``(B,)`` in ``(-1, 1)``, a monotone time warp ``u -> u + warp sin(pi u) / pi`` (ends
    fixed; training augmentation)."""
    B = positions.shape[0]
    dt = positions.dtype
    last = (lengths.to(dt) - 1.0).clamp(min=0.0)  # (B,)
    s0 = torch.zeros_like(last) if start is None else start.to(dt)
    s1 = last if stop is None else stop.to(dt)
    u = torch.linspace(0.0, 1.0, frames, dtype=dt, device=positions.device)[None, :]
    if warp is not None:
        u = u + warp.to(dt)[:, None] * torch.sin(math.pi * u) / math.pi
    t = s0[:, None] + u * (s1 - s0)[:, None]  # (B, frames)
    t = torch.minimum(t.clamp(min=0.0), last[:, None])
    i0 = t.floor().to(torch.int64)
    i1 = torch.minimum(i0 + 1, (lengths.to(torch.int64) - 1).clamp(min=0)[:, None])
    w = (t - i0.to(dt)).view(B, frames, *([1] * (positions.ndim - 2)))
    rest = positions.shape[2:]

    def take(idx: torch.Tensor) -> torch.Tensor:
        return torch.gather(positions, 1, idx.view(B, frames, *([1] * len(rest))).expand(B, frames, *rest))

    return take(i0) * (1.0 - w) + take(i1) * w


def _unit(v: torch.Tensor, eps: float = 1e-9) -> torch.Tensor:
    n = torch.linalg.vector_norm(v, dim=-1, keepdim=True)
    return v / n.clamp(min=eps)


def _angle(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Angle (radians, [0, pi]) between the vectors ``a`` and ``b`` (..., 3); atan2 of the cross
    and dot products of the unit vectors (accurate near 0 and pi)."""
    a, b = _unit(a), _unit(b)
    return torch.atan2(torch.linalg.vector_norm(torch.cross(a, b, dim=-1), dim=-1), (a * b).sum(-1))


def judge_features(positions: torch.Tensor, lengths: torch.Tensor | None = None, frames: int = FRAMES, *,
                   start: torch.Tensor | None = None, stop: torch.Tensor | None = None,
                   warp: torch.Tensor | None = None) -> torch.Tensor:
    """The judge's input ``(B, CHANNELS, frames)`` from ``positions (B, T, 22, 3)`` mm (zero-padded;
    ``lengths (B,)`` frames, all ``T`` when None): bone unit directions and joint angles (radians)
    of each repetition resampled to ``frames`` (see the module docstring; ``start``/``stop``: a
    time crop, :func:`resample`). Vectorised over the batch; no checks (:class:`JudgeTCN` checks)."""
    if positions.ndim != 4 or positions.shape[2] != JOINTS or positions.shape[3] != 3:
        raise ValueError(f"positions: expected shape (batch, frames, {JOINTS}, 3) (joint positions in mm), "
                         f"got {tuple(positions.shape)}")
    frames = check_int("frames", frames, 2)
    B, T = positions.shape[0], positions.shape[1]
    if lengths is None:
        lengths = torch.full((B,), T, dtype=torch.int64, device=positions.device)
    p = resample(positions, torch.as_tensor(lengths, device=positions.device), frames, start=start, stop=stop,
                 warp=warp)
    child = torch.tensor(_CHILD, device=p.device)
    parent = torch.tensor(_PARENT, device=p.device)
    dirs = _unit(p[:, :, child] - p[:, :, parent])  # (B, frames, 21, 3)
    up = torch.zeros(3, dtype=p.dtype, device=p.device)
    up[1] = 1.0

    def vec(spec):
        return up.expand_as(dirs[:, :, 0]) if spec is None else sum(sign * dirs[:, :, b] for b, sign in spec)

    angles = [_angle(vec(first), vec(second)) for first, second in ANGLES.values()]
    f = torch.cat([dirs.flatten(2), torch.stack(angles, dim=2)], dim=2).transpose(1, 2)  # (B, 72, frames)
    return torch.cat([f, f - f.mean(dim=2, keepdim=True)], dim=1).contiguous()  # (B, CHANNELS, frames)


class JudgeTCN(nn.Module):
    """The independent judge: a temporal CNN on :func:`judge_features` (module docstring).

    ``forward(positions (B, T, 22, 3) mm, lengths (B,) or None) -> log_probs (B, classes)``.
    Parameters: ``classes`` (20), ``frames`` (64, the resampled length), ``widths`` (64, 96, 128:
    one Conv1d block each), ``kernel`` (5, odd), ``strides`` (1, 2, 1), ``dropout`` (0.2, after
    each block and before the linear layer). ``hparams`` rebuilds it: ``JudgeTCN(**m.hparams)``."""

    has_classifier = True
    has_corrector = False

    def __init__(self, classes: int = 20, *, frames: int = FRAMES, widths: tuple[int, ...] | list[int] = (64, 96, 128),
                 kernel: int = 5, strides: tuple[int, ...] | list[int] | None = None, dropout: float = 0.2):
        super().__init__()
        self.joints = JOINTS
        self.classes = check_int("classes", classes, 2)
        self.frames = check_int("frames", frames, 8)
        self.kernel = check_int("kernel", kernel, 1)
        if self.kernel % 2 == 0:
            raise ValueError(f"kernel: expected an odd integer, got {kernel}")
        widths = [check_int("widths", w, 1) for w in widths]
        if not widths:
            raise ValueError("widths: expected at least one block")
        if strides is None:
            strides = [2 if i == 1 else 1 for i in range(len(widths))]
        strides = [check_int("strides", s, 1) for s in strides]
        if len(strides) != len(widths):
            raise ValueError(f"strides: {len(strides)} strides for {len(widths)} blocks")
        if not 0.0 <= float(dropout) < 1.0:
            raise ValueError(f"dropout: expected a probability in [0, 1), got {dropout!r}")
        self.hparams: dict[str, Any] = dict(classes=self.classes, frames=self.frames, widths=list(widths),
                                            kernel=self.kernel, strides=list(strides), dropout=float(dropout))
        self.bn_in = nn.BatchNorm1d(CHANNELS)
        layers: list[nn.Module] = []
        c = CHANNELS
        for w, s in zip(widths, strides):
            layers += [nn.Conv1d(c, w, self.kernel, stride=s, padding=self.kernel // 2, bias=False), nn.BatchNorm1d(w),
                       nn.ReLU(), nn.Dropout(float(dropout))]
            c = w
        self.blocks = nn.Sequential(*layers)
        self.drop = nn.Dropout(float(dropout))
        self.head = nn.Linear(2 * c, self.classes)

    def _check(self, positions: torch.Tensor, lengths: torch.Tensor | None) -> torch.Tensor:
        """Checked ``lengths (B,)`` int64; ValueError / TypeError naming the argument."""
        return check_repetitions(positions, lengths, self.joints, MIN_FRAMES)

    def features(self, positions: torch.Tensor, lengths: torch.Tensor | None = None) -> torch.Tensor:
        """Checked :func:`judge_features` at this model's ``frames``: ``(B, CHANNELS, frames)``."""
        lengths = self._check(positions, lengths)
        return judge_features(positions, lengths, self.frames)

    def classify(self, features: torch.Tensor) -> torch.Tensor:
        """``(B, CHANNELS, frames)`` features -> log-probs ``(B, classes)``."""
        z = self.blocks(self.bn_in(features))
        z = torch.cat([z.mean(dim=2), z.amax(dim=2)], dim=1)
        return torch.log_softmax(self.head(self.drop(z)), dim=1)

    def forward(self, positions: torch.Tensor, lengths: torch.Tensor | None = None) -> torch.Tensor:
        """Log-probs ``(B, classes)`` of ``positions (B, T, 22, 3)`` mm (zero-padded, ``lengths (B,)``)."""
        return self.classify(self.features(positions, lengths))

