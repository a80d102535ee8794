"""Interpretable measures of one exercise repetition, and the plain-words hints built from them.

Exercise feedback (thesis chapter 6) returns a corrected repetition; a patient needs to hear
*what* to change. This module measures a repetition the way a physiotherapist would (joint angles
in degrees, sway in cm) and compares the input with its correction:
:func:`measure_repetition` gives each :data:`MEASURES` entry's value, :func:`hints` the two or
three that differ most, as sentences like "bend your knees more: smallest left knee angle 79° →
54°".

Input: positions ``(T, 22, 3)`` mm in the **Kinect** layout
(:data:`humomo.data.skeletons.KINECT_JOINTS`) after
:func:`humomo.data.skeletons.preprocess_repetition` (root at 0, y up, facing +z). Angles are
between bone vectors (180° = straight), elevations against the downward vertical (0° = arm
hanging, 90° = horizontal). Every value is a reduction over frames (smallest, largest or range)
of a per-frame series, so that one number describes the repetition.

These are heuristics for wording, not labels: UI-PRMD has one unnamed mistake per movement
(``shared/data/uiprmd/FORMAT.md``), so which measure a hint names is whatever changed most
between the input and the model's correction; nothing here was fitted to mistake types.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["MEASURES", "Hint", "Measure", "hints", "measure_repetition"]

# Kinect joint indices (humomo.data.skeletons.KINECT_JOINTS)
WAIST, SPINE, CHEST, NECK, HEAD = 0, 1, 2, 3, 4
L_SHOULDER, L_ELBOW, L_WRIST = 7, 8, 9
R_SHOULDER, R_ELBOW, R_WRIST = 11, 12, 13
L_HIP, L_KNEE, L_ANKLE = 14, 15, 16
R_HIP, R_KNEE, R_ANKLE = 18, 19, 20


@dataclass(frozen=True)
class Measure:
    """One interpretable number of a repetition: a per-frame series reduced by ``reduce``
    (``"min"`` | ``"max"``), in ``unit``; ``scale`` is the change (in ``unit``) that counts as
    one step when ranking hints; ``more`` / ``less`` are what to tell the patient when the
    correction raises / lowers the value. ``kind`` and ``joints`` say how the series is computed
    (:func:`_series`): ``"angle"`` at ``joints[1]`` between the bones to ``joints[0]`` and
    ``joints[2]`` (degrees); ``"elevation"`` of the bone ``joints[0] -> joints[1]`` from the
    downward vertical (degrees); ``"lean"`` of waist -> neck from the upward vertical (degrees);
    ``"sway"`` the neck's sideways (x, left-right) distance from its median position over the
    waist (cm; forward lean is ``"lean"``'s);
    ``"lift"`` the height of ankle ``joints[0]`` above ankle ``joints[1]`` (cm)."""

    key: str
    label: str
    unit: str
    reduce: str
    scale: float
    more: str
    less: str
    kind: str
    joints: tuple[int, ...] = ()


def _build() -> tuple[Measure, ...]:
    out: list[Measure] = []
    for side, (sh, el, wr, hip, kn, an, other_an) in (
        ("left", (L_SHOULDER, L_ELBOW, L_WRIST, L_HIP, L_KNEE, L_ANKLE, R_ANKLE)),
        ("right", (R_SHOULDER, R_ELBOW, R_WRIST, R_HIP, R_KNEE, R_ANKLE, L_ANKLE)),
    ):
        s = side[0]
        out += [
            Measure(f"knee_min_{s}", f"smallest {side} knee angle", "°", "min", 10.0, f"bend your {side} knee less",
                    f"bend your {side} knee more (go lower)", "angle", (hip, kn, an)),
            Measure(f"hip_min_{s}", f"smallest {side} hip angle", "°", "min", 10.0, f"bend less at your {side} hip",
                    f"bend more at your {side} hip", "angle", (CHEST, hip, kn)),
            Measure(f"elbow_min_{s}", f"smallest {side} elbow angle", "°", "min", 10.0,
                    f"keep your {side} arm straighter", f"bend your {side} elbow more", "angle", (sh, el, wr)),
            Measure(f"arm_max_{s}", f"highest {side} arm elevation", "°", "max", 10.0, f"raise your {side} arm higher",
                    f"do not raise your {side} arm as high", "elevation", (sh, el)),
            Measure(f"foot_lift_{s}", f"highest {side} foot lift", " cm", "max", 5.0, f"lift your {side} foot higher",
                    f"do not lift your {side} foot as high", "lift", (an, other_an)),
        ]
    out += [
        Measure("trunk_lean", "largest trunk lean", "°", "max", 8.0, "lean your trunk further forward",
                "keep your trunk upright", "lean", (WAIST, NECK)),
        Measure("trunk_sway", "sideways chest sway", " cm", "max", 3.0, "let your trunk follow the movement more",
                "keep your trunk steady, do not sway sideways", "sway", (WAIST, NECK)),
    ]
    return tuple(out)


#: The measures hints are drawn from (knees, hips, elbows, arm elevation and foot lift on each
#: side; trunk lean and sway).
MEASURES: tuple[Measure, ...] = _build()


def _angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angles in degrees between vectors ``a`` and ``b`` ``(..., 3)``."""
    c = np.einsum("...i,...i->...", a, b) / np.maximum(np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1), 1e-9)
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def _index(kind: str) -> tuple[list[int], np.ndarray]:
    rows = [i for i, m in enumerate(MEASURES) if m.kind == kind]
    return rows, np.array([MEASURES[i].joints for i in rows], dtype=np.int64).reshape(len(rows), -1)


_BY_KIND = {k: _index(k) for k in ("angle", "elevation", "lift", "lean", "sway")}


def _series(p: np.ndarray) -> np.ndarray:
    """Every measure's per-frame series, ``(T, len(MEASURES))``, vectorised by kind."""
    out = np.empty((p.shape[0], len(MEASURES)))
    rows, j = _BY_KIND["angle"]
    out[:, rows] = _angles(p[:, j[:, 0]] - p[:, j[:, 1]], p[:, j[:, 2]] - p[:, j[:, 1]])
    rows, j = _BY_KIND["elevation"]
    out[:, rows] = _angles(p[:, j[:, 1]] - p[:, j[:, 0]], np.array([0.0, -1.0, 0.0]))
    rows, j = _BY_KIND["lift"]
    out[:, rows] = (p[:, j[:, 0], 1] - p[:, j[:, 1], 1]) / 10.0
    trunk = p[:, NECK] - p[:, WAIST]
    rows, _ = _BY_KIND["lean"]
    out[:, rows] = _angles(trunk, np.array([0.0, 1.0, 0.0]))[:, None]
    rows, _ = _BY_KIND["sway"]
    d = trunk[:, 0]
    out[:, rows] = (np.abs(d - np.median(d)) / 10.0)[:, None]
    return out


def _check(positions) -> np.ndarray:
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim != 3 or p.shape[1:] != (22, 3):
        raise ValueError(f"positions: expected (frames, 22, 3) Kinect joint positions in mm, got shape {p.shape}")
    if p.shape[0] < 2:
        raise ValueError(f"positions: {p.shape[0]} frames; a repetition has at least 2")
    if not np.isfinite(p).all():
        t, j, _ = np.argwhere(~np.isfinite(p))[0]
        raise ValueError(f"positions: NaN or infinite value at frame {t}, joint {j}")
    return p


def measure_repetition(positions) -> dict[str, float]:
    """Every :data:`MEASURES` value of one preprocessed repetition ``(T, 22, 3)`` mm."""
    p = _check(positions)
    s = _series(p)
    lo, hi = s.min(axis=0), s.max(axis=0)
    return {m.key: float(lo[i] if m.reduce == "min" else hi[i]) for i, m in enumerate(MEASURES)}


@dataclass(frozen=True)
class Hint:
    """One piece of advice: ``text`` (e.g. "bend your left knee more (go lower): smallest left
    knee angle 79° → 54°"), from measure ``key`` going from ``before`` (the input) to ``after``
    (the correction), in ``unit``; ``score`` the change in units of the measure's ``scale``."""

    key: str
    text: str
    before: float
    after: float
    unit: str
    score: float

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


def hints(before, after, *, top: int = 3, threshold: float = 0.5) -> list[Hint]:
    """The (at most) ``top`` measures that change most from ``before`` (the input repetition) to
    ``after`` (its correction), both ``(T, 22, 3)`` mm preprocessed, as :class:`Hint` s, largest
    change first. A change under ``threshold`` times a measure's ``scale`` (5° for angles) is not
    worth saying; an empty list means nothing changed that much."""
    if top < 1:
        raise ValueError(f"top: expected an integer >= 1, got {top}")
    mb, ma = measure_repetition(before), measure_repetition(after)
    out = []
    for m in MEASURES:
        b, a = mb[m.key], ma[m.key]
        score = abs(a - b) / m.scale
        if score < threshold:
            continue
        advice = m.more if a > b else m.less
        out.append(Hint(m.key, f"{advice}: {m.label} {b:.0f}{m.unit} → {a:.0f}{m.unit}", b, a, m.unit.strip(), score))
    out.sort(key=lambda h: -h.score)
    return out[:top]
