"""EC3D (Zhao et al., ACCV 2022) ``data_3D.pickle``: a loader that never runs pickled code.

The file (not available here; see ``shared/data/ec3d/FORMAT.md``) is a pickled dict:

- ``poses``: float array (N, 3, 25), indexed (frame, xyz, joint), OpenPose BODY_25 joints
  (:data:`~humomo.data.skeletons.BODY25_JOINTS`);
- ``labels``: string array (N, 5), columns [exercise, subject, instruction label, repetition,
  frame id]. One sequence = the frames sharing (exercise, subject, label, repetition).

A pickle can name any importable callable and have it called while loading (``os.system`` through
``__reduce__``). :func:`load_ec3d` therefore unpickles with :class:`SafeUnpickler`, whose
``find_class`` admits only what numpy arrays need (``_reconstruct``, ``ndarray``, ``dtype``, the
scalar and protocol-5 buffer reconstructors, ``_codecs.encode`` for protocol-2 byte strings) and
builtin containers; anything else raises :class:`UnsafePickleError` naming the file and the global,
before it is called.

Units and axes of the stored poses are not documented in what is known here (a third-party note
says MidHip is 0 in every frame and the torso orientation is normalised); :func:`load_ec3d` returns
them as stored. Map them to the shared joint set with
:func:`~humomo.data.skeletons.ec3d_to_common` and give their vertical axis to
:func:`~humomo.data.skeletons.preprocess_repetition` (``up=``).
"""

from __future__ import annotations

import builtins
import codecs
import io
import pickle
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .skeletons import BODY25_JOINTS
from .uiprmd import MAX_FILE_BYTES, _read_bounded

#: EC3D instruction labels (ids shared across exercises). 10 occurs for one squat subject, undocumented.
EC3D_LABELS: dict[int, str] = {
    1: "correct", 2: "feet too wide", 3: "knees inward", 4: "not low enough", 5: "front bent",
    6: "knee passes toe", 7: "arched back", 8: "hunched back", 10: "undocumented (squat, one subject)",
}  # fmt: skip
EC3D_EXERCISES: tuple[str, ...] = ("SQUAT", "Lunges", "Plank")
EC3D_FPS = 30.0


class UnsafePickleError(pickle.UnpicklingError, ValueError):
    """A pickle asked for a global that :class:`SafeUnpickler` does not admit."""


def _numpy_allowed() -> dict[tuple[str, str], object]:
    allowed: dict[tuple[str, str], object] = {}
    for mod in ("numpy.core.multiarray", "numpy._core.multiarray"):
        allowed[(mod, "_reconstruct")] = np.ndarray.__reduce__(np.zeros(1))[0]  # the real _reconstruct
        allowed[(mod, "scalar")] = np.float64(0).__reduce__()[0]
    for mod in ("numpy.core.numeric", "numpy._core.numeric"):
        try:
            frombuffer = np.zeros(2).__reduce_ex__(5)[0]
        except Exception:  # pragma: no cover - numpy without protocol-5 support
            continue
        if getattr(frombuffer, "__name__", "") == "_frombuffer":
            allowed[(mod, "_frombuffer")] = frombuffer
    allowed[("numpy", "ndarray")] = np.ndarray
    allowed[("numpy", "dtype")] = np.dtype
    return allowed


# Containers, plus bytes (protocol 2 pickles b"" as a call of builtins.bytes).
_BUILTINS = ("dict", "list", "tuple", "set", "frozenset", "bytearray", "bytes")


class SafeUnpickler(pickle.Unpickler):
    """An unpickler that resolves only numpy-array and builtin-container globals.

    ``find_class`` looks the allowed ones up in a fixed table (it never imports the module the
    pickle names) and raises :class:`UnsafePickleError` for everything else, so a refused global
    is never called. Persistent ids are refused too."""

    def __init__(self, file, *, name: str = "<pickle>"):
        super().__init__(file)
        self._name = name
        self._allowed = _numpy_allowed()
        for b in _BUILTINS:
            for mod in ("builtins", "__builtin__"):
                self._allowed[(mod, b)] = getattr(builtins, b)
        self._allowed[("_codecs", "encode")] = codecs.encode  # protocol-2 pickles of bytes

    def find_class(self, module: str, name: str):
        try:
            return self._allowed[(module, name)]
        except KeyError:
            raise UnsafePickleError(
                f"{self._name}: refused to load global {module}.{name}: only numpy arrays and builtin containers are allowed"
            ) from None

    def persistent_load(self, pid):
        raise UnsafePickleError(f"{self._name}: refused a persistent id ({pid!r}): only numpy arrays and builtin containers are allowed")


def safe_load_pickle(path: str | Path, *, max_bytes: int = MAX_FILE_BYTES):
    """Unpickle ``path`` with :class:`SafeUnpickler` (file size checked against ``max_bytes``)."""
    path = Path(path)
    data = _read_bounded(path, max_bytes)  # gunzips a .gz name, within max_bytes
    try:
        return SafeUnpickler(io.BytesIO(data), name=str(path)).load()
    except UnsafePickleError:
        raise
    except Exception as e:  # truncated or malformed: whatever the opcode stream raised
        raise ValueError(f"{path}: not a readable pickle ({type(e).__name__}: {e})") from None


class Ec3dKey(NamedTuple):
    """One EC3D sequence: exercise name, subject name, instruction label id, repetition."""

    exercise: str
    subject: str
    label: int
    repetition: int


@dataclass(frozen=True, eq=False)
class Ec3dSequence:
    """``positions`` (T, 25, 3) float64 BODY_25 as stored (units/axes undocumented), frames sorted
    by ``frame_ids``."""

    key: Ec3dKey
    positions: np.ndarray
    frame_ids: np.ndarray

    @property
    def correct(self) -> bool:
        return self.key.label == 1

    @property
    def label_name(self) -> str:
        return EC3D_LABELS.get(self.key.label, f"unknown ({self.key.label})")


@dataclass
class Ec3dSet(Mapping[Ec3dKey, Ec3dSequence]):
    """Mapping :class:`Ec3dKey` -> :class:`Ec3dSequence`, in first-appearance order."""

    sequences: dict[Ec3dKey, Ec3dSequence]
    source: str
    fps: float = EC3D_FPS
    joint_names: tuple[str, ...] = BODY25_JOINTS

    def __getitem__(self, key) -> Ec3dSequence:
        return self.sequences[Ec3dKey(*key)]

    def __iter__(self) -> Iterator[Ec3dKey]:
        return iter(self.sequences)

    def __len__(self) -> int:
        return len(self.sequences)

    def report(self) -> str:
        frames = sum(len(s.frame_ids) for s in self.sequences.values())
        lines = [f"EC3D ({self.source}): {len(self)} sequences, {frames} frames"]
        counts: dict[tuple[str, int], int] = {}
        for k in self.sequences:
            counts[(k.exercise, k.label)] = counts.get((k.exercise, k.label), 0) + 1
        for (ex, lab), n in sorted(counts.items()):
            lines.append(f"  {ex} label {lab} ({EC3D_LABELS.get(lab, 'unknown')}): {n}")
        return "\n".join(lines)


def load_ec3d(path: str | Path, *, max_bytes: int = MAX_FILE_BYTES) -> Ec3dSet:
    """Load EC3D's ``data_3D.pickle`` safely (see the module docstring) into sequences.

    Checks: a dict with ``poses`` (N, 3, 25) of finite floats and ``labels`` (N, 5) strings;
    label and repetition are integers; no frame id repeats within a sequence. ``ValueError`` names
    the file and the problem; :class:`UnsafePickleError` (a ``ValueError``) a refused global."""
    path = Path(path)
    obj = safe_load_pickle(path, max_bytes=max_bytes)
    if not isinstance(obj, dict) or not {"poses", "labels"} <= set(obj):
        got = sorted(map(str, obj)) if isinstance(obj, dict) else type(obj).__name__
        raise ValueError(f"{path}: expected a dict with 'poses' and 'labels', got {got}")
    poses, labels = obj["poses"], obj["labels"]
    if not isinstance(poses, np.ndarray) or poses.ndim != 3 or poses.shape[1:] != (3, 25) or poses.dtype.kind not in "iuf":
        raise ValueError(f"{path}: 'poses' must be a numeric array (frames, 3, 25), got {getattr(poses, 'shape', type(poses).__name__)}")
    if not isinstance(labels, np.ndarray) or labels.ndim != 2 or labels.shape != (poses.shape[0], 5) or labels.dtype.kind not in "USO":
        raise ValueError(f"{path}: 'labels' must be a string array ({poses.shape[0]}, 5), got {getattr(labels, 'shape', type(labels).__name__)}")
    if poses.shape[0] == 0:
        raise ValueError(f"{path}: no frames")
    pos = poses.astype(np.float64)
    bad = ~np.isfinite(pos)
    if bad.any():
        raise ValueError(f"{path}: poses row {int(np.argwhere(bad)[0][0])} holds NaN/inf")
    groups: dict[Ec3dKey, list[int]] = {}
    frame = np.empty(len(labels), dtype=np.int64)
    for i, row in enumerate(labels):
        ex, sub, lab, rep, fr = (str(v).strip() for v in row)
        try:
            key = Ec3dKey(ex, sub, int(lab), int(rep))
            frame[i] = int(fr)
        except ValueError:
            raise ValueError(f"{path}: labels row {i}: label, repetition and frame must be integers, got {list(map(str, row))}") from None
        groups.setdefault(key, []).append(i)
    seqs = {}
    for key, rows in groups.items():
        idx = np.array(rows)
        idx = idx[np.argsort(frame[idx], kind="stable")]
        fids = frame[idx]
        if (np.diff(fids) == 0).any():
            raise ValueError(f"{path}: sequence {tuple(key)} repeats frame id {int(fids[np.flatnonzero(np.diff(fids) == 0)[0]])}")
        seqs[key] = Ec3dSequence(key, np.ascontiguousarray(pos[idx].transpose(0, 2, 1)), fids)
    return Ec3dSet(seqs, str(path))
