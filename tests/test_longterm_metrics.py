"""Long-term metrics of the keypose chapter: PSKL (bone-angle power-spectrum KL) and diversity."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from conftest import SHARED_DATA
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.distance import pdist
from scipy.spatial.transform import Rotation

from humomo.eval import longterm_metrics as L

H36M_DIR = SHARED_DATA / "h36m"
CMU_RUNNING = SHARED_DATA / "cmu" / "raw" / "test" / "running" / "running_1.txt"

# The (joint, parent, child) triplets, derived by hand from get_body_members' chains: tree rooted
# at 0, children sorted, depth-first, the root's three angles dropped.
H36M_TRIPLETS = [(1, 0, 2), (2, 1, 3), (6, 0, 7), (7, 6, 8), (12, 0, 13), (13, 12, 14), (13, 12, 17),
                 (13, 12, 25), (14, 13, 15), (17, 13, 18), (18, 17, 19), (25, 13, 26), (26, 25, 27)]
CMU_TRIPLETS = [(2, 0, 3), (3, 2, 4), (8, 0, 9), (9, 8, 10), (14, 0, 20), (20, 14, 17), (20, 14, 21),
                (20, 14, 30), (17, 20, 18), (21, 20, 22), (22, 21, 23), (30, 20, 31), (31, 30, 32)]


@pytest.fixture(scope="module")
def h36m_seq() -> np.ndarray:
    """S5 walking_1, 25 fps FK positions (T, 32, 3) in mm, humomo axes (x, z, y)."""
    if not (H36M_DIR / "h36m_expmap_25fps.npz").is_file():
        pytest.skip(f"Human3.6M data not at {H36M_DIR}")
    from humomo.data import load_h36m

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ms = load_h36m(H36M_DIR, subjects=["S5"], actions=["walking"], warn=False)
    return np.asarray(ms[("S5", "walking", 1)], dtype=np.float64)


@pytest.fixture(scope="module")
def cmu_seq() -> np.ndarray:
    if not CMU_RUNNING.is_file():
        pytest.skip(f"CMU data not at {CMU_RUNNING}")
    from humomo.kinematics import cmu_fk

    return np.asarray(cmu_fk(np.loadtxt(CMU_RUNNING, delimiter=",")), dtype=np.float64)


# ---------------------------------------------------------------- a plain port of the original


def _port_quaternion_between(u, v):
    if u.sum() == 0:
        q = np.r_[1.0, u]
    elif v.sum() == 0:
        q = np.r_[1.0, v]
    else:
        w = math.sqrt((u @ u) * (v @ v)) + u @ v
        q = np.r_[0.0, -u[2], u[1], u[0]] if w < 1e-4 else np.r_[w, np.cross(u, v)]
    return q / math.sqrt(q @ q)


def _port_quat2expmap(q):
    s = math.sqrt(q[1:] @ q[1:] + 1e-8)
    r0 = q[1:] / s
    theta = (2 * math.atan2(s, q[0]) + 2 * math.pi) % (2 * math.pi)
    if theta > math.pi:
        theta, r0 = 2 * math.pi - theta, -r0
    return r0 * theta


def _port_expmap2rotmat(r):
    theta = math.sqrt(r @ r + 1e-8)
    x, y, z = r / theta
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(theta) * k + (1 - math.cos(theta)) * k @ k


def _port_rotmat2euler(R):  # data_utils.rotmat2euler (the scalar Matlab port), regular branch
    e2 = -math.asin(R[0, 2])
    c = math.cos(e2)
    return np.array([math.atan2(R[1, 2] / c, R[2, 2] / c), e2, math.atan2(R[0, 1] / c, R[0, 0] / c)])


def _port_features(frame_xzy, triplets):
    """One frame (J, 3) in humomo axes -> the 39 features that compute_ent_metrics transforms."""
    p = frame_xzy[:, [0, 2, 1]]  # back to the original's FK order (x, y, z)
    first, second = [], []
    for j, par, c in triplets:
        r = _port_quat2expmap(_port_quaternion_between(p[par] - p[j], p[c] - p[j]))
        e = _port_rotmat2euler(_port_expmap2rotmat(r))
        first.append(e)
        second.append(_port_rotmat2euler(_port_expmap2rotmat(e)))
    return np.concatenate(first), np.concatenate(second)


def _wrap(d):
    return np.angle(np.exp(1j * d))


# ---------------------------------------------------------------- bone angles


def test_angle_bones_match_the_chain_lists():
    assert list(L.angle_bones("h36m")) == H36M_TRIPLETS
    assert list(L.angle_bones("cmu")) == CMU_TRIPLETS
    for ds in ("h36m", "cmu"):
        edges = sum(len(c) - 1 for c in L.BODY_MEMBERS[ds].values())
        assert edges == 16 and len(L.angle_bones(ds)) == 13  # 16 - 3 root edges -> F = 39


def test_bone_angles_match_a_port_of_the_original_h36m(h36m_seq):
    x = h36m_seq[:125]
    a, f = L.bone_angles(x), L.spectral_features(x)
    assert a.shape == f.shape == (125, 39) and np.isfinite(f).all()
    for t in (0, 31, 77, 124):
        first, second = _port_features(x[t], H36M_TRIPLETS)
        np.testing.assert_allclose(a[t], first, rtol=0, atol=1e-9)
        np.testing.assert_allclose(f[t], second, rtol=0, atol=1e-9)


def test_bone_angles_match_a_port_of_the_original_cmu(cmu_seq):
    x = cmu_seq[::2][:60]
    a, f = L.bone_angles(x, "cmu"), L.spectral_features(x, "cmu")
    assert a.shape == (60, 39) and np.isfinite(f).all()
    for t in (0, 29, 59):
        first, second = _port_features(x[t], CMU_TRIPLETS)
        np.testing.assert_allclose(a[t], first, rtol=0, atol=1e-9)
        np.testing.assert_allclose(f[t], second, rtol=0, atol=1e-9)


def test_bone_expmap_norm_is_the_angle_between_bones(h36m_seq):
    x = h36m_seq[:50][..., [0, 2, 1]]
    r = L.bone_expmaps(x, axes="xyz")
    for b, (j, par, c) in enumerate(H36M_TRIPLETS):
        u, v = x[:, par] - x[:, j], x[:, c] - x[:, j]
        cos = np.sum(u * v, -1) / np.linalg.norm(u, axis=-1) / np.linalg.norm(v, axis=-1)
        np.testing.assert_allclose(np.linalg.norm(r[:, b], axis=-1), np.arccos(np.clip(cos, -1, 1)), atol=1e-6)


def test_the_conversions_agree_with_scipy():
    """rotmat2euler(expmap2rotmat(r)) = -(intrinsic XYZ Euler angles of the rotation vector r)."""
    rng = np.random.default_rng(3)
    r = rng.uniform(-3, 3, size=(500, 3))
    ref = -Rotation.from_rotvec(r).as_euler("XYZ")
    np.testing.assert_allclose(_wrap(L.reconvert_euler(r) - ref), 0, atol=1e-7)
    small = rng.normal(scale=1e-3, size=(50, 3))
    np.testing.assert_allclose(L.reconvert_euler(small), -small, atol=1e-5)  # first order: x -> -x


def test_bone_angles_invariances(h36m_seq):
    x = h36m_seq[200:240]
    a = L.bone_angles(x)
    rng = np.random.default_rng(0)
    moved = x + rng.normal(scale=500, size=(len(x), 1, 3))  # per-frame translation
    np.testing.assert_allclose(L.bone_angles(moved), a, atol=1e-9)
    np.testing.assert_allclose(L.bone_angles(3.7 * x), a, atol=1e-9)  # uniform scale
    np.testing.assert_allclose(L.bone_angles(x[..., [0, 2, 1]], axes="xyz"), a, atol=0)
    # A global rotation keeps the angle between bones and turns the exp-maps with it (the Euler
    # features themselves are not rotation invariant).
    R = Rotation.from_euler("xyz", [0.3, -1.1, 2.0]).as_matrix()
    r0, r1 = L.bone_expmaps(x), L.bone_expmaps(x @ R.T)
    np.testing.assert_allclose(np.linalg.norm(r1, axis=-1), np.linalg.norm(r0, axis=-1), atol=1e-7)
    P = np.eye(3)[[0, 2, 1]]  # humomo (x, z, y) -> original (x, y, z)
    np.testing.assert_allclose(r1, r0 @ (P @ R @ P.T).T, atol=1e-6)
    assert not np.allclose(L.bone_angles(x @ R.T), a, atol=1e-3)


# ---------------------------------------------------------------- spectra and KL


def test_power_spectrum_matches_an_explicit_dft():
    rng = np.random.default_rng(1)
    f = rng.normal(size=(30, 4))
    t = np.arange(30)
    k = t[:, None]
    re, im = np.cos(2 * np.pi * k * t / 30) @ f, -np.sin(2 * np.pi * k * t / 30) @ f
    power = re**2 + im**2 + 1e-8
    ref = (power / power.sum(axis=0)).T
    ps = L.power_spectrum(f)
    assert ps.shape == (4, 30)
    np.testing.assert_allclose(ps, ref, rtol=1e-10, atol=1e-15)
    np.testing.assert_allclose(ps.sum(axis=1), 1.0)


def test_pskl_of_two_sines_by_hand():
    T, eps = 125, 1e-8
    t = np.arange(T)
    f1 = np.sin(2 * np.pi * 3 * t / T)[:, None]
    f2 = 2.0 * np.sin(2 * np.pi * 7 * t / T)[:, None]
    # |FFT|^2 of A sin(2 pi k t / T): (A T / 2)^2 at bins k and T - k, 0 elsewhere.
    def spectrum(A):
        peak = (A * T / 2) ** 2 + eps
        total = 2 * peak + (T - 2) * eps
        return peak / total, eps / total

    a1, b1 = spectrum(1.0)
    a2, b2 = spectrum(2.0)
    # p = f1 (peaks at 3, 122), q = f2 (peaks at 7, 118): two bins p-peak/q-floor, two the reverse,
    # the other T - 4 bins floor/floor; mean over the T bins.
    kl12 = (2 * a1 * math.log(a1 / b2) + 2 * b1 * math.log(b1 / a2) + (T - 4) * b1 * math.log(b1 / b2)) / T
    kl21 = (2 * a2 * math.log(a2 / b1) + 2 * b2 * math.log(b2 / a1) + (T - 4) * b2 * math.log(b2 / b1)) / T
    got = L.pskl_features(f1, f2)
    assert got[0] == pytest.approx(kl12, rel=1e-6) and got[1] == pytest.approx(kl21, rel=1e-6)
    assert 0.2 < kl12 < 0.25  # ~ the two peak bins: 2 * 0.5 * log(0.5 / b2) / T, b2 ~ 1e-8 / (2 T^2)
    # Mean over features: a second, identical feature pair adds 0 and halves the value.
    same = np.sin(2 * np.pi * 5 * t / T)[:, None]
    got2 = L.pskl_features(np.hstack([f1, same]), np.hstack([f2, same]))
    assert got2[0] == pytest.approx(kl12 / 2, rel=1e-6) and got2[1] == pytest.approx(kl21 / 2, rel=1e-6)


def test_pskl_of_positions_goes_through_the_features(h36m_seq):
    pred, gt = h36m_seq[300:425], h36m_seq[:125]
    kl = L.pskl(pred, gt)
    ref = L.pskl_features(L.spectral_features(pred), L.spectral_features(gt))
    assert kl == pytest.approx(ref, rel=1e-12)
    assert 0 < kl[0] < 0.1 and 0 < kl[1] < 0.1
    assert L.pskl(gt, gt) == (0.0, 0.0)


def test_pskl_samples_ave_and_min(h36m_seq):
    gt = h36m_seq[:125]
    samples = np.stack([h36m_seq[s:s + 125] for s in (400, 0, 250, 700)])
    out = L.pskl_samples(samples, gt)
    each = np.array([L.pskl(s, gt) for s in samples])
    np.testing.assert_allclose(out["kl_pred_gt"], each[:, 0], rtol=1e-10)
    np.testing.assert_allclose(out["kl_gt_pred"], each[:, 1], rtol=1e-10)
    assert out["kl_pred_gt_ave"] == pytest.approx(each[:, 0].mean())
    assert out["kl_gt_pred_ave"] == pytest.approx(each[:, 1].mean())
    assert out["min_index"] == 1 and out["kl_pred_gt_min"] == 0 and out["kl_gt_pred_min"] == 0
    out3 = L.pskl_samples(samples[[0, 2, 3]], gt)
    best = int(np.argmin(each[[0, 2, 3]].sum(axis=1)))
    assert out3["min_index"] == best
    assert (out3["kl_pred_gt_min"], out3["kl_gt_pred_min"]) == pytest.approx(tuple(each[[0, 2, 3]][best]))


_features = st.integers(2, 40).flatmap(
    lambda t: st.integers(1, 5).flatmap(
        lambda f: st.tuples(*[arrays(np.float64, (t, f), elements=st.floats(-10, 10)) for _ in range(2)])))


@given(_features)
def test_pskl_features_zero_on_itself_and_nonnegative(pair):
    a, b = pair
    assert L.pskl_features(a, a) == (0.0, 0.0)
    k1, k2 = L.pskl_features(a, b)
    assert k1 >= -1e-12 and k2 >= -1e-12


_mm = st.integers(-10**6, 10**6).map(lambda i: i / 1000.0)  # mm, to the micrometre


@given(arrays(np.float64, (4, 32, 3), elements=_mm))
def test_pskl_zero_on_itself_any_pose(x):
    assert L.pskl(x, x) == (0.0, 0.0)


# ---------------------------------------------------------------- diversity


def test_diversity_matches_pdist():
    rng = np.random.default_rng(2)
    for n, t, j in [(2, 3, 1), (7, 5, 4), (20, 10, 32)]:
        s = rng.normal(scale=100, size=(n, t, j, 3))
        assert L.diversity(s) == pytest.approx(pdist(s.reshape(n, -1)).mean(), rel=1e-12)


def test_diversity_known_sets():
    base = np.random.default_rng(4).normal(size=(125, 32, 3))
    shift = np.zeros_like(base)
    shift[17, 5, 1] = 3.0
    shift[90, 20, 2] = 4.0
    assert L.diversity(np.stack([base, base + shift])) == pytest.approx(5.0, rel=1e-12)
    assert L.diversity(np.stack([base] * 6)) == 0.0


def test_diversity_thesis_size_and_dataset_check():
    rng = np.random.default_rng(5)
    s = rng.normal(scale=100, size=(100, 125, 32, 3)).astype(np.float32)
    ref = pdist(s.reshape(100, -1).astype(np.float64)).mean()
    assert L.diversity(s, "h36m") == pytest.approx(ref, rel=1e-12)
    with pytest.raises(ValueError, match="samples: cmu needs the full 38-joint"):
        L.diversity(s, "cmu")


def test_apd_is_root_relative_metres():
    rng = np.random.default_rng(6)
    s = rng.normal(scale=100, size=(5, 10, 32, 3))
    rel = (s[:, :, list(L.DLOW_H36M_16)] - s[:, :, :1]) / 1000.0
    assert L.apd(s) == pytest.approx(pdist(rel.reshape(5, -1)).mean(), rel=1e-12)


_samples = st.integers(2, 6).flatmap(
    lambda n: st.integers(2, 5).flatmap(
        lambda t: arrays(np.float64, (n, t, 2, 3), elements=st.floats(-100, 100))))


@given(_samples, st.randoms(use_true_random=False))
def test_diversity_invariant_to_sample_order(s, rnd):
    order = list(range(len(s)))
    rnd.shuffle(order)
    assert L.diversity(s[order]) == pytest.approx(L.diversity(s), rel=1e-9, abs=1e-9)


@given(_samples, st.floats(-5, 5))
def test_diversity_scales_about_the_mean(s, c):
    m = s.mean(axis=0)
    assert L.diversity(m + c * (s - m)) == pytest.approx(abs(c) * L.diversity(s), rel=1e-9, abs=1e-9)


# ---------------------------------------------------------------- bad input

GOOD = np.zeros((5, 32, 3))


@pytest.mark.parametrize(
    "call, exc, msg",
    [
        (lambda: L.bone_angles(np.zeros((5, 32))), ValueError, r"positions: expected positions of shape \(T, 32, 3\)"),
        (lambda: L.bone_angles(np.zeros((5, 32, 2))), ValueError, "positions: expected positions"),
        (lambda: L.bone_angles(np.zeros((5, 22, 3))), ValueError, "positions: h36m needs the full 32-joint"),
        (lambda: L.bone_angles(GOOD, "cmu"), ValueError, "positions: cmu needs the full 38-joint"),
        (lambda: L.bone_angles(np.zeros((1, 32, 3))), ValueError, "positions: needs at least 2 frames"),
        (lambda: L.bone_angles(np.zeros((0, 32, 3))), ValueError, "positions: is empty"),
        (lambda: L.bone_angles(GOOD, "amass"), ValueError, "dataset: expected 'h36m' or 'cmu'"),
        (lambda: L.bone_angles(GOOD, 3), TypeError, "dataset:"),
        (lambda: L.bone_angles(GOOD, axes="zyx"), ValueError, "axes:"),
        (lambda: L.bone_angles(np.full((5, 32, 3), "a")), TypeError, "positions: expected a real numeric"),
        (lambda: L.bone_angles([[1, 2], [3]]), ValueError, "positions:"),
        (lambda: L.power_spectrum(np.zeros(5)), ValueError, r"features: expected features of shape \(T, F\)"),
        (lambda: L.power_spectrum(np.zeros((1, 3))), ValueError, "features: needs at least 2 frames"),
        (lambda: L.power_spectrum(np.zeros((4, 0))), ValueError, "features: is empty"),
        (lambda: L.pskl_features(np.zeros((4, 3)), np.zeros((5, 3))), ValueError, "f_pred: shape"),
        (lambda: L.pskl_features(np.zeros((4, 3)), np.full((4, 3), np.inf)), ValueError, "f_gt: 12 NaN or infinite"),
        (lambda: L.pskl(GOOD, np.zeros((6, 32, 3))), ValueError, "pred: shape"),
        (lambda: L.pskl(GOOD, np.zeros((5, 38, 3))), ValueError, "gt: h36m needs the full 32-joint"),
        (lambda: L.pskl_samples(GOOD, GOOD), ValueError, r"samples: expected positions of shape \(N, T, 32, 3\)"),
        (lambda: L.pskl_samples(np.zeros((2, 6, 32, 3)), GOOD), ValueError, "samples: per-sample shape"),
        (lambda: L.diversity(np.zeros((1, 5, 32, 3))), ValueError, "samples: diversity needs at least 2 samples"),
        (lambda: L.diversity(np.zeros((3, 1, 32, 3))), ValueError, "samples: needs at least 2 frames"),
        (lambda: L.diversity(GOOD), ValueError, "samples: expected positions of shape"),
        (lambda: L.apd(np.zeros((3, 5, 22, 3))), ValueError, "samples: h36m needs the full 32-joint"),
        (lambda: L.apd(np.zeros((3, 5, 32, 3)), joints=(40,)), ValueError, "joints:"),
        (lambda: L.reconvert_euler(np.zeros((3, 4))), ValueError, "angles:"),
        (lambda: L.reconvert_euler(np.array([0.0, np.nan, 0.0])), ValueError, r"angles: 1 NaN .*\(1,\)"),
    ],
)
def test_bad_input(call, exc, msg):
    with pytest.raises(exc, match=msg):
        call()


def test_degenerate_bones_raise_instead_of_nan():
    x = np.zeros((5, 32, 3))
    x[3, 2, 0] = 1e-200  # a 1e-200 mm bone: its squared length underflows (the original gives NaN)
    with pytest.raises(ValueError, match=r"positions: degenerate bones .*frame \(3,\)"):
        L.bone_angles(x)
    with pytest.raises(ValueError, match=r"samples: degenerate bones .*frame \(1, 3\)"):
        L.pskl_samples(np.stack([GOOD, x]), GOOD)


def test_nan_is_located():
    x = np.zeros((5, 32, 3))
    x[3, 7, 2] = np.nan
    with pytest.raises(ValueError, match=r"pred: 1 NaN or infinite values \(first at index \(3, 7, 2\)\)"):
        L.pskl(x, GOOD)
    s = np.zeros((3, 5, 32, 3))
    s[2, 1, 0, 0] = np.inf
    with pytest.raises(ValueError, match=r"samples: 1 NaN .*\(2, 1, 0, 0\)"):
        L.diversity(s)
