"""Synthetic exercise repetitions in UI-PRMD's Kinect layout, made by humomo's own code.

These are **not recordings**: a rigid skeleton with the template bone lengths of
:data:`humomo.data.skeletons.KINECT_SKELETON` moved by smooth joint-angle curves, for examples,
the demo and tests that must run without a download. Nothing here is fitted to UI-PRMD.

:func:`synthetic_squat`: a deep squat (UI-PRMD movement 1) whose depth is the smallest knee
angle reached; ``knee_min=54`` is about the depth of UI-PRMD's correct squats and ``79`` that of
its incorrect ("not low enough") ones (``shared/data/uiprmd/FORMAT.md``: measured medians).
Output ``(frames, 22, 3)`` float64 mm, y up, facing +z, the feet on the ground (y = 0), 30 fps.
"""

from __future__ import annotations

import numpy as np

from .skeletons import KINECT_SKELETON

__all__ = ["synthetic_squat"]

_UP, _DOWN, _FWD = np.array([0.0, 1.0, 0.0]), np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.0, 1.0])


def _unit(x: float, y: float, z: float) -> np.ndarray:
    v = np.array([x, y, z], dtype=np.float64)
    return v / np.linalg.norm(v)


def _rot_x(deg: float) -> np.ndarray:
    """Rotation about +x by ``deg`` degrees (positive tips +y towards +z: a forward lean)."""
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def synthetic_squat(frames: int = 75, *, knee_min: float = 54.0, lean: float = 35.0, noise_mm: float = 0.0,
                    seed: int = 0) -> np.ndarray:
    """One synthetic deep squat (see the module docstring): stand, go down to a knee angle of
    ``knee_min`` degrees (180 = straight) with the trunk leaning forward by up to ``lean``
    degrees, come back up, arms held overhead in a V (about 140° of elevation, as in the
    overhead deep squat UI-PRMD records), knees tracking slightly outwards; optional Gaussian
    jitter of ``noise_mm`` per coordinate (seeded)."""
    if frames < 10:
        raise ValueError(f"frames: expected at least 10, got {frames}")
    if not 20.0 <= knee_min <= 180.0:
        raise ValueError(f"knee_min: expected degrees in [20, 180], got {knee_min}")
    sk = KINECT_SKELETON
    L = np.asarray(sk.template)
    # depth profile: 0 standing -> 1 at the bottom (half-way) -> 0, smooth (raised cosine)
    u = 0.5 - 0.5 * np.cos(2 * np.pi * np.linspace(0.0, 1.0, frames))
    bend = (180.0 - knee_min) * u  # knee flexion, degrees
    out = np.zeros((frames, len(sk.joints), 3))
    for t in range(frames):
        thigh_a = np.radians(0.7 * bend[t])  # hip flexion (thigh forward)
        shank_a = np.radians(0.3 * bend[t])  # shank backward: knee angle = 180 - bend
        trunk = _rot_x(lean * u[t])
        up = trunk @ _UP
        p = out[t]
        p[1] = L[1] * up
        p[2] = p[1] + L[2] * up
        p[3] = p[2] + L[3] * up
        p[4] = p[3] + L[4] * up
        p[5] = p[4] + L[5] * up
        for side, (col, sh, el, ha, hip, kn, an, toe) in ((1.0, (6, 7, 8, 9, 14, 15, 16, 17)),
                                                          (-1.0, (10, 11, 12, 13, 18, 19, 20, 21))):
            x = trunk @ np.array([side, 0.0, 0.0])
            upper = trunk @ _unit(side * 0.5, 0.7, 0.35)  # overhead V
            fore = trunk @ _unit(side * 0.3, 0.85, 0.3)
            thigh = _unit(side * 0.15, -np.cos(thigh_a), np.sin(thigh_a))
            p[col] = p[2] + L[col] * x
            p[sh] = p[col] + L[sh] * x
            p[el] = p[sh] + L[el] * upper
            p[ha] = p[el] + L[ha] * fore
            p[hip] = L[hip] * _unit(side * 0.9, 0.0, 0.45)
            p[kn] = p[hip] + L[kn] * thigh
            p[an] = p[kn] + L[an] * _unit(side * 0.05, -np.cos(shank_a), -np.sin(shank_a))
            p[toe] = p[an] + L[toe] * (0.3 * _DOWN + _FWD) / np.hypot(0.3, 1.0)
        # keep the feet on the ground: the waist goes down as the legs fold
        p -= np.array([0.0, p[[16, 20], 1].mean(), 0.0])
    if noise_mm > 0:
        out = out + np.random.default_rng(seed).normal(0.0, noise_mm, out.shape)
    return out
