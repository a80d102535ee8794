"""Keypose tokens of the long-term predictor (thesis ch. 5): cluster labels + durations.

A motion is summarised by its keyposes (the frames where linear interpolation between
neighbours would miss the motion by more than a threshold), each keypose by the label of its
nearest k-means centre, and the time between keyposes by one of 5 duration classes. This module
builds those tokens from the Rust kernels (``_core.keyposes``, ``kmeans``, ``assign``,
``prune_keyposes``) with the settings of the original code, ``senakicir/keypose-prediction``
(``main_keypose.py``, ``utils/keypose_extract/``, ``utils/loss_funcs.py``, ``utils/data_utils.py``;
``shared/research/ORIGINALS.md`` section 3):

=====================  ==========================================  ==========================
                       Human3.6M                                   CMU-Mocap
=====================  ==========================================  ==========================
pose vector            22 joints ``H36M_USED_22`` -> 66 values, mm  25 joints ``CMU_USED_25``
                                                                   -> 75 values (~mm)
frames                 25 fps                                      60 fps (120 Hz, every 2nd)
keypose threshold      500 (Euclidean norm of the whole vector)    250
clusters               1000                                        100
training data          S1, S6, S7, S8, S9 (S11 is validation)      ``train`` split, 6 actions
=====================  ==========================================  ==========================

Pose vectors are root-centred positions (root translation and rotation zeroed before forward
kinematics, as :mod:`humomo.kinematics` does), **not** mean-normalised: the original clusters the
raw millimetre vectors. Human3.6M frames whose head (joint 14) is below the right foot (joint 3)
have their vertical coordinate negated first (``load_human36m_full_data``). The original's FK
keeps the skeleton's (x, y, z) with y vertical; humomo's FK orders axes (x, z, y), so the
vertical axis is index 2 here (no frame of the release here meets the condition). Distances and
k-means are invariant to the axis order, so the tokens are those of the original.

Tokens (:class:`KeyposeTokens`): keypose frames after pruning, labels (nearest centre),
durations (frames since the previous kept keypose; the first keypose gets the original's
placeholder :data:`FIRST_DURATION` = 10), duration classes (:func:`duration_class`). The GRU
reads a keypose as :func:`soft_distribution` (heated softmax of the max-scaled negative
distances, T = 0.03) and a duration as :func:`duration_targets` (soft one-hot over 5 classes);
sampled classes decode to 3 / 6 / 12 / 16 / 25 frames (:func:`decode_duration`).

The thesis' section and equation numbers could not be checked here (no thesis text in
``shared/research``); the docstrings cite the original code, which ORIGINALS.md verified.
"""

from __future__ import annotations

import io
import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from .. import _core
from .._atomic import save_atomic
from ..kinematics import CMU_USED_25, H36M_USED_22
from .protocols import CMU_KEYPOSE_ACTIONS

__all__ = [
    "DATASETS",
    "KeyposeConfig",
    "KeyposeTokens",
    "FIRST_DURATION",
    "DURATION_EDGES",
    "DURATION_FRAMES",
    "SYNTH_FRAMES",
    "TEMPERATURE",
    "TOKEN_SCHEMES",
    "NAIVE_STEP",
    "H36M_TRAIN_SUBJECTS",
    "CMU_VAL_FILES",
    "CENTRES_FORMAT",
    "SHIPPED_DIR",
    "pose_vectors",
    "training_sequences",
    "extract_keyposes",
    "candidate_frames",
    "fit_clusters",
    "tokenize",
    "soft_distribution",
    "label_distribution",
    "duration_class",
    "duration_targets",
    "decode_duration",
    "token_statistics",
    "save_centres",
    "load_centres",
    "shipped_centres_path",
    "load_shipped_centres",
]


@dataclass(frozen=True)
class KeyposeConfig:
    """The original's per-dataset keypose settings (``pretrained/kp_model/*_args.txt``).

    ``joints``: skeleton joints kept in the pose vector (``dimension_info``); ``skeleton_joints``:
    joints of the full FK skeleton; ``threshold``: keypose threshold on the Euclidean norm of the
    whole pose-vector difference, mm; ``fps``: frame rate the durations are counted at."""

    name: str
    clusters: int
    threshold: float
    joints: tuple[int, ...]
    joint_set: str
    skeleton_joints: int
    fps: float

    @property
    def dims(self) -> int:
        """Length of the pose vector, ``3 * len(joints)``."""
        return 3 * len(self.joints)


#: ``h36m``: 1000 clusters, 500 mm, 66-D, 25 fps; ``cmu``: 100 clusters, 250 mm, 75-D, 60 fps.
DATASETS: dict[str, KeyposeConfig] = {
    "h36m": KeyposeConfig("h36m", 1000, 500.0, H36M_USED_22, "humomo.kinematics.H36M_USED_22", 32, 25.0),
    "cmu": KeyposeConfig("cmu", 100, 250.0, CMU_USED_25, "humomo.kinematics.CMU_USED_25", 38, 60.0),
}
#: Human3.6M clustering subjects: the original's ``[1,5,6,7,8,9]`` minus the test subject 5.
H36M_TRAIN_SUBJECTS: tuple[str, ...] = ("S1", "S6", "S7", "S8", "S9")
#: CMU training files held out for validation (the public release has no ``val/`` folder; the
#: same files as :data:`humomo.train.loop.CMU_VAL_FILES`).
CMU_VAL_FILES: tuple[int, ...] = (5,)
#: Duration of the first keypose of a sequence (``load_keyposes``: ``keypose["duration"] = 10.0``).
FIRST_DURATION = 10
#: Upper edges (frames, inclusive) of duration classes 0-3; class 4 is ``> 25``
#: (``categorize_durations``: ``<= 5``, ``(5, 10]``, ``(10, 14]``, ``(14, 25]``, ``> 25``).
DURATION_EDGES: tuple[float, ...] = (5.0, 10.0, 14.0, 25.0)
#: Frames a duration class decodes to (``decategorize_durations``: ``{0:3, 1:6, 2:12, 3:16, 4:25}``).
DURATION_FRAMES: tuple[int, ...] = (3, 6, 12, 16, 25)
#: Frames each duration class spans in the synthesised motion of the original's evaluation
#: (``run_value.py``: the sampled class is fed back as the soft vector of its decoded duration,
#: and the interpolation decodes that vector's argmax: class 4 (25 frames) -> class 3 -> 16).
SYNTH_FRAMES: tuple[int, ...] = (3, 6, 12, 16, 16)
#: Token temperature ``kd_t`` of the heated softmax.
TEMPERATURE = 0.03
#: How a sequence's token frames are chosen (thesis Table 5.6): ``"keyposes"`` (the thesis'
#: method: recursive subdivision at the threshold, then pruning), ``"naive"`` (every
#: :data:`NAIVE_STEP`-th frame, not pruned), ``"naive-pruned"`` (the same, pruned) and
#: ``"every-pose"`` (every frame clustered, then pruned, so a run of one label keeps its ends).
TOKEN_SCHEMES: tuple[str, ...] = ("keyposes", "naive", "naive-pruned", "every-pose")
#: Frames between the tokens of the naive schemes (Table 5.6: "naive sampling every 15 frames").
NAIVE_STEP = 15
#: ``format`` field of the centres file.
CENTRES_FORMAT = "humomo-keypose-centres/1"
#: Folder of the shipped centres (``centres-<dataset>.npz`` with a ``.md`` card each).
SHIPPED_DIR = Path(__file__).resolve().parents[1] / "models_onnx" / "keypose"

# Soft one-hot weights of the 5 classes (categorize_durations).
_DURATION_SOFT = np.array(
    [
        [0.9, 0.1, 0.0, 0.0, 0.0],
        [0.1, 0.8, 0.1, 0.0, 0.0],
        [0.0, 0.1, 0.8, 0.1, 0.0],
        [0.0, 0.0, 0.1, 0.8, 0.1],
        [0.0, 0.0, 0.0, 0.1, 0.9],
    ]
)
_MAX_SCALE_EPS = 1e-7  # dist_to_prob: distances / (max + 1e-7)
_META_REQUIRED = ("format", "dataset", "clusters", "threshold", "subjects", "seed", "joints", "units")


# --- argument checks -------------------------------------------------------------------------


def _config(dataset: str) -> KeyposeConfig:
    if not isinstance(dataset, str) or dataset not in DATASETS:
        raise ValueError(f"dataset: expected one of {sorted(DATASETS)}, got {dataset!r}")
    return DATASETS[dataset]


def _float_array(x: npt.ArrayLike, arg: str) -> np.ndarray:
    if isinstance(x, (str, bytes)):
        raise TypeError(f"{arg}: expected a numeric array, got a string")
    a = np.asarray(x)
    if a.dtype == object or not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        raise TypeError(f"{arg}: expected a numeric array, got dtype {a.dtype}")
    return a.astype(np.float64, copy=False)


def _check_finite(a: np.ndarray, arg: str) -> None:
    if a.size and not np.isfinite(a).all():
        bad = np.argwhere(~np.isfinite(a))[0]
        raise ValueError(f"{arg}: contains NaN or inf (first at index {tuple(int(i) for i in bad)})")


def _vectors(x: npt.ArrayLike, arg: str, dataset: str | None = None) -> tuple[np.ndarray, KeyposeConfig]:
    """``x`` as pose vectors (T, D) float64, with the dataset they belong to.

    Accepts full-skeleton positions (T, 32, 3) / (T, 38, 3) (converted by :func:`pose_vectors`)
    or pose vectors (T, 66) / (T, 75)."""
    a = _float_array(x, arg)
    if a.ndim == 3:
        return pose_vectors(a, dataset, arg=arg), _config(_infer_dataset(a, arg, dataset))
    if a.ndim != 2:
        raise ValueError(f"{arg}: expected positions (T, J, 3) or pose vectors (T, D), got shape {a.shape}")
    if a.shape[0] == 0:
        raise ValueError(f"{arg}: is empty (0 frames)")
    cfg = _config(dataset) if dataset is not None else next((c for c in DATASETS.values() if c.dims == a.shape[1]), None)
    if cfg is None or cfg.dims != a.shape[1]:
        want = " or ".join(f"{c.dims} ({c.name})" for c in DATASETS.values()) if cfg is None else f"{cfg.dims} ({cfg.name})"
        raise ValueError(f"{arg}: pose vectors of {a.shape[1]} values; expected {want}")
    _check_finite(a, arg)
    return np.ascontiguousarray(a), cfg


def _infer_dataset(a: np.ndarray, arg: str, dataset: str | None) -> str:
    if dataset is not None:
        cfg = _config(dataset)
        if a.shape[1:] != (cfg.skeleton_joints, 3):
            raise ValueError(f"{arg}: {cfg.name} positions are (T, {cfg.skeleton_joints}, 3), got shape {a.shape}")
        return dataset
    for cfg in DATASETS.values():
        if a.shape[1:] == (cfg.skeleton_joints, 3):
            return cfg.name
    raise ValueError(f"{arg}: expected positions (T, 32, 3) (h36m) or (T, 38, 3) (cmu), got shape {a.shape}")


def _centres(centres: npt.ArrayLike, arg: str = "centres") -> np.ndarray:
    c = _float_array(centres, arg)
    if c.ndim != 2 or c.shape[0] == 0 or c.shape[1] == 0:
        raise ValueError(f"{arg}: expected (clusters, D) with clusters, D >= 1, got shape {c.shape}")
    _check_finite(c, arg)
    return np.ascontiguousarray(c)


def _threshold(threshold: float | None, cfg: KeyposeConfig) -> float:
    if threshold is None:
        return cfg.threshold
    if isinstance(threshold, bool) or not isinstance(threshold, (int, float, np.integer, np.floating)):
        raise TypeError(f"threshold: expected a number, got {type(threshold).__name__}")
    t = float(threshold)
    if not math.isfinite(t) or t < 0:
        raise ValueError(f"threshold: must be finite and >= 0 (mm), got {threshold!r}")
    return t


def _int(value: object, arg: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{arg}: expected an integer, got {type(value).__name__}")
    if value < minimum:
        raise ValueError(f"{arg}: must be an integer >= {minimum}, got {value}")
    return int(value)


# --- pose vectors and data -------------------------------------------------------------------


def pose_vectors(positions: npt.ArrayLike, dataset: str | None = None, *, arg: str = "positions") -> np.ndarray:
    """Pose vectors the original clusters: full FK positions -> (T, 3 J_used) float64, mm.

    ``positions``: (T, 32, 3) Human3.6M or (T, 38, 3) CMU root-centred FK output of
    :mod:`humomo.kinematics` (axes (x, z, y)); ``dataset`` is inferred from the joint count when
    omitted. Keeps the joints of ``DATASETS[dataset].joints`` (joint ``j`` -> values ``3k..3k+2``
    for its position ``k`` in that list). Human3.6M only: frames whose head (joint 14) is below
    the right foot (joint 3) get their vertical coordinate (index 2 here; the original's FK
    index 1) negated on every joint, as ``utils/h36motion3d.py::load_human36m_full_data`` does.
    """
    a = _float_array(positions, arg)
    if a.ndim != 3:
        raise ValueError(f"{arg}: expected positions (T, J, 3), got shape {a.shape}")
    name = _infer_dataset(a, arg, dataset)
    if a.shape[0] == 0:
        raise ValueError(f"{arg}: is empty (0 frames)")
    _check_finite(a, arg)
    cfg = DATASETS[name]
    if name == "h36m":
        upside_down = a[:, 14, 2] < a[:, 3, 2]
        if upside_down.any():
            a = a.copy()
            a[upside_down, :, 2] *= -1.0
    return np.ascontiguousarray(a[:, list(cfg.joints), :].reshape(a.shape[0], cfg.dims))


def training_sequences(
    root: str | os.PathLike[str],
    dataset: str,
    *,
    subjects: Sequence[str] | None = None,
    val_files: Sequence[int] = CMU_VAL_FILES,
    mode: str = "as released",
) -> dict[tuple[str, str, int], np.ndarray]:
    """The sequences the centres are fitted on: key -> full FK positions (T, J, 3), mm.

    ``"h36m"``: ``root`` as :func:`~humomo.data.load_h36m` (``shared/data/h36m``), ``subjects``
    (default :data:`H36M_TRAIN_SUBJECTS`), all 15 actions, 25 fps, ``mode`` "as released" (the
    release's copies of S5 data in S6/S8 are kept, as the original trains) or "clean".
    ``"cmu"``: ``root`` as :func:`~humomo.data.load_cmu` (``shared/data/cmu``), the ``train``
    split at 60 fps (``step=2``, ``load_cmu_full_data(sample_rate=2)``), the 6 keypose actions,
    without the files ``<action>_<k>`` with ``k`` in ``val_files``."""
    import warnings

    from .cmu import load_cmu
    from .h36m import load_h36m

    cfg = _config(dataset)
    if cfg.name == "h36m":
        subs = tuple(H36M_TRAIN_SUBJECTS if subjects is None else subjects)
        if not subs:
            raise ValueError("subjects: is empty")
        if "S5" in subs:
            raise ValueError("subjects: S5 is the test subject")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the release's missing files are known (MANIFEST.md)
            ms = load_h36m(root, mode=mode, subjects=subs)
        out = {k: v for k, v in ms.items() if k[0] in set(subs)}
    else:
        if subjects is not None:
            raise ValueError("subjects: the CMU release has no subjects; use val_files")
        if mode != "as released":
            raise ValueError(f"mode: {mode!r} is a Human3.6M option; the CMU release has one mode")
        held = {_int(k, "val_files", 1) for k in val_files}
        ms = load_cmu(root, step=2, warn=False)
        out = {k: v for k, v in ms.items() if k[0] == "train" and k[1] in CMU_KEYPOSE_ACTIONS and k[2] not in held}
    if not out:
        raise ValueError(f"root: no {cfg.name} training sequence under {root}")
    return dict(sorted(out.items()))


def extract_keyposes(vectors: npt.ArrayLike, *, threshold: float | None = None) -> np.ndarray:
    """Keypose frames of one sequence by recursive subdivision (``pline.py::recSubdivide``).

    ``vectors``: pose vectors (T, D) or positions (T, J, 3) (see :func:`pose_vectors`).
    Starting from the first and last frame, the frame whose pose is farthest (Euclidean norm of
    the whole D-vector, mm) from the linear interpolation of the segment ends is split off while
    that distance is strictly greater than ``threshold`` (default: the dataset's, 500 / 250 mm).
    Returns the frame indices (int64, strictly increasing, with 0 and T - 1)."""
    x, cfg = _vectors(vectors, "vectors")
    return _core.keyposes(x, threshold=_threshold(threshold, cfg))


def _scheme(scheme: str) -> str:
    if not isinstance(scheme, str) or scheme not in TOKEN_SCHEMES:
        raise ValueError(f"scheme: expected one of {list(TOKEN_SCHEMES)}, got {scheme!r}")
    return scheme


def _frames_of(x: np.ndarray, scheme: str, thr: float, step: int, *, anchor_end: bool) -> np.ndarray:
    """Candidate frames of one stretch ``x (T, D)``. Naive grids start at frame 0, or with
    ``anchor_end`` end one step after the stretch (so the frame that follows it is on the grid)."""
    T = x.shape[0]
    if scheme == "keyposes":
        return _core.keyposes(x, threshold=thr)
    if scheme == "every-pose":
        return np.arange(T, dtype=np.int64)
    if anchor_end:
        return np.arange(T - step, -1, -step, dtype=np.int64)[::-1].copy()
    return np.arange(0, T, step, dtype=np.int64)


def candidate_frames(
    vectors: npt.ArrayLike,
    scheme: str = "keyposes",
    *,
    threshold: float | None = None,
    step: int = NAIVE_STEP,
    split_at: int | None = None,
) -> np.ndarray:
    """Token frames of one sequence before labelling and pruning, by ``scheme``
    (:data:`TOKEN_SCHEMES`, thesis Table 5.6).

    ``"keyposes"``: :func:`extract_keyposes` at ``threshold``; ``"naive"`` / ``"naive-pruned"``:
    frames ``0, step, 2 step, ...``; ``"every-pose"``: every frame. With ``split_at = p`` the frames
    before and from ``p`` are chosen separately (no future leaks into the past); a naive grid then
    runs through ``p`` (``p - step, p - 2 step, ... >= 0`` before, ``p, p + step, ...`` from it), so
    a past whose last frame is appended as ``p`` has tokens ``step`` frames apart, as the training
    windows have. Returns int64 frame indices, strictly increasing."""
    x, cfg = _vectors(vectors, "vectors")
    sch = _scheme(scheme)
    thr = _threshold(threshold, cfg)
    st = _int(step, "step", 1)
    if split_at is None:
        return _frames_of(x, sch, thr, st, anchor_end=False)
    p = _int(split_at, "split_at", 1)
    T = x.shape[0]
    if p >= T:
        raise ValueError(f"split_at: must be in [1, {T - 1}] for {T} frames, got {p}")
    head = _frames_of(x[:p], sch, thr, st, anchor_end=True)
    return np.concatenate([head, _frames_of(x[p:], sch, thr, st, anchor_end=False) + p])


# --- clusters ---------------------------------------------------------------------------------


def fit_clusters(
    sequences: Iterable[npt.ArrayLike],
    dataset: str,
    *,
    clusters: int | None = None,
    threshold: float | None = None,
    seed: int = 0,
    n_init: int = 10,
    max_iter: int = 300,
    subjects: Sequence[str] = (),
    extra_meta: Mapping[str, Any] | None = None,
    scheme: str = "keyposes",
    step: int = NAIVE_STEP,
) -> tuple[np.ndarray, dict[str, Any]]:
    """k-means centres of the keyposes of the training sequences (``main_keypose.py``).

    ``sequences``: positions (T, J, 3) or pose vectors (T, D) of ``dataset`` (the training
    sequences only). Every sequence's keyposes (:func:`extract_keyposes`, *before* pruning, as the
    original clusters them) are stacked and clustered into ``clusters`` (default 1000 / 100)
    with :func:`humomo.kmeans` (k-means++ seeding, Lloyd, best of ``n_init``; scikit-learn's
    ``KMeans()`` defaults of the original's time were ``n_init=10, max_iter=300, tol=1e-4``),
    seeded and deterministic. Returns ``(centres, meta)``: centres (clusters, D) float64 holding
    float32-rounded values (the stored precision, so a saved and reloaded file tokenises
    identically), and the metadata :func:`save_centres` writes (``subjects`` is recorded as given).
    ``scheme`` (Table 5.6's ablations, :data:`TOKEN_SCHEMES`): the frames clustered are
    :func:`candidate_frames` of that scheme (``step`` for the naive ones); recorded as ``tokens``
    (and ``step``) in the metadata when it is not ``"keyposes"``.
    """
    cfg = _config(dataset)
    if isinstance(sequences, (np.ndarray, str, bytes, Mapping)) or not hasattr(sequences, "__iter__"):
        raise TypeError("sequences: expected a list of arrays (one per sequence)")
    sequences = list(sequences)
    if len(sequences) == 0:
        raise ValueError("sequences: is empty")
    k = cfg.clusters if clusters is None else _int(clusters, "clusters", 1)
    thr = _threshold(threshold, cfg)
    seed = _int(seed, "seed", 0)
    n_init = _int(n_init, "n_init", 1)
    max_iter = _int(max_iter, "max_iter", 1)
    sch = _scheme(scheme)
    st = _int(step, "step", 1)
    vecs = [_vectors(s, f"sequences[{i}]", cfg.name)[0] for i, s in enumerate(sequences)]
    if sch == "keyposes":
        kps = _core.keyposes_batch(vecs, threshold=thr)
    else:
        kps = [candidate_frames(v, sch, threshold=thr, step=st) for v in vecs]
    points = np.concatenate([v[i] for v, i in zip(vecs, kps)], axis=0)
    if points.shape[0] < k:
        raise ValueError(f"clusters: {k} clusters but only {points.shape[0]} keyposes in the sequences")
    centres, _, inertia = _core.kmeans(points, k, seed=seed, n_init=n_init, max_iter=max_iter)
    centres = centres.astype(np.float32).astype(np.float64)
    meta: dict[str, Any] = {
        "format": CENTRES_FORMAT,
        "dataset": cfg.name,
        "clusters": int(k),
        "threshold": thr,
        "subjects": [str(s) for s in subjects],
        "seed": seed,
        "n_init": n_init,
        "max_iter": max_iter,
        "joints": list(cfg.joints),
        "joint_set": cfg.joint_set,
        "axes": "humomo.kinematics (x, z, y), root-centred",
        "units": "mm",
        "fps": cfg.fps,
        "sequences": len(vecs),
        "frames": int(sum(v.shape[0] for v in vecs)),
        "keyposes": int(points.shape[0]),
        "inertia": float(inertia),
    }
    if sch != "keyposes":
        meta["tokens"] = sch
        if sch.startswith("naive"):
            meta["step"] = st
    if extra_meta:
        clash = sorted(set(extra_meta) & set(meta))
        if clash:
            raise ValueError(f"extra_meta: keys {clash} are set by fit_clusters")
        meta.update(extra_meta)
    return centres, meta


# --- tokens -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class KeyposeTokens:
    """A tokenised sequence (``main_keypose.py::cluster_keyposes`` + ``load_keyposes``).

    ``frames`` (n,) int64: frame index of each kept keypose, strictly increasing;
    ``labels`` (n,) int64: nearest centre; ``durations`` (n,) int64: frames since the previous
    kept keypose, ``durations[0] = FIRST_DURATION``; ``classes`` (n,) int64: duration classes 0-4;
    ``poses`` (n, D) float64: the keypose vectors, mm; ``length``: frames of the sequence;
    ``unpruned``: keyposes before pruning."""

    frames: np.ndarray
    labels: np.ndarray
    durations: np.ndarray
    classes: np.ndarray
    poses: np.ndarray
    length: int
    unpruned: int

    def __len__(self) -> int:
        return int(self.frames.shape[0])


def tokenize(
    positions: npt.ArrayLike,
    centres: npt.ArrayLike,
    *,
    threshold: float | None = None,
    split_at: int | None = None,
    scheme: str = "keyposes",
    step: int = NAIVE_STEP,
) -> KeyposeTokens:
    """Keypose tokens of one sequence: keyposes, labels, pruning, durations, classes.

    ``positions``: (T, J, 3) full FK positions or (T, D) pose vectors; ``centres``: (k, D).
    Keyposes by :func:`extract_keyposes` (``threshold`` default 500 / 250 mm by D). With
    ``split_at = p`` (0 < p < T) the frames before and from ``p`` are extracted separately and
    concatenated, as the original does for its test points so no future leaks into the past
    (``main_keypose.py``: ``input_sequence[:p]``, ``input_sequence[p:] + p``). Each keypose is
    labelled with its nearest centre (Euclidean, ties to the lower index). Pruning: an interior
    keypose whose label equals both its (unpruned) neighbours' labels, or whose frame is not
    strictly between theirs, is dropped; the first and last are kept. Durations are the frame
    differences of the kept keyposes (the first: :data:`FIRST_DURATION`).

    ``scheme`` picks the token frames instead of keyposes (Table 5.6's ablations,
    :func:`candidate_frames`); ``"naive"`` is the one scheme that is not pruned."""
    x, cfg = _vectors(positions, "positions")
    c = _centres(centres)
    if c.shape[1] != x.shape[1]:
        raise ValueError(f"centres: {c.shape[1]} values per centre but the poses have {x.shape[1]}")
    T = x.shape[0]
    idx = candidate_frames(x, scheme, threshold=threshold, step=step, split_at=split_at)
    labels, _ = _core.assign(x[idx], c)
    keep = np.arange(idx.shape[0]) if scheme == "naive" else _core.prune_keyposes(idx, labels)
    frames = idx[keep]
    durations = np.empty(frames.shape[0], dtype=np.int64)
    durations[0] = FIRST_DURATION
    durations[1:] = np.diff(frames)
    return KeyposeTokens(
        frames=frames,
        labels=labels[keep],
        durations=durations,
        classes=duration_class(durations),
        poses=x[frames],
        length=T,
        unpruned=int(idx.shape[0]),
    )


def _distances(x: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Euclidean distances (n, k) of the rows of x (n, D) to the centres c (k, D).

    ``|x|^2 + |c|^2 - 2 x.c`` by BLAS, with the cells where that expansion cancels (below 1e-3 of
    ``|x|^2 + |c|^2``) recomputed exactly as ``|x - c|^2``, so a pose equal to a centre is 0."""
    xx = np.einsum("ij,ij->i", x, x)
    cc = np.einsum("ij,ij->i", c, c)
    out = np.empty((x.shape[0], c.shape[0]))
    step = 4096
    for s in range(0, x.shape[0], step):
        xs = x[s:s + step]
        scale = xx[s:s + step, None] + cc[None, :]
        sq = scale - 2.0 * (xs @ c.T)
        rows, cols = np.nonzero(sq < 1e-3 * scale)
        if rows.size:
            diff = xs[rows] - c[cols]
            sq[rows, cols] = np.einsum("ij,ij->i", diff, diff)
        np.sqrt(np.maximum(sq, 0.0, out=sq), out=out[s:s + step])
    return out


def soft_distribution(
    poses: npt.ArrayLike,
    centres: npt.ArrayLike,
    temperature: float = TEMPERATURE,
    *,
    noise: npt.ArrayLike | None = None,
) -> np.ndarray:
    """Soft cluster distribution of poses, the GRU's keypose token (``loss_funcs.py::dist_to_prob``).

    ``poses``: (..., D) pose vectors (mm); ``centres``: (k, D). For each pose, ``d_j`` = Euclidean
    distance to centre ``j``; ``s_j = -d_j / (max_j |d_j| + 1e-7)`` (scaled to [-1, 0]);
    ``p = softmax((s + noise) / temperature)`` over the k clusters (``knowledge_distillation``).
    ``noise`` (broadcastable to (..., k), e.g. N(0, 0.1) during training) is added to ``s``
    before the softmax, as the original's ``input_noise``. Returns (..., k) float64; rows sum to 1."""
    x = _float_array(poses, "poses")
    c = _centres(centres)
    if x.ndim < 1 or x.shape[-1] != c.shape[1]:
        raise ValueError(f"poses: expected (..., {c.shape[1]}) to match centres (k, {c.shape[1]}), got shape {x.shape}")
    if x.size == 0:
        raise ValueError(f"poses: is empty (shape {x.shape})")
    _check_finite(x, "poses")
    if isinstance(temperature, bool) or not isinstance(temperature, (int, float, np.integer, np.floating)):
        raise TypeError(f"temperature: expected a number, got {type(temperature).__name__}")
    t = float(temperature)
    if not math.isfinite(t) or t <= 0:
        raise ValueError(f"temperature: must be finite and > 0, got {temperature!r}")
    lead = x.shape[:-1]
    d = _distances(np.ascontiguousarray(x.reshape(-1, c.shape[1])), c)
    s = -d / (np.abs(d).max(axis=1, keepdims=True) + _MAX_SCALE_EPS)
    s = s.reshape(*lead, c.shape[0])
    if noise is not None:
        n = _float_array(noise, "noise")
        try:
            s = s + n
        except ValueError:
            raise ValueError(f"noise: shape {n.shape} does not broadcast to {s.shape}") from None
        _check_finite(s, "noise")
    z = s / t
    z -= z.max(axis=-1, keepdims=True)
    np.exp(z, out=z)
    z /= z.sum(axis=-1, keepdims=True)
    return z


def label_distribution(labels: npt.ArrayLike, centres: npt.ArrayLike, temperature: float = TEMPERATURE) -> np.ndarray:
    """Soft distribution of cluster labels (``loss_funcs.py::convert_label_to_input``): the
    :func:`soft_distribution` of the labels' centres. ``labels`` (...,) ints in [0, k); returns
    (..., k). This is how the GRU's own predictions are fed back as its next input."""
    c = _centres(centres)
    lab = np.asarray(labels)
    if not np.issubdtype(lab.dtype, np.integer) or lab.dtype == np.bool_:
        raise TypeError(f"labels: expected integers, got dtype {lab.dtype}")
    if lab.size == 0:
        raise ValueError(f"labels: is empty (shape {lab.shape})")
    if lab.min() < 0 or lab.max() >= c.shape[0]:
        raise ValueError(f"labels: must be in [0, {c.shape[0]}), got values in [{lab.min()}, {lab.max()}]")
    return soft_distribution(c[lab], c, temperature)


# --- durations --------------------------------------------------------------------------------


def _durations(frames: npt.ArrayLike, arg: str = "frames") -> np.ndarray:
    a = _float_array(frames, arg)
    if a.size == 0:
        raise ValueError(f"{arg}: is empty (shape {a.shape})")
    _check_finite(a, arg)
    if (a < 0).any():
        raise ValueError(f"{arg}: durations must be >= 0 frames, got {a.min()}")
    return a


def duration_class(frames: npt.ArrayLike) -> Any:
    """Duration class 0-4 of durations in frames (``loss_funcs.py::categorize_durations``, 5 classes).

    ``<= 5`` -> 0, ``(5, 10]`` -> 1, ``(10, 14]`` -> 2, ``(14, 25]`` -> 3, ``> 25`` -> 4 (the
    argmax of the original's soft one-hot). ``frames``: a number or array (>= 0, finite); returns
    an int for a scalar, else an int64 array of the same shape."""
    a = _durations(frames)
    cls = np.searchsorted(np.asarray(DURATION_EDGES), a, side="left").astype(np.int64)
    return int(cls) if cls.ndim == 0 else cls


def duration_targets(frames: npt.ArrayLike) -> np.ndarray:
    """Soft one-hot duration targets (..., 5) (``categorize_durations``): weights 0.9 / 0.1 for
    classes 0 and 4, 0.1 / 0.8 / 0.1 around classes 1-3."""
    return _DURATION_SOFT[np.asarray(duration_class(frames))]


def decode_duration(cls: npt.ArrayLike) -> Any:
    """Frames a duration class stands for (``decategorize_durations``): 0 -> 3, 1 -> 6,
    2 -> 12, 3 -> 16, 4 -> 25. ``cls``: an int or int array in 0..4; returns the same shape."""
    a = np.asarray(cls)
    if a.dtype == np.bool_ or not np.issubdtype(a.dtype, np.integer):
        raise TypeError(f"cls: expected integer duration classes 0..4, got dtype {a.dtype}")
    if a.size == 0:
        raise ValueError(f"cls: is empty (shape {a.shape})")
    if a.min() < 0 or a.max() >= len(DURATION_FRAMES):
        raise ValueError(f"cls: duration classes are 0..{len(DURATION_FRAMES) - 1}, got values in [{a.min()}, {a.max()}]")
    out = np.asarray(DURATION_FRAMES, dtype=np.int64)[a]
    return int(out) if out.ndim == 0 else out


# --- statistics -------------------------------------------------------------------------------


def token_statistics(tokens: Sequence[KeyposeTokens], *, fps: float, clusters: int) -> dict[str, Any]:
    """Summary of tokenised sequences: keyposes per second (before / after pruning), the
    duration-class histogram (first keyposes, whose duration is the placeholder, left out),
    mean / median duration in frames and cluster usage (clusters used, perplexity
    ``exp(entropy)`` of the label frequencies, share of the most used cluster)."""
    if not tokens:
        raise ValueError("tokens: is empty")
    fps = float(fps)
    if not math.isfinite(fps) or fps <= 0:
        raise ValueError(f"fps: must be finite and > 0, got {fps!r}")
    clusters = _int(clusters, "clusters", 1)
    seconds = sum(t.length for t in tokens) / fps
    kept = sum(len(t) for t in tokens)
    durs = np.concatenate([t.durations[1:] for t in tokens])
    classes = np.concatenate([t.classes[1:] for t in tokens])
    labels = np.concatenate([t.labels for t in tokens])
    counts = np.bincount(labels, minlength=clusters)
    freq = counts[counts > 0] / counts.sum()
    hist = np.bincount(classes, minlength=len(DURATION_FRAMES)) if classes.size else np.zeros(len(DURATION_FRAMES), np.int64)
    return {
        "sequences": len(tokens),
        "seconds": seconds,
        "keyposes_unpruned": int(sum(t.unpruned for t in tokens)),
        "keyposes": int(kept),
        "keyposes_per_second_unpruned": sum(t.unpruned for t in tokens) / seconds,
        "keyposes_per_second": kept / seconds,
        "duration_mean": float(durs.mean()) if durs.size else float("nan"),
        "duration_median": float(np.median(durs)) if durs.size else float("nan"),
        "duration_max": int(durs.max()) if durs.size else 0,
        "duration_class_counts": [int(v) for v in hist],
        "clusters_used": int((counts > 0).sum()),
        "cluster_perplexity": float(np.exp(-(freq * np.log(freq)).sum())),
        "cluster_top_share": float(counts.max() / counts.sum()),
        "cluster_counts": counts,
    }


# --- files ------------------------------------------------------------------------------------


def _check_meta(meta: Mapping[str, Any], centres_shape: tuple[int, ...], where: str) -> dict[str, Any]:
    if not isinstance(meta, Mapping):
        raise ValueError(f"{where}: meta must be a mapping, got {type(meta).__name__}")
    missing = [k for k in _META_REQUIRED if k not in meta]
    if missing:
        raise ValueError(f"{where}: meta lacks {missing}")
    if meta["format"] != CENTRES_FORMAT:
        raise ValueError(f"{where}: meta format {meta['format']!r}, expected {CENTRES_FORMAT!r}")
    ds = meta["dataset"]
    if ds not in DATASETS:
        raise ValueError(f"{where}: meta dataset {ds!r}, expected one of {sorted(DATASETS)}")
    k, d = centres_shape
    if isinstance(meta["clusters"], bool) or not isinstance(meta["clusters"], int) or meta["clusters"] != k:
        raise ValueError(f"{where}: meta clusters {meta['clusters']!r} but the centres have {k} rows")
    joints = meta["joints"]
    if not isinstance(joints, (list, tuple)) or not all(isinstance(j, int) and not isinstance(j, bool) for j in joints):
        raise ValueError(f"{where}: meta joints must be a list of joint indices, got {joints!r}")
    if 3 * len(joints) != d:
        raise ValueError(f"{where}: meta names {len(joints)} joints ({3 * len(joints)} values) but the centres have {d} columns")
    if tuple(joints) != DATASETS[ds].joints:
        raise ValueError(f"{where}: meta joints {list(joints)} are not the {ds} joint set {DATASETS[ds].joint_set}")
    thr = meta["threshold"]
    if isinstance(thr, bool) or not isinstance(thr, (int, float)) or not math.isfinite(thr) or thr < 0:
        raise ValueError(f"{where}: meta threshold must be a finite number >= 0 (mm), got {thr!r}")
    if meta["units"] != "mm":
        raise ValueError(f"{where}: meta units {meta['units']!r}, expected 'mm'")
    if not isinstance(meta["subjects"], (list, tuple)) or not all(isinstance(s, str) for s in meta["subjects"]):
        raise ValueError(f"{where}: meta subjects must be a list of strings, got {meta['subjects']!r}")
    seed = meta["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"{where}: meta seed must be an integer >= 0, got {seed!r}")
    try:
        return json.loads(json.dumps(dict(meta), allow_nan=False))
    except (TypeError, ValueError) as e:
        raise ValueError(f"{where}: meta must be JSON-serialisable (no NaN): {e}") from None


def save_centres(path: str | os.PathLike[str], centres: npt.ArrayLike, meta: Mapping[str, Any]) -> Path:
    """Write centres (k, D) and their metadata to ``path`` (.npz), atomically.

    The file holds ``centres`` (float32) and ``meta`` (a JSON string); ``meta`` must carry
    ``format`` (:data:`CENTRES_FORMAT`), ``dataset``, ``clusters`` (= k), ``threshold`` (mm),
    ``subjects``, ``seed``, ``joints`` (the dataset's joint set, 3 * len = D) and ``units``
    ("mm") (:func:`fit_clusters` returns such a dict). Written by
    :func:`humomo._atomic.save_atomic`: ``path`` has its old content or the complete new one."""
    c = _centres(centres)
    if np.abs(c).max() > np.finfo(np.float32).max:
        raise ValueError("centres: values overflow float32")
    c32 = c.astype(np.float32)
    if not isinstance(meta, Mapping):
        raise TypeError(f"meta: expected a mapping, got {type(meta).__name__}")
    m = _check_meta({"format": CENTRES_FORMAT, **meta}, c.shape, "meta")
    blob = json.dumps(m, sort_keys=True, allow_nan=False)

    def writer(obj: tuple[np.ndarray, str], f: io.BufferedWriter) -> None:
        np.savez_compressed(f, centres=obj[0], meta=np.array(obj[1]))

    return save_atomic((c32, blob), path, writer=writer)


def load_centres(path: str | os.PathLike[str], *, dataset: str | None = None) -> tuple[np.ndarray, dict[str, Any]]:
    """Read a centres file written by :func:`save_centres`: ``(centres (k, D) float64, meta)``.

    Refuses (ValueError naming the file) anything that is not such a file: not an npz, other or
    missing arrays, centres not a finite 2-D float32 array, metadata missing, malformed or
    inconsistent with the centres (clusters, joints), or of another ``dataset`` than asked."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"path: {p} does not exist or is not a file")
    try:
        with np.load(p, allow_pickle=False) as z:
            names = sorted(z.files)
            if names != ["centres", "meta"]:
                raise ValueError(f"{p}: expected the arrays ['centres', 'meta'], found {names}")
            c = z["centres"]
            blob = z["meta"]
    except ValueError as e:
        if str(e).startswith(str(p)):
            raise
        raise ValueError(f"{p}: not a readable centres file ({e})") from None
    except Exception as e:  # BadZipFile, EOFError, OSError, zlib.error ...
        raise ValueError(f"{p}: not a readable centres file ({type(e).__name__}: {e})") from None
    if c.dtype != np.float32 or c.ndim != 2 or c.shape[0] == 0 or c.shape[1] == 0:
        raise ValueError(f"{p}: centres must be a (clusters, D) float32 array, got {c.dtype} {c.shape}")
    if not np.isfinite(c).all():
        raise ValueError(f"{p}: centres contain NaN or inf")
    if blob.dtype.kind != "U" or blob.ndim != 0:
        raise ValueError(f"{p}: meta must be a JSON string, got {blob.dtype} {blob.shape}")
    try:
        meta = json.loads(str(blob))
    except json.JSONDecodeError as e:
        raise ValueError(f"{p}: meta is not valid JSON ({e})") from None
    meta = _check_meta(meta, c.shape, str(p))
    if dataset is not None and meta["dataset"] != _config(dataset).name:
        raise ValueError(f"{p}: centres of dataset {meta['dataset']!r}, expected {dataset!r}")
    return c.astype(np.float64), meta


def shipped_centres_path(dataset: str) -> Path:
    """Path of the shipped centres of ``dataset`` (``models_onnx/keypose/centres-<dataset>.npz``)."""
    return SHIPPED_DIR / f"centres-{_config(dataset).name}.npz"


def load_shipped_centres(dataset: str) -> tuple[np.ndarray, dict[str, Any]]:
    """The shipped centres of ``dataset`` (see their model card beside the file)."""
    return load_centres(shipped_centres_path(dataset), dataset=dataset)
