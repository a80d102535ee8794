"""Atomic file writes (layer 0: standard library only; torch is imported only to pickle).

:func:`save_atomic` writes a checkpoint, an ONNX file or a log so that a crash or an
interruption never leaves a half-written file behind: ``path`` has either its old content or
the complete new one. Used by :mod:`humomo.train.loop` (checkpoints, ``log.csv``) and
:mod:`humomo.export` (``.onnx``); ``humomo.train.save_atomic`` re-exports it.
"""

from __future__ import annotations

import io
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["save_atomic"]


def save_atomic(obj: Any, path: str | os.PathLike[str], *, writer: Callable[[Any, io.BufferedWriter], None] | None = None) -> Path:
    """Write ``obj`` (``torch.save``, or ``writer(obj, file)``) to ``path`` atomically.

    The bytes go to a temporary file in the same folder, are flushed and fsync'ed, and the file
    is renamed over ``path`` (``os.replace``); the folder is fsync'ed too. If anything fails the
    temporary file is removed and ``path`` keeps its previous content. With ``writer`` no torch
    is needed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp creates 0600; give the file the usual mode
        with os.fdopen(fd, "wb") as f:
            if writer is None:
                import torch  # only to pickle; looked up at call time (tests patch torch.save)

                torch.save(obj, f)
            else:
                writer(obj, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    try:
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:  # some filesystems refuse fsync on folders
        pass
    return path


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask
