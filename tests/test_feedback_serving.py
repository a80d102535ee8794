"""Exercise feedback served from Rust: the ONNX export's contract, torch-vs-Rust parity, the
user-facing ``humomo.feedback`` front (real UI-PRMD files), the plain-words hints, the
``humomo feedback`` command and its refusals of bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

torch = pytest.importorskip("torch")
pytest.importorskip("onnx")

from humomo import _core, feedback  # noqa: E402
from humomo.data.skeletons import median_filter, preprocess_repetition  # noqa: E402
from humomo.data.uiprmd import read_kinect_repetition  # noqa: E402
from humomo.export import export_feedback_onnx  # noqa: E402
from humomo.measures import MEASURES, hints, measure_repetition  # noqa: E402
from humomo.models.feedback import build_feedback_model  # noqa: E402

RAW = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "uiprmd" / "raw" / "kinect"
INC = RAW / "m01_s01_e01_positions_inc.txt"
COR = RAW / "m01_s01_e01_positions.txt"
needs_raw = pytest.mark.skipif(not INC.is_file(), reason="UI-PRMD raw Kinect files absent")


@pytest.fixture(autouse=True)
def _one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _random_model(variant: str = "full", seed: int = 0, **kw):
    """A model whose every layer does something: random corrector output and BatchNorm statistics."""
    torch.manual_seed(seed)
    m = build_feedback_model(variant, **kw)
    with torch.no_grad():
        for p in m.gc_out.parameters():
            p.normal_(0.0, 0.2)
        for mod in m.modules():
            if isinstance(mod, torch.nn.BatchNorm1d):
                mod.running_mean.normal_(0.0, 0.1)
                mod.running_var.uniform_(0.5, 2.0)
    return m.eval()


def _rep(T: int, seed: int = 0) -> np.ndarray:
    """A preprocessed-looking repetition: a standing Kinect pose moving smoothly (mm)."""
    rng = np.random.default_rng(seed)
    base = rng.normal(0.0, 300.0, (22, 3))
    t = np.linspace(0.0, 2 * np.pi, T)[:, None, None]
    return (base + 80.0 * np.sin(t + rng.uniform(0, 6, (22, 3)))).astype(np.float32)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    torch.set_num_threads(1)
    d = tmp_path_factory.mktemp("fb")
    out = {}
    for dct in ("time", "time+joints"):
        m = _random_model(dct=dct)
        path = export_feedback_onnx(m, d / f"fb-{dct.replace('+', '-')}.onnx", name=f"test-{dct}")
        out[dct] = (m, path)
    return out


# --- the Rust runtime against torch ------------------------------------------------------------


@pytest.mark.parametrize("dct", ["time", "time+joints"])
@pytest.mark.parametrize("T", [10, 24, 25, 72, 301])
def test_rust_matches_torch(exported, dct, T):
    """log_probs to 1e-4, the correction (corrected - input) to 1e-4 mm, the fed class equal,
    at lengths below, at and above dct_n = 25 (the basis is cut at min(T, 25) rows)."""
    model, path = exported[dct]
    rust = _core.OnnxFeedback(str(path))
    x = _rep(T, seed=T)
    lp, pred, fed, corrected = rust.assess(x)
    with torch.no_grad():
        xt = torch.from_numpy(x)[None]
        out = model(xt)
        want_lp = out.log_probs[0].numpy()
        # torch's correction on its own, not through the float32 rounding of positions + it
        _, delta, _ = model.core(model.time_coefficients(xt, torch.tensor([T])))
        want_shift = model.time_synthesis(delta, torch.tensor([T]), T)[0].double().numpy()
    assert corrected.shape == (T, 22, 3) and corrected.dtype == np.float32
    assert np.abs(lp - want_lp).max() < 1e-4
    assert pred == int(np.argmax(want_lp)) and fed == int(out.feedback[0])
    shift = corrected.astype(np.float64) - x.astype(np.float64)
    assert np.abs(want_shift).max() > 1.0  # the corrector really moves the joints
    assert np.abs(shift - want_shift).max() < 1e-4


def test_export_metadata_and_front(exported, tmp_path):
    model, path = exported["time"]
    fm = feedback.load(path)
    md = fm.metadata
    assert md["humomo.task"] == "feedback" and md["humomo.dct_n"] == "25" and md["humomo.joints"] == "22"
    assert len(fm.class_names) == 20 and fm.class_names[1] == "m01 incorrect"
    assert fm.fps == 30.0


def test_export_refuses_unservable_models(tmp_path):
    with pytest.raises(ValueError, match="combined"):
        export_feedback_onnx(build_feedback_model("separated-classifier"), tmp_path / "c.onnx", name="c")
    with pytest.raises(ValueError, match="random"):
        export_feedback_onnx(build_feedback_model("combined-random-feedback"), tmp_path / "r.onnx", name="r")
    with pytest.raises(TypeError, match="FeedbackGCN"):
        export_feedback_onnx(torch.nn.Linear(2, 2), tmp_path / "l.onnx", name="l")


def test_rust_refuses_bad_input(exported):
    rust = _core.OnnxFeedback(str(exported["time"][1]))
    with pytest.raises(ValueError, match=r"positions: expected \(frames, 22, 3\)"):
        rust.assess(np.zeros((30, 21, 3), np.float32))
    with pytest.raises(ValueError, match="9 frames"):
        rust.assess(_rep(9))
    x = _rep(30)
    x[7, 3, 1] = np.nan
    with pytest.raises(ValueError, match="frame 7, joint 3"):
        rust.assess(x)
    with pytest.raises(ValueError, match="one repetition"):
        rust.assess(np.zeros((2, 30, 22, 3), np.float32))


def test_rust_refuses_a_predictor_model(tmp_path):
    """A motion-prediction ONNX file is not a feedback model: a clear error, not a crash."""
    from humomo.predict import MODELS_DIR

    path = MODELS_DIR / "simlpe-h36m-short.onnx"
    assert path.is_file()
    with pytest.raises(ValueError, match="humomo.task"):
        feedback.load(path)
    with pytest.raises(FileNotFoundError):
        feedback.load(tmp_path / "missing.onnx")
    with pytest.raises(FileNotFoundError, match="no feedback model named"):
        feedback.load("no-such-model")


# --- the front on real UI-PRMD files ----------------------------------------------------------


@needs_raw
def test_assess_real_text_file(exported, tmp_path):
    fm = feedback.load(exported["time"][1])
    a = fm.assess(INC)
    pos, _ = read_kinect_repetition(INC)
    assert a.input.shape == a.corrected.shape == (len(pos), 22, 3)
    np.testing.assert_allclose(a.input, preprocess_repetition(pos, "kinect").astype(np.float32))
    assert 1 <= a.movement <= 10 and 0.0 <= a.p_verdict <= 1.0 and 0.0 <= a.p_movement <= 1.0
    assert abs(sum(a.probabilities.values()) - 1.0) < 1e-6
    assert a.summary().startswith(a.movement_name)
    report = a.save_json(tmp_path / "r.json", positions=True)
    d = json.loads(report.read_text())
    assert d["verdict"] in ("correct", "incorrect") and d["frames"] == len(pos)
    assert np.asarray(d["corrected"]).shape == (len(pos), 22, 3)
    # the same repetition as an array and as .npy gives the same result
    np.save(tmp_path / "rep.npy", pos)
    b = fm.assess(tmp_path / "rep.npy")
    np.testing.assert_array_equal(a.corrected, b.corrected)


@needs_raw
def test_assess_refuses_bad_input(exported, tmp_path):
    fm = feedback.load(exported["time"][1])
    pos, _ = read_kinect_repetition(INC)
    with pytest.raises(ValueError, match=r"rep: expected one repetition of shape \(frames, 22, 3\)"):
        fm.assess(pos[:, :20])
    with pytest.raises(ValueError, match="frames"):
        fm.assess(pos[:5])
    bad = pos.copy()
    bad[4, 2, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        fm.assess(bad)
    junk = tmp_path / "junk.npy"
    junk.write_bytes(b"this is not a numpy file")
    with pytest.raises(ValueError, match="junk.npy"):
        fm.assess(junk)
    txt = tmp_path / "m01_s01_e01_positions.txt"
    txt.write_text("1,2,3\n4,5,6\n")
    with pytest.raises((ValueError, FileNotFoundError), match="m01_s01_e01"):
        fm.assess(txt)
    np.save(tmp_path / "obj.npy", np.array([{"a": 1}], dtype=object))
    with pytest.raises(ValueError, match="obj.npy"):
        fm.assess(tmp_path / "obj.npy")  # allow_pickle=False: refused, never unpickled


# --- hints ---------------------------------------------------------------------------------------


@needs_raw
def test_hints_name_the_squat_depth():
    """Real squats: the incorrect m01 repetition is shallower (FORMAT.md: minimum knee angle 79°
    against 54°). With the paired correct repetition as the 'correction', the hints say to go
    lower, with the knee angles in degrees."""
    inc = preprocess_repetition(read_kinect_repetition(INC)[0], "kinect")
    cor = preprocess_repetition(read_kinect_repetition(COR)[0], "kinect")
    mi, mc = measure_repetition(inc), measure_repetition(cor)
    assert mi["knee_min_l"] > mc["knee_min_l"] + 10 and mi["knee_min_r"] > mc["knee_min_r"] + 10
    # resample the correct one to the incorrect one's length (hints compare reductions only)
    idx = np.linspace(0, len(cor) - 1, len(inc)).round().astype(int)
    hs = hints(inc, cor[idx])
    assert 1 <= len(hs) <= 3
    knee = [h for h in hs if h.key.startswith("knee_min")]
    assert knee and "go lower" in knee[0].text and "°" in knee[0].text
    assert hints(inc, inc) == []


def test_measures_on_known_poses():
    """A straight vertical leg has a 180° knee; a horizontal arm an elevation of 90°; an upright
    trunk leans 0°."""
    p = np.zeros((4, 22, 3))
    p[:, 3] = [0, 500, 0]  # neck above the waist
    p[:, 2] = [0, 300, 0]
    for hip, knee, ankle, x in ((14, 15, 16, 100), (18, 19, 20, -100)):
        p[:, hip], p[:, knee], p[:, ankle] = [x, 0, 0], [x, -400, 0], [x, -800, 0]
    p[:, 7], p[:, 8], p[:, 9] = [150, 450, 0], [450, 450, 0], [700, 450, 0]  # left arm out sideways
    p[:, 11], p[:, 12], p[:, 13] = [-150, 450, 0], [-150, 150, 0], [-150, -100, 0]  # right arm hanging
    m = measure_repetition(p)
    assert m["knee_min_l"] == pytest.approx(180.0) and m["knee_min_r"] == pytest.approx(180.0)
    assert m["arm_max_l"] == pytest.approx(90.0) and m["arm_max_r"] == pytest.approx(0.0)
    assert m["elbow_min_l"] == pytest.approx(180.0)
    assert m["trunk_lean"] == pytest.approx(0.0) and m["trunk_sway"] == pytest.approx(0.0)
    assert set(m) == {x.key for x in MEASURES}
    with pytest.raises(ValueError, match="22, 3"):
        measure_repetition(np.zeros((4, 21, 3)))


@given(T=st.integers(1, 40), window=st.sampled_from([3, 5]), seed=st.integers(0, 2**16), ties=st.booleans())
def test_median_filter_equals_numpy_median(T, window, seed, ties):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(T, 4, 3))
    if ties:
        x = np.round(x)
    h = window // 2
    padded = np.concatenate([np.repeat(x[:1], h, 0), x, np.repeat(x[-1:], h, 0)])
    want = np.median(np.lib.stride_tricks.sliding_window_view(padded, window, axis=0), axis=-1)
    np.testing.assert_array_equal(median_filter(x, window), want)


# --- the command ----------------------------------------------------------------------------------


@needs_raw
def test_cli_feedback(exported, tmp_path):
    model = exported["time"][1]
    r = subprocess.run([sys.executable, "-m", "humomo", "feedback", str(INC), "--model", str(model), "--json",
                        str(tmp_path / "r.json"), "--corrected", str(tmp_path / "c.npy")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "Deep squat" in r.stdout or "done" in r.stdout
    d = json.loads((tmp_path / "r.json").read_text())
    c = np.load(tmp_path / "c.npy")
    assert c.shape == (d["frames"], 22, 3)
    r = subprocess.run([sys.executable, "-m", "humomo", "feedback", str(tmp_path / "missing.npy"), "--model",
                        str(model)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "missing.npy" in r.stderr and "Traceback" not in r.stderr


def test_overlay_animation(exported, tmp_path):
    """The overlay GIF of input vs corrected is written (a real GIF with several frames)."""
    pytest.importorskip("matplotlib")
    PIL = pytest.importorskip("PIL.Image")
    from humomo.data.synthetic_exercise import synthetic_squat

    a = feedback.load(exported["time"][1]).assess(synthetic_squat(frames=30))
    out = a.animate(tmp_path / "o.gif", stride=5, dpi=40, size=2.0)
    with PIL.open(out) as im:
        assert im.format == "GIF" and im.n_frames == 6


@pytest.mark.parametrize("knee", [54.0, 79.0, 120.0])
def test_synthetic_squat_reaches_its_depth(knee):
    from humomo.data.skeletons import KINECT_SKELETON, bone_lengths
    from humomo.data.synthetic_exercise import synthetic_squat

    x = synthetic_squat(knee_min=knee)
    m = measure_repetition(preprocess_repetition(x, "kinect"))
    assert abs(m["knee_min_l"] - knee) < 3.0 and abs(m["knee_min_r"] - knee) < 3.0
    np.testing.assert_allclose(bone_lengths(x)[:, 1:], np.broadcast_to(np.asarray(KINECT_SKELETON.template)[1:], (len(x), 21)),
                               atol=1e-6)
    with pytest.raises(ValueError, match="frames"):
        synthetic_squat(frames=5)
    with pytest.raises(ValueError, match="knee_min"):
        synthetic_squat(knee_min=5.0)
