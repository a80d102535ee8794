"""The README's main job (`python -m humomo demo`) runs on the embedded examples."""

from __future__ import annotations

import re

import numpy as np
import subprocess
import sys

from humomo.demo import active_capture_demo


def test_demo_command_runs_and_reports_every_part():
    out = subprocess.run([sys.executable, "-m", "humomo", "demo", "--frames", "60"], check=True, capture_output=True, text=True).stdout
    assert "SYNTHETIC" in out and "dtw_cdist" in out and "Active motion capture" in out and "Motion prediction" in out
    assert "Exercise feedback (uiprmd-kinect" in out
    assert "Long-term prediction (keypose-h36m" in out and "skipped" not in out


def test_active_capture_demo_prefers_the_active_policy():
    lines = active_capture_demo(steps=30)
    err = {m.group(1): float(m.group(2)) for m in (re.search(r"^\s+(\w+)\s+mean error\s+([\d.]+) mm", ln) for ln in lines) if m}
    assert set(err) == {"active", "random", "constant_rotation"}
    assert err["active"] < err["constant_rotation"]


def test_prediction_demo_runs_the_committed_models_from_rust():
    from humomo.demo import prediction_demo, prediction_errors, synthetic_h36m_walk

    walk = synthetic_h36m_walk(frames=60)
    assert walk.shape == (60, 32, 3)
    # A walk in place: the feet swing forward and back by some 0.3 m or more, the head stays up.
    assert np.ptp(walk[:, 3, 1]) > 300 and np.ptp(walk[:, 8, 1]) > 300 and walk[:, 15, 2].min() > 600
    errors = prediction_errors()
    assert "tim-gcn-h36m-short" in errors
    zero = errors["zero velocity"][0]
    for name, (err, ms) in errors.items():
        if name != "zero velocity":
            # Any working model beats a constant pose over the first 160 ms of a smooth walk.
            assert err[80] < zero[80] and err[160] < zero[160], (name, err, zero)
            assert ms is not None and ms > 0
    lines = prediction_demo()
    assert sum(any(ln.startswith(f"  {name} (") for name in errors) for ln in lines) == len(errors) - 1


def test_feedback_demo_judges_synthetic_squats_with_the_shipped_model():
    """The shipped model is there, runs from Rust, and the shallow synthetic squat (knees to 95°,
    far above UI-PRMD's correct 54°) is read as a squat done wrong, with a knee hint."""
    from humomo import feedback
    from humomo.data.synthetic_exercise import synthetic_squat
    from humomo.demo import feedback_demo

    assert "uiprmd-kinect" in feedback.available()
    lines = feedback_demo()
    assert lines[0].startswith("Exercise feedback (uiprmd-kinect") and "SYNTHETIC" in lines[0]
    a = feedback.load().assess(synthetic_squat(knee_min=95.0, noise_mm=3.0))
    assert a.movement == 1 and not a.correct
    assert any(h.key.startswith("knee_min") and h.after < h.before for h in a.hints)


def test_longterm_demo_samples_futures_with_the_shipped_model():
    """The shipped keypose model is there and samples 100 distinct 5-second futures of the
    synthetic walk from Rust, the same for the same seed."""
    from humomo import longterm
    from humomo.demo import longterm_demo, synthetic_h36m_walk

    assert {"keypose-h36m", "keypose-cmu"} <= set(longterm.available())
    lines = longterm_demo()
    assert lines[0].startswith("Long-term prediction (keypose-h36m") and "SYNTHETIC" in lines[0]
    m = longterm.load()
    past = synthetic_h36m_walk(frames=200)
    a, b = m.sample(past, n=100, seed=1), m.sample(past, n=100, seed=1)
    assert a.poses.shape == (100, 125, 22, 3) and np.isfinite(a.poses).all()
    np.testing.assert_array_equal(a.poses, b.poses)
    assert len({tuple(v) for v in a.labels}) > 50
