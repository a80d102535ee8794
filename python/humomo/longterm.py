"""Long-term prediction with keyposes (thesis chapter 5): many plausible futures of a pose stream.

    import humomo.longterm
    model = humomo.longterm.load("keypose-h36m")
    fut = model.sample(past, n=100, seconds=5, temperature=0.3, seed=0)
    fut.poses            # (100, 125, 22, 3) float32 mm: the frames after the last observed one
    fut.labels[0]        # the sampled keypose labels of the first future
    fut.durations[0]     # their durations (frames)
    refined = humomo.longterm.load("keypose-h36m", refiner=True)   # + the GCN refiner

``past``: a motion whose last frame is "now", mm, root-centred (as :mod:`humomo.kinematics`'s
forward kinematics gives it, axes (x, z, y)): full-skeleton positions ``(T, 32, 3)``
(Human3.6M; ``(T, 38, 3)`` CMU), or the model's joints ``(T, 22, 3)`` / ``(T, 66)``
(``humomo.kinematics.H36M_USED_22``; CMU ``CMU_USED_25``). Its keyposes become tokens, a KP-GRU
samples the labels and durations of the next keyposes, and the cluster centres are interpolated
back to frames, all in Rust (``humomo_infer::longterm``, ONNX Runtime); no torch needed. The same
seed gives the same futures; sample ``i`` does not depend on ``n``. With ``refiner`` the
piecewise-linear futures are then refined by a GCN (``humomo_infer::refiner``; the thesis'
interpolator network), also in Rust; ``Futures.interpolated`` keeps the unrefined ones.

The frames returned start one frame after "now". The keypose protocol of the thesis (Tables
5.1-5.6) counts the last observed frame as frame 1 of its 125; :func:`protocol_futures` gives that
layout.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from . import _core

__all__ = ["DEFAULT_MODEL", "MODELS_DIR", "REFINER_SUFFIX", "Futures", "LongtermModel", "available",
           "available_refiners", "load", "protocol_futures"]

#: The committed keypose models (``keypose-<dataset>.onnx`` with a ``.md`` card each, beside the
#: cluster centres they were trained with).
MODELS_DIR = Path(__file__).resolve().parent / "models_onnx" / "keypose"
#: The model :func:`load` opens by default.
DEFAULT_MODEL = "keypose-h36m"
#: A committed refiner of model ``M`` is ``M-refiner.onnx``.
REFINER_SUFFIX = "-refiner"


def available() -> list[str]:
    """Names of the committed keypose models (not their refiners)."""
    return sorted(p.stem for p in MODELS_DIR.glob("keypose-*.onnx") if not p.stem.endswith(REFINER_SUFFIX))


def available_refiners() -> list[str]:
    """Names of the committed refiners (``<model>-refiner``)."""
    return sorted(p.stem for p in MODELS_DIR.glob(f"keypose-*{REFINER_SUFFIX}.onnx"))


@dataclass
class Futures:
    """Sampled futures. ``poses (n, frames, J, 3)`` float32 mm in the model's joints
    (``joints``, indices into the full skeleton), the frames after the last observed one at
    ``fps``; per sample ``labels`` (cluster of each future keypose), ``classes`` (duration class
    0-4) and ``durations`` (frames each keypose spans in ``poses``); ``observed``: the tokens read
    from the past (labels, durations, frames, padded); ``uniforms``: the random draws;
    ``interpolated``: the futures before the refiner (None when no refiner ran)."""

    poses: np.ndarray
    labels: list[np.ndarray]
    classes: list[np.ndarray]
    durations: list[np.ndarray]
    observed: dict[str, Any]
    fps: float
    joints: tuple[int, ...]
    uniforms: list[np.ndarray] = field(repr=False, default_factory=list)
    interpolated: np.ndarray | None = field(repr=False, default=None)

    @property
    def n(self) -> int:
        return int(self.poses.shape[0])

    @property
    def frames(self) -> int:
        return int(self.poses.shape[1])


class LongtermModel:
    """An exported keypose model (``humomo.task`` = ``keypose-sampler``); see :func:`load`."""

    def __init__(self, path: str | os.PathLike[str], *, threads: int = 1,
                 refiner: str | os.PathLike[str] | None = None):
        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise ValueError(f"threads: expected an integer >= 1, got {threads!r}")
        self._s = _core.OnnxKeyposeSampler(os.fspath(path), intra_threads=threads)
        self._r = None
        if refiner is not None:
            r = _core.OnnxKeyposeRefiner(os.fspath(refiner), intra_threads=threads)
            ri, si = dict(r.info), dict(self._s.info)
            if ri["dims"] != si["dims"] or ri["dataset"] != si["dataset"]:
                raise ValueError(f"refiner: {refiner} refines {ri['dataset']} poses of {ri['dims']} values; "
                                 f"{si['name']} samples {si['dataset']} poses of {si['dims']}")
            self._r = r
        self.info: dict[str, Any] = dict(self._s.info)
        self.name: str = self.info["name"]
        self.dataset: str = self.info["dataset"]
        self.fps: float = float(self.info["fps"])
        self.joints: tuple[int, ...] = tuple(self.info["joints"])
        self.path = Path(self._s.path)

    def __repr__(self) -> str:
        i = self.info
        ref = f", refiner={self.refiner!r}" if self.refiner else ""
        return f"LongtermModel({self.name!r}, dataset={self.dataset!r}, clusters={i['clusters']}, fps={self.fps:g}{ref})"

    @property
    def refiner(self) -> str | None:
        """The name of the refiner :meth:`sample` applies, or None."""
        return None if self._r is None else str(self._r.info["name"])

    @property
    def centres(self) -> np.ndarray:
        """The cluster centres ``(K, D)`` float64 mm."""
        return self._s.centres

    def _past(self, past: npt.ArrayLike) -> np.ndarray:
        if isinstance(past, (str, bytes, os.PathLike)):
            p = Path(os.fspath(past))
            if not p.is_file():
                raise FileNotFoundError(f"past: {p} does not exist")
            past = np.load(p, allow_pickle=False)
        a = np.asarray(past)
        if a.dtype == object or not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
            raise TypeError(f"past: expected a numeric array of poses, got dtype {a.dtype}")
        if a.ndim == 3:
            if a.shape[2] != 3:
                raise ValueError(f"past: expected (frames, joints, 3) positions, got shape {a.shape}")
            a = a.reshape(a.shape[0], -1)
        elif a.ndim != 2:
            raise ValueError(f"past: expected (frames, joints, 3) positions or (frames, features), got shape {a.shape}")
        return np.ascontiguousarray(a, dtype=np.float64)

    def tokens(self, past: npt.ArrayLike) -> dict[str, Any]:
        """The observed keypose tokens of ``past`` (labels, durations, frames, distributions,
        last_pose, padded)."""
        return dict(self._s.observe(self._past(past)))

    def sample(self, past: npt.ArrayLike, n: int = 100, seconds: float = 5.0, temperature: float = 0.3,
               seed: int = 0, refine: bool = True) -> Futures:
        """``n`` futures of ``seconds`` after ``past`` (module docstring). ``temperature`` (> 0)
        sharpens (< 1) or flattens the label and duration distributions; ``seed`` (in [0, 2**64)) makes
        it reproducible; ``refine=False`` skips the model's refiner."""
        for name, v in (("n", n), ("seed", seed)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                raise TypeError(f"{name}: expected an integer, got {type(v).__name__}")
        if n < 1:
            raise ValueError(f"n: must be >= 1, got {n}")
        if not 0 <= seed < 2**64:
            raise ValueError(f"seed: must be an integer in [0, 2**64), got {seed}")
        for name, v in (("seconds", seconds), ("temperature", temperature)):
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
                raise TypeError(f"{name}: expected a number, got {type(v).__name__}")
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"{name}: must be finite and > 0, got {v!r}")
        frames = int(round(float(seconds) * self.fps))
        if frames < 1:
            raise ValueError(f"seconds: {seconds} s is less than one frame at {self.fps:g} fps")
        r = self._s.sample(self._past(past), n=int(n), frames=frames, temperature=float(temperature), seed=int(seed))
        J = len(self.joints)
        poses, interp = r["poses"], None
        if refine and self._r is not None:
            interp = poses.reshape(int(n), frames, J, 3)
            poses = self._r.refine(poses, np.asarray(r["observed"]["last_pose"], dtype=np.float64))
        return Futures(poses=poses.reshape(int(n), frames, J, 3), labels=list(r["labels"]),
                       classes=list(r["classes"]), durations=list(r["durations"]), observed=dict(r["observed"]),
                       fps=self.fps, joints=self.joints, uniforms=list(r["uniforms"]), interpolated=interp)


def _resolve(name: str | os.PathLike[str], arg: str, what: str, names: list[str]) -> Path:
    """A committed file by name (``MODELS_DIR/<name>.onnx``) or an existing path."""
    p = Path(os.fspath(name))
    if p.suffix != ".onnx" and len(p.parts) == 1:
        cand = MODELS_DIR / f"{p.name}.onnx"
        if not cand.is_file():
            raise FileNotFoundError(f"{arg}: no committed {what} {str(name)!r}; available: {names}")
        return cand
    if not p.is_file():
        raise FileNotFoundError(f"{arg}: {p} does not exist")
    return p


def load(name: str | os.PathLike[str] = DEFAULT_MODEL, *, threads: int = 1,
         refiner: bool | str | os.PathLike[str] | None = None) -> LongtermModel:
    """Open a committed keypose model by name (:func:`available`) or an exported ``.onnx`` path.
    ``refiner``: None / False (the interpolated futures), True (the committed ``<name>-refiner``),
    or a refiner's name or ``.onnx`` path."""
    if refiner is True:
        refiner = f"{Path(os.fspath(name)).stem}{REFINER_SUFFIX}"
    ref = None if refiner is None or refiner is False else _resolve(refiner, "refiner", "refiner", available_refiners())
    return LongtermModel(_resolve(name, "name", "keypose model", available()), threads=threads, refiner=ref)


def protocol_futures(futures: Futures) -> np.ndarray:
    """The keypose protocol's 125-frame layout ``(n, 1 + frames, D)``: the last observed pose
    (the tokens' ``last_pose``) as frame 1, then the sampled frames (LONGTERM.md 1.5: prediction
    index 0 is the last observed frame)."""
    last = np.asarray(futures.observed["last_pose"], dtype=np.float32).reshape(1, 1, -1)
    flat = futures.poses.reshape(futures.n, futures.frames, -1)
    return np.concatenate([np.broadcast_to(last, (futures.n, 1, flat.shape[2])), flat], axis=1)
