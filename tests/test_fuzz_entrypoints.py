"""Every Python entry point of the extension, driven with generated arguments.

Arrays of any rank, size, dtype and memory order, with NaN, infinities and huge values; odd
scalars (negative, zero, huge, NaN, wrong types); command lines made of the CLI's own words.
The only outcomes allowed are a result without NaN, or ValueError / TypeError / MemoryError /
OverflowError / FileNotFoundError: never an abort, a panic across the FFI (pyo3's
PanicException derives from BaseException, so it is not caught here and fails the test), a hang
or a silent NaN. This is the short seeded run of the suite (the ``humomo`` hypothesis profile);
``python benches/fuzz_python_entrypoints.py --examples N`` runs the same functions longer.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import humomo
from humomo import _core

ALLOWED = (ValueError, TypeError, MemoryError, OverflowError, FileNotFoundError)

_floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.sampled_from([0.0, -0.0, 1e-300, 1e300, -1e308, 1.0, 3.0]),
)
_dtypes = st.sampled_from([np.float64, np.float32, np.int64, np.int8, np.uint16, np.bool_, np.complex128, np.float16])


@st.composite
def arrays(draw, max_dims: int = 3, max_side: int = 12):
    """A numpy array of any rank 0..max_dims, any dtype, possibly strided or F-ordered."""
    dtype = draw(_dtypes)
    shape = draw(hnp.array_shapes(min_dims=0, max_dims=max_dims, min_side=0, max_side=max_side))
    if np.issubdtype(dtype, np.floating) or np.issubdtype(dtype, np.complexfloating):
        # Drawn as float64, then cast as numpy casts (overflow to inf in float16/32 included).
        a = draw(hnp.arrays(np.float64, shape, elements=_floats))
        with np.errstate(all="ignore"):
            a = a.astype(dtype)
    else:
        a = draw(hnp.arrays(dtype, shape))
    layout = draw(st.sampled_from(["C", "F", "reversed", "strided"]))
    if layout == "F":
        a = np.asfortranarray(a)
    elif layout == "reversed" and a.ndim:
        a = a[::-1]
    elif layout == "strided" and a.ndim:
        a = np.repeat(a, 2, axis=0)[::2]
    return a


def _seqish():
    """Mostly plausible (frames, features) float arrays, sometimes anything at all."""
    good = hnp.arrays(np.float64, st.tuples(st.integers(1, 30), st.integers(1, 6)),
                      elements=st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False))
    return st.one_of(good, good, arrays(), st.lists(st.lists(_floats, max_size=4), max_size=4), st.none(), st.text(max_size=3))


_int = st.one_of(st.integers(-5, 40), st.sampled_from([0, -1, 2**31, 2**62, -(2**63)]), st.floats(allow_nan=True), st.none())
_gamma = st.one_of(_floats, st.none(), st.text(max_size=2))


def _no_silent_nan(out) -> None:
    if isinstance(out, np.ndarray):
        if out.dtype.kind == "f":
            assert np.isfinite(out).all(), "silent NaN/inf in a result"
    elif isinstance(out, float):
        assert np.isfinite(out), "silent NaN/inf in a result"
    elif isinstance(out, (tuple, list)):
        for o in out:
            _no_silent_nan(o)


def _call(f, *args, **kw):
    try:
        out = f(*args, **kw)
    except ALLOWED:
        return None
    _no_silent_nan(out)
    return out


@given(x=_seqish(), y=_seqish(), band=_int)
def test_dtw_family(x, y, band):
    for f in (humomo.dtw, humomo.dtw_path):
        _call(f, x, y, band=band)
    _call(humomo.dtw_batch, [x, y], [y, x], band=band)
    _call(humomo.dtw_cdist, [x, y], band=band)
    _call(humomo.dtw_cdist, [x], [y])


@given(x=_seqish(), y=_seqish(), gamma=_gamma)
def test_soft_dtw_family(x, y, gamma):
    for f in (humomo.soft_dtw, humomo.soft_dtw_grad, humomo.soft_dtw_alignment,
              humomo.soft_dtw_divergence, humomo.soft_dtw_divergence_grad):
        _call(f, x, y, gamma=gamma)
    _call(humomo.soft_dtw_batch, [x], [y], gamma=gamma)


@given(x=arrays(), y=arrays(), xl=st.lists(_int, max_size=3), yl=st.lists(_int, max_size=3), gamma=_gamma,
       grad=st.sampled_from([True, False, "x", "y", "both", "no", 3]))
def test_soft_dtw_padded(x, y, xl, yl, gamma, grad):
    _call(humomo.soft_dtw_batch_padded, x, y, xl, yl, gamma=gamma, grad=grad)


@given(seq=_seqish(), threshold=_gamma, idx=st.one_of(arrays(1), st.lists(_int, max_size=5)), length=_int,
       k=_int, n_init=_int, seed=_int)
def test_keypose_and_cluster_family(seq, threshold, idx, length, k, n_init, seed):
    _call(humomo.keyposes, seq, threshold=threshold)
    _call(humomo.keyposes_batch, [seq, seq], threshold=threshold)
    _call(humomo.interpolate, seq, idx, length)
    _call(humomo.prune_keyposes, idx, idx)
    _call(humomo.kmeans, seq, k, seed=seed, n_init=n_init, max_iter=5)
    _call(humomo.assign, seq, seq)


@given(n=_int, name=st.sampled_from(["walk", "squat", "wave", "", "x" * 5]), frames=_int, fps=_gamma, tempo=_gamma,
       expmap=arrays(2, 8), skel=st.sampled_from(["h36m", "cmu", "CMU", ""]))
def test_small_entry_points(n, name, frames, fps, tempo, expmap, skel):
    _call(humomo.dct_matrix, n)
    _call(humomo.example_motion, name, frames=frames, fps=fps, tempo=tempo)
    _call(_core.forward_kinematics, expmap, skeleton=skel)
    w = np.zeros((3, 99)) if skel != "cmu" else np.zeros((3, 117))
    _call(_core.forward_kinematics, w + (expmap.ravel()[:1].astype(float) if expmap.size and expmap.dtype.kind in "fiu" else 0), skeleton=skel)


_WORDS = ["dtw", "data", "summary", "predict", "activemocap", "run", "table", "--band", "--path", "--soft", "--model",
          "--input", "--out", "--horizon", "--threads", "--help", "-h", "-V", "0", "-1", "nan", "1e400", "x.npy",
          "/nonexistent/a.npy", "--motion", "--data", "/nonexistent", "--experiment", "teleport",
          "--steps", "", "\u00e9", "--"]


@given(argv=st.lists(st.sampled_from(_WORDS), max_size=7))
def test_command_line(argv):
    # Only the Rust commands are driven (the Python ones parse with argparse, tested elsewhere);
    # paths never exist, so nothing is written and nothing long runs.
    out = _core.cli_main(argv, "humomo")
    assert isinstance(out, int) and out in (0, 2), out


def _stick_walk(frames: int) -> np.ndarray:
    """A (frames, 15, 3) m walk from the built-in example motion (mm -> m, z up)."""
    m = humomo.example_motion("walk", frames=frames).reshape(frames, 15, 3) / 1000.0
    return m[:, :, [0, 2, 1]]


@given(motion=st.one_of(st.integers(1, 25).map(_stick_walk), arrays(3, 6)),
       fps=_gamma, frames=st.one_of(st.integers(-2, 3), st.sampled_from([2**62, 10**6])),
       mode=st.sampled_from(["teleport", "flight", "x"]), policy=st.sampled_from(["active", "random", "oracle", ""]),
       seed=_int, noise=st.one_of(st.none(), _floats))
def test_active_capture(motion, fps, frames, mode, policy, seed, noise):
    import humomo.activemocap as am

    _call(am.simulate, motion, fps=fps, mode=mode, policy=policy, seed=seed, frames=frames, pixel_noise=noise)
