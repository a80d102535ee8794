"""ONNX motion predictors run from Rust (humomo-infer via humomo.predict and `humomo predict`).

A small torch predictor (joint mixing as in a GCN layer, a temporal Conv1d, a linear head and a
residual on the last frame) is built here with a fixed seed, exported with torch.onnx.export
(opset 17, dynamic batch, names past/future, humomo.* metadata added with the onnx package),
and the three runtimes are compared: torch eager, onnxruntime-python and the Rust runtime.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import SHARED_DATA

from humomo import predict

torch = pytest.importorskip("torch")
onnx = pytest.importorskip("onnx")
ort = pytest.importorskip("onnxruntime")

ROOT = Path(__file__).resolve().parents[1]
T_IN, T_OUT, J = 50, 25, 22
#: Max abs difference allowed between runtimes for one model call, mm. Poses are float32 mm
#: below 1 m, where one float32 ulp is 6.1e-5 mm: torch and ONNX Runtime may round the last
#: operation differently, so this allows one ulp (and the Rust runtime, being the same ONNX
#: Runtime as onnxruntime-python, agrees with it bit for bit).
PARITY_MM = 1e-4


def rollout_tolerance(horizon: int) -> float:
    """torch vs ONNX Runtime after an autoregressive rollout: each fed-back call may add its
    one-ulp rounding difference, so PARITY_MM per model call."""
    return PARITY_MM * -(-horizon // T_OUT)


class TinyPredictor(torch.nn.Module):
    """past (B, T_in, J*3) mm -> future (B, T_out, J*3) mm: joint mixing (a GCN layer with a
    learnt adjacency), Conv1d over time, tanh, a linear head, plus the last past frame."""

    def __init__(self, t_in: int = T_IN, t_out: int = T_OUT, joints: int = J, hidden: int = 16, seed: int = 0):
        super().__init__()
        g = torch.Generator().manual_seed(seed)
        self.t_in, self.t_out, self.joints = t_in, t_out, joints
        self.adj = torch.nn.Parameter(torch.eye(joints) + 0.05 * torch.randn(joints, joints, generator=g))
        self.conv = torch.nn.Conv1d(joints * 3, hidden, kernel_size=3, padding=1)
        self.head = torch.nn.Linear(t_in * hidden, t_out * joints * 3)
        with torch.no_grad():
            for p in (*self.conv.parameters(), *self.head.parameters()):
                p.copy_(0.05 * torch.randn(p.shape, generator=g))

    def forward(self, past: torch.Tensor) -> torch.Tensor:
        b = past.shape[0]
        last = past[:, -1:, :]
        x = (past - last).reshape(b, self.t_in, self.joints, 3) / 100.0  # relative, dm
        x = torch.einsum("ij,btjc->btic", self.adj, x).reshape(b, self.t_in, self.joints * 3)
        h = torch.tanh(self.conv(x.transpose(1, 2)))  # (B, hidden, T_in)
        delta = self.head(h.reshape(b, -1)).reshape(b, self.t_out, self.joints * 3)
        return last + 10.0 * delta  # a few mm per frame: outputs stay within the data range


def export_onnx(model: torch.nn.Module, path: Path, name: str = "tiny") -> Path:
    """Export a (B, T_in, J*3) -> (B, T_out, J*3) module with the humomo.* metadata."""
    model.eval()
    example = torch.zeros(2, model.t_in, model.joints * 3)
    torch.onnx.export(
        model, (example,), str(path), input_names=["past"], output_names=["future"],
        dynamic_axes={"past": {0: "batch"}, "future": {0: "batch"}}, opset_version=17, dynamo=False,
    )
    m = onnx.load(str(path))
    meta = {"humomo.input_frames": model.t_in, "humomo.output_frames": model.t_out, "humomo.joints": model.joints, "humomo.name": name}
    for k, v in meta.items():
        m.metadata_props.add(key=k, value=str(v))
    onnx.checker.check_model(m)
    onnx.save(m, str(path))
    return path


def torch_predict(model: torch.nn.Module, past: np.ndarray, horizon: int) -> np.ndarray:
    """Reference rollout in torch: (B, T, J, 3) -> (B, horizon, J, 3), float32."""
    b = past.shape[0]
    window = torch.from_numpy(np.ascontiguousarray(past[:, -model.t_in:], dtype=np.float32)).reshape(b, model.t_in, -1)
    out = []
    with torch.no_grad():
        while sum(o.shape[1] for o in out) < horizon:
            pred = model(window)
            out.append(pred)
            window = torch.cat([window, pred], dim=1)[:, -model.t_in:]
    return torch.cat(out, dim=1)[:, :horizon].reshape(b, horizon, model.joints, 3).numpy()


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> tuple[torch.nn.Module, Path]:
    model = TinyPredictor()
    return model, export_onnx(model, tmp_path_factory.mktemp("onnx") / "tiny.onnx")


@pytest.fixture(scope="module")
def windows() -> np.ndarray:
    """Real past windows (B, 50, 22, 3) mm: Human3.6M S5 walking, 22 used joints, stride 5."""
    if not (SHARED_DATA / "h36m").exists():
        pytest.skip(f"Human3.6M not at {SHARED_DATA / 'h36m'}")
    from humomo.data import load_h36m
    from humomo.kinematics import H36M_USED_22

    ms = load_h36m(SHARED_DATA / "h36m", subjects=["S5"], actions=["walking"])
    seqs = [ms[k][:, list(H36M_USED_22)] for k in sorted(ms) if k[0] == "S5" and k[1] == "walking"]
    assert seqs, "no S5 walking sequences"
    w = [s[t : t + T_IN] for s in seqs for t in range(0, len(s) - T_IN, 5)]
    return np.stack(w).astype(np.float32)


def smooth_motion(b: int, t: int, j: int = J, seed: int = 0) -> np.ndarray:
    """Synthetic smooth poses (B, T, J, 3) mm for the tests that need no real data."""
    rng = np.random.default_rng(seed)
    base = rng.normal(0, 300, size=(b, 1, j, 3))
    vel = np.cumsum(rng.normal(0, 2, size=(b, t, j, 3)), axis=1)
    return (base + np.cumsum(vel, axis=1) * 0.1).astype(np.float32)


def ort_session(path: Path) -> ort.InferenceSession:
    so = ort.SessionOptions()
    so.intra_op_num_threads = 1
    return ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])


# ----------------------------------------------------------------------------- contract


def test_loads_the_exported_contract(tiny):
    _, path = tiny
    p = predict.load(path)
    assert (p.name, p.input_frames, p.output_frames, p.joints, p.intra_threads) == ("tiny", T_IN, T_OUT, J, 1)
    assert p.metadata["humomo.joints"] == str(J)
    assert p.path == path
    assert "tiny" in repr(p)
    lib = predict.onnxruntime_library()
    assert Path(lib).name.startswith("libonnxruntime") and Path(lib).is_file()
    # The graph really is what the contract says.
    m = onnx.load(str(path))
    assert [i.name for i in m.graph.input] == ["past"] and [o.name for o in m.graph.output] == ["future"]
    assert m.opset_import[0].version >= 17


def test_does_not_import_torch():
    code = (
        "import sys; from humomo import predict\n"
        f"p = predict.load({str(ROOT / 'crates/humomo-infer/tests/fixtures/constvel.onnx')!r})\n"
        "import numpy as np; p.predict(np.zeros((10, 2, 3)), 3)\n"
        "assert 'torch' not in sys.modules and 'onnxruntime' not in sys.modules, sorted(sys.modules)\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


# ----------------------------------------------------------------------------- parity


@pytest.mark.parametrize("batch", [1, 256])
def test_parity_torch_onnxruntime_rust_on_h36m(tiny, windows, batch):
    model, path = tiny
    idx = np.linspace(0, len(windows) - 1, batch).astype(int)
    past = windows[idx]
    want = torch_predict(model, past, T_OUT)
    via_ort = ort_session(path).run(["future"], {"past": past.reshape(batch, T_IN, J * 3)})[0].reshape(batch, T_OUT, J, 3)
    got = predict.load(path).predict(past, T_OUT)
    assert got.dtype == np.float32 and got.shape == (batch, T_OUT, J, 3)
    assert np.abs(via_ort - want).max() <= PARITY_MM
    assert np.abs(got - want).max() <= PARITY_MM
    assert np.abs(got - via_ort).max() <= PARITY_MM
    # The model must do something: the prediction is not the last frame repeated.
    assert np.abs(got - past[:, -1:]).max() > 1.0


def ort_rollout(session, past: np.ndarray, horizon: int) -> np.ndarray:
    """The rollout rule written out in Python over onnxruntime-python calls."""
    b = past.shape[0]
    window = np.ascontiguousarray(past[:, -T_IN:], dtype=np.float32).reshape(b, T_IN, J * 3)
    out = []
    while sum(o.shape[1] for o in out) < horizon:
        pred = session.run(["future"], {"past": window})[0]
        out.append(pred)
        window = np.concatenate([window, pred], axis=1)[:, -T_IN:]
    return np.concatenate(out, axis=1)[:, :horizon].reshape(b, horizon, J, 3)


def test_rollout_matches_torch_and_onnxruntime_on_h36m(tiny, windows):
    model, path = tiny
    p = predict.load(path)
    session = ort_session(path)
    past = windows[::7][:32]
    for horizon in (10, 25, 26, 60, 101):
        got = p.predict(past, horizon)
        assert got.shape == (len(past), horizon, J, 3)
        err_ort = np.abs(got - ort_rollout(session, past, horizon)).max()
        assert err_ort <= PARITY_MM, f"horizon {horizon}: {err_ort} mm from onnxruntime-python"
        err_torch = np.abs(got - torch_predict(model, past, horizon)).max()
        assert err_torch <= rollout_tolerance(horizon), f"horizon {horizon}: {err_torch} mm from torch"
    # Truncation and rollout agree with one call where they overlap.
    full = p.predict(past, 60)
    np.testing.assert_array_equal(p.predict(past, 10), full[:, :10])
    np.testing.assert_array_equal(p.predict(past, 25), full[:, :25])


def test_single_sequence_longer_input_and_float64(tiny):
    _, path = tiny
    p = predict.load(path)
    seq = smooth_motion(1, 80, seed=3)[0]
    want = p.predict(seq[None, -T_IN:], 30)[0]
    out = p.predict(seq, 30)  # (T, J, 3), T > T_in: the last T_in frames are used
    assert out.shape == (30, J, 3)
    np.testing.assert_array_equal(out, want)
    np.testing.assert_array_equal(p.predict(seq.astype(np.float64), 30), want)
    np.testing.assert_array_equal(p.predict(seq.tolist(), 30), want)
    # NaN in a frame that is not used does not matter; strided views work.
    bad_early = seq.copy()
    bad_early[0, 0, 0] = np.nan
    np.testing.assert_array_equal(p.predict(bad_early, 30), want)
    wide = np.zeros((80, J, 6), dtype=np.float32)
    wide[..., ::2] = seq
    np.testing.assert_array_equal(p.predict(wide[..., ::2], 30), want)


def test_threads_and_gil(tiny):
    _, path = tiny
    past = smooth_motion(64, T_IN, seed=5)
    p1 = predict.load(path)
    p2 = predict.load(path, intra_threads=2)
    want = p1.predict(past, 25)
    np.testing.assert_allclose(p2.predict(past, 25), want, atol=PARITY_MM, rtol=0)
    results, errors = [], []

    def work():
        try:
            for _ in range(5):
                results.append(p1.predict(past, 25))
        except Exception as e:  # pragma: no cover - reported below
            errors.append(e)

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and len(results) == 20
    for r in results:
        np.testing.assert_array_equal(r, want)


def test_gil_is_released_while_predicting(tiny):
    # One long Rust call (a 400-frame rollout of 256 windows, ~0.2 s) in a thread: if it held
    # the GIL, this thread would stall for the whole call; released, it keeps ticking.
    _, path = tiny
    p = predict.load(path)
    past = smooth_motion(256, T_IN, seed=6)
    span = {}

    def work():
        span["t0"] = time.perf_counter()
        p.predict(past, 400)
        span["t1"] = time.perf_counter()

    t = threading.Thread(target=work)
    ticks = []
    t.start()
    while t.is_alive():
        ticks.append(time.perf_counter())
    t.join()
    ticks = np.array([x for x in ticks if span["t0"] <= x <= span["t1"]])
    call = span["t1"] - span["t0"]
    assert len(ticks) > 2, f"main thread never ran during a {call:.3f} s call"
    gaps = np.diff(np.concatenate([[span["t0"]], ticks, [span["t1"]]]))
    assert gaps.max() < 0.5 * call, f"main thread stalled {gaps.max():.3f} s of a {call:.3f} s call"


# ----------------------------------------------------------------------------- errors


def test_bad_inputs(tiny):
    _, path = tiny
    p = predict.load(path)
    good = smooth_motion(2, T_IN)
    with pytest.raises(ValueError, match=r"wrong joint count: model \"tiny\" expects 22 joints, got 32"):
        p.predict(np.zeros((2, T_IN, 32, 3), np.float32), 5)
    with pytest.raises(ValueError, match=r"too few input frames: model \"tiny\" needs at least 50 past frames, got 49"):
        p.predict(good[:, 1:], 5)
    for v, text in [(np.nan, "NaN"), (np.inf, "inf"), (-np.inf, "-inf")]:
        x = good.copy()
        x[1, -1, 4, 2] = v
        with pytest.raises(ValueError, match=rf"past: contains {text} at batch 1, frame 49, joint 4, coordinate 2"):
            p.predict(x, 5)
    with pytest.raises(ValueError, match="last axis 2"):
        p.predict(good[..., :2], 5)
    with pytest.raises(ValueError, match=r"expected poses of shape \(frames, joints, 3\) or \(batch, frames, joints, 3\), got 2-D"):
        p.predict(good[0, :, :, 0], 5)
    with pytest.raises(ValueError, match="empty batch"):
        p.predict(good[:0], 5)
    with pytest.raises(ValueError, match="horizon: must be an integer >= 1, got 0"):
        p.predict(good, 0)
    with pytest.raises(TypeError, match="past: expected a numeric array"):
        p.predict("not poses", 5)


def test_bad_model_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such model file"):
        predict.load(tmp_path / "missing.onnx")
    junk = tmp_path / "junk.onnx"
    junk.write_text("definitely not a protobuf\n")
    with pytest.raises(ValueError, match="not a usable ONNX model"):
        predict.load(junk)
    with pytest.raises(ValueError, match=r"has no input named \"past\"; its inputs are \[\"x\"\]"):
        predict.load(ROOT / "crates/humomo-infer/tests/fixtures/wrong_io.onnx")


def test_load_by_name(tiny, tmp_path, monkeypatch):
    _, path = tiny
    models = tmp_path / "models_onnx"
    monkeypatch.setattr(predict, "MODELS_DIR", models)
    with pytest.raises(FileNotFoundError, match=r"no model named 'tiny': .*models_onnx does not exist yet"):
        predict.load("tiny")
    models.mkdir()
    with pytest.raises(FileNotFoundError, match="has no models yet"):
        predict.load("tiny")
    shutil.copy(path, models / "tiny.onnx")
    assert predict.available() == ["tiny"]
    with pytest.raises(FileNotFoundError, match=r"no model named 'tim_gcn': .* has \['tiny'\]"):
        predict.load("tim_gcn")
    assert predict.load("tiny").name == "tiny"


def test_committed_models_load():
    # Whatever is committed in python/humomo/models_onnx must meet the contract.
    for name in predict.available():
        p = predict.load(name)
        out = p.predict(np.zeros((p.input_frames, p.joints, 3), np.float32), p.output_frames)
        assert out.shape == (p.output_frames, p.joints, 3) and np.isfinite(out).all()


# ----------------------------------------------------------------------------- CLI


@pytest.fixture(scope="module")
def cli(cli_binary) -> Path:
    return cli_binary


def test_cli_round_trip(tiny, cli, tmp_path):
    model, path = tiny
    past = smooth_motion(3, 60, seed=11).astype(np.float64)
    np.save(tmp_path / "past.npy", past)
    r = subprocess.run(
        [str(cli), "predict", "--model", str(path), "--input", str(tmp_path / "past.npy"), "--horizon", "40", "--out", str(tmp_path / "future.npy")],
        capture_output=True, text=True, timeout=120,
    )
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["output_shape"] == [3, 40, J, 3] and summary["name"] == "tiny"
    out = np.load(tmp_path / "future.npy")
    assert out.dtype == np.float32 and out.shape == (3, 40, J, 3)
    np.testing.assert_array_equal(out, predict.load(path).predict(past, 40))
    assert np.abs(out - torch_predict(model, past, 40)).max() <= rollout_tolerance(40)
    # (T, J, 3) in, (horizon, J, 3) out.
    np.save(tmp_path / "one.npy", past[0].astype(np.float32))
    subprocess.run([str(cli), "predict", "--model", str(path), "--input", str(tmp_path / "one.npy"), "--horizon", "5", "--out", str(tmp_path / "one_out.npy")], check=True, capture_output=True, timeout=120)
    assert np.load(tmp_path / "one_out.npy").shape == (5, J, 3)
    # Errors: exit status 2 and a message naming the problem.
    r = subprocess.run([str(cli), "predict", "--model", str(tmp_path / "nope.onnx"), "--input", str(tmp_path / "past.npy"), "--out", str(tmp_path / "x.npy")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "no such model file" in r.stderr
    np.save(tmp_path / "short.npy", past[:, :10])
    r = subprocess.run([str(cli), "predict", "--model", str(path), "--input", str(tmp_path / "short.npy"), "--out", str(tmp_path / "x.npy")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "too few input frames" in r.stderr
    r = subprocess.run([str(cli), "predict", "--model", str(path), "--input", str(tmp_path / "past.npy"), "--out", str(tmp_path / "x.npy"), "--ort-lib", str(tmp_path / "nope.so")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "pip install onnxruntime" in r.stderr


def test_missing_runtime_message(tmp_path):
    # A fresh interpreter pointed at a non-existent library gets the install hint.
    code = (
        "from humomo import predict\n"
        "try:\n"
        f"    predict.load({str(ROOT / 'crates/humomo-infer/tests/fixtures/constvel.onnx')!r})\n"
        "except ImportError as e:\n"
        "    print(e)\n"
    )
    env = dict(os.environ, ORT_DYLIB_PATH=str(tmp_path / "libonnxruntime.so.1.99.0"))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env).stdout
    assert "pip install onnxruntime, or set ORT_DYLIB_PATH" in out and "is not a file" in out
