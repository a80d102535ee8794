"""The independent judge of exercise-feedback correction success (thesis chapter 6): features,
model, training, and that it never sees corrector outputs or test subjects."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from humomo.data.skeletons import KINECT_PARENTS, get_skeleton  # noqa: E402
from humomo.eval.feedback import class_index  # noqa: E402
from humomo.models.judge import (  # noqa: E402
    ANGLES,
    CHANNELS,
    FRAMES,
    MIN_FRAMES,
    POSE_CHANNELS,
    JudgeTCN,
    judge_features,
    resample,
)
from humomo.train.feedback import prepare_uiprmd, split_subjects  # noqa: E402
from humomo.train.judge import (  # noqa: E402
    JUDGE_FORMAT,
    JudgeConfig,
    judge_data,
    judge_log_probs,
    load_judge,
    train_judge,
)

from conftest import torch_one_thread  # noqa: E402

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "uiprmd"
needs_data = pytest.mark.skipif(not (DATA / "uiprmd_kinect_joints.npz").exists(), reason="shared/data/uiprmd not present")

one_thread = pytest.fixture(autouse=True)(torch_one_thread)

#: Fold 0 (tests s05, s10; validates on s01), restricted to two subjects for speed.
TRAIN, VAL = [2, 3], [1]


def _poses(B=3, T=40, seed=0) -> tuple[torch.Tensor, torch.Tensor]:
    """Smoothly moving random skeletons with the Kinect template's bone lengths, root at 0."""
    sk = get_skeleton("kinect")
    g = np.random.default_rng(seed)
    t = np.linspace(0, 1, T)[None, :, None, None]
    d = g.normal(size=(B, 1, 22, 3)) + 0.4 * np.sin(2 * np.pi * t + g.normal(size=(B, 1, 22, 3)))
    d /= np.linalg.norm(d, axis=3, keepdims=True)
    p = np.zeros((B, T, 22, 3))
    for j in sk.order[1:]:
        p[:, :, j] = p[:, :, sk.parents[j]] + sk.template[j] * d[:, :, j]
    L = torch.tensor([T] + [max(MIN_FRAMES, T - 9 * i) for i in range(1, B)])
    x = torch.tensor(p, dtype=torch.float32)
    x[torch.arange(T)[None, :] >= L[:, None]] = 0.0  # zero-padded
    return x, L


# --------------------------------------------------------------------------- features and model


def test_feature_shapes_and_channels():
    x, L = _poses()
    f = judge_features(x, L)
    assert f.shape == (3, CHANNELS, FRAMES) and CHANNELS == 2 * POSE_CHANNELS == 2 * (3 * 21 + len(ANGLES))
    assert judge_features(x, L, 32).shape == (3, CHANNELS, 32)
    dirs = f[:, : 3 * 21].reshape(3, 21, 3, FRAMES)
    np.testing.assert_allclose(torch.linalg.vector_norm(dirs, dim=2).numpy(), 1.0, atol=1e-5)  # unit vectors
    ang = f[:, 3 * 21: POSE_CHANNELS]
    assert float(ang.min()) >= 0.0 and float(ang.max()) <= np.pi + 1e-6
    centred = f[:, POSE_CHANNELS:]
    np.testing.assert_allclose(centred.numpy(), (f[:, :POSE_CHANNELS] - f[:, :POSE_CHANNELS].mean(2, keepdim=True)).numpy(),
                               atol=1e-6)
    # bone b is parent -> child of the Kinect skeleton: bone 14 is Waist -> Left upper leg (joint 15's parent 14)
    child = [j for j, p in enumerate(KINECT_PARENTS) if p >= 0]
    b = child.index(15)
    v = x[0, 0, 15] - x[0, 0, 14]
    np.testing.assert_allclose(f[0, 3 * b: 3 * b + 3, 0].numpy(), (v / v.norm()).numpy(), atol=1e-5)


def test_features_are_invariant_to_translation_and_bone_lengths():
    x, L = _poses()
    x = x.double()  # float32 would lose the 7 mm neck bone's direction to rounding 500 mm away
    f = judge_features(x, L)
    g = torch.Generator().manual_seed(0)
    shift = torch.randn(3, x.shape[1], 1, 3, generator=g, dtype=x.dtype) * 500.0  # any translation, even per frame
    np.testing.assert_allclose(judge_features(x + shift, L).numpy(), f.numpy(), atol=1e-9)
    sk = get_skeleton("kinect")
    scale = 0.5 + torch.rand(22, generator=g, dtype=x.dtype) * 1.5  # every bone its own factor
    y = torch.zeros_like(x)
    for j in sk.order[1:]:
        par = sk.parents[j]
        y[:, :, j] = y[:, :, par] + scale[j] * (x[:, :, j] - x[:, :, par])
    np.testing.assert_allclose(judge_features(y, L).numpy(), f.numpy(), atol=1e-9)
    # a rotation about the vertical leaves the angles
    c, s = np.cos(0.7), np.sin(0.7)
    R = torch.tensor([[c, 0, s], [0, 1, 0], [-s, 0, c]], dtype=x.dtype)
    fr = judge_features(x @ R.T, L)
    np.testing.assert_allclose(fr[:, 63:POSE_CHANNELS].numpy(), f[:, 63:POSE_CHANNELS].numpy(), atol=1e-9)
    assert not np.allclose(fr[:, :63].numpy(), f[:, :63].numpy(), atol=1e-3)  # the directions turn


def test_each_repetition_is_resampled_from_its_own_length():
    x, L = _poses(B=3, T=50)
    n = int(L[2])
    # the padding is never read: any value there (NaN included) gives the same features
    y = x.clone()
    y[2, n:] = float("nan")
    f = judge_features(x, L)
    np.testing.assert_allclose(judge_features(y, L).numpy(), f.numpy())
    # alone and unpadded, the same repetition gives the same features
    np.testing.assert_allclose(judge_features(x[2:, :n], L[2:]).numpy(), f[2:].numpy(), atol=1e-6)
    # linear interpolation at i (n - 1) / (frames - 1): ends exact, a linear ramp stays linear
    r = resample(x, L, 64)
    assert r.shape == (3, 64, 22, 3)
    torch.testing.assert_close(r[2, 0], x[2, 0])
    torch.testing.assert_close(r[2, -1], x[2, n - 1])
    ramp = torch.arange(50, dtype=torch.float64)[None, :, None].repeat(3, 1, 1)
    got = resample(ramp, L, 16)[:, :, 0]
    want = torch.linspace(0, 1, 16, dtype=torch.float64)[None, :] * (L - 1)[:, None]
    torch.testing.assert_close(got, want)
    # a time crop and a warp keep the ends of the window
    w = resample(ramp, L, 9, start=torch.tensor([2.0, 3.0, 1.5]), stop=torch.tensor([40.0, 20.0, 9.0]),
                 warp=torch.tensor([0.5, -0.5, 0.9]))[:, :, 0]
    torch.testing.assert_close(w[:, 0], torch.tensor([2.0, 3.0, 1.5], dtype=torch.float64))
    torch.testing.assert_close(w[:, -1], torch.tensor([40.0, 20.0, 9.0], dtype=torch.float64))
    assert bool((w.diff(dim=1) > 0).all())  # monotone


def test_model_shapes_parameters_and_reconstruction():
    torch.manual_seed(0)
    m = JudgeTCN().eval()
    assert m.has_classifier and sum(p.numel() for p in m.parameters()) < 150_000
    x, L = _poses()
    lp = m(x, L)
    assert lp.shape == (3, 20)
    np.testing.assert_allclose(lp.exp().sum(1).detach().numpy(), 1.0, rtol=1e-5)
    m2 = JudgeTCN(**m.hparams)
    m2.load_state_dict(m.state_dict())
    torch.testing.assert_close(m2.eval()(x, L), lp)
    # the padding is ignored and a batch gives each repetition its own result
    torch.testing.assert_close(m(x[2:, : int(L[2])], L[2:]), lp[2:], atol=1e-5, rtol=1e-5)
    with pytest.raises(ValueError, match="kernel"):
        JudgeTCN(kernel=4)
    with pytest.raises(ValueError, match="strides"):
        JudgeTCN(widths=(8, 8), strides=(1,))


def test_bad_input_raises_value_error_naming_the_argument():
    m = JudgeTCN().eval()
    x, L = _poses()
    with pytest.raises(ValueError, match=r"positions: expected shape \(batch, frames, 22, 3\)"):
        m(torch.zeros(2, 30, 17, 3))
    with pytest.raises(ValueError, match="positions"):
        m(torch.zeros(2, 30, 66))
    with pytest.raises(ValueError, match=f"positions: 5 frames; a repetition needs at least {MIN_FRAMES}"):
        m(torch.zeros(1, 5, 22, 3))
    with pytest.raises(ValueError, match="lengths: a repetition of 4 frames"):
        m(x, torch.tensor([40, 4, 20]))
    with pytest.raises(ValueError, match="lengths: 41 frames"):
        m(x, torch.tensor([41, 30, 20]))
    with pytest.raises(ValueError, match=r"lengths: expected \(3,\)"):
        m(x, torch.tensor([40, 30]))
    bad = x.clone()
    bad[1, 3, 7, 1] = float("nan")
    with pytest.raises(ValueError, match="positions: NaN or infinite value in repetition 1, frame 3, joint 7"):
        m(bad, L)
    bad = x.clone()
    bad[1, int(L[1]):] = float("inf")  # beyond the length: ignored
    torch.testing.assert_close(m(bad, L), m(x, L))
    with pytest.raises(TypeError, match="positions"):
        m(np.zeros((1, 30, 22, 3)))
    with pytest.raises(ValueError, match="positions"):
        judge_log_probs(m, np.zeros((30, 22, 3)), np.array([30]))


# --------------------------------------------------------------------------- training and independence


@pytest.fixture(scope="module")
def prep():
    if not (DATA / "uiprmd_kinect_joints.npz").exists():
        pytest.skip("shared/data/uiprmd not present")
    # s05 is a test subject of fold 0: present in the prepared data, never to be used by the judge
    return prepare_uiprmd(DATA, movements=[1, 7], subjects=[1, 2, 3, 5])


def _cfg(**kw) -> JudgeConfig:
    base = dict(fold=0, movements=[1, 7], train_subjects=TRAIN, val_subjects=VAL, epochs=6, batch_size=16,
                progress=False)
    return JudgeConfig(**{**base, **kw})


@pytest.fixture(scope="module")
def run(prep, tmp_path_factory):
    """One short judge run on fold 0 (2 training subjects, 6 epochs) with the feedback model's
    forward booby-trapped, every atomic write and every training batch (before augmentation)
    recorded."""
    import humomo.train.judge as tj
    from humomo.models.feedback import FeedbackGCN

    out = tmp_path_factory.mktemp("judge") / "run"
    saved, batches, judge_pt_seen = [], [], []
    real_save, real_augment = tj.save_atomic, tj._augment

    def save(obj, path, **kw):
        saved.append(Path(path).name)
        return real_save(obj, path, **kw)

    def augment(x, L, cfg, g):
        batches.append((x.clone(), L.clone()))
        return real_augment(x, L, cfg, g)

    def trap(self, *a, **k):
        raise AssertionError("the judge's training called FeedbackGCN.forward")

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(FeedbackGCN, "forward", trap)
        mp.setattr(tj, "save_atomic", save)
        mp.setattr(tj, "_augment", augment)
        res = train_judge(prep, 0, out, config=_cfg(), log=lambda s: None,
                          on_epoch=lambda e, r: judge_pt_seen.append((out / "judge.pt").exists()))
    return dict(res=res, out=out, saved=saved, batches=batches, judge_pt_seen=judge_pt_seen)


@needs_data
def test_short_training_lowers_the_loss_and_writes_judge_pt_atomically(run):
    res, out = run["res"], run["out"]
    h = res.history
    assert len(h) == 6 and h[-1]["train_loss"] < 0.8 * h[0]["train_loss"]
    assert res.path == out / "judge.pt" and res.path.is_file()
    assert run["saved"].count("judge.pt") == 1 and run["saved"][-1] == "judge.pt"  # once, at the end, atomically
    assert not any(run["judge_pt_seen"])  # absent while training: its presence means "finished"
    assert not list(out.glob(".*.tmp")) and (out / "last.pt").is_file()
    lines = (out / "log.csv").read_text().splitlines()
    assert lines[0].startswith("epoch,train_loss") and len(lines) == 7
    ckpt = torch.load(res.path, map_location="cpu", weights_only=True)
    assert ckpt["format"] == JUDGE_FORMAT == "humomo-feedback-judge-1"
    assert {"hparams", "state_dict", "config", "provenance"} <= set(ckpt)
    model, meta = load_judge(res.path)
    assert not model.training and meta["epoch"] == res.best_epoch and meta["val"]["acc"] == res.val_acc
    assert 0 < res.best_epoch <= 6 and h[res.best_epoch - 1]["val_acc"] == max(r["val_acc"] for r in h)
    with pytest.raises(ValueError, match="already holds a judge run"):
        train_judge(DATA, 0, out, config=_cfg(), log=lambda s: None)


@needs_data
def test_provenance_names_only_training_subjects_real_repetitions(run, prep):
    prov = run["res"].provenance
    assert prov == load_judge(run["res"].path)[1]["provenance"]
    tr, va, te = split_subjects("cross-subject", 0)
    assert te == (5, 10) and prov["excluded_subjects"] == [5, 10] and prov["fold"] == 0
    assert prov["train_subjects"] == TRAIN and prov["val_subjects"] == VAL
    real = {str(k): k for k in prep.sequences}
    keys = prov["train_keys"]
    assert len(keys) == len(set(keys)) == 2 * 2 * 20
    assert all(k in real for k in keys)  # real repetitions (RepKey strings)
    subj = {real[k].subject for k in keys}
    assert subj == set(TRAIN) and not subj & {*VAL, 5, 10}
    assert sorted(keys) == sorted(str(k) for k in prep.sequences if k.subject in TRAIN)
    assert all(real[k].subject in VAL for k in prov["val_keys"])


@needs_data
def test_training_data_are_the_real_preprocessed_repetitions(run, prep):
    prov = run["res"].provenance
    by_key = {str(k): v for k, v in prep.sequences.items()}

    def digest(a: np.ndarray) -> str:
        return hashlib.sha256(np.ascontiguousarray(a, dtype=np.float32).tobytes()).hexdigest()

    # every batch fed to the augmentation (the only way into the network) is a real repetition
    # of a training key, bit for bit: nothing corrected, nothing of another subject
    real = {digest(by_key[k]): k for k in by_key}
    seen = set()
    for x, L in run["batches"]:
        for i in range(len(L)):
            n = int(L[i])
            assert (x[i, n:] == 0).all()
            k = real.get(digest(x[i, :n].numpy()))
            assert k is not None and k in prov["train_keys"]
            seen.add(k)
    assert seen == set(prov["train_keys"])  # batch 16 divides the 80 repetitions: all of them each epoch
    # the stored fingerprint is that of prepare_uiprmd's positions for those keys
    h = hashlib.sha256()
    for k in prov["train_keys"]:
        h.update(np.ascontiguousarray(by_key[k], dtype=np.float32).tobytes())
    assert prov["train_sha256"] == h.hexdigest()
    # and the labels are those of the keys
    d = judge_data(prep, _cfg())
    assert [str(k) for k in d.train.keys] == prov["train_keys"] and len(d.test) == 0
    assert d.train.labels.tolist() == [class_index(k.movement, k.correct) for k in d.train.keys]


@needs_data
def test_test_subjects_are_never_read(monkeypatch):
    import humomo.data.uiprmd as du

    asked = []
    real = du.load_uiprmd

    def spy(root, *a, subjects=None, **k):
        asked.append(sorted(subjects))
        return real(root, *a, subjects=subjects, **k)

    monkeypatch.setattr(du, "load_uiprmd", spy)
    d = judge_data(DATA, JudgeConfig(fold=0, movements=[7]))
    assert asked == [[1, 2, 3, 4, 6, 7, 8, 9]] and len(d.test) == 0
    assert {k.subject for k in d.train.keys} == {2, 3, 4, 6, 7, 8, 9} and {k.subject for k in d.val.keys} == {1}
    with pytest.raises(ValueError, match="test subjects of cross-subject fold 0"):
        JudgeConfig(fold=0, train_subjects=[2, 5]).subjects()


@needs_data
def test_resume_continues_bit_identically(prep, tmp_path):
    cfg = _cfg(epochs=3)
    ref = train_judge(prep, 0, tmp_path / "a", config=cfg, log=lambda s: None)

    class Stop(Exception):
        pass

    def stop(epoch, row):
        if epoch == 2:
            raise Stop

    with pytest.raises(Stop):
        train_judge(prep, 0, tmp_path / "b", config=cfg, log=lambda s: None, on_epoch=stop)
    assert not (tmp_path / "b" / "judge.pt").exists()
    res = train_judge(prep, 0, tmp_path / "b", config=cfg, resume=True, log=lambda s: None)
    for k, v in ref.model.state_dict().items():
        assert torch.equal(v, res.model.state_dict()[k]), k
    strip = [{k: v for k, v in r.items() if k != "seconds"} for r in res.history]
    assert strip == [{k: v for k, v in r.items() if k != "seconds"} for r in ref.history]
    with pytest.raises(ValueError, match="resume: the configuration differs"):
        train_judge(prep, 0, tmp_path / "b", config=_cfg(epochs=3, lr=0.01), resume=True, log=lambda s: None)


@needs_data
def test_judge_log_probs_and_load_errors(run, prep, tmp_path):
    model, meta = load_judge(run["res"].path)
    d = judge_data(prep, _cfg())
    lp = judge_log_probs(model, d.val.positions, d.val.lengths, batch_size=7)
    assert lp.shape == (40, 20) and lp.dtype == np.float32
    with torch.no_grad():
        want = model(torch.from_numpy(d.val.positions), torch.from_numpy(d.val.lengths)).numpy()
    np.testing.assert_allclose(lp, want, atol=1e-5)
    assert np.mean(lp.argmax(1) == d.val.labels) == pytest.approx(meta["val"]["acc"])
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_judge(tmp_path / "missing.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="not a readable torch checkpoint"):
        load_judge(tmp_path / "junk.pt")
    with pytest.raises(ValueError, match=f"not a {JUDGE_FORMAT} checkpoint"):
        load_judge(run["out"] / "last.pt")  # the resume state is not a judge


@needs_data
def test_command_line(tmp_path, capsys):
    from humomo.cli import _TRAIN_COMMANDS, run_python
    from humomo.train.__main__ import main

    assert "feedback-judge" in _TRAIN_COMMANDS["train"]
    assert main(["feedback-judge", "--data", str(tmp_path / "nope"), "--out", str(tmp_path / "x")]) == 2
    assert "--data" in capsys.readouterr().err
    out = tmp_path / "cli"
    assert run_python("train", ["feedback-judge", "--data", str(DATA), "--fold", "0", "--out", str(out), "--epochs",
                                "1", "--threads", "1", "--no-progress"]) == 0
    _, meta = load_judge(out / "judge.pt")
    assert meta["provenance"]["train_subjects"] == [2, 3, 4, 6, 7, 8, 9] and meta["config"]["epochs"] == 1
    assert main(["feedback-judge", "--data", str(DATA), "--out", str(out)]) == 2  # already there, no --resume
    assert "already holds a judge run" in capsys.readouterr().err
