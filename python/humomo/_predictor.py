"""The ONNX predictor runtime behind :mod:`humomo.predict` (layer 1: only ``humomo._core``).

:mod:`humomo.predict` is the public face (module docs there: the model contract, shapes,
units); this module holds the implementation so that lower layers (the evaluation of exported
models, :func:`humomo.eval.shortterm.evaluate_onnx`) can load models without importing the
user-facing front. ``models_dir`` defaults to :data:`MODELS_DIR`.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import numpy.typing as npt

from . import _core

__all__ = ["MODELS_DIR", "Predictor", "available", "load", "onnxruntime_library"]

#: Committed model files, loaded by name: ``MODELS_DIR / f"{name}.onnx"``.
MODELS_DIR = Path(__file__).resolve().parent / "models_onnx"


def available(models_dir: str | os.PathLike[str] | None = None) -> list[str]:
    """Names of the models in ``models_dir`` (default :data:`MODELS_DIR`; empty if the folder is absent)."""
    d = MODELS_DIR if models_dir is None else Path(models_dir)
    if not d.is_dir():
        return []
    return sorted(p.stem for p in d.glob("*.onnx"))


def onnxruntime_library(path: str | os.PathLike[str] | None = None) -> str:
    """Load ONNX Runtime now (once per process) and return the library file in use.

    With ``path``, that file; otherwise ``ORT_DYLIB_PATH``, then this interpreter's
    ``onnxruntime`` package, then the virtualenvs and ``python3`` on PATH. ImportError when
    none is found (``pip install onnxruntime``)."""
    return _core.onnxruntime_library(None if path is None else os.fspath(path))


class Predictor:
    """A loaded ONNX motion predictor (see :mod:`humomo.predict` for the model contract)."""

    def __init__(self, path: str | os.PathLike[str], *, intra_threads: int = 1) -> None:
        self._p = _core.OnnxPredictor(os.fspath(path), intra_threads=intra_threads)

    @property
    def name(self) -> str:
        """``humomo.name`` from the metadata, else the file stem."""
        return self._p.name

    @property
    def input_frames(self) -> int:
        """Past frames the model reads (T_in); more are accepted, the last T_in are used."""
        return self._p.input_frames

    @property
    def output_frames(self) -> int:
        """Future frames one model call returns (T_out)."""
        return self._p.output_frames

    @property
    def joints(self) -> int:
        """Joints per pose (J)."""
        return self._p.joints

    @property
    def path(self) -> Path:
        """The model file."""
        return Path(self._p.path)

    @property
    def intra_threads(self) -> int:
        """ONNX Runtime threads per operator (1: the calling thread only)."""
        return self._p.intra_threads

    @property
    def metadata(self) -> dict[str, str]:
        """The model's ONNX ``metadata_props``."""
        return self._p.metadata

    def predict(self, past: npt.ArrayLike, horizon: int) -> npt.NDArray[np.float32]:
        """Predict ``horizon`` frames after ``past`` (``(T, J, 3)`` or ``(B, T, J, 3)``, mm,
        ``T >= input_frames``). Returns float32 ``(horizon, J, 3)`` or ``(B, horizon, J, 3)``.
        ValueError for a wrong joint count, too few frames or NaN/inf in the frames used."""
        return self._p.predict(past, int(horizon))

    def __repr__(self) -> str:
        return (
            f"Predictor(name={self.name!r}, input_frames={self.input_frames}, "
            f"output_frames={self.output_frames}, joints={self.joints}, path={str(self.path)!r})"
        )


def _resolve(name_or_path: str | os.PathLike[str], models_dir: str | os.PathLike[str] | None = None) -> Path:
    d = MODELS_DIR if models_dir is None else Path(models_dir)
    s = os.fspath(name_or_path)
    looks_like_path = isinstance(name_or_path, os.PathLike) or s.endswith(".onnx") or os.sep in s or "/" in s
    if looks_like_path:
        return Path(s).expanduser()
    f = d / f"{s}.onnx"
    if f.is_file():
        return f
    names = available(d)
    where = f"{d} has {names}" if names else f"{d} has no models yet" if d.is_dir() else f"{d} does not exist yet"
    raise FileNotFoundError(f"no model named {s!r}: {where}; pass a path to an .onnx file to load it directly")


def load(name_or_path: str | os.PathLike[str], *, intra_threads: int = 1,
         models_dir: str | os.PathLike[str] | None = None) -> Predictor:
    """Load a predictor: a model of ``models_dir`` by name (default: the committed
    ``python/humomo/models_onnx/<name>.onnx``, see :func:`available`) or any ``.onnx`` file by
    path. FileNotFoundError when it does not exist, ValueError when the file is not a predictor
    model, ImportError without onnxruntime."""
    return Predictor(_resolve(name_or_path, models_dir), intra_threads=intra_threads)
