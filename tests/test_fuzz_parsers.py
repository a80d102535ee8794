"""Generated and mutated files through the Python-facing parsers (issue 9: no input
may crash the interpreter; a bad file raises ``ValueError`` or ``MemoryError``
naming it). A short seeded hypothesis run; ``benches/fuzz_python_parsers.py``
runs a million and more executions (atheris), and ``fuzz/`` the Rust parsers.

Targets: :func:`humomo.data.read_expmap_text` (pure Python) and
:func:`humomo.data.load_bvh` (Rust through the bindings).
"""

from __future__ import annotations

import math
import os
import re
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from humomo.data import _text, load_bvh, read_expmap_text

SEEDED = settings(
    max_examples=int(os.environ.get("HUMOMO_FUZZ_EXAMPLES", "150")),
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture, HealthCheck.data_too_large],
)

# --------------------------------------------------------------------- checks


def check_text_result(path: Path, data: bytes, columns: int) -> None:
    """Read ``data`` as an exp-map text file: an array or a clear error, nothing else."""
    path.write_bytes(data)
    try:
        a = read_expmap_text(path, columns)
    except (ValueError, MemoryError) as e:
        assert str(path) in str(e), f"error does not name the file: {e}"
        return
    assert a.dtype == np.float64 and a.ndim == 2 and a.shape[1] == columns and a.shape[0] >= 1
    assert np.isfinite(a).all()
    # Every non-blank line became a row (lines end in \n, \r\n or \r only).
    text = data.decode("utf-8")
    assert a.shape[0] == sum(1 for ln in re.split(r"\r\n|\r|\n", text) if ln.strip())


def check_bvh_result(path: Path, data: bytes) -> None:
    path.write_bytes(data)
    try:
        b = load_bvh(path)
    except (ValueError, MemoryError) as e:
        assert str(path) in str(e), f"error does not name the file: {e}"
        return
    t, c = b.motion.shape
    j = len(b.names)
    assert b.positions.shape == (t, j, 3) and b.offsets.shape == (j, 3) and b.parents.shape == (j,)
    assert sum(len(ch) for ch in b.channels) == c
    assert np.isfinite(b.positions).all() and np.isfinite(b.motion).all()
    assert b.frame_time > 0 and math.isfinite(b.frame_time) and math.isfinite(b.fps)


# ----------------------------------------------------------------- strategies

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
weird_token = st.sampled_from(
    ["", " ", "nan", "inf", "-inf", "1e400", "1_0", "0x10", "١٢", "1,", "--1", ".", "e5", "\x00", "\ufeff1", "1e-400"]
)


@st.composite
def expmap_text(draw) -> tuple[bytes, int, np.ndarray | None]:
    """(file bytes, columns, expected array or None when the file may be bad)."""
    columns = draw(st.sampled_from([1, 2, 3, 7, 99]))
    n = draw(st.integers(1, 6))
    rows = [[draw(finite) for _ in range(columns)] for _ in range(n)]
    eol = draw(st.sampled_from(["\n", "\r\n", "\r"]))
    text = eol.join(",".join(repr(v) for v in r) for r in rows) + draw(st.sampled_from(["", eol, eol + eol]))
    good = np.array(rows, dtype=np.float64)
    if draw(st.booleans()):
        return text.encode(), columns, good
    # Break it: a wrong token, a dropped or added comma, bytes that are not UTF-8, ...
    data = bytearray(text.encode())
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["token", "byte", "delete", "dup"]))
        i = draw(st.integers(0, len(data)))
        if kind == "token":
            data[i:i] = draw(weird_token).encode()
        elif kind == "byte":
            data[i:i] = bytes([draw(st.integers(0, 255))])
        elif kind == "delete":
            del data[i : i + draw(st.integers(1, 8))]
        else:
            data[i:i] = data[i : i + draw(st.integers(1, 32))]
    return bytes(data), columns, None


CHANNELS = ["Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"]


@st.composite
def bvh_text(draw) -> tuple[bytes, int | None]:
    """(file bytes, expected frame count or None when the file may be bad)."""
    nj = draw(st.integers(1, 5))
    parents = [None] + [draw(st.integers(0, k - 1)) for k in range(1, nj)]
    chans = [draw(st.lists(st.sampled_from(CHANNELS), max_size=6)) for _ in range(nj)]
    chans[0] = chans[0] or ["Xrotation"]
    num = st.floats(-1000, 1000, allow_nan=False)
    lines = ["HIERARCHY"]

    def emit(j: int, depth: int) -> None:
        ind = "\t" * depth
        lines.append(f"{ind}{'ROOT' if j == 0 else 'JOINT'} j{j}")
        lines.append(ind + "{")
        lines.append(f"{ind}\tOFFSET {draw(num)} {draw(num)} {draw(num)}")
        if chans[j]:
            lines.append(f"{ind}\tCHANNELS {len(chans[j])} {' '.join(chans[j])}")
        kids = [k for k in range(nj) if parents[k] == j]
        if not kids:
            lines.extend([f"{ind}\tEnd Site", f"{ind}\t{{", f"{ind}\t\tOFFSET 0 {draw(num)} 0", f"{ind}\t}}"])
        for k in kids:
            emit(k, depth + 1)
        lines.append(ind + "}")

    emit(0, 0)
    frames = draw(st.integers(0, 4))
    nchan = sum(map(len, chans))
    lines += ["MOTION", f"Frames: {frames}", "Frame Time: 0.0083333"]
    lines += [" ".join(repr(draw(num)) for _ in range(nchan)) for _ in range(frames)]
    data = ("\r\n" if draw(st.booleans()) else "\n").join(lines).encode() + b"\n"
    if draw(st.booleans()):
        return data, frames
    buf = bytearray(data)
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["token", "byte", "delete", "dup", "frames"]))
        i = draw(st.integers(0, len(buf)))
        if kind == "token":
            tok = draw(st.sampled_from(["{", "}", "\n", "JOINT x", "End Site", "1e308", "nan", "CHANNELS 2 Xrotation", "18446744073709551615"]))
            buf[i:i] = tok.encode()
        elif kind == "byte":
            buf[i:i] = bytes([draw(st.integers(0, 255))])
        elif kind == "delete":
            del buf[i : i + draw(st.integers(1, 8))]
        elif kind == "dup":
            buf[i:i] = buf[i : i + draw(st.integers(1, 64))]
        else:
            buf = bytearray(bytes(buf).replace(b"Frames: ", f"Frames: {draw(st.integers(0, 2**64))}".encode()[:-1], 1))
    return bytes(buf), None


# ---------------------------------------------------------------- properties


@SEEDED
@given(case=expmap_text())
def test_expmap_text_generated_and_mutated(tmp_path_factory, case):
    data, columns, expected = case
    path = tmp_path_factory.mktemp("txt") / "gen.txt"
    if expected is not None:
        path.write_bytes(data)
        np.testing.assert_array_equal(read_expmap_text(path, columns), expected)
    check_text_result(path, data, columns)


@SEEDED
@given(data=st.binary(max_size=256), columns=st.integers(1, 4))
def test_expmap_text_random_bytes(tmp_path_factory, data, columns):
    check_text_result(tmp_path_factory.mktemp("txt") / "raw.txt", data, columns)


@SEEDED
@given(case=bvh_text())
def test_load_bvh_generated_and_mutated(tmp_path_factory, case):
    data, frames = case
    path = tmp_path_factory.mktemp("bvh") / "gen.bvh"
    if frames is not None:
        path.write_bytes(data)
        assert load_bvh(path).motion.shape[0] == frames
    check_bvh_result(path, data)


@SEEDED
@given(data=st.binary(max_size=256))
def test_load_bvh_random_bytes(tmp_path_factory, data):
    check_bvh_result(tmp_path_factory.mktemp("bvh") / "raw.bvh", b"HIERARCHY\n" + data)


# --------------------------------------------------------------- regressions

TINY = (
    "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Zrotation Yrotation Xrotation\n"
    " End Site\n {\n  OFFSET 0 -5 0\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.5\n1 2 3\n"
)


def test_bvh_billion_frames_is_a_clean_error(tmp_path):
    # Issue 9: this header made load_bvh reserve 48 GB and abort the interpreter.
    p = tmp_path / "huge.bvh"
    p.write_text(TINY.replace("Frames: 1", "Frames: 1000000000"))
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=r"huge\.bvh:12: file ends after 1 of 1000000000 frames"):
        load_bvh(p)
    assert time.perf_counter() - t0 < 5


def test_bvh_values_that_overflow_kinematics_are_an_error(tmp_path):
    p = tmp_path / "big.bvh"
    p.write_text(TINY.replace("OFFSET 0 0 0", "OFFSET 1e308 0 0").replace("OFFSET 0 -5 0", "OFFSET 1e308 0 0"))
    with pytest.raises(ValueError, match=r"big\.bvh:\d+: .*too large for forward kinematics"):
        load_bvh(p)


def test_bvh_not_a_regular_file(tmp_path):
    with pytest.raises(ValueError, match="not a regular file"):
        load_bvh(tmp_path)
    if Path("/dev/zero").exists():
        with pytest.raises(ValueError, match="not a regular file"):
            load_bvh("/dev/zero")


def test_expmap_text_not_a_regular_file_or_not_utf8(tmp_path):
    with pytest.raises(ValueError, match="not a regular file"):
        read_expmap_text(tmp_path, 3)
    if Path("/dev/zero").exists():
        with pytest.raises(ValueError, match="not a regular file"):
            read_expmap_text("/dev/zero", 3)
    p = tmp_path / "latin1.txt"
    p.write_bytes(b"1,2,3\n4,5,\xe96\n")
    with pytest.raises(ValueError, match=r"latin1\.txt:2: not UTF-8"):
        read_expmap_text(p, 3)
    with pytest.raises(FileNotFoundError, match="no such file"):
        read_expmap_text(tmp_path / "none.txt", 3)
    with pytest.raises(ValueError, match="columns"):
        read_expmap_text(p, 0)


def test_expmap_text_over_the_budget_is_a_memory_error(tmp_path, monkeypatch):
    p = tmp_path / "big.txt"
    p.write_text("1,2,3\n" * 1000)
    # A budget of 100 bytes and no small-request exemption: the file is refused
    # before it is read.
    monkeypatch.setattr(_text, "_SMALL", 0)
    monkeypatch.setattr(_text, "memory_budget", lambda: 100)
    with pytest.raises(MemoryError, match=r"big\.txt: reading the file: needs 6000 bytes"):
        read_expmap_text(p, 3)
    # A budget the file fits but its rows do not: refused while the rows grow.
    monkeypatch.setattr(_text, "memory_budget", lambda: 10_000)
    monkeypatch.setattr(_text, "_BLOCK", 100)
    with pytest.raises(MemoryError, match=r"big\.txt:\d+: .*rows of 3 values"):
        read_expmap_text(p, 3)


def test_expmap_budget_follows_the_rust_budget():
    import humomo

    humomo.set_memory_limit(12345)
    try:
        assert _text.memory_budget() == 12345
    finally:
        humomo.set_memory_limit(None)
    assert _text._parse_size("2K") == 2048 and _text._parse_size("x") is None
