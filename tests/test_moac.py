"""MOAC, the motion-only HCN action classifier of the keypose long-term paper (thesis chapter 5):
architecture, motion input, invariance, accuracy helpers, training, resume and bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from humomo.models.hcn import (  # noqa: E402
    FRAMES,
    HCN,
    check_windows,
    classify,
    fc_input_size,
    moac_windows,
    motion_input,
    topk_accuracy,
)
from humomo.train.moac import (  # noqa: E402
    ACTIONS,
    MOAC_FORMAT,
    MoacConfig,
    MoacData,
    load_moac,
    main,
    make_bank,
    moac_data,
    train_moac,
)

from conftest import torch_one_thread  # noqa: E402

one_thread = pytest.fixture(autouse=True)(torch_one_thread)

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
H36M = DATA / "h36m" / "h36m_expmap_25fps.npz"
CMU = DATA / "cmu" / "cmu_expmap.npz"
needs_h36m = pytest.mark.skipif(not H36M.exists(), reason="shared/data/h36m not present")
needs_cmu = pytest.mark.skipif(not CMU.exists(), reason="shared/data/cmu not present")


def _walk(B: int, T: int, J: int, seed: int = 0) -> torch.Tensor:
    """Random-walk joint trajectories (B, T, J, 3) in mm."""
    g = torch.Generator().manual_seed(seed)
    walk = torch.cumsum(torch.randn((B, T, J, 3), generator=g) * 10.0, dim=1)
    return walk + torch.randn((B, 1, J, 3), generator=g) * 200


# --------------------------------------------------------------------------- architecture


@pytest.mark.parametrize("joints,classes,params", [(22, 15, 2_243_535), (25, 6, 2_239_782)])
def test_output_shapes_and_parameter_counts(joints, classes, params):
    m = HCN(classes, joints)
    assert sum(p.numel() for p in m.parameters()) == params
    assert m.fc_in == 3584 == fc_input_size(125, 32, 64)
    assert m.fc7[0].in_features == 3584 and m.fc8.out_features == classes
    assert m.conv3m[0].in_channels == joints  # joints become channels
    x = _walk(3, FRAMES, joints)
    assert m(x).shape == (3, classes)
    m.eval()
    with torch.no_grad():
        f = m.features(motion_input(x))
    assert f.shape == (3, 3584)  # 256 channels x 7 (125 frames, 4 halvings) x 2 (window 32)
    assert HCN(**m.hparams).hparams == m.hparams


def test_fc_input_size_follows_the_pooled_shape():
    for frames, window, channels in ((125, 32, 64), (64, 16, 8), (50, 48, 16)):
        m = HCN(4, 5, frames, window=window, channels=channels).eval()
        with torch.no_grad():
            f = m.features(motion_input(_walk(2, frames, 5)))
        assert f.shape[1] == m.fc_in == 4 * channels * (window // 16) * (frames // 16)


def test_initialisation_is_glorot_uniform_with_zero_biases():
    m = HCN()
    w = m.conv3m[0].weight  # (32, 22, 3, 3)
    bound = np.sqrt(6.0 / (22 * 9 + 32 * 9))
    w = w.detach()
    assert float(w.abs().max()) <= bound and float(w.abs().max()) > 0.9 * bound
    layers = [mod for mod in m.modules() if isinstance(mod, (torch.nn.Conv2d, torch.nn.Linear))]
    assert len(layers) == 8 and all(float(mod.bias.detach().abs().max()) == 0.0 for mod in layers)


def test_frame_differences_resized_by_hand():
    """T = 5: 4 differences d0..d3 resized to 5 frames (align_corners=False): source positions
    (i + 0.5) * 4 / 5 - 0.5 = -0.1, 0.7, 1.5, 2.3, 3.1, clamped to [0, 3]."""
    x = _walk(2, 5, 3, seed=1).double()
    d = x[:, 1:] - x[:, :-1]  # (B, 4, J, 3)
    want = torch.stack([d[:, 0], 0.3 * d[:, 0] + 0.7 * d[:, 1], 0.5 * d[:, 1] + 0.5 * d[:, 2],
                        0.7 * d[:, 2] + 0.3 * d[:, 3], d[:, 3]], dim=1)  # (B, 5, J, 3)
    got = motion_input(x)  # (B, 3, 5, J)
    assert got.shape == (2, 3, 5, 3)
    torch.testing.assert_close(got, want.permute(0, 3, 1, 2), rtol=0, atol=1e-9)


def test_frame_differences_resized_to_125_frames():
    x = _walk(1, FRAMES, 22, seed=2).double()
    d = (x[:, 1:] - x[:, :-1]).numpy()[0]  # (124, 22, 3)
    src = np.clip((np.arange(FRAMES) + 0.5) * 124 / 125 - 0.5, 0, None)
    i0 = np.floor(src).astype(int)
    i1 = np.minimum(i0 + 1, 123)
    w = (src - i0)[:, None, None]
    want = d[i0] * (1 - w) + d[i1] * w
    got = motion_input(x)[0].permute(1, 2, 0).numpy()
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


def test_constant_offset_does_not_change_the_output_in_eval_mode():
    m = HCN(15, 22).double().eval()
    x = _walk(4, FRAMES, 22, seed=3).double()
    offset = torch.randn((4, 1, 22, 3), dtype=torch.float64) * 500.0  # per window, joint and axis
    with torch.no_grad():
        a, b = m(x), m(x + offset)
        c = m(x + torch.randn(x.shape, dtype=torch.float64) * 20.0)  # per-frame noise does change it
    torch.testing.assert_close(a, b, rtol=1e-9, atol=1e-9)
    assert float((a - c).abs().max()) > 1e-3


def test_eval_mode_is_deterministic_and_per_window():
    m = HCN(6, 25).eval()
    x = _walk(5, FRAMES, 25, seed=4)
    with torch.no_grad():
        full = m(x)
        one = m(x[2:3])
    torch.testing.assert_close(full[2:3], one, rtol=1e-5, atol=1e-5)


# --------------------------------------------------------------------------- helpers


def test_topk_accuracy_by_hand():
    s = torch.tensor([[0.9, 0.05, 0.03, 0.02, 0.001, 0.002],   # label 0: highest
                      [0.1, 0.2, 0.3, 0.4, 0.001, 0.002],      # label 2: 2nd highest
                      [0.5, 0.4, 0.01, 0.02, 0.03, 0.04],      # label 4: 4th highest
                      [0.5, 0.4, 0.05, 0.03, 0.02, 0.001]])    # label 5: 6th
    acc = topk_accuracy(s.log(), np.array([0, 2, 4, 5]))
    assert acc == {1: 0.25, 2: 0.5, 3: 0.5, 5: 0.75}
    lp = s.log()
    lp[3, 5] = -float("inf")  # a zero probability is a valid log-prob
    assert topk_accuracy(lp, [0, 2, 4, 5]) == acc
    assert topk_accuracy(s, torch.tensor([0, 2, 4, 5]), ks=(6,)) == {6: 1.0}


def test_classify_gives_log_probs_batched_and_restores_the_mode():
    m = HCN(15, 22)
    m.train()
    x = _walk(7, FRAMES, 22, seed=5)
    lp = classify(m, x.numpy(), batch_size=3)
    assert lp.shape == (7, 15) and lp.dtype == torch.float32
    torch.testing.assert_close(lp.exp().sum(1), torch.ones(7), rtol=1e-5, atol=1e-5)
    assert m.training
    m.eval()
    with torch.no_grad():
        assert torch.equal(lp.argmax(1), m(x).argmax(1))
    # pose vectors (N, 125, 66) are accepted too
    torch.testing.assert_close(classify(m, x.reshape(7, FRAMES, 66)), lp, rtol=1e-5, atol=1e-5)
    assert classify(m, np.zeros((0, FRAMES, 22, 3), np.float32)).shape == (0, 15)


def test_moac_windows_picks_the_used_joints():
    from humomo.kinematics import CMU_USED_25, H36M_USED_22

    g = np.random.default_rng(0)
    full = g.normal(size=(2, 10, 32, 3))
    full[..., 14, 2] = 10.0  # head above the right foot: no flip
    full[..., 3, 2] = -10.0
    w = moac_windows(full, "h36m")
    assert w.shape == (2, 10, 22, 3) and w.dtype == np.float32
    np.testing.assert_allclose(w, full[:, :, list(H36M_USED_22)].astype(np.float32))
    c = g.normal(size=(1, 4, 38, 3))
    np.testing.assert_allclose(moac_windows(c, "cmu"), c[:, :, list(CMU_USED_25)].astype(np.float32))
    assert moac_windows(w, "h36m").shape == w.shape


# --------------------------------------------------------------------------- bad input


def test_bad_input_raises_naming_the_argument():
    m = HCN(15, 22)
    with pytest.raises(ValueError, match=r"windows: 25 joints; this classifier takes 22"):
        m(torch.zeros(2, FRAMES, 25, 3))
    with pytest.raises(ValueError, match=r"windows: 100 frames; this classifier takes windows of 125"):
        m(torch.zeros(2, 100, 22, 3))
    x = torch.zeros(2, FRAMES, 22, 3)
    x[1, 7, 4, 2] = float("nan")
    with pytest.raises(ValueError, match=r"windows: NaN or infinite value in window 1, frame 7, joint 4"):
        m(x)
    with pytest.raises(ValueError, match=r"windows: expected shape \(batch, 125, 22, 3\)"):
        m(torch.zeros(2, FRAMES, 66))
    with pytest.raises(TypeError, match=r"windows: expected a floating-point tensor"):
        m(torch.zeros(2, FRAMES, 22, 3, dtype=torch.int64))
    with pytest.raises(TypeError, match=r"windows: expected a torch.Tensor"):
        m(np.zeros((2, FRAMES, 22, 3)))
    with pytest.raises(ValueError, match=r"windows: empty batch"):
        check_windows(torch.zeros(0, FRAMES, 22, 3), 22, FRAMES)
    with pytest.raises(ValueError, match=r"windows: NaN"):
        classify(m, np.full((1, FRAMES, 22, 3), np.inf, np.float32))
    with pytest.raises(ValueError, match=r"windows: 20 joints"):
        classify(m, np.zeros((1, FRAMES, 20, 3), np.float32))
    with pytest.raises(TypeError, match=r"model: expected an HCN"):
        classify(torch.nn.Linear(2, 2), x)
    for kw, pat in ((dict(classes=1), "classes"), (dict(joints=0), "joints"), (dict(frames=8), "frames"),
                    (dict(window=8), "window"), (dict(dropout=1.0), "dropout"), (dict(channels=3), "channels")):
        with pytest.raises(ValueError, match=pat):
            HCN(**kw)
    s = torch.zeros(3, 6)
    with pytest.raises(ValueError, match=r"labels: expected class indices in \[0, 6\)"):
        topk_accuracy(s, [0, 1, 6])
    with pytest.raises(ValueError, match=r"labels: expected \(3,\) integers"):
        topk_accuracy(s, [0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match=r"ks: k = 7 exceeds the 6 classes"):
        topk_accuracy(s, [0, 1, 2], ks=(1, 7))
    with pytest.raises(ValueError, match=r"scores: expected a floating-point \(N, classes\)"):
        topk_accuracy(torch.zeros(3), [0, 1, 2])
    with pytest.raises(ValueError, match="dataset"):
        moac_windows(np.zeros((1, 4, 32, 3)), "amass")
    with pytest.raises(ValueError, match=r"positions: expected \(N, frames, 32, 3\)"):
        moac_windows(np.zeros((1, 4, 31, 3)), "h36m")
    for kw, pat in ((dict(dataset="amass"), "dataset"), (dict(stride=0), "stride"), (dict(lr=0.0), "lr"),
                    (dict(aug_prob=1.5), "aug_prob"), (dict(dataset="cmu", mode="clean"), "mode"),
                    (dict(model_kwargs=dict(joints=3)), "model_kwargs")):
        with pytest.raises(ValueError, match=pat):
            MoacConfig(**kw)


# --------------------------------------------------------------------------- training and resume


def _tiny_data(seed: int = 0) -> MoacData:
    """Synthetic CMU-shaped windows (25 joints, 32 frames), 6 classes of distinct speeds."""
    g = np.random.default_rng(seed)
    seqs = {}
    for c, a in enumerate(ACTIONS["cmu"][:4]):
        steps = g.normal(size=(60, 25, 3)) * (5.0 + 10.0 * c)
        seqs[("train", a, 1)] = np.cumsum(steps, axis=0)
    train = make_bank(seqs, "cmu", 4, length=32)
    val = make_bank(seqs, "cmu", 9, length=32)
    return MoacData(train, val, dict(dataset="cmu", train_windows=len(train), val_windows=len(val)))


_TINY = dict(dataset="cmu", epochs=3, batch_size=8, lr=1e-3, stride=4, val_stride=9,
             model_kwargs=dict(frames=32, channels=8, window=16), threads=1, progress=False, checkpoint_every=0)


def _params(model) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in model.state_dict().items()}


def test_resume_is_bit_identical_to_an_uninterrupted_run(tmp_path):
    data = _tiny_data()
    cfg = MoacConfig(**_TINY)
    steps = -(-len(data.train) // cfg.batch_size)
    assert steps >= 3
    quiet = dict(log=lambda s: None, test=False, data=data)
    ref = train_moac(cfg, tmp_path / "ref", **quiet)
    assert ref.status == "finished" and len(ref.history) == 3
    want = _params(load_moac(tmp_path / "ref" / "last.pt")[0])
    # stopped in the middle of epoch 2, then at the end of epoch 2 (an epoch-end checkpoint)
    for name, first in (("mid", steps + 2), ("edge", 2 * steps)):
        r = train_moac(cfg, tmp_path / name, stop_after=first, **quiet)
        assert r.status == "stopped"
        r2 = train_moac(MoacConfig(**_TINY), tmp_path / name, **quiet)
        assert r2.status == "finished"
        got = _params(load_moac(tmp_path / name / "last.pt")[0])
        assert got.keys() == want.keys()
        for k in want:
            assert torch.equal(got[k], want[k]), (name, k)
        def timeless(h):
            return [{k: v for k, v in row.items() if k != "seconds"} for row in h]

        assert timeless(r2.history) == timeless(ref.history)
        assert (tmp_path / name / "best.pt").exists()
    best, meta = load_moac(tmp_path / "ref" / "best.pt")
    assert meta["format"] == MOAC_FORMAT and meta["epoch"] == ref.best_epoch and not best.training


def test_resume_refuses_a_changed_configuration_and_no_resume_refuses_a_run(tmp_path):
    data = _tiny_data()
    quiet = dict(log=lambda s: None, test=False, data=data)
    train_moac(MoacConfig(**_TINY), tmp_path, stop_after=1, **quiet)
    with pytest.raises(ValueError, match=r"resume: the configuration differs.*lr"):
        train_moac(MoacConfig(**(_TINY | dict(lr=5e-4))), tmp_path, **quiet)
    with pytest.raises(ValueError, match=r"already holds a MOAC run"):
        train_moac(MoacConfig(**_TINY), tmp_path, resume=False, **quiet)


@needs_h36m
def test_a_few_steps_on_real_windows_lower_the_loss(tmp_path):
    cfg = MoacConfig(dataset="h36m", stride=60, val_stride=400, threads=1, progress=False, epochs=8, batch_size=16,
                     lr=1e-3, checkpoint_every=0)
    full = moac_data(DATA, cfg)
    assert full.train.frames.shape[1:] == (22, 3)
    # 3 actions of S1..S9, 48 of their windows 180 frames apart: a tiny real subset
    keep = torch.isin(full.train.labels, torch.tensor([0, 5, 9]))  # walking, greeting, sitting
    idx = torch.nonzero(keep)[:, 0][::3][:48]
    sub = MoacData(type(full.train)(full.train.frames, full.train.starts[idx], full.train.labels[idx],
                                    full.train.seq[idx.numpy()], full.train.keys), full.val, full.info)
    x, y = sub.train.batch(torch.arange(len(sub.train))), sub.train.labels

    def loss(model) -> float:
        return float(torch.nn.functional.nll_loss(classify(model, x), y))

    torch.manual_seed(cfg.seed)
    before = loss(cfg.build_model())  # the run's initial weights (same seed)
    r = train_moac(cfg, tmp_path, data=sub, test=False, log=lambda s: None)
    after = loss(load_moac(tmp_path / "last.pt")[0])  # the weights after 8 epochs x 3 steps
    print(f"loss on the subset: {before:.3f} -> {after:.3f}")
    # well below chance (ln 15 = 2.71), not only smaller initial logits
    assert after < 0.6 * np.log(15) and after < before / 5, (before, after)
    assert r.history[-1]["train_loss"] < r.history[0]["train_loss"]


@needs_cmu
def test_command_line_stops_at_max_minutes_and_resumes_to_a_summary(tmp_path, capsys):
    import json

    out = tmp_path / "run"
    args = ["--dataset", "cmu", "--data", str(DATA), "--out", str(out), "--epochs", "1", "--stride", "80",
            "--val-stride", "80", "--test-stride", "80", "--threads", "1", "--no-progress"]
    assert main(args + ["--max-minutes", "0"]) == 0
    assert (out / "last.pt").exists() and not (out / "summary.json").exists()
    assert main(args) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["dataset"] == "cmu" and s["classes"] == list(ACTIONS["cmu"])
    assert s["model"]["fc_in"] == 3584 and s["model"]["hparams"]["joints"] == 25
    assert s["data"]["untrained_classes"] == ["washwindow"]  # train/washwindow_* are not in the release
    # oracle: the 125 future frames of cmu_longterm's 32 windows per present test file
    assert s["oracle"]["protocol"] == "cmu_longterm" and s["oracle"]["windows"] == 128
    assert set(s["oracle"]["per_action"]) == {"basketball", "jumping", "soccer", "washwindow"}
    assert {"top1", "top2", "top3", "top5"} <= set(s["val"]) and "top5" in s["test_all"]
    assert "| oracle | 128 |" in (out / "summary.md").read_text()
    model, meta = load_moac(out / "best.pt")
    assert meta["actions"] == list(ACTIONS["cmu"]) and model.joints == 25
    assert main(args) == 0  # a finished run only reports


def test_command_line_reports_bad_arguments(tmp_path, capsys):
    assert main(["--data", str(tmp_path / "absent"), "--out", str(tmp_path / "o")]) == 2
    assert "--data:" in capsys.readouterr().err
    assert main(["--data", str(tmp_path), "--out", str(tmp_path / "o"), "--stride", "0"]) == 2
    assert "stride: expected an integer >= 1" in capsys.readouterr().err
    assert main(["--dataset", "cmu", "--mode", "clean", "--data", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "mode:" in capsys.readouterr().err


def test_balanced_selection_picks_the_best_mean_per_action_top1(tmp_path):
    r = train_moac(MoacConfig(**(_TINY | dict(select="balanced", epochs=4))), tmp_path, data=_tiny_data(),
                   test=False, log=lambda s: None)
    scores = [row["val_balanced_top1"] for row in r.history]
    assert scores[r.best_epoch - 1] == max(scores)  # (ties go to the lower validation loss)
    v = r.val
    assert v["balanced_top1"] == pytest.approx(np.mean([p["top1"] for p in v["per_action"].values()]))
