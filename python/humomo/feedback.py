"""Exercise feedback for one repetition: is it right, what is wrong, and what the right version
of it looks like (thesis chapter 6), served from Rust (no torch).

>>> from humomo import feedback
>>> model = feedback.load()                          # the shipped UI-PRMD Kinect model
>>> a = model.assess("m01_s01_e01_positions.txt")    # or positions (T, 22, 3) mm, Kinect layout
>>> print(a.summary())
Deep squat, done incorrectly (p = 0.97; movement p = 1.00)
- bend your left knee more (go lower): smallest left knee angle 79° → 56°
...
>>> a.save_json("report.json"); a.animate("overlay.gif")

The input is one repetition in UI-PRMD's **Kinect** layout (22 joints,
:data:`humomo.data.skeletons.KINECT_JOINTS`, y up, mm, 30 fps): an array ``(T, 22, 3)`` or
``(T, 66)``, a ``.npy`` file of one, or a UI-PRMD positions text file (with its ``_angles`` file
beside it, as the release ships them). It is preprocessed by
:func:`humomo.data.skeletons.preprocess_repetition`, the same function the model was trained on
(root at 0, template bone lengths, facing +z, 5-frame median); the corrected repetition is in
that frame too. The network (classifier, feedback module, corrector) runs in ONNX Runtime from
Rust (``humomo_infer::feedback``), which also does the time DCT at the repetition's own length.
The hints compare :mod:`humomo.measures` of the input and the correction.

Shipped models live in ``python/humomo/models_onnx/feedback/<name>.onnx`` with a model card
``<name>.md`` beside each (:func:`available`).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import _core
from ._atomic import save_atomic
from ._predictor import MODELS_DIR as _PREDICTOR_DIR
from .data.skeletons import KINECT_JOINTS, preprocess_repetition
from .data.uiprmd import MOVEMENTS, read_kinect_repetition
from .measures import Hint, hints

__all__ = ["DEFAULT_MODEL", "MODELS_DIR", "Assessment", "FeedbackModel", "available", "load", "read_repetition"]

#: Shipped feedback models: ``MODELS_DIR / f"{name}.onnx"``.
MODELS_DIR = _PREDICTOR_DIR / "feedback"
#: The model :func:`load` picks without a name.
DEFAULT_MODEL = "uiprmd-kinect"
#: Largest ``.npy`` repetition read (bytes): 100,000 frames of 66 float64.
MAX_NPY_BYTES = 100_000 * 66 * 8 + 4096


def available() -> list[str]:
    """Names of the shipped feedback models."""
    return sorted(p.stem for p in MODELS_DIR.glob("*.onnx")) if MODELS_DIR.is_dir() else []


def _resolve(name_or_path: str | os.PathLike[str]) -> Path:
    s = os.fspath(name_or_path)
    if isinstance(name_or_path, os.PathLike) or s.endswith(".onnx") or "/" in s or os.sep in s:
        return Path(s).expanduser()
    f = MODELS_DIR / f"{s}.onnx"
    if f.is_file():
        return f
    names = available()
    raise FileNotFoundError(f"no feedback model named {s!r}: {MODELS_DIR} has {names or 'none'}; "
                            "pass a path to an .onnx file to load it directly")


def read_repetition(rep: Any, *, angles: str | os.PathLike[str] | None = None) -> np.ndarray:
    """One repetition as ``(T, 22, 3)`` float64 mm (Kinect layout, device frame) from an array
    (``(T, 22, 3)`` or ``(T, 66)``), a ``.npy`` file, or a UI-PRMD positions text file (its
    ``_angles`` file found beside it, or given as ``angles``). ValueError naming the file or the
    argument for anything that is not one repetition."""
    if isinstance(rep, (str, os.PathLike)):
        path = Path(rep)
        if not path.is_file():
            raise FileNotFoundError(f"rep: {path} is not a file")
        if path.suffix.lower() == ".npy":
            if path.stat().st_size > MAX_NPY_BYTES:
                raise ValueError(f"{path}: {path.stat().st_size} bytes; a repetition's .npy holds at most {MAX_NPY_BYTES}")
            try:
                arr = np.load(path, allow_pickle=False)
            except Exception as e:  # noqa: BLE001 - any unreadable file is the same user error
                raise ValueError(f"{path}: not a readable .npy array ({type(e).__name__}: {e})") from None
            return _as_repetition(arr, str(path))
        pos, _ = read_kinect_repetition(path, angles)
        return pos
    return _as_repetition(rep, "rep")


def _as_repetition(arr: Any, what: str) -> np.ndarray:
    try:
        a = np.asarray(arr)
    except Exception as e:  # noqa: BLE001
        raise TypeError(f"{what}: expected an array of joint positions, got {type(arr).__name__}") from e
    if a.dtype == object or not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        raise TypeError(f"{what}: expected numeric joint positions, got dtype {a.dtype}")
    J = len(KINECT_JOINTS)
    if a.ndim == 2 and a.shape[1] == 3 * J:
        a = a.reshape(a.shape[0], J, 3)
    if a.ndim != 3 or a.shape[1:] != (J, 3):
        raise ValueError(f"{what}: expected one repetition of shape (frames, {J}, 3) or (frames, {3 * J}) in the "
                         f"Kinect layout (mm), got shape {a.shape}")
    return a.astype(np.float64)


@dataclass
class Assessment:
    """The result of :meth:`FeedbackModel.assess` for one repetition.

    ``movement`` (1-10) and ``movement_name``; ``correct`` the verdict; ``p_movement`` the
    probability of that movement (its two classes summed), ``p_verdict`` the verdict's
    probability given the movement; ``probabilities`` every class's; ``input`` and ``corrected``
    ``(T, 22, 3)`` float32 mm, preprocessed frame (root at 0, y up, facing +z); ``hints`` the
    largest changes the correction makes, in words; ``fps`` the frame rate."""

    movement: int
    movement_name: str
    correct: bool
    p_movement: float
    p_verdict: float
    probabilities: dict[str, float]
    input: np.ndarray
    corrected: np.ndarray
    hints: list[Hint]
    model: str
    fps: float
    fed_class: str = ""
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def verdict(self) -> str:
        return "correct" if self.correct else "incorrect"

    def summary(self) -> str:
        """Plain words: the movement, the verdict with its probabilities, then the hints."""
        head = (f"{self.movement_name}, done {'correctly' if self.correct else 'incorrectly'} "
                f"(p = {self.p_verdict:.2f}; movement p = {self.p_movement:.2f})")
        if self.hints:
            lines = [f"- {h.text}" for h in self.hints]
        elif self.correct:
            lines = ["- well done: no joint angle of the corrected version differs from yours by 10° or more"]
        else:
            lines = ["- the correction changes no joint angle by 5° or more: compare the overlay animation"]
        return "\n".join([head, *lines])

    def to_dict(self, *, positions: bool = False) -> dict[str, Any]:
        """A JSON-ready report; ``positions=True`` adds both repetitions (mm, nested lists)."""
        d: dict[str, Any] = {
            "model": self.model, "movement": self.movement, "movement_name": self.movement_name,
            "verdict": self.verdict, "p_verdict": self.p_verdict, "p_movement": self.p_movement,
            "probabilities": self.probabilities, "fed_class": self.fed_class,
            "frames": int(self.input.shape[0]), "fps": self.fps, "units": "mm",
            "hints": [h.to_dict() for h in self.hints], "summary": self.summary(),
        }
        if positions:
            d["input"] = np.round(self.input.astype(np.float64), 2).tolist()
            d["corrected"] = np.round(self.corrected.astype(np.float64), 2).tolist()
        return d

    def save_json(self, path: str | os.PathLike[str], *, positions: bool = False) -> Path:
        """Write :meth:`to_dict` to ``path`` atomically."""
        text = json.dumps(self.to_dict(positions=positions), indent=2, ensure_ascii=False) + "\n"
        path = Path(path)
        save_atomic(text.encode(), path, writer=lambda b, f: f.write(b))
        return path

    def animate(self, path: str | os.PathLike[str], **kwargs: Any) -> Path:
        """The input and the corrected repetition overlaid, as a GIF or MP4 (needs
        ``humomo[viz]``; keyword arguments go to :func:`humomo.viz.animate`)."""
        from .viz import animate

        kw = dict(fps=self.fps, layout="overlay", labels=["yours", "corrected"], up="y",
                  title=f"{self.movement_name}: {self.verdict} (p = {self.p_verdict:.2f})")
        kw.update(kwargs)
        return animate([self.input, self.corrected], "kinect", path, **kw)


class FeedbackModel:
    """A loaded exercise-feedback model (see the module docstring)."""

    def __init__(self, path: str | os.PathLike[str], *, intra_threads: int = 1) -> None:
        self._m = _core.OnnxFeedback(os.fspath(path), intra_threads=intra_threads)
        self.class_names: list[str] = list(self._m.class_names)
        self._classes = [_parse_class(n) for n in self.class_names]  # (movement, correct) of each class
        if self._m.skeleton != "kinect" or self._m.joints != len(KINECT_JOINTS):
            raise ValueError(f"{path}: a {self._m.skeleton} model of {self._m.joints} joints; this front serves "
                             f"the Kinect layout ({len(KINECT_JOINTS)} joints)")

    @property
    def name(self) -> str:
        return self._m.name

    @property
    def path(self) -> Path:
        return Path(self._m.path)

    @property
    def fps(self) -> float:
        return float(self._m.fps)

    @property
    def metadata(self) -> dict[str, str]:
        return dict(self._m.metadata)

    def run(self, positions) -> tuple[np.ndarray, int, int, np.ndarray]:
        """The network on an already preprocessed repetition ``(T, 22, 3)`` mm: ``(log_probs (C,),
        predicted class, fed class, corrected (T, 22, 3))`` float32 (no preprocessing, no hints)."""
        return self._m.assess(np.ascontiguousarray(positions, dtype=np.float32))

    def assess(self, rep: Any, *, angles: str | os.PathLike[str] | None = None, up: str = "+y",
               top: int = 3) -> Assessment:
        """Classify one repetition, correct it and say what changed (see the module docstring).
        ``rep``: an array ``(T, 22, 3)`` mm, a ``.npy`` file or a UI-PRMD positions text file;
        ``up``: its vertical axis; ``top``: at most this many hints."""
        raw = read_repetition(rep, angles=angles)
        pre = preprocess_repetition(raw, "kinect", up=up).astype(np.float32)
        log_probs, predicted, fed, corrected = self.run(pre)
        probs = np.exp(log_probs.astype(np.float64))
        probs /= probs.sum()
        names = self.class_names
        movement, verdict = self._classes[predicted]
        p_movement = float(sum(p for p, (m, _) in zip(probs, self._classes) if m == movement))
        return Assessment(
            movement=movement, movement_name=MOVEMENTS[movement - 1] if 1 <= movement <= len(MOVEMENTS) else f"m{movement:02d}",
            correct=verdict, p_movement=p_movement,
            p_verdict=float(probs[predicted] / p_movement) if p_movement > 0 else math.nan,
            probabilities={n: float(p) for n, p in zip(names, probs)},
            input=pre, corrected=corrected, model=self.name, fps=self.fps,
            # a repetition judged right gets only changes of a full step (10°, 3-5 cm)
            hints=hints(pre, corrected, top=top, threshold=0.5 if not verdict else 1.0),
            fed_class=names[fed])

    def __repr__(self) -> str:
        return f"FeedbackModel(name={self.name!r}, classes={len(self.class_names)}, path={str(self.path)!r})"


def _parse_class(name: str) -> tuple[int, bool]:
    """``"m01 incorrect"`` -> ``(1, False)``."""
    m, _, label = name.partition(" ")
    if not (m.startswith("m") and m[1:].isdigit() and label in ("correct", "incorrect")):
        raise ValueError(f"model: class name {name!r} is not 'mNN correct|incorrect'")
    return int(m[1:]), label == "correct"


def load(name_or_path: str | os.PathLike[str] = DEFAULT_MODEL, *, intra_threads: int = 1) -> FeedbackModel:
    """Load a feedback model: a shipped one by name (:func:`available`) or an ``.onnx`` file by
    path. FileNotFoundError when it does not exist, ValueError when it is not a feedback model,
    ImportError without onnxruntime."""
    return FeedbackModel(_resolve(name_or_path), intra_threads=intra_threads)
