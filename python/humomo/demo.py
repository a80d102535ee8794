"""The main job on an embedded default: the DTW family on built-in example motions, a drone
filming a synthetic walk, the committed TIM-GCN models predicting a synthetic walk, and the
shipped exercise-feedback model judging two synthetic squats, and the shipped keypose model
sampling 5-second futures of the synthetic walk.

The example motions are *synthetic*: 15-joint stick figures generated in Rust
(``humomo.example_motion``), and a walking gait on the Human3.6M skeleton made from a few
sinusoidal joint angles (:func:`synthetic_h36m_walk`, through the Rust forward kinematics). No
data download is needed. Run with ``humomo demo`` (or ``python -m humomo demo``).
"""

from __future__ import annotations

import time

import numpy as np

from . import _core


def run(frames: int = 100) -> str:
    """Run the demo and return its report as text."""
    motions = [("walk", 1.0), ("walk", 1.3), ("squat", 1.0), ("wave", 1.0)]
    # Metres, so that gamma = 1 m^2 is a meaningful soft-DTW temperature.
    seqs = [_core.example_motion(name, frames=frames, fps=25.0, tempo=tempo) / 1000.0 for name, tempo in motions]
    labels = [f"{n}@{t:.1f}x" for n, t in motions]
    lines = [
        f"humomo {_core.__version__} demo: built-in SYNTHETIC example motions "
        f"(15 joints, {frames} frames at 25 fps, metres)",
        "",
        f"{'a':<11} {'b':<11} {'dtw [m^2]':>10} {'band=10':>10} {'path':>6} {'rms [mm]':>9} {'soft g=1':>10} {'div g=1':>9}",
    ]
    for i, j in [(0, 1), (0, 2), (0, 3), (2, 3)]:
        x, y = seqs[i], seqs[j]
        cost, path = _core.dtw_path(x, y)
        rms = np.sqrt(cost / (len(path) * 15)) * 1000.0
        lines.append(
            f"{labels[i]:<11} {labels[j]:<11} {cost:>10.3f} {_core.dtw(x, y, band=10):>10.3f} {len(path):>6d} "
            f"{rms:>9.1f} {_core.soft_dtw(x, y, gamma=1.0):>10.3f} {_core.soft_dtw_divergence(x, y, gamma=1.0):>9.3f}"
        )
    d = _core.dtw_cdist(seqs)
    lines += ["", "All-pairs DTW matrix [m^2] (dtw_cdist):"]
    lines.append(" " * 11 + "".join(f"{lab:>12}" for lab in labels))
    for lab, row in zip(labels, d):
        lines.append(f"{lab:<11}" + "".join(f"{v:>12.3f}" for v in row))
    # A gradient step on soft-DTW moves the fast walk towards the slow one.
    x = seqs[1].copy()
    before = _core.soft_dtw_divergence(x, seqs[0], gamma=1.0)
    for _ in range(20):
        _, g = _core.soft_dtw_divergence_grad(x, seqs[0], gamma=1.0)
        x -= 0.01 * g
    after = _core.soft_dtw_divergence(x, seqs[0], gamma=1.0)
    lines += ["", f"20 gradient steps on the soft-DTW divergence (walk@1.3x -> walk@1.0x): {before:.3f} -> {after:.3f}"]
    rng = np.random.default_rng(0)
    xs = [rng.standard_normal((100, 66)) for _ in range(64)]
    ys = [rng.standard_normal((100, 66)) for _ in range(64)]
    t0 = time.perf_counter()
    _core.soft_dtw_batch(xs, ys, gamma=0.1)
    ms = (time.perf_counter() - t0) * 1e3
    lines.append(f"soft-DTW value+gradients, batch of 64 pairs of (100, 66): {ms:.1f} ms on this machine")
    lines += ["", *active_capture_demo()]
    lines += ["", *prediction_demo()]
    lines += ["", *feedback_demo()]
    lines += ["", *longterm_demo()]
    return "\n".join(lines)


#: The example figure's joints in the 15-joint order of the active-capture chapter.
_EXAMPLE_TO_MPI15 = [0, 1, 6, 7, 8, 3, 4, 5, 12, 13, 14, 9, 10, 11, 2]


def active_capture_demo(steps: int = 40, seed: int = 5) -> list[str]:
    """A drone films the synthetic walk (in place, feet on the ground) for ``steps``
    decisions at 5 Hz in teleport mode: the active policy against random and constant
    rotation (mean middle-frame error, metres)."""
    from . import activemocap

    walk = _core.example_motion("walk", frames=400, fps=25.0, tempo=1.0).reshape(400, 15, 3)[:, _EXAMPLE_TO_MPI15] / 1000.0
    walk[:, :, 2] -= walk[:, :, 2].min()  # feet on the ground
    lines = [f"Active motion capture (teleport, 18 viewpoints at 7 m, {steps} decisions at 5 Hz, seed {seed}) "
             "on the synthetic walk:"]
    for policy in ("active", "random", "constant_rotation"):
        t0 = time.perf_counter()
        r = activemocap.simulate(walk, fps=25.0, mode="teleport", policy=policy, seed=seed, frames=steps)
        dt = time.perf_counter() - t0
        lines.append(f"  {policy:<18} mean error {r.mean_error * 1000:6.1f} mm   "
                     f"({np.median(r.seconds) * 1000:.1f} ms per decision, {dt:.2f} s in all)")
    return lines


def synthetic_h36m_walk(frames: int = 200, fps: float = 25.0, period: float = 1.3) -> np.ndarray:
    """A walk in place on the Human3.6M skeleton, ``(frames, 32, 3)`` mm, root at the origin.

    Exp-map angles (radians, the release's channel layout: joint ``j`` at columns
    ``3 + 3j ... 5 + 3j``): hips swing +-0.35 about a 0.25 flexion, knees bend up to 0.7 in the
    swing phase, arms hang (shoulder angles near the release's average walking pose) and swing
    +-0.35 against the legs, elbows bent 0.5; one gait cycle every ``period`` seconds."""
    from .kinematics import h36m_fk

    t = np.arange(frames) / fps
    ph = 2.0 * np.pi * t / period
    e = np.zeros((frames, 99))

    def ch(joint: int, axis: int) -> int:
        return 3 + 3 * joint + axis

    e[:, ch(1, 0)] = 0.25 + 0.35 * np.sin(ph)  # right hip
    e[:, ch(6, 0)] = 0.25 + 0.35 * np.sin(ph + np.pi)  # left hip
    e[:, ch(2, 0)] = np.minimum(0.0, -0.15 - 0.55 * np.sin(ph + 0.6 * np.pi))  # right knee (hinge)
    e[:, ch(7, 0)] = np.minimum(0.0, -0.15 - 0.55 * np.sin(ph + 1.6 * np.pi))  # left knee
    e[:, ch(12, 0)] = 0.05 * np.sin(2.0 * ph)  # spine
    e[:, ch(16, 2)], e[:, ch(24, 2)] = 2.0, -2.04  # arm chains start at the thorax
    e[:, ch(17, 2)], e[:, ch(25, 2)] = 0.78, -0.84  # shoulders: arms down
    e[:, ch(17, 1)] = e[:, ch(25, 1)] = 0.35 * np.sin(ph)  # arm swing
    e[:, ch(18, 0)] = e[:, ch(26, 0)] = -0.5  # elbows
    return h36m_fk(e)


#: Horizons of the prediction demo: ms -> index of the predicted frame at 25 fps.
_HORIZONS = {80: 1, 160: 3, 320: 7, 400: 9, 560: 13, 1000: 24}


def prediction_errors(windows: int = 16) -> dict[str, tuple[dict[int, float], float | None]]:
    """The committed Human3.6M models (``humomo.predict``, Rust + ONNX Runtime, no torch) predict
    1 s of :func:`synthetic_h36m_walk` from the last 10 (siMLPe: 50) of 50 observed frames, on
    ``windows`` windows at different gait phases. Returns ``{name: ({ms: MPJPE mm (32-joint convention)}, ms per batch-1 call)}``,
    with ``"zero velocity"`` (no time) first. ImportError without ONNX Runtime."""
    from . import predict
    from .eval import mpjpe_32
    from .kinematics import H36M_USED_22

    names = [n for n in ("tim-gcn-h36m-short", "tim-gcn-h36m-long", "simlpe-h36m-short") if n in predict.available()]
    predict.onnxruntime_library()
    walk = synthetic_h36m_walk(frames=50 + 25 + windows * 2)
    starts = np.arange(windows) * 2 + 50  # a new gait phase every 2 frames (80 ms); 50 frames of history
    past = np.stack([walk[s - 50:s] for s in starts])[:, :, list(H36M_USED_22)].astype(np.float32)
    truth = np.stack([walk[s:s + 25] for s in starts])

    def score(pred: np.ndarray) -> dict[int, float]:
        curve = mpjpe_32(pred, truth, per_frame=True)
        return {ms: float(curve[i]) for ms, i in _HORIZONS.items()}

    out: dict[str, tuple[dict[int, float], float | None]] = {
        "zero velocity": (score(np.repeat(past[:, -1:], 25, axis=1)), None)}
    for name in names:
        p = predict.load(name)
        pred = p.predict(past, 25)
        t0 = time.perf_counter()
        for _ in range(5):
            p.predict(past[:1], p.output_frames)
        out[name] = (score(pred), (time.perf_counter() - t0) / 5 * 1e3)
    return out


def prediction_demo(windows: int = 16) -> list[str]:
    """:func:`prediction_errors` as report lines."""
    from . import predict

    try:
        errors = prediction_errors(windows)
    except ImportError as e:
        return [f"Motion prediction: skipped, ONNX Runtime is not available ({e})."]
    if len(errors) == 1:
        return ["Motion prediction: no committed model in humomo/models_onnx (skipped)."]
    lines = [f"Motion prediction of the synthetic walk (Human3.6M skeleton, {windows} windows, 10 (siMLPe 50) -> 25 frames "
             "at 25 fps), "
             "MPJPE in mm (32-joint convention):",
             f"  {'model':<40}" + "".join(f"{h:>7} ms" for h in _HORIZONS) + "   ms/call (batch 1)"]
    for name, (err, ms) in errors.items():
        label = name
        if name != "zero velocity":
            t_out = predict.load(name).output_frames
            label = f"{name} ({t_out} out{', rolled out' if t_out < 25 else ''})"
        cells = "".join(f"{err[h]:>10.1f}" for h in _HORIZONS)
        lines.append(f"  {label:<40}{cells}" + (f"   {ms:8.2f}" if ms is not None else ""))
    lines.append("  (a synthetic gait, not a benchmark: the Human3.6M tables are `humomo eval shortterm`)")
    return lines


def feedback_demo() -> list[str]:
    """The shipped exercise-feedback model (``humomo.feedback``) on two SYNTHETIC deep squats
    made by :func:`humomo.data.synthetic_exercise.synthetic_squat` (not recordings): one deep
    (smallest knee angle 54°, UI-PRMD's correct median) and one shallow (95°)."""
    from . import feedback
    from .data.synthetic_exercise import synthetic_squat

    try:
        model = feedback.load()
    except ImportError as e:
        return [f"Exercise feedback: skipped, ONNX Runtime is not available ({e})."]
    except FileNotFoundError:
        return ["Exercise feedback: no shipped model in humomo/models_onnx/feedback (skipped)."]
    lines = [f"Exercise feedback ({model.name}, served from Rust) on SYNTHETIC deep squats made by "
             "humomo.data.synthetic_exercise (not recordings; 75 frames at 30 fps):"]
    model.assess(synthetic_squat())  # warm-up: the first call builds ONNX Runtime's kernels
    for label, knee in (("deep squat, knees to 54°", 54.0), ("shallow squat, knees to 95°", 95.0)):
        rep = synthetic_squat(knee_min=knee, noise_mm=3.0)
        t0 = time.perf_counter()
        a = model.assess(rep)
        ms = (time.perf_counter() - t0) * 1e3
        lines.append(f"  {label} ({ms:.1f} ms): " + a.summary().replace("\n", "\n    "))
    return lines


def longterm_demo(samples: int = 100, seconds: float = 5.0) -> list[str]:
    """The shipped keypose model (``humomo.longterm``, thesis chapter 5) sampling ``samples``
    futures of ``seconds`` after 8 s of the SYNTHETIC walk (:func:`synthetic_h36m_walk`)."""
    from . import longterm
    from .eval.longterm_metrics import diversity

    try:
        model = longterm.load()
    except ImportError as e:
        return [f"Long-term prediction: skipped, ONNX Runtime is not available ({e})."]
    except FileNotFoundError:
        return ["Long-term prediction: no shipped keypose model in humomo/models_onnx (skipped)."]
    past = synthetic_h36m_walk(frames=200)
    model.sample(past, n=2, seconds=1.0)  # warm-up
    t0 = time.perf_counter()
    fut = model.sample(past, n=samples, seconds=seconds, temperature=0.3, seed=0)
    ms = (time.perf_counter() - t0) * 1e3
    kp = np.mean([len(v) for v in fut.labels])
    first = ", ".join(f"{lab}:{d}" for lab, d in zip(fut.labels[0][:6], fut.durations[0][:6]))
    spread = np.linalg.norm(fut.poses[:, -1] - fut.poses[:, -1].mean(0), axis=-1).mean()
    return [
        f"Long-term prediction ({model.name}, keyposes, served from Rust) after 8 s of the SYNTHETIC walk:",
        f"  {samples} futures x {seconds:g} s ({fut.frames} frames, {len(fut.joints)} joints) in {ms:.0f} ms; "
        f"{kp:.1f} sampled keyposes per future (T = 0.3)",
        f"  observed keyposes (label:frames) {', '.join(f'{a}:{b}' for a, b in zip(fut.observed['labels'], fut.observed['durations']))}",
        f"  future 0 starts with {first} ...",
        f"  diversity of the futures {diversity(fut.poses):.0f} mm (mean pairwise distance, {fut.frames} x "
        f"{len(fut.joints)} x 3 values); joints at 5 s lie {spread:.0f} mm from their mean on average",
    ]
