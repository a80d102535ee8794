"""Long-term prediction with keyposes (issue 11): export, the Rust sampler against the torch
sampler, determinism, the tokens of a past against the Python tokens, bad input, training."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("onnx")

import humomo.longterm as lt  # noqa: E402
from humomo.data.keypose_tokens import DATASETS, load_shipped_centres, pose_vectors  # noqa: E402
from humomo.data.keypose_windows import observed_tokens, training_windows  # noqa: E402
from humomo.export import ORIGINAL_SYNTH_FRAMES, export_kp_gru_onnx  # noqa: E402
from humomo.models.kp_gru import KPGRU  # noqa: E402
from humomo.models.kp_sampler import draw, sample_futures  # noqa: E402

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
H36M = DATA / "h36m"


def _motion(T: int = 160, D: int = 66, seed: int = 0) -> np.ndarray:
    """A smooth synthetic pose-vector motion (mm) with keyposes at the 500 mm threshold."""
    g = np.random.default_rng(seed)
    t = np.arange(T)[:, None] / 25.0
    amp = g.uniform(50, 250, D)
    freq = g.uniform(0.2, 1.5, D)
    phase = g.uniform(0, 2 * np.pi, D)
    base = g.normal(0, 300, D)
    return base + amp * np.sin(2 * np.pi * freq * t + phase)


@pytest.fixture(scope="module")
def small_model(tmp_path_factory):
    """A random KP-GRU with K = 24 clusters over the 66 values of Human3.6M, exported."""
    torch.manual_seed(0)
    g = np.random.default_rng(1)
    x = _motion(400)
    centres = x[g.choice(400, 24, replace=False)] + g.normal(0, 20, (24, 66))
    model = KPGRU(24, 32, centres=centres).eval()
    with torch.no_grad():  # make the logits peaky enough that the draws matter
        model.label_head.weight.mul_(20.0)
        model.duration_head.weight.mul_(5.0)
    path = tmp_path_factory.mktemp("kp") / "kp-small.onnx"
    export_kp_gru_onnx(model, path, dataset="h36m", centres=centres, name="kp-small")
    return model, centres, path


def test_export_metadata(small_model):
    model, centres, path = small_model
    m = lt.load(path)
    assert m.dataset == "h36m" and m.fps == 25.0 and m.joints == DATASETS["h36m"].joints
    assert m.info["clusters"] == 24 and m.info["hidden"] == 32 and m.info["observed"] == 7
    assert tuple(m.info["synth_frames"]) == ORIGINAL_SYNTH_FRAMES
    np.testing.assert_array_equal(m.centres, centres.astype(np.float32).astype(np.float64))


def test_rust_sampler_matches_torch_with_the_same_draws(small_model):
    model, centres, path = small_model
    m = lt.load(path)
    past = _motion(140, seed=3)
    fut = m.sample(past, n=16, seconds=5, temperature=0.3, seed=11)
    assert fut.poses.shape == (16, 125, 22, 3) and fut.poses.dtype == np.float32
    tok = m.tokens(past)
    c32 = m.centres
    ref = sample_futures(model, tok["distributions"], tok["durations"], tok["last_pose"], c32, n=16, frames=125,
                         temperature=0.3, uniforms=fut.uniforms)
    for b in range(16):
        np.testing.assert_array_equal(fut.labels[b], ref.labels[b])
        np.testing.assert_array_equal(fut.classes[b], ref.classes[b])
        np.testing.assert_array_equal(fut.durations[b], ref.durations[b])
    np.testing.assert_allclose(fut.poses.reshape(16, 125, 66), ref.poses, atol=1e-4, rtol=0)
    # the draws matter: the futures differ between samples
    assert len({tuple(v) for v in fut.labels}) > 1
    # synthesis: every future covers the horizon, and the first frame leaves the last pose
    assert all(int(d.sum()) >= 125 for d in fut.durations)


def test_synthesis_is_the_original_interpolation(small_model):
    _, centres, path = small_model
    m = lt.load(path)
    past = _motion(120, seed=5)
    fut = m.sample(past, n=3, seconds=2, temperature=0.3, seed=0)
    c = m.centres
    for b in range(3):
        prev = fut.observed["last_pose"].astype(np.float64)
        frames = []
        for lab, d in zip(fut.labels[b], fut.durations[b]):
            for i in range(1, d + 1):
                frames.append(prev + i * (c[lab] - prev) / (d + 1))
            prev = c[lab]
        want = np.asarray(frames[:50])
        np.testing.assert_allclose(fut.poses[b].reshape(50, 66), want, atol=1e-3)
    protocol = lt.protocol_futures(fut)
    assert protocol.shape == (3, 51, 66)
    np.testing.assert_allclose(protocol[:, 0], np.broadcast_to(fut.observed["last_pose"], (3, 66)), atol=1e-3)


def test_seeded_and_deterministic(small_model):
    _, _, path = small_model
    m = lt.load(path)
    past = _motion(130, seed=7)
    a = m.sample(past, n=8, seed=3)
    b = m.sample(past, n=8, seed=3)
    c = m.sample(past, n=8, seed=4)
    np.testing.assert_array_equal(a.poses, b.poses)
    assert any(not np.array_equal(x, y) for x, y in zip(a.labels, c.labels))
    # a sample does not depend on how many are drawn with it
    few = m.sample(past, n=3, seed=3)
    np.testing.assert_array_equal(few.poses, a.poses[:3])


def test_inverse_cdf_draw():
    logits = np.array([0.0, np.log(3.0), 0.0], dtype=np.float32)
    assert [draw(logits, 1.0, u) for u in (0.0, 0.199, 0.201, 0.799, 0.801)] == [0, 0, 1, 1, 2]


def test_bad_input_is_a_clear_error(small_model):
    _, _, path = small_model
    m = lt.load(path)
    past = _motion(100)
    with pytest.raises(ValueError, match="past"):
        m.sample(past[:1])
    bad = past.copy()
    bad[40, 7] = np.nan
    with pytest.raises(ValueError, match="past.*frame 40"):
        m.sample(bad)
    with pytest.raises(ValueError, match="n: must be >= 1"):
        m.sample(past, n=0)
    for seed in (-1, 2**64, 2**70):  # a named ValueError, not an OverflowError from the binding
        with pytest.raises(ValueError, match=r"seed: must be an integer in \[0, 2\*\*64\)"):
            m.sample(past, seed=seed)
    assert m.sample(past, n=1, seed=2**64 - 1).n == 1
    for t in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="temperature"):
            m.sample(past, temperature=t)
    with pytest.raises(ValueError, match="past"):
        m.sample(past[:, :65])
    with pytest.raises(ValueError, match="seconds"):
        m.sample(past, seconds=0.001)
    with pytest.raises(TypeError, match="past"):
        m.sample(np.array([["a"] * 66] * 10))
    with pytest.raises(FileNotFoundError, match="no committed keypose model"):
        lt.load("no-such-model")


@pytest.mark.skipif(not H36M.exists(), reason="needs ../shared/data/h36m")
def test_rust_tokens_match_python_tokens_on_real_data(small_model):
    """The tokens of a real S5 past, full 32-joint skeleton, through Rust (with the shipped
    Human3.6M centres) against humomo.data.keypose_windows.observed_tokens."""
    import warnings

    from humomo.data.h36m import load_h36m

    centres, _ = load_shipped_centres("h36m")
    model = KPGRU(1000, 16, centres=centres).eval()
    path = Path(small_model[2]).with_name("kp-h36m-tokens.onnx")
    export_kp_gru_onnx(model, path, dataset="h36m", centres=centres, name="tokens")
    m = lt.load(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ms = load_h36m(H36M, subjects=("S5",))
    seq = ms[("S5", "walking", 1)]
    for end in (60, 300, 777):
        past = seq[:end]
        got = m.tokens(past)
        want = observed_tokens(past, centres)
        np.testing.assert_array_equal(got["labels"], want.labels)
        np.testing.assert_array_equal(got["durations"], want.durations)
        np.testing.assert_array_equal(got["frames"], want.frames)
        assert got["padded"] == want.padded
        np.testing.assert_allclose(got["distributions"], want.distributions, atol=1e-6)
        np.testing.assert_allclose(got["last_pose"], pose_vectors(past)[-1], atol=1e-9)


@pytest.mark.skipif(not H36M.exists(), reason="needs ../shared/data/h36m")
@pytest.mark.parametrize("scheme", ["naive", "naive-pruned", "every-pose"])
def test_rust_tokens_match_python_tokens_for_the_table_5_6_schemes(small_model, scheme):
    """An export with ``humomo.tokens`` set reads a real past as that scheme's tokens in Rust,
    identically to observed_tokens(..., scheme=...) (Table 5.6's ablations)."""
    import warnings

    from humomo.data.h36m import load_h36m

    centres, _ = load_shipped_centres("h36m")
    model = KPGRU(1000, 16, centres=centres).eval()
    path = Path(small_model[2]).with_name(f"kp-h36m-{scheme}.onnx")
    export_kp_gru_onnx(model, path, dataset="h36m", centres=centres, name=scheme,
                       metadata={"humomo.tokens": scheme, "humomo.token_step": "15"})
    m = lt.load(path)
    assert m.info["tokens"] == scheme
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ms = load_h36m(H36M, subjects=("S5",))
    seq = ms[("S5", "walking", 1)]
    for end in (2, 16, 60, 301, 777):
        past = seq[:end]
        got = m.tokens(past)
        want = observed_tokens(past, centres, scheme=scheme)
        np.testing.assert_array_equal(got["labels"], want.labels)
        np.testing.assert_array_equal(got["durations"], want.durations)
        np.testing.assert_array_equal(got["frames"], want.frames)
        assert got["padded"] == want.padded
        np.testing.assert_allclose(got["distributions"], want.distributions, atol=1e-6)
        if scheme.startswith("naive") and end > 16:
            assert want.frames[-1] == end - 1
            if scheme == "naive":  # the grid runs back from the last frame, 15 frames apart
                np.testing.assert_array_equal(np.diff(want.frames[want.padded:]), 15)
    bad = path.with_name("kp-bad-scheme.onnx")
    export_kp_gru_onnx(model, bad, dataset="h36m", centres=centres, name="bad", metadata={"humomo.tokens": "every-frame"})
    with pytest.raises(ValueError, match="humomo.tokens"):
        lt.load(bad)
    nostep = path.with_name("kp-no-step.onnx")
    export_kp_gru_onnx(model, nostep, dataset="h36m", centres=centres, name="nostep", metadata={"humomo.tokens": "naive"})
    with pytest.raises(ValueError, match="token_step"):
        lt.load(nostep)


def test_candidate_frames_of_each_scheme():
    """Token frames of the Table 5.6 schemes against their definitions, whole and split."""
    from humomo.data.keypose_tokens import candidate_frames, extract_keyposes, tokenize

    x = _motion(100, seed=3)
    np.testing.assert_array_equal(candidate_frames(x), extract_keyposes(x))
    np.testing.assert_array_equal(candidate_frames(x, "naive"), np.arange(0, 100, 15))
    np.testing.assert_array_equal(candidate_frames(x, "naive-pruned", step=7), np.arange(0, 100, 7))
    np.testing.assert_array_equal(candidate_frames(x, "every-pose"), np.arange(100))
    # split at 50: the grid runs through frame 50 (5, 20, 35 | 50, 65, 80, 95)
    np.testing.assert_array_equal(candidate_frames(x, "naive", split_at=50), [5, 20, 35, 50, 65, 80, 95])
    np.testing.assert_array_equal(candidate_frames(x, "every-pose", split_at=50), np.arange(100))
    centres = x[::10]
    naive = tokenize(x, centres, scheme="naive")
    assert len(naive) == naive.unpruned == 7
    np.testing.assert_array_equal(naive.durations[1:], 15)
    every = tokenize(x, centres, scheme="every-pose")
    # every frame labelled by brute force; the kept frames are the two ends of each run of one label
    lab = np.argmin(((x[:, None, :] - centres[None]) ** 2).sum(-1), axis=1)
    ends = np.flatnonzero(np.diff(lab) != 0)
    want = np.unique(np.concatenate([[0, 99], ends, ends + 1]))
    assert 2 < want.size < 100
    np.testing.assert_array_equal(every.frames, want)
    np.testing.assert_array_equal(every.labels, lab[want])
    with pytest.raises(ValueError, match="scheme"):
        candidate_frames(x, "every-frame")
    with pytest.raises(ValueError, match="step"):
        candidate_frames(x, "naive", step=0)


def test_training_windows_rule():
    """Windows of 7 + 12 consecutive keyposes around every keypose with 100 frames before and
    125 after it."""
    g = np.random.default_rng(0)
    seqs = {("a",): _motion(900, seed=1), ("b",): _motion(200, seed=2)}
    centres = np.concatenate([v for v in seqs.values()])[g.choice(1100, 30, replace=False)]
    w = training_windows(seqs, centres, dataset="h36m")
    assert w.index.shape[1] == 19 and len(w) > 0
    from humomo.data.keypose_tokens import tokenize

    tok = tokenize(seqs[("a",)], centres)
    want = [i for i in range(6, len(tok) - 12) if 100 <= tok.frames[i] <= 900 - 125]
    rows = np.flatnonzero(w.sequence == 0)
    np.testing.assert_array_equal(w.frame[rows], tok.frames[want])
    np.testing.assert_array_equal(w.index[rows, 6], want)
    np.testing.assert_array_equal(np.diff(w.index, axis=1), 1)
    d, f, lab = w.batch(rows[:2])
    assert d.shape == (2, 19, 30) and f.shape == lab.shape == (2, 19)
    np.testing.assert_allclose(d.sum(-1), 1.0, atol=1e-5)
    with pytest.raises(ValueError, match="rows"):
        w.batch(np.array([len(w)]))
    with pytest.raises(ValueError, match="no window"):
        training_windows({("c",): _motion(150)}, centres, dataset="h36m")


def test_cli_longterm_writes_the_same_futures(small_model, tmp_path):
    """``humomo longterm`` (Rust CLI) gives the futures of humomo.longterm for the same seed,
    writes the keyposes as JSON, and fails cleanly on bad input without leaving files."""
    import json
    import subprocess
    import sys

    exe = Path(sys.executable).with_name("humomo")
    if not exe.is_file():
        pytest.skip("no humomo console script (install the package with pip)")
    _, _, path = small_model
    past = _motion(150, seed=9)
    np.save(tmp_path / "past.npy", past)
    out, kp = tmp_path / "fut.npy", tmp_path / "kp.json"
    r = subprocess.run([str(exe), "longterm", "--model", str(path), "--input", str(tmp_path / "past.npy"), "--samples", "6",
                        "--seconds", "2", "--seed", "5", "--out", str(out), "--keyposes", str(kp)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["output_shape"] == [6, 50, 22, 3]
    want = lt.load(path).sample(past, n=6, seconds=2, seed=5)
    np.testing.assert_array_equal(np.load(out), want.poses)
    doc = json.loads(kp.read_text())
    assert [s["labels"] for s in doc["samples"]] == [v.tolist() for v in want.labels]
    bad = past.copy()
    bad[3, 3] = np.nan
    np.save(tmp_path / "bad.npy", bad)
    for args, needle in (([str(tmp_path / "bad.npy")], "bad.npy"), ([str(tmp_path / "past.npy"), "--samples", "0"], "--samples"),
                         ([str(tmp_path / "past.npy"), "--temperature", "0"], "--temperature")):
        o = tmp_path / "x.npy"
        r = subprocess.run([str(exe), "longterm", "--model", str(path), "--input", *args, "--out", str(o)],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr, r.stderr
        assert not o.exists()
    # the shipped models are found by name, as the README shows (a CMU-shaped (T, 38, 3) past)
    from humomo.kinematics import CMU_USED_25

    cmu_past = np.zeros((120, 38, 3))
    cmu_past[:, list(CMU_USED_25)] = _motion(120, D=75, seed=4).reshape(120, 25, 3)
    np.save(tmp_path / "cmu_past.npy", cmu_past)
    r = subprocess.run([str(exe), "longterm", "--model", "keypose-cmu", "--input", str(tmp_path / "cmu_past.npy"),
                        "--samples", "3", "--seconds", "1", "--out", str(tmp_path / "c.npy")], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert np.load(tmp_path / "c.npy").shape == (3, 60, 25, 3)


CMU = DATA / "cmu"


@pytest.mark.skipif(not CMU.exists(), reason="needs ../shared/data/cmu")
def test_kp_gru_training_lowers_the_loss_and_resumes_exactly(tmp_path):
    """Real CMU windows: two epochs lower the validation loss from the untrained model's, and
    one epoch + a resumed second equals two uninterrupted epochs, parameter for parameter."""
    from humomo.train.kp_gru import KPGRUTrainConfig, _validate, kp_gru_data, load_kp_gru, train_kp_gru

    cfg = dict(dataset="cmu", epochs=2, hidden_size=16, lr=3e-3, threads=1, progress=False)
    train_kp_gru(CMU, tmp_path / "a", KPGRUTrainConfig(**cfg))
    stop = KPGRUTrainConfig(**cfg, max_minutes=1e-9)  # stops before its first epoch
    res = train_kp_gru(CMU, tmp_path / "b", stop)
    assert res["epochs_done"] == 0 and not res["finished"]
    with pytest.raises(ValueError, match="already holds"):
        train_kp_gru(CMU, tmp_path / "b", KPGRUTrainConfig(**cfg))
    train_kp_gru(CMU, tmp_path / "b", KPGRUTrainConfig(**cfg), resume=True)
    a = torch.load(tmp_path / "a" / "last.pt", weights_only=True)
    b = torch.load(tmp_path / "b" / "last.pt", weights_only=True)
    a_state = a["model"]
    for k, v in a["model"].items():
        torch.testing.assert_close(b["model"][k], v, rtol=0, atol=0)
    with pytest.raises(ValueError, match="configuration differs"):
        train_kp_gru(CMU, tmp_path / "b", KPGRUTrainConfig(**{**cfg, "lr": 1e-4}), resume=True)
    model, meta = load_kp_gru(tmp_path / "a" / "best.pt")
    assert meta["config"]["dataset"] == "cmu" and model.clusters == 100
    final, fmeta = load_kp_gru(tmp_path / "a" / "last.pt")  # the latest epoch's weights
    assert fmeta["epoch"] == 2
    for k, v in a_state.items():
        torch.testing.assert_close(final.state_dict()[k], v, rtol=0, atol=0)
    _, vw, centres, _ = kp_gru_data(CMU, "cmu")
    torch.manual_seed(0)
    fresh = KPGRU(100, 16, centres=centres)
    c = KPGRUTrainConfig(**cfg)
    assert _validate(model, vw, c)["val_loss"] < _validate(fresh, vw, c)["val_loss"]
    assert a["history"][1]["train_loss"] < a["history"][0]["train_loss"]


@pytest.mark.skipif(not CMU.exists(), reason="needs ../shared/data/cmu")
def test_kp_gru_ablation_run_fits_its_centres_and_exports_its_scheme(tmp_path):
    """``--tokens naive-pruned`` (Table 5.6): the run fits its own centres on the training
    sequences' 15-frame grid into the run folder, keeps them in its checkpoint, refuses a resume
    with another scheme, and its export makes the Rust sampler read pasts on that grid."""
    from humomo.data.keypose_tokens import candidate_frames, load_centres, pose_vectors, training_sequences
    from humomo.train.kp_gru import RUN_CENTRES, KPGRUTrainConfig, export_kp_gru, train_kp_gru

    cfg = dict(dataset="cmu", epochs=1, hidden_size=16, lr=3e-3, threads=1, progress=False, tokens="naive-pruned")
    train_kp_gru(CMU, tmp_path / "r", KPGRUTrainConfig(**cfg))
    c, meta = load_centres(tmp_path / "r" / RUN_CENTRES, dataset="cmu")
    assert meta["tokens"] == "naive-pruned" and meta["step"] == 15 and c.shape == (100, 75)
    seqs = training_sequences(CMU, "cmu")
    assert meta["keyposes"] == sum(candidate_frames(pose_vectors(v, "cmu"), "naive").size for v in seqs.values())
    ck = torch.load(tmp_path / "r" / "last.pt", weights_only=True)
    np.testing.assert_array_equal(ck["provenance"]["centres_array"].numpy(), c.astype(np.float32))
    with pytest.raises(ValueError, match="holds naive-pruned centres"):
        train_kp_gru(CMU, tmp_path / "r", KPGRUTrainConfig(**{**cfg, "epochs": 2, "tokens": "naive"}), resume=True)
    onnx_path = export_kp_gru(tmp_path / "r" / "last.pt", tmp_path / "naive.onnx")
    m = lt.load(onnx_path)
    assert m.info["tokens"] == "naive-pruned" and m.info["token_step"] == 15
    np.testing.assert_allclose(m.centres, c, atol=1e-3)  # the run's own centres, not the shipped ones
    past = next(iter(seqs.values()))[:200]
    want = observed_tokens(past, c, scheme="naive-pruned")
    got = m.tokens(past)
    np.testing.assert_array_equal(got["labels"], want.labels)
    np.testing.assert_array_equal(got["frames"], want.frames)
    assert set(np.diff(want.frames[want.padded:]) % 15) <= {0}
    fut = m.sample(past, n=3, seconds=1, seed=0)
    assert np.isfinite(fut.poses).all() and fut.poses.shape[0] == 3


def test_quantized_export_stays_close_to_float32(small_model, tmp_path):
    """The int8 export (dynamic quantization) keeps the contract and metadata, and its logits
    stay within a few per cent of the float32 export's range on the same inputs."""
    import onnxruntime as ort

    model, centres, path = small_model
    q = export_kp_gru_onnx(model, tmp_path / "q.onnx", dataset="h36m", centres=centres, name="q", quantize=True)
    mq = lt.load(q)
    assert mq.info["clusters"] == 24 and mq._s.metadata["humomo.weights"] == "int8-dynamic"
    g = np.random.default_rng(0)
    feed = {"labels": g.dirichlet(np.ones(24), 8).astype(np.float32),
            "durations": g.dirichlet(np.ones(5), 8).astype(np.float32),
            "hidden": g.normal(0, 0.5, (3, 8, 32)).astype(np.float32)}
    a = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).run(None, feed)
    b = ort.InferenceSession(str(q), providers=["CPUExecutionProvider"]).run(None, feed)
    for x, y in zip(a, b):
        assert np.abs(x - y).max() <= 0.05 * (np.abs(x).max() + 1e-6)
    fut = mq.sample(_motion(140, seed=3), n=4, seconds=2, seed=0)
    assert fut.poses.shape == (4, 50, 22, 3) and np.isfinite(fut.poses).all()


@pytest.mark.skipif(not H36M.exists(), reason="needs ../shared/data/h36m")
def test_protocol_windows_and_scoring():
    """The keypose protocol's windows (S5, 32 per subaction, past up to and including the point
    p, target p..p+124), and the scoring: a method that returns the ground truth scores 0, zero
    velocity and a rolled-out predictor are exact at frame 1 (the last observed frame)."""
    from humomo.eval.longterm import (LONGTERM_FRAMES, evaluate_method, predictor_method, protocol_windows,
                                      results_table, validation_windows, zero_velocity_method)

    ws = protocol_windows(H36M, "h36m", actions=["walking", "eating"])
    assert len(ws) == 128 and {w.action for w in ws} == {"walking", "eating"}
    for w in ws[:5]:
        assert w.past.shape[0] == w.point + 1 and w.target.shape == (LONGTERM_FRAMES, 32, 3)
        np.testing.assert_array_equal(w.past[-1], w.target[0])
    sub = ws[::32]
    oracle = evaluate_method("oracle", lambda past: next(w.target for w in sub if w.past is past)[None], sub,
                             progress=False)
    assert np.abs(oracle.mean("mpjpe_ave")).max() < 1e-9
    assert max(oracle.mean("pskl_min").values()) < 1e-12
    zv = evaluate_method("zero-velocity", zero_velocity_method()[0], sub, progress=False)
    tg = evaluate_method("tim-gcn", predictor_method("tim-gcn-h36m-long", "h36m")[0], sub, progress=False)
    for r in (zv, tg):
        curve = r.mean("mpjpe_ave")
        assert curve.shape == (125,) and curve[0] < 1e-3 and curve[124] > 20.0
        assert r.mean("diversity") is None
    text = results_table([zv, tg], dataset="h36m")
    assert "Table 5.3" in text and "| zero-velocity |" in text and "walking" in text
    val = validation_windows(H36M, "h36m")
    assert {w.key[0] for w in val} == {"S11"} and len(val) > 500


@pytest.mark.skipif(not CMU.exists(), reason="needs ../shared/data/cmu")
def test_kp_gru_bf16_training_runs_and_learns(tmp_path):
    """``--bf16`` (autocast on the training steps): finite losses that fall, float32 weights."""
    from humomo.train.kp_gru import KPGRUTrainConfig, train_kp_gru

    train_kp_gru(CMU, tmp_path / "r", KPGRUTrainConfig(dataset="cmu", epochs=2, hidden_size=16, lr=3e-3, threads=1,
                                                        progress=False, bf16=True))
    ck = torch.load(tmp_path / "r" / "last.pt", weights_only=True)
    h = ck["history"]
    assert all(np.isfinite(r["train_loss"]) and np.isfinite(r["val_loss"]) for r in h)
    assert h[1]["train_loss"] < h[0]["train_loss"] and ck["config"]["bf16"] is True
    assert all(v.dtype == torch.float32 for v in ck["model"].values() if v.is_floating_point())


def test_int8_weights_as_uint8_is_exact_where_uint8_by_int8_saturates():
    """A MatMulInteger with int8 weights, rewritten to uint8 (+128, zero points too), gives
    exactly (a - za)(w - zw) in int32, also for products that saturate vpmaddubsw on AVX2."""
    import onnx
    import onnxruntime as ort
    from onnx import TensorProto, helper, numpy_helper

    from humomo.export import int8_weights_as_uint8

    g = np.random.default_rng(0)
    w = g.integers(-128, 128, size=(64, 16)).astype(np.int8)
    w[:, 0] = 127  # pairs of 255 x 127 overflow int16
    a = g.integers(0, 256, size=(5, 64)).astype(np.uint8)
    a[0] = 255
    node = helper.make_node("MatMulInteger", ["a", "w", "za", "zw"], ["y"])
    graph = helper.make_graph(
        [node], "g", [helper.make_tensor_value_info("a", TensorProto.UINT8, [5, 64])],
        [helper.make_tensor_value_info("y", TensorProto.INT32, [5, 16])],
        [numpy_helper.from_array(w, "w"), numpy_helper.from_array(np.array(3, np.uint8), "za"),
         numpy_helper.from_array(np.array(-2, np.int8), "zw")])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    fixed = int8_weights_as_uint8(model.SerializeToString())
    m2 = onnx.load_from_string(fixed)
    assert {t.name: t.data_type for t in m2.graph.initializer} == {"w": TensorProto.UINT8, "za": TensorProto.UINT8,
                                                                   "zw": TensorProto.UINT8}
    want = (a.astype(np.int64) - 3) @ (w.astype(np.int64) + 2)
    got = ort.InferenceSession(fixed, providers=["CPUExecutionProvider"]).run(None, {"a": a})[0]
    np.testing.assert_array_equal(got, want)
