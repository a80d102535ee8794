"""The exp-map text format: comma-separated rows of floats, one frame a line.

Nothing read from the file sizes memory before it is checked: the file must be
a regular file no larger than the memory budget (``humomo.memory_limit()``:
``humomo.set_memory_limit``, ``HUMOMO_MAX_MEMORY`` or the memory available),
it is read line by line, and the rows parsed so far are checked against the
budget as they grow. A row holds ``columns`` values, so the array is at most
4 times the file's size (every value takes at least two bytes of text).
"""

from __future__ import annotations

import math
import os
import stat
from pathlib import Path

import numpy as np

# Requests under this many bytes skip the budget lookup (as humomo_core::memory).
_SMALL = 64 << 20
# Rows parsed per block before the block is turned into one float64 array.
_BLOCK = 4096


def _parse_size(s: str) -> int | None:
    t = s.strip().rstrip("bB")
    if not t:
        return None
    mul = {"k": 1 << 10, "m": 1 << 20, "g": 1 << 30, "t": 1 << 40}.get(t[-1].lower(), 1)
    if mul != 1:
        t = t[:-1]
    try:
        v = float(t)
    except ValueError:
        return None
    return int(v * mul) if math.isfinite(v) and v > 0 else None


def memory_budget() -> int | None:
    """The memory budget in bytes now, as the Rust parsers see it (``None``: unknown)."""
    try:
        from .. import _core

        get = getattr(_core, "memory_limit", None)
    except ImportError:  # pragma: no cover - the extension is always built
        get = None
    if get is not None:
        return get()
    env = os.environ.get("HUMOMO_MAX_MEMORY")
    if env is not None and (b := _parse_size(env)) is not None:
        return b
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _check_budget(nbytes: int, what: str) -> None:
    if nbytes < _SMALL:
        return
    limit = memory_budget()
    if limit is not None and nbytes > limit:
        raise MemoryError(
            f"{what}: needs {nbytes} bytes, more than the memory budget of {limit} bytes; "
            "set HUMOMO_MAX_MEMORY or humomo.set_memory_limit to change it"
        )


def _is_number(p: str) -> bool:
    try:
        float(p)
    except ValueError:
        return False
    return p.isascii()


def regular_file(path: Path) -> os.stat_result:
    """``path``'s stat, if it is a regular file: FileNotFoundError, or ValueError for a folder,
    device or pipe (``/dev/zero`` would be read forever)."""
    try:
        st = path.stat()
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such file") from None
    if not stat.S_ISREG(st.st_mode):
        raise ValueError(f"{path}: not a regular file")
    return st


def read_expmap_text(path: str | Path, columns: int) -> np.ndarray:
    """Read an exp-map text file into a ``(frames, columns)`` float64 array.

    Raises ``ValueError`` naming the file and the 1-based line for a wrong
    column count, an unparsable number, a NaN/inf value, text that is not
    UTF-8, an empty file or one that is not a regular file;
    ``FileNotFoundError`` for a missing file; ``MemoryError`` (naming the file)
    for a file or array larger than the memory budget."""
    path = Path(path)
    if isinstance(columns, bool) or not isinstance(columns, (int, np.integer)) or columns < 1:
        raise ValueError(f"columns: must be an integer >= 1, got {columns!r}")
    columns = int(columns)
    st = regular_file(path)
    _check_budget(st.st_size, f"{path}: reading the file")
    blocks: list[np.ndarray] = []
    rows: list[list[float]] = []
    held = 0  # bytes of the blocks made so far
    lineno = 0
    with open(path, "rb") as f:
        left = st.st_size  # read no more than the size checked above, even if the file grows
        for raw in f:
            left -= len(raw)
            if left < 0:
                break
            # Line ends: "\n", "\r\n" and a lone "\r" (as str.splitlines), nothing else.
            if raw.endswith(b"\n"):
                raw = raw[:-2] if raw.endswith(b"\r\n") else raw[:-1]
            for piece in raw.split(b"\r"):
                lineno += 1
                try:
                    s = piece.decode("utf-8").strip()
                except UnicodeDecodeError as e:
                    raise ValueError(f"{path}:{lineno}: not UTF-8 text ({e.reason})") from None
                if not s:
                    continue
                parts = s.split(",")
                if len(parts) != columns:
                    raise ValueError(f"{path}:{lineno}: expected {columns} comma-separated values, got {len(parts)}")
                try:
                    if not s.isascii():  # float() takes other scripts' digits too
                        raise ValueError
                    vals = [float(p) for p in parts]
                except ValueError:
                    bad = next((p for p in parts if not _is_number(p)), s)
                    raise ValueError(f"{path}:{lineno}: not a number: {bad.strip()[:40]!r}") from None
                if not all(map(math.isfinite, vals)):
                    raise ValueError(f"{path}:{lineno}: NaN or infinite value")
                rows.append(vals)
                if len(rows) == _BLOCK:
                    held += 8 * _BLOCK * columns
                    # The final concatenation holds every block twice.
                    _check_budget(2 * held, f"{path}:{lineno}: {len(blocks) + 1} x {_BLOCK} rows of {columns} values")
                    blocks.append(np.asarray(rows, dtype=np.float64))
                    rows = []
    if rows:
        blocks.append(np.asarray(rows, dtype=np.float64))
    if not blocks:
        raise ValueError(f"{path}: no data rows")
    return blocks[0] if len(blocks) == 1 else np.concatenate(blocks)
