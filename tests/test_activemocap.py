"""humomo.activemocap: the Python face of the capture engine."""

from __future__ import annotations

import numpy as np
import pytest

import humomo.activemocap as am
from conftest import SHARED_DATA
from humomo.data import activemocap_motion

needs_data = pytest.mark.skipif(not (SHARED_DATA / "cmu_raw_mocap").exists(), reason="shared/data not present")

STAND = np.array(
    [[0, 0, 1.7], [0, 0, 1.5], [0, -0.18, 1.45], [0.02, -0.2, 1.17], [0.06, -0.21, 0.92], [0, 0.18, 1.45],
     [0.02, 0.2, 1.17], [0.06, 0.21, 0.92], [0, -0.1, 0.95], [0.03, -0.1, 0.52], [0, -0.1, 0.1], [0, 0.1, 0.95],
     [0.03, 0.1, 0.52], [0, 0.1, 0.1], [0, 0, 1.0]]
)


def walk(frames: int = 120, fps: float = 30.0) -> np.ndarray:
    t = np.arange(frames) / fps
    m = np.repeat(STAND[None], frames, axis=0)
    m[:, :, 1] += 1.2 * t[:, None]
    m[:, [9, 10], 0] += 0.2 * np.sin(2 * np.pi * t)[:, None]
    m[:, [12, 13], 0] -= 0.2 * np.sin(2 * np.pi * t)[:, None]
    return m


def bones_of(p: np.ndarray) -> np.ndarray:
    return np.array([np.linalg.norm(p[a] - p[b]) for a, b in am.BONES])


def test_simulate_shapes_and_determinism():
    m = walk()
    r = am.simulate(m, fps=30.0, mode="teleport", policy="active", seed=3, frames=10)
    assert r.estimates.shape == (10, 15, 3) and r.truths.shape == (10, 15, 3)
    assert r.drone.shape == (10, 3) and r.candidates.shape == (10, 18, 3) and r.scores.shape == (10, 18)
    assert np.all(np.isfinite(r.scores))
    np.testing.assert_array_equal(r.chosen, np.nanargmin(r.scores, axis=1))
    assert r.mean_error == pytest.approx(r.errors.mean())
    assert np.all(np.linalg.norm(r.drone[1:, :2] - r.truths[1:, 14, :2], axis=1) < 8.0)
    r2 = am.simulate(m, fps=30.0, mode="teleport", policy="active", seed=3, frames=10)
    np.testing.assert_array_equal(r.estimates, r2.estimates)
    r3 = am.simulate(m, fps=30.0, mode="teleport", policy="active", seed=4, frames=10)
    assert not np.array_equal(r.estimates, r3.estimates)


def test_lift_debias_and_motion_smoothness_are_reconstruction_options():
    """The issue-13 options: the debiased lift rescale and the motion and root-relative
    smoothness are reconstruction choices; each changes the estimates and stays finite and
    close."""
    m = walk(200)
    base = am.simulate(m, fps=30.0, mode="teleport", policy="constant_angle", seed=2, frames=12)
    plain = am.simulate(m, fps=30.0, mode="teleport", policy="constant_angle", seed=2, frames=12, lift_debias=False)
    motion = am.simulate(m, fps=30.0, mode="teleport", policy="constant_angle", seed=2, frames=12, smoothness="motion")
    relative = am.simulate(m, fps=30.0, mode="teleport", policy="constant_angle", seed=2, frames=12, smoothness="relative")
    original = am.simulate(m, fps=30.0, mode="teleport", policy="constant_angle", seed=2, frames=12, solver="original")
    for r in (plain, motion, relative, original):
        assert not np.array_equal(r.estimates, base.estimates)
        assert np.all(np.isfinite(r.estimates)) and r.mean_error < 1.0


def test_biased_noise_is_an_option_that_leaves_zero_mean_runs_unchanged():
    """pixel_bias / lift_bias add fixed per-joint mean errors (the thesis' noise has means);
    zero (the default) gives exactly the zero-mean run, and the bias is seeded."""
    m = walk(200)
    kw = dict(fps=30.0, mode="teleport", policy="constant_angle", seed=2, frames=12)
    base = am.simulate(m, **kw)
    np.testing.assert_array_equal(am.simulate(m, pixel_bias=0.0, lift_bias=0.0, **kw).estimates, base.estimates)
    biased = am.simulate(m, pixel_bias=2.0, lift_bias=0.05, **kw)
    assert not np.array_equal(biased.estimates, base.estimates)
    assert np.all(np.isfinite(biased.estimates)) and biased.mean_error < 1.0
    np.testing.assert_array_equal(am.simulate(m, pixel_bias=2.0, lift_bias=0.05, **kw).estimates, biased.estimates)
    for bad in (dict(pixel_bias=-1.0), dict(lift_bias=float("nan"))):
        with pytest.raises(ValueError, match="bias"):
            am.simulate(m, **bad, **kw)


def test_flight_mode_keeps_the_altitude_limits_and_the_speed():
    r = am.simulate(walk(), fps=30.0, mode="flight", policy="random", seed=1, frames=12)
    assert r.candidates.shape == (12, 9, 3)
    assert np.all(r.drone[:, 2] > 0.2) and np.all(r.drone[:, 2] < 3.6)
    step = np.linalg.norm(np.diff(r.drone, axis=0), axis=1)
    assert np.all(step <= 5.0 * 0.2 + 1e-3)  # at most 5 m/s over a 0.2 s control period


def test_decide_prefers_a_new_viewpoint():
    rng = np.random.default_rng(0)
    truth = np.stack([STAND, STAND + [0.05, 0.0, 0.0]])
    eye0 = np.array([7.0, 0.0, 1.5])
    R0 = am.look_at(eye0, truth[1, 14])
    kp = np.stack([(R0 @ (p - eye0).T).T for p in truth])
    kp = 512 * kp[..., :2] / kp[..., 2:] + [512, 288]
    lifts = truth - truth[:, 14:15]
    angles = np.deg2rad([0, 90, 180])
    eyes = np.stack([[7 * np.cos(a), 7 * np.sin(a), 1.5] for a in angles])
    rots = np.stack([am.look_at(e, truth[1, 14]) for e in eyes])
    out = am.decide(truth + rng.normal(0, 0.02, truth.shape), rotations=np.stack([R0, R0]), centres=np.stack([eye0, eye0]),
                    keypoints=kp, lifts=lifts, bones=bones_of(STAND), candidate_rotations=rots[:, None],
                    candidate_centres=eyes[:, None], repeat=3)
    assert out["estimate"].shape == (2, 15, 3) and out["future"].shape == (1, 15, 3)
    s = out["scores"]
    assert s[1] < s[0], f"orthogonal view {s[1]} should beat the same view {s[0]}"
    cov = out["covariances"]
    assert cov.shape == (3, 15, 3, 3)
    np.testing.assert_allclose(cov, np.swapaxes(cov, -1, -2), atol=1e-12)
    assert np.all(np.linalg.eigvalsh(cov) > 0)
    assert out["seconds"] > 0


def test_energy_is_consistent():
    truth = STAND[None]
    eye = np.array([6.0, 2.0, 1.5])
    R = am.look_at(eye, truth[0, 14])[None]
    c = (R[0] @ (truth[0] - eye).T).T
    kp = (512 * c[:, :2] / c[:, 2:] + [512, 288])[None]
    e, g, h = am.energy(truth, rotations=R, centres=eye[None], keypoints=kp, lifts=truth - truth[:, 14:15],
                        bones=bones_of(STAND))
    assert e == pytest.approx(0.0, abs=1e-20) and np.allclose(g, 0.0, atol=1e-12)
    assert h.shape == (45, 45) and np.allclose(h, h.T)
    x = truth + 0.01
    e1, g1, _ = am.energy(x, rotations=R, centres=eye[None], keypoints=kp, lifts=truth - truth[:, 14:15], bones=bones_of(STAND))
    d = np.zeros_like(x)
    d[0, 3, 1] = 1e-6
    e2, _, _ = am.energy(x + d, rotations=R, centres=eye[None], keypoints=kp, lifts=truth - truth[:, 14:15], bones=bones_of(STAND))
    assert (e2 - e1) / 1e-6 == pytest.approx(g1[3 * 3 + 1], rel=1e-4)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(mode="orbit"), "mode"),
        (dict(policy="best"), "policy"),
        (dict(seed=-1), "seed"),
        (dict(fps=0.0), "fps"),
        (dict(frames=0), "frames"),
        (dict(frames=2**62), "frames"),  # reserved up front: must be refused, not an abort
        (dict(pixel_noise=-1.0), "noise"),
        (dict(hessian="newton"), "hessian"),
        (dict(part="left"), "part"),
        (dict(weights=(1e-4, -1.0, 0.1, 1.0)), "weights"),
        (dict(smoothness="velocity"), "smoothness"),
        (dict(solver="scipy"), "solver"),
    ],
)
def test_bad_options_are_clear_errors(kwargs, match):
    args = dict(fps=30.0, frames=3)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        am.simulate(walk(20), **args)


def test_bad_motions_are_clear_errors():
    with pytest.raises(ValueError, match="motion"):
        am.simulate(walk(20)[:, :14], fps=30.0, frames=2)
    with pytest.raises(ValueError, match="motion"):
        am.simulate(np.zeros((0, 15, 3)), fps=30.0, frames=2)
    bad = walk(20)
    bad[4, 2, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        am.simulate(bad, fps=30.0, frames=2)
    with pytest.raises(TypeError, match="motion"):
        am.simulate(np.array([["a"] * 3] * 15)[None], fps=30.0, frames=2)
    behind = walk(20)
    behind[:, :, 0] += 50.0  # the subject far outside the ring still works (the ring follows it)
    assert np.isfinite(am.simulate(behind, fps=30.0, frames=2).mean_error)


@needs_data
@pytest.mark.parametrize("name", ["cmu-walk", "cmu-dance", "cmu-run", "cmu-basketball"])
def test_thesis_motions_load(name):
    m = activemocap_motion(name, SHARED_DATA)
    assert m.positions.shape[1:] == (15, 3) and m.fps == pytest.approx(120.0, abs=0.1)
    # Both the standard and the renamed (38_03) conversions give the same body proportions.
    b = np.median([bones_of(p) for p in m.positions[::20]], axis=0)
    assert 0.3 < b[9] < 0.5 and 0.3 < b[10] < 0.5  # thigh, shin (m)
    assert abs(b[2] - b[5]) < 0.03  # the two clavicle-to-shoulder bones


@needs_data
def test_motion_errors():
    with pytest.raises(ValueError, match="name"):
        activemocap_motion("cmu-swim", SHARED_DATA)
    with pytest.raises(FileNotFoundError):
        activemocap_motion("cmu-walk", SHARED_DATA / "nowhere")
