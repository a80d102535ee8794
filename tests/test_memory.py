"""Memory: DTW values in O(m) memory; everything that needs a matrix checks its size first and
raises MemoryError with the bytes it needs, before allocating. Strided and float32 inputs give
exactly the results of contiguous float64 ones (one copy at most)."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import humomo

from conftest import make_pair


@pytest.fixture
def limit():
    """Set a memory budget for one test, restored afterwards."""
    yield humomo.set_memory_limit
    humomo.set_memory_limit(None)


def _bytes_in(msg: str) -> int:
    m = re.search(r"needs (\d+) bytes", msg)
    assert m, msg
    return int(m.group(1))


def test_two_hour_sequences_dtw_with_a_band_is_fast_and_small():
    rng = np.random.default_rng(0)
    x, y = rng.standard_normal((200_000, 3)), rng.standard_normal((200_000, 3))
    v = humomo.dtw(x, y, band=100)
    # The same value as the banded path, whose (banded) matrix is ~320 MB: the O(m) value is
    # the path's cost bit for bit.
    c, path = humomo.dtw_path(x[:20_000], y[:20_000], band=100)
    assert humomo.dtw(x[:20_000], y[:20_000], band=100) == c
    assert np.isfinite(v) and v > 0


def test_paths_of_two_hour_sequences_are_a_memory_error_not_an_abort():
    x = np.zeros((200_000, 3))
    with pytest.raises(MemoryError, match=r"dtw_path\(x, y\).*200000 x 200000") as e:
        humomo.dtw_path(x, x)
    assert _bytes_in(str(e.value)) == 8 * 200_001 * 200_001
    with pytest.raises(MemoryError, match="soft-DTW of a 200000 x 200000 pair"):
        humomo.soft_dtw(x, x, gamma=1.0)
    with pytest.raises(MemoryError):
        humomo.soft_dtw_grad(x, x, gamma=1.0)
    with pytest.raises(MemoryError):
        humomo.soft_dtw_batch([x], [x], gamma=1.0)


def test_the_budget_is_settable_and_checked_before_allocating(limit):
    x, y = make_pair(3000, 3000, 3)
    want = humomo.dtw_path(x, y)[0]  # 72 MB matrix: within the default budget
    limit(65 << 20)
    assert humomo.memory_limit() == 65 << 20
    with pytest.raises(MemoryError, match=r"limit of 68157440 bytes \(65.0 MiB\)") as e:
        humomo.dtw_path(x, y)
    assert _bytes_in(str(e.value)) == 8 * 3001 * 3001
    assert humomo.dtw(x, y) == want  # the value needs only rows
    with pytest.raises(MemoryError, match="soft-DTW"):
        humomo.soft_dtw(x, y, gamma=1.0)
    # A result that is itself too large: 4000 x 4000 all-pairs with the symmetric buffers.
    with pytest.raises(MemoryError, match=r"dtw_cdist: the 3000 x 3000 result"):
        humomo.dtw_cdist([x[:2]] * 3000)
    limit(None)
    assert humomo.dtw_path(x, y)[0] == want
    for bad in (0, -5):
        with pytest.raises(ValueError, match="nbytes"):
            humomo.set_memory_limit(bad)


def test_budget_from_the_environment(tmp_path):
    import subprocess
    import sys

    code = ("import numpy as np, humomo\n"
            "x = np.zeros((3000, 3))\n"
            "try:\n    humomo.dtw_path(x, x)\nexcept MemoryError as e:\n    print('MemoryError', e)\n")
    env = {**__import__("os").environ, "HUMOMO_MAX_MEMORY": "64M"}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert "MemoryError" in r.stdout and "HUMOMO_MAX_MEMORY" in r.stdout, r.stdout + r.stderr


# --------------------------------------------------------------- strided and odd inputs


def _views(a: np.ndarray):
    """The same values as `a` (n, d) in other memory layouts and dtypes."""
    n, d = a.shape
    wide = np.zeros((n, 2 * d + 1))
    wide[:, 1 : 2 * d + 1 : 2] = a
    rev = np.ascontiguousarray(a[::-1])[::-1]
    yield "F-order", np.asfortranarray(a)
    yield "column stride 2", wide[:, 1 : 2 * d + 1 : 2]
    yield "negative row stride", rev
    yield "row stride 3", np.repeat(a, 3, axis=0)[::3]
    yield "F-order, columns reversed", np.asfortranarray(a[:, ::-1])[:, ::-1]


@given(n=st.integers(1, 40), m=st.integers(1, 40), d=st.integers(1, 9), seed=st.integers(0, 2**16))
def test_strided_inputs_give_identical_results(n, m, d, seed):
    x, y = make_pair(n, m, d, seed)
    want = (humomo.dtw(x, y), humomo.dtw(x, y, band=2), humomo.soft_dtw(x, y, gamma=0.5))
    want_kp = humomo.keyposes_batch([x, y], threshold=0.5)
    for name, v in _views(x):
        assert not v.flags.c_contiguous or n == 1 or d == 1 or name == "negative row stride"
        assert (humomo.dtw(v, y), humomo.dtw(v, y, band=2), humomo.soft_dtw(v, y, gamma=0.5)) == want, name
        assert humomo.dtw_batch([v], [y])[0] == want[0], name
        got_kp = humomo.keyposes_batch([v, y], threshold=0.5)
        assert all(np.array_equal(a, b) for a, b in zip(got_kp, want_kp)), name
        vals, gx, _ = humomo.soft_dtw_batch([v], [y], gamma=0.5)
        vals0, gx0, _ = humomo.soft_dtw_batch([x], [y], gamma=0.5)
        assert vals[0] == vals0[0] and np.array_equal(gx[0], gx0[0]), name


def test_empty_strided_inputs_are_errors_not_panics():
    # Found by the entry-point fuzzer: a strided (n, 0) array made the copy chunk rows of 0.
    z = np.zeros((5, 0))[::-1]
    for f in (lambda: humomo.dtw_cdist([z, z]), lambda: humomo.dtw_batch([z], [z]), lambda: humomo.keyposes_batch([z], threshold=1.0),
              lambda: humomo.dtw(z, z), lambda: humomo.dtw_cdist([np.zeros((0, 3))[::-1]])):
        with pytest.raises(ValueError, match="empty sequence"):
            f()


def test_float32_and_3d_batches_match():
    x, y = make_pair(30, 25, 6, seed=4)
    x32 = x.astype(np.float32)
    assert humomo.dtw(x32, y) == humomo.dtw(x32.astype(np.float64), y)
    batch = np.stack([x, x[::-1]])  # (2, 30, 6)
    strided = np.asfortranarray(batch)
    assert np.array_equal(humomo.dtw_batch(batch, [y, y]), humomo.dtw_batch(strided, [y, y]))
    kp = humomo.keyposes_batch(np.asfortranarray(batch.astype(np.float32)), threshold=1.0)
    ref = humomo.keyposes_batch(batch.astype(np.float32).astype(np.float64), threshold=1.0)
    assert all(np.array_equal(a, b) for a, b in zip(kp, ref))


def _batch_layouts(a: np.ndarray):
    """The same (batch, frames, features) values with the batch axis varying fastest, in four ways."""
    yield "F-order", np.asfortranarray(a)
    yield "batch last in memory", np.ascontiguousarray(a.transpose(2, 1, 0)).transpose(2, 1, 0)
    yield "batch last, reversed", np.ascontiguousarray(a[::-1].transpose(1, 2, 0)).transpose(2, 0, 1)[::-1]
    yield "F-order float32 values", np.asfortranarray(a.astype(np.float32).astype(np.float64))


@given(b=st.integers(2, 150), t=st.integers(1, 9), d=st.integers(1, 11), seed=st.integers(0, 2**16))
@settings(max_examples=25, deadline=None)
def test_3d_batches_whose_batch_axis_varies_fastest_match_contiguous_ones(b, t, d, seed):
    # Such arrays are copied as a whole (convert.rs batch_inner), in groups of sequences.
    rng = np.random.default_rng(seed)
    xs = rng.normal(size=(b, t, d))
    ys = rng.normal(size=(b, t + 1, d))
    want = humomo.dtw_batch(xs, ys)
    want_soft = humomo.soft_dtw_batch(xs, ys, gamma=0.5)
    want_padded = humomo.soft_dtw_batch_padded(xs, ys, [t] * b, [t + 1] * b, gamma=0.5)
    for name, v in _batch_layouts(xs):
        assert not v.flags.c_contiguous or t * d == 1, name
        np.testing.assert_array_equal(v, xs if "float32" not in name else xs.astype(np.float32).astype(np.float64))
        ref = want if "float32" not in name else humomo.dtw_batch(np.ascontiguousarray(v), ys)
        assert np.array_equal(humomo.dtw_batch(v, ys), ref), name
        if "float32" not in name:
            vals, gx, gy = humomo.soft_dtw_batch(v, ys, gamma=0.5)
            assert np.array_equal(vals, want_soft[0]) and all(np.array_equal(p, q) for p, q in zip(gx, want_soft[1])), name
            got = humomo.soft_dtw_batch_padded(v, ys, [t] * b, [t + 1] * b, gamma=0.5)
            assert all(np.array_equal(p, q) for p, q in zip(got, want_padded)), name
    f32 = np.asfortranarray(xs.astype(np.float32))
    assert np.array_equal(humomo.dtw_batch(f32, ys), humomo.dtw_batch(xs.astype(np.float32).astype(np.float64), ys))
    # keyposes_batch reads such a batch a group of sequences at a time (convert.rs LazyItem::Grouped).
    kp_want = humomo.keyposes_batch(xs, threshold=0.5)
    for name, v in _batch_layouts(xs):
        ref = kp_want if "float32" not in name else humomo.keyposes_batch(np.ascontiguousarray(v), threshold=0.5)
        assert all(np.array_equal(p, q) for p, q in zip(humomo.keyposes_batch(v, threshold=0.5), ref)), name


def test_3d_batch_copied_as_a_whole_still_names_the_bad_sequence():
    xs = np.asfortranarray(np.zeros((70, 5, 3)))
    xs[66, 2, 1] = np.nan
    with pytest.raises(ValueError, match=r"xs\[66\]"):
        humomo.dtw_batch(xs, xs)
    with pytest.raises(ValueError, match=r"seqs\[66\]: contains NaN or infinity at frame 2, feature 1"):
        humomo.keyposes_batch(xs, threshold=1.0)


@pytest.mark.parametrize("n, d", [(5000, 66), (4099, 7), (700, 5), (3, 5), (2, 66)])
def test_long_row_strided_sequences_give_the_same_keyposes(n, d):
    # Longer than one block of the fused copy-and-first-split (convert.rs fill_checked,
    # humomo_core::keyposes_filled), with the stride-2 AVX2 gather's ragged tail.
    rng = np.random.default_rng(n + d)
    a = np.cumsum(rng.normal(size=(n, d)), axis=0)
    wide = np.zeros((n, 2 * d + 1))
    wide[:, 1 : 2 * d + 1 : 2] = a
    views = {"column stride 2": wide[:, 1 : 2 * d + 1 : 2], "row stride 3": np.repeat(a, 3, axis=0)[::3],
             "negative column stride": np.ascontiguousarray(a[:, ::-1])[:, ::-1]}
    for thr in (0.0, 3.0, 40.0):
        want = humomo.keyposes_batch([a, a[::-1].copy()], threshold=thr)
        for name, v in views.items():
            got = humomo.keyposes_batch([v, a[::-1].copy()], threshold=thr)
            assert all(np.array_equal(p, q) for p, q in zip(got, want)), (name, thr)
        a32 = a.astype(np.float32)
        got = humomo.keyposes_batch([a32, a32[::-1]], threshold=thr)
        ref = humomo.keyposes_batch([a32.astype(np.float64), a32[::-1].astype(np.float64)], threshold=thr)
        assert all(np.array_equal(p, q) for p, q in zip(got, ref)), ("float32", thr)
    # A bad value late in a strided or float32 sequence is named by frame and feature.
    for bad in (np.nan, np.inf):
        w = wide.copy()
        w[n - 1, 2 * (d - 1) + 1] = bad
        with pytest.raises(ValueError, match=rf"seqs\[1\]: contains NaN or infinity at frame {n - 1}, feature {d - 1}"):
            humomo.keyposes_batch([a, w[:, 1 : 2 * d + 1 : 2]], threshold=1.0)
        f = a.astype(np.float32)
        f[n // 2, d // 2] = bad
        with pytest.raises(ValueError, match=rf"seqs\[0\]: contains NaN or infinity at frame {n // 2}, feature {d // 2}"):
            humomo.keyposes_batch([f], threshold=1.0)


@pytest.mark.parametrize("n, d", [(5000, 7), (4099, 66), (3, 5)])
def test_long_column_major_views_copy_exactly(n, d):
    # Longer than one band of 2048 rows, with ragged 4 x 4 edges (convert.rs transpose_avx2).
    rng = np.random.default_rng(n)
    a = rng.normal(size=(n, d))
    c = rng.normal(size=(9, d))
    want = humomo.assign(a, c)
    for v in (np.asfortranarray(a), np.asfortranarray(a[:, ::-1])[:, ::-1], np.asfortranarray(a.astype(np.float32))):
        got = humomo.assign(v, c)
        ref = want if v.dtype == np.float64 else humomo.assign(v.astype(np.float64), c)
        assert np.array_equal(got[0], ref[0]) and np.array_equal(got[1], ref[1])
