"""Active motion capture (ActiveMoCap, CVPR'20): a drone picks the viewpoints that make
monocular 3D pose estimation most accurate. The engine is Rust (``humomo-capture``); this
module is its Python face. Units: metres, seconds; world frame z up.

- :func:`simulate`: one run of a policy on a (T, 15, 3) motion.
- :func:`decide`: one planner decision on a problem you build (benchmarks, your own loop).
- :func:`energy`: the space-time pose energy, gradient and Hessian of a window.

Joint order (15, "MPI"): head, neck, r_shoulder, r_elbow, r_wrist, l_shoulder, l_elbow,
l_wrist, r_hip, r_knee, r_ankle, l_hip, l_knee, l_ankle, spine1 (the root).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from . import _core

__all__ = ["MODES", "POLICIES", "BONES", "Run", "simulate", "decide", "energy", "look_at"]

MODES = ("teleport", "flight")
POLICIES = ("active", "constant_rotation", "random", "constant_angle", "oracle")
#: The 14 bones (parent, child) of the 15-joint set.
BONES: tuple[tuple[int, int], ...] = tuple(tuple(b) for b in _core.ACTIVEMOCAP_BONES)  # type: ignore[misc]


@dataclass(frozen=True)
class Run:
    """The result of :func:`simulate`; per-step arrays have one row per decision (S steps)."""

    estimates: np.ndarray  # (S, 15, 3) middle-frame estimates (m)
    truths: np.ndarray  # (S, 15, 3) their ground truth
    drone: np.ndarray  # (S, 3) camera position when measuring
    candidates: np.ndarray  # (S, C, 3) candidate positions for the next step
    scores: np.ndarray  # (S, C) uncertainty scores (NaN where not computed, inf invalid)
    oracle_errors: np.ndarray  # (S, C) oracle policy: error each candidate would give (else NaN)
    chosen: np.ndarray  # (S,) chosen candidate
    frames: np.ndarray  # (S,) motion frame measured at each step
    errors: np.ndarray  # (S,) middle-frame mean per-joint error (m)
    errors_current: np.ndarray  # (S,) current-frame error (m)
    seconds: np.ndarray  # (S,) wall time of each decision
    mean_error: float  # mean of ``errors`` (m)
    mean_error_current: float
    bones: np.ndarray  # (14,) calibrated bone lengths (m)


def simulate(
    motion: npt.ArrayLike,
    *,
    fps: float,
    mode: str = "teleport",
    policy: str = "active",
    seed: int = 0,
    frames: int = 120,
    pixel_noise: float | None = None,
    lift_noise: float | None = None,
    pixel_bias: float = 0.0,
    lift_bias: float = 0.0,
    hessian: str = "gauss-newton",
    part: str = "whole",
    weights: tuple[float, float, float, float] | None = None,
    decision_weights: tuple[float, float, float, float] | None = None,
    flight_model: bool = True,
    record_scores: bool = False,
    smoothness: str = "position",
    lift_debias: bool = True,
    solver: str = "lm",
) -> Run:
    """Simulate ``frames`` decisions (5 Hz) of a drone filming ``motion``.

    ``motion``: (T, 15, 3) world positions in metres (z up) recorded at ``fps``; clips
    shorter than the run play forward and back. ``mode``: "teleport" (18 viewpoints on a
    7 m ring) or "flight" (a Rapier quadrotor, 9 directions). ``policy``: one of
    :data:`POLICIES`. ``weights``/``decision_weights``: (proj, smooth, lift, bone); the
    reconstruction defaults are tuned on CMU 06_13 and the decision defaults keep the
    thesis' smoothness 1 and projection 1e-3 (the thesis' weights are (1e-4, 1, 0.1, 1) and
    (1e-3, 1, 0.1, 1); ``docs/ACTIVEMOCAP.md``, H1 and H4). ``smoothness``: "position"
    (the thesis' ``|X_{f+1} - X_f|^2``), "motion" (against the previous estimate's
    motion, H2) or "relative" (the root-relative pose only, the root's path unsmoothed, H7).
    ``lift_debias``: rescale each lifted pose correcting for the lift noise's lengthening of
    bones (H3; False: the original's total-length rescale). ``solver``: "lm" (to convergence)
    or "original" (an emulation of the original's scipy trust region on the scalar energy,
    which stops short of the minimum; H8). ``pixel_noise`` (px) and ``lift_noise`` (m) are the standard
    deviations of the simulated detections (defaults 2.5 px, 0.055 m). ``pixel_bias`` (px) and
    ``lift_bias`` (m) make the noise biased, as the thesis' (per-joint means of real networks'
    errors): each joint gets a fixed mean error drawn once per run from N(0, bias^2) per
    coordinate, in the image and in the camera frame (``measure.rs``); default 0 (zero-mean).
    Deterministic for a seed. Errors: ``ValueError`` naming the argument."""
    if mode not in MODES:
        raise ValueError(f"mode: expected one of {MODES}, got {mode!r}")
    if policy not in POLICIES:
        raise ValueError(f"policy: expected one of {POLICIES}, got {policy!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed: expected a non-negative integer, got {seed!r}")
    if not np.isfinite(fps) or fps <= 0:
        raise ValueError(f"fps: must be > 0, got {fps}")
    d = _core.activemocap_simulate(
        motion, fps=float(fps), mode=mode, policy=policy, seed=int(seed), steps=int(frames),
        pixel_noise=pixel_noise, lift_noise=lift_noise, pixel_bias=float(pixel_bias), lift_bias=float(lift_bias),
        hessian=hessian, part=part, weights=weights,
        decision_weights=decision_weights, flight_model=flight_model, record_scores=record_scores,
        smoothness=smoothness, lift_debias=bool(lift_debias), solver=solver,
    )
    return Run(**d)


def look_at(eye: npt.ArrayLike, target: npt.ArrayLike) -> np.ndarray:
    """World-to-camera rotation (3, 3) of a camera at ``eye`` looking at ``target`` with
    world z up (rows: right, down, forward), the convention of the engine."""
    eye = np.asarray(eye, dtype=np.float64)
    fwd = np.asarray(target, dtype=np.float64) - eye
    n = np.linalg.norm(fwd)
    if not np.isfinite(n) or n < 1e-9:
        raise ValueError("target: must differ from eye")
    fwd /= n
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right = right / np.linalg.norm(right) if np.linalg.norm(right) > 1e-9 else np.array([1.0, 0.0, 0.0])
    down = np.cross(fwd, right)
    return np.stack([right, down, fwd])


INTRINSICS = (512.0, 512.0, 288.0, 1024.0, 576.0)  # f, cx, cy, width, height (px)


def energy(x: npt.ArrayLike, *, rotations, centres, keypoints, lifts, bones, weights=(1e-4, 1.0, 0.1, 1.0),
           intrinsics=INTRINSICS, hessian: str = "exact") -> tuple[float, np.ndarray, np.ndarray]:
    """Energy, gradient (F*45,) and dense Hessian of a window of F frames with one view
    (``rotations`` (F, 3, 3), ``centres`` (F, 3), ``keypoints`` (F, 15, 2) px) and one
    lifted root-relative pose (``lifts`` (F, 15, 3) m) each, at ``x`` (F, 15, 3)."""
    return _core.activemocap_energy(x, rotations=rotations, centres=centres, keypoints=keypoints, lifts=lifts,
                                    bones=bones, weights=tuple(weights), intrinsics=tuple(intrinsics), hessian=hessian)


def decide(x0: npt.ArrayLike, *, rotations, centres, keypoints, lifts, bones, candidate_rotations, candidate_centres,
           weights=(1e-4, 1.0, 0.1, 1.0), decision_weights=(1e-3, 1.0, 0.1, 1.0), intrinsics=INTRINSICS,
           future: int = 1, hessian: str = "gauss-newton", part: str = "whole", repeat: int = 1) -> dict:
    """One decision: reconstruct the measured frames from ``x0`` (M, 15, 3), forecast
    ``future`` frames, and score each candidate (cameras per future frame:
    ``candidate_rotations`` (C, future, 3, 3), ``candidate_centres`` (C, future, 3)).
    Returns ``estimate``, ``future``, ``scores`` (C,), ``covariances`` (C, 15, 3, 3) of the
    immediate-future frame's joints, ``iterations`` and ``seconds``
    (median wall time over ``repeat`` runs)."""
    return _core.activemocap_decide(
        x0, rotations=rotations, centres=centres, keypoints=keypoints, lifts=lifts, bones=bones,
        candidate_rotations=candidate_rotations, candidate_centres=candidate_centres, intrinsics=tuple(intrinsics),
        weights=tuple(weights), decision_weights=tuple(decision_weights), future=future, hessian=hessian, part=part,
        repeat=repeat,
    )
