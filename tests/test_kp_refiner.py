"""The GCN refiner of the keypose futures (issue 11, step 3): the training pairs against the
sampler's synthesis rule on real windows, the model (identity at start, shapes, loss lowering,
resume), the export, the Rust refiner against torch (one window and the chunked long horizon),
humomo.longterm with a refiner, the CLI, bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("onnx")
from conftest import torch_one_thread  # noqa: E402

import humomo.longterm as lt  # noqa: E402
from humomo import _core  # noqa: E402
from humomo.data.keypose_refiner import refiner_pairs, synthesise  # noqa: E402
from humomo.data.keypose_tokens import load_shipped_centres, pose_vectors, training_sequences  # noqa: E402
from humomo.export import export_kp_refiner_onnx  # noqa: E402
from humomo.models.kp_refiner import KPRefiner, refiner_loss  # noqa: E402

_one_thread = pytest.fixture(autouse=True)(torch_one_thread)

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
H36M = DATA / "h36m"
needs_h36m = pytest.mark.skipif(not H36M.exists(), reason="needs ../shared/data/h36m")


def _motion(T: int = 160, D: int = 66, seed: int = 0) -> np.ndarray:
    g = np.random.default_rng(seed)
    t = np.arange(T)[:, None] / 25.0
    return g.normal(0, 300, D) + g.uniform(50, 250, D) * np.sin(2 * np.pi * g.uniform(0.2, 1.5, D) * t
                                                                  + g.uniform(0, 2 * np.pi, D))


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A small refiner with non-zero weights (so that it changes its input), exported."""
    torch.manual_seed(0)
    m = KPRefiner(66, 125, hidden=16, stages=1)
    with torch.no_grad():
        m.gc7.weight.normal_(0, 0.05)
        m.gc7.bias.normal_(0, 0.01)
        for bn in (m.bn1, m.blocks[0].bn1, m.blocks[0].bn2):
            bn.running_mean.normal_(0, 0.1)
            bn.running_var.uniform_(0.5, 2.0)
    m.eval()
    path = tmp_path_factory.mktemp("ref") / "tiny-refiner.onnx"
    export_kp_refiner_onnx(m, path, dataset="h36m", name="tiny-refiner")
    return m, path


def test_synthesise_is_the_sampler_rule():
    first = np.zeros(3)
    c = np.array([[3.0, 0, 0], [3.0, 6.0, 0]])
    out = synthesise(first, c, np.array([2, 1]))
    want = [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 3, 0]]  # s/(d+1) of the way, never reaching the keypose
    np.testing.assert_allclose(out, want)
    with pytest.raises(ValueError, match="durations"):
        synthesise(first, c, np.array([2, 0]))
    with pytest.raises(ValueError, match="durations"):
        synthesise(first, c, np.array([2]))


@needs_h36m
def test_pairs_on_real_windows_follow_the_keyposes_and_centres():
    seqs = training_sequences(H36M, "h36m", subjects=("S1",))
    seqs = dict(list(seqs.items())[:2])
    centres, _ = load_shipped_centres("h36m")
    p = refiner_pairs(seqs, centres, "h36m", stride=100)
    assert p.inputs.shape == p.targets.shape and p.inputs.shape[1:] == (125, 66) and len(p) == len(p.keys)
    # frame 0 is the real pose; the target is the real window
    np.testing.assert_array_equal(p.inputs[:, 0], p.targets[:, 0])
    k, s = p.keys[1], int(p.starts[1])
    x = pose_vectors(seqs[k], "h36m")[s:s + 125]
    np.testing.assert_allclose(p.targets[1], x, atol=1e-3)
    # the input is the centre interpolation of the window's own keyposes (numpy re-implementation)
    kp = _core.keyposes(x, threshold=500.0)
    d = np.linalg.norm(x[kp[1:], None] - centres[None], axis=2)
    want = synthesise(x[0], centres[d.argmin(1)], np.diff(kp))
    np.testing.assert_allclose(p.inputs[1], want, atol=1e-2)
    err = np.linalg.norm((p.inputs - p.targets).reshape(len(p), 125, 22, 3), axis=-1)
    assert np.isfinite(err).all() and 20 < err[:, 1:].mean() < 200  # centres are coarse (1000 of them)


def test_model_starts_at_the_identity_and_checks_shapes():
    m = KPRefiner(66, 125, hidden=8, stages=2).eval()
    x = torch.from_numpy(_motion(125).astype(np.float32))[None]
    torch.testing.assert_close(m(x), x, rtol=0, atol=1e-3)
    with pytest.raises(ValueError, match=r"\(B, 125, 66\)"):
        m(x[:, :100])
    with pytest.raises(ValueError, match="hidden"):
        KPRefiner(66, 125, hidden=0)
    raw = KPRefiner(66, 125, hidden=8, stages=2, residual=False).eval()
    assert not torch.allclose(raw(x)[:, 1:], x[:, 1:], atol=1.0)
    torch.testing.assert_close(raw(x)[:, :1], x[:, :1])  # frame 0 is always the observed pose


def test_loss_lowers_on_a_fixed_batch():
    g = np.random.default_rng(0)
    t = torch.from_numpy(np.stack([_motion(125, seed=i) for i in range(8)]).astype(np.float32))
    x = t + torch.from_numpy(g.normal(0, 30, t.shape).astype(np.float32))
    x[:, 0] = t[:, 0]
    torch.manual_seed(0)
    m = KPRefiner(66, 125, hidden=32, stages=1, dropout=0.0)
    opt = torch.optim.Adam(m.parameters(), lr=3e-3)
    with torch.no_grad():
        first = float(refiner_loss(m(x), t)["loss"])
    for _ in range(100):
        loss = refiner_loss(m(x), t)["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        assert float(refiner_loss(m(x), t)["loss"]) < 0.6 * first  # it learns to smooth the noise


def test_rust_refiner_matches_torch(tiny):
    model, path = tiny
    r = _core.OnnxKeyposeRefiner(str(path))
    assert r.info == {"name": "tiny-refiner", "dataset": "h36m", "frames": 125, "dims": 66}
    assert r.metadata["humomo.task"] == "keypose-refiner"
    start = _motion(1, seed=1)[0]
    fut = np.stack([_motion(124, seed=s) for s in range(5)]).astype(np.float32)
    got = r.refine(fut, start)
    win = torch.from_numpy(np.concatenate([np.broadcast_to(start.astype(np.float32), (5, 1, 66)), fut], axis=1))
    with torch.no_grad():
        want = model(win)[:, 1:].numpy()
    assert not np.allclose(want, fut, atol=1.0)  # the refiner does change the frames
    np.testing.assert_allclose(got, want, atol=2e-3, rtol=0)  # mm, float32 of values ~1000 mm


def test_long_horizons_are_refined_window_by_window(tiny):
    model, path = tiny
    r = _core.OnnxKeyposeRefiner(str(path))
    start = _motion(1, seed=2)[0].astype(np.float32)
    fut = np.stack([_motion(300, seed=s) for s in range(3)]).astype(np.float32)
    got = r.refine(fut, start.astype(np.float64))
    # the same chunking in torch: windows of 124 frames, each after the last refined frame
    want = np.empty_like(fut)
    prev = np.broadcast_to(start, (3, 66)).copy()
    for c0 in range(0, 300, 124):
        seg = fut[:, c0:c0 + 124]
        n = seg.shape[1]
        if n < 124:
            seg = np.concatenate([seg, np.repeat(seg[:, -1:], 124 - n, axis=1)], axis=1)
        with torch.no_grad():
            y = model(torch.from_numpy(np.concatenate([prev[:, None], seg], axis=1)))[:, 1:1 + n].numpy()
        want[:, c0:c0 + n] = y
        prev = y[:, -1]
    np.testing.assert_allclose(got, want, atol=5e-3, rtol=0)


def test_longterm_with_a_refiner(tiny):
    _, path = tiny
    past = np.repeat(_motion(150, seed=3)[None], 1, axis=0)[0]
    plain = lt.load("keypose-h36m")
    ref = lt.load("keypose-h36m", refiner=path)
    assert ref.refiner == "tiny-refiner" and plain.refiner is None
    a = plain.sample(past, n=4, seconds=2, seed=7)
    b = ref.sample(past, n=4, seconds=2, seed=7)
    np.testing.assert_array_equal(b.interpolated, a.poses)  # the same draws, before the refiner
    assert not np.allclose(b.poses, a.poses, atol=1.0)
    np.testing.assert_array_equal(ref.sample(past, n=4, seconds=2, seed=7).poses, b.poses)  # deterministic
    np.testing.assert_array_equal(ref.sample(past, n=4, seconds=2, seed=7, refine=False).poses, a.poses)
    assert a.interpolated is None


def test_bad_input_and_mismatched_models(tiny, tmp_path):
    _, path = tiny
    r = _core.OnnxKeyposeRefiner(str(path))
    start = np.zeros(66)
    fut = np.zeros((2, 10, 66), dtype=np.float32)
    fut[1, 4, 7] = np.nan
    with pytest.raises(ValueError, match="poses"):
        r.refine(fut, start)
    with pytest.raises(ValueError, match="66"):
        r.refine(np.zeros((2, 10, 75), dtype=np.float32), start)
    with pytest.raises(ValueError, match="last_pose"):
        r.refine(np.zeros((2, 10, 66), dtype=np.float32), np.zeros(65))
    with pytest.raises(ValueError, match="last_pose"):
        r.refine(np.zeros((2, 10, 66), dtype=np.float32), np.full(66, np.inf))
    with pytest.raises(ValueError, match="keypose-refiner"):  # a sampler is not a refiner
        _core.OnnxKeyposeRefiner(str(lt.MODELS_DIR / "keypose-h36m.onnx"))
    with pytest.raises(ValueError, match="refiner"):  # an H3.6M refiner on the CMU model
        lt.load("keypose-cmu", refiner=path)
    with pytest.raises(FileNotFoundError, match="refiner"):
        lt.load("keypose-h36m", refiner=tmp_path / "missing.onnx")
    with pytest.raises(FileNotFoundError, match="no committed refiner"):
        lt.load("keypose-h36m", refiner="keypose-nope-refiner")
    assert all(not n.endswith("-refiner") for n in lt.available())


def test_cli_longterm_refiner(tiny, tmp_path):
    exe = Path(sys.executable).with_name("humomo")
    if not exe.is_file():
        pytest.skip("no humomo console script (install the package with pip)")
    _, path = tiny
    past = _motion(150, seed=9)
    np.save(tmp_path / "past.npy", past)
    out = tmp_path / "fut.npy"
    r = subprocess.run([str(exe), "longterm", "--model", "keypose-h36m", "--refiner", str(path), "--input",
                        str(tmp_path / "past.npy"), "--samples", "3", "--seconds", "6", "--seed", "2", "--out", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["refiner"] == "tiny-refiner"
    want = lt.load("keypose-h36m", refiner=path).sample(past, n=3, seconds=6, seed=2)
    np.testing.assert_array_equal(np.load(out), want.poses)  # 150 frames: two refiner windows
    bad = subprocess.run([str(exe), "longterm", "--model", "keypose-cmu", "--refiner", str(path), "--input",
                          str(tmp_path / "past.npy"), "--out", str(tmp_path / "x.npy")], capture_output=True, text=True,
                         timeout=120)
    assert bad.returncode == 2 and "--refiner" in bad.stderr and "Traceback" not in bad.stderr
    assert not (tmp_path / "x.npy").exists()


@needs_h36m
def test_training_lowers_the_error_and_resumes_exactly(tmp_path):
    from humomo.train.kp_refiner import KPRefinerTrainConfig, export_kp_refiner, load_kp_refiner, train_kp_refiner

    cfg = dict(dataset="h36m", epochs=2, hidden=8, stages=1, stride=250, val_stride=250, lr=3e-3, threads=1,
               progress=False)
    res = train_kp_refiner(H36M, tmp_path / "a", KPRefinerTrainConfig(**cfg))
    assert res["finished"] and res["epochs_done"] == 2
    stop = KPRefinerTrainConfig(**cfg, max_minutes=1e-9)
    assert train_kp_refiner(H36M, tmp_path / "b", stop)["epochs_done"] == 0
    with pytest.raises(ValueError, match="already holds"):
        train_kp_refiner(H36M, tmp_path / "b", KPRefinerTrainConfig(**cfg))
    train_kp_refiner(H36M, tmp_path / "b", KPRefinerTrainConfig(**cfg), resume=True)
    a = torch.load(tmp_path / "a" / "last.pt", weights_only=True)
    b = torch.load(tmp_path / "b" / "last.pt", weights_only=True)
    for k, v in a["model"].items():
        torch.testing.assert_close(b["model"][k], v, rtol=0, atol=0)
    with pytest.raises(ValueError, match="configuration differs"):
        train_kp_refiner(H36M, tmp_path / "b", KPRefinerTrainConfig(**{**cfg, "lr": 1e-4}), resume=True)
    h = a["history"]
    # the training loss falls; validation starts at the interpolation (the untrained refiner is the
    # identity) and stays near it after so few steps (RESULTS: the full run gains little too)
    assert h[-1]["train_loss"] < h[0]["train_loss"]
    assert abs(h[0]["val_loss"] / h[0]["val_loss_input"] - 1) < 0.05
    model, meta = load_kp_refiner(tmp_path / "a" / "best.pt")
    assert meta["config"]["dataset"] == "h36m" and model.hidden == 8
    onnx_path = export_kp_refiner(tmp_path / "a" / "best.pt", tmp_path / "r.onnx")
    r = _core.OnnxKeyposeRefiner(str(onnx_path))
    assert r.metadata["humomo.epoch"] == str(meta["epoch"])


@needs_h36m
def test_plot_futures_with_a_refiner(tiny, tmp_path, capsys):
    pytest.importorskip("matplotlib")
    from humomo.cli import main

    _, path = tiny
    out = tmp_path / "fan.png"
    args = ["plot", "futures", "--data", str(H36M), "--subject", "S5", "--action", "walking", "--frame", "120",
            "--samples", "2", "--seconds", "2", "--out", str(out)]
    assert main([*args, "--refiner", str(path)]) == 0
    assert out.stat().st_size > 5000
    assert main([*args, "--refiner", str(tmp_path / "none.onnx")]) == 2
    assert "--refiner" in capsys.readouterr().err


def test_quantised_pairs_take_the_sampler_timing():
    """A piecewise-linear motion with corners every 20 frames (class 3, decoded to 16 frames) and
    the corners as centres: the input is the sampler's interpolation at 16 frames a keypose, the
    target the real segments resampled to 16 frames (exactly linear here)."""
    g = np.random.default_rng(0)
    way = g.normal(0, 2000, (20, 66))
    T = 19 * 20 + 1
    x = np.empty((T, 66))
    for i in range(19):
        w = (np.arange(20) / 20.0)[:, None]
        x[i * 20:(i + 1) * 20] = way[i] + w * (way[i + 1] - way[i])
    x[-1] = way[19]
    assert list(_core.keyposes(x, threshold=500.0)) == list(range(0, T, 20))
    p = refiner_pairs({("S1", "walking", 1): x}, way, "h36m", stride=20, synth_frames=(3, 6, 12, 16, 16))
    q = refiner_pairs({("S1", "walking", 1): x}, way, "h36m", stride=20)
    # 124 quantised frames need 8 keyposes = 160 real frames: windows start at 0..220 (q: 0..240)
    assert list(p.starts) == list(range(0, 221, 20)) and list(q.starts) == list(range(0, 241, 20))
    inp, tgt = p.inputs[0].astype(np.float64), p.targets[0].astype(np.float64)
    want_in = synthesise(way[0], way[1:9], np.full(8, 16))[:125]
    np.testing.assert_allclose(inp, want_in, atol=1e-2)
    t = np.arange(1, 17)[:, None] / 16.0
    want_tgt = np.concatenate([way[0][None]] + [way[i] + t * (way[i + 1] - way[i]) for i in range(8)])[:125]
    np.testing.assert_allclose(tgt, want_tgt, atol=1e-2)
    with pytest.raises(ValueError, match="synth_frames"):
        refiner_pairs({("S1", "walking", 1): x}, way, "h36m", synth_frames=(3, 6, 12))


@needs_h36m
def test_the_committed_refiner_keeps_the_draws_and_matches_its_card():
    """The shipped ``keypose-h36m-refiner``: its card names the file's sha256; it changes the
    interpolated futures but keeps their draws, shape and first frame's continuity, stays finite,
    and stays within a plausible distance of the interpolation it reworks."""
    import hashlib

    from humomo.data import load_h36m

    assert "keypose-h36m-refiner" in lt.available_refiners()
    onnx = lt.MODELS_DIR / "keypose-h36m-refiner.onnx"
    card = onnx.with_suffix(".md").read_text()
    assert hashlib.sha256(onnx.read_bytes()).hexdigest() in card
    walk = load_h36m(H36M, subjects=["S5"], actions=["walking"])[("S5", "walking", 1)]
    plain = lt.load("keypose-h36m").sample(walk[:300], n=6, seconds=5, seed=3)
    ref = lt.load("keypose-h36m", refiner=True).sample(walk[:300], n=6, seconds=5, seed=3)
    np.testing.assert_array_equal(ref.interpolated, plain.poses)
    assert [list(x) for x in ref.labels] == [list(x) for x in plain.labels]
    assert ref.poses.shape == plain.poses.shape == (6, 125, 22, 3)
    assert np.isfinite(ref.poses).all()
    d = np.linalg.norm(ref.poses - plain.poses, axis=-1)  # (6, 125, 22) mm
    assert d.mean() > 0.5  # it does something
    assert d.mean() < 150.0  # a correction, not a different motion
    assert np.abs(ref.poses).max() < 5000.0  # mm, hip-centred-scale values


@needs_h36m
def test_eval_scores_plain_and_refined_rows_from_one_draw_per_window(tiny, monkeypatch):
    """``humomo eval longterm --refiner``: the plain and refined rows come from one pass over
    the windows that samples each window once, and score exactly what separate passes score."""
    import types

    import humomo.eval.longterm as ev

    _, path = tiny
    windows = ev.protocol_windows(H36M, "h36m", actions=["walking", "eating"])[::4][:3]
    separate = [ev.evaluate_method("plain", ev.keypose_method("keypose-h36m", samples=4, seed=2)[0], windows, progress=False),
                ev.evaluate_method("refined", ev.keypose_method("keypose-h36m", samples=4, seed=2, refiner=path)[0], windows,
                                   progress=False)]
    calls = {"n": 0}

    class Counting:
        def __init__(self, *a, **k):
            self._s = _core.OnnxKeyposeSampler(*a, **k)
            self.info = self._s.info

        def sample(self, *a, **k):
            calls["n"] += 1
            return self._s.sample(*a, **k)

    monkeypatch.setattr(ev, "_core", types.SimpleNamespace(OnnxKeyposeSampler=Counting,
                                                            OnnxKeyposeRefiner=_core.OnnxKeyposeRefiner))
    ms = ev.keypose_methods("keypose-h36m", samples=4, seed=2, refiners=[path])
    joint = ev.evaluate_methods([("plain", *ms[0]), ("refined", *ms[1])], windows, progress=False)
    assert calls["n"] == len(windows)  # one draw per window for both rows
    assert joint[1].meta["refiner"] == "tiny-refiner" and joint[0].meta["refiner"] is None
    for a, b in zip(joint, separate):
        assert a.per_action.keys() == b.per_action.keys()
        for act in a.per_action:
            x, y = a.per_action[act], b.per_action[act]
            np.testing.assert_array_equal(x["mpjpe_ave"], y["mpjpe_ave"])
            np.testing.assert_array_equal(x["mpjpe_best"], y["mpjpe_best"])
            assert x["pskl_ave"] == y["pskl_ave"] and x["diversity"] == y["diversity"]
    # The refiner changed the futures, so the rows differ.
    act = next(iter(joint[0].per_action))
    assert not np.array_equal(joint[0].per_action[act]["mpjpe_ave"], joint[1].per_action[act]["mpjpe_ave"])
