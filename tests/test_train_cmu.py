"""CMU-Mocap in the learning pipeline: training data (train split at 60 fps, files _5 held out),
the 38-joint validation metric, a short real training run, LTD's test protocol, and the
``python -m humomo train|eval`` front door. Tiny models and budgets on the real release."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")
from conftest import SHARED_DATA, torch_one_thread  # noqa: E402

from humomo.kinematics import CMU_USED_25  # noqa: E402

CMU = SHARED_DATA / "cmu"
H36M = SHARED_DATA / "h36m"
pytestmark = pytest.mark.skipif(not (CMU / "cmu_expmap.npz").exists(), reason="shared CMU-Mocap data absent")

from humomo.train import TrainConfig, load_training_data, mpjpe_full_torch, train  # noqa: E402
from humomo.train.loop import _check_resume, validate  # noqa: E402

_one_thread = pytest.fixture(autouse=True)(torch_one_thread)


@pytest.fixture(scope="module")
def cmu_walking():
    return load_training_data(CMU, input_n=10, output_n=10, dataset="cmu", actions=["walking", "running"],
                              val_stride=5)


def test_cmu_training_data_uses_the_train_split_only(cmu_walking):
    from humomo.data import load_cmu

    d = cmu_walking
    assert d.info["dataset"] == "cmu" and d.info["val_subjects"] == ["train/*_5"]
    assert d.train.frames.shape[1] == 75 and d.val.frames.shape[1] == 75
    keys = set(d.train.keys) | set(d.val.keys)
    assert all(k[0] == "train" for k in keys)  # the test split is never read
    assert {k[2] for k in d.val.keys} == {5} and 5 not in {k[2] for k in d.train.keys}
    # 60 fps (every other row of the 120 Hz release, as LTD), the 25 used joints in index order.
    ms = load_cmu(CMU, step=2, warn=False)
    seq = ms[("train", "walking", 1)][:, list(CMU_USED_25)].reshape(-1, 75).astype(np.float32)
    first = d.train.keys.index(("train", "running", 1))  # sorted keys: running before walking
    assert first == 0
    n_run = sum(ms[k].shape[0] for k in d.train.keys if k[1] == "running")
    w = int(np.searchsorted(d.train.starts.numpy(), n_run))
    np.testing.assert_array_equal(d.train.batch(np.array([w]))[0].numpy(), seq[:20])
    with pytest.raises(ValueError, match="unknown CMU actions"):
        load_training_data(CMU, input_n=10, output_n=10, dataset="cmu", actions=["flying"])
    with pytest.raises(ValueError, match="Human3.6M option"):
        load_training_data(CMU, input_n=10, output_n=10, dataset="cmu", mode="clean")
    with pytest.raises(ValueError, match="dataset"):
        load_training_data(CMU, input_n=10, output_n=10, dataset="amass")


def test_mpjpe_full_torch_matches_the_38_joint_convention():
    from humomo.data import load_cmu
    from humomo.eval import mpjpe_38

    seq = load_cmu(CMU, step=2, warn=False)[("train", "soccer", 2)][:30]
    gt25 = seq[:, list(CMU_USED_25)]
    pred = gt25 + np.random.default_rng(1).normal(scale=15.0, size=gt25.shape)
    want = mpjpe_38(pred, seq, per_frame=True)
    got = mpjpe_full_torch(torch.tensor(pred.reshape(1, 30, 75)), torch.tensor(gt25.reshape(1, 30, 75)), "cmu")
    np.testing.assert_allclose(got.numpy(), want, rtol=1e-12, atol=1e-9)
    with pytest.raises(ValueError, match="joints per frame"):
        mpjpe_full_torch(torch.zeros(1, 2, 66), torch.zeros(1, 2, 66), "cmu")


def test_cmu_training_lowers_the_error(tmp_path, cmu_walking):
    cfg = TrainConfig(model="tim-gcn", dataset="cmu", model_kwargs={"num_stage": 1}, epochs=3, steps_per_epoch=25,
                      batch_size=16, lr=2e-3, progress=False, threads=1)
    torch.manual_seed(cfg.seed)
    model = cfg.build_model()
    assert model.nodes == 75
    before = float(validate(model, cmu_walking.val, 10, 10, dataset="cmu").mean())
    res = train(cfg, tmp_path / "run", data=cmu_walking, log=lambda s: None)
    assert res.history[-1]["train_loss"] < res.history[0]["train_loss"]
    assert res.best_val < 0.95 * before, (before, [r["val_mean"] for r in res.history])
    # The configuration must match the data: CMU windows for an H3.6M model are refused.
    with pytest.raises(ValueError, match="cmu windows for a h36m configuration"):
        train(TrainConfig(model="tim-gcn", epochs=1, steps_per_epoch=1, progress=False), tmp_path / "x",
              data=cmu_walking, log=lambda s: None)


def test_checkpoints_from_before_the_dataset_field_still_resume():
    cfg = TrainConfig(model="tim-gcn", epochs=2)
    saved = cfg.to_dict()
    del saved["dataset"]  # written before CMU support: Human3.6M
    _check_resume(saved, cfg)
    with pytest.raises(ValueError, match="dataset"):
        _check_resume(saved, TrainConfig(model="tim-gcn", epochs=2, dataset="cmu"))


def test_cmu_protocol_evaluation_of_zero_velocity():
    from humomo.data import load_cmu, test_windows
    from humomo.eval import mpjpe_38
    from humomo.eval.shortterm import evaluate

    def zero_velocity(past: np.ndarray) -> np.ndarray:
        return np.repeat(past[:, -1:], 25, axis=1)

    res = evaluate(zero_velocity, CMU, protocol="cmu", input_n=10, output_n=25, name="zero velocity")
    assert res.horizons == (80, 160, 320, 400, 560, 1000)
    # Test files present here: 6 of LTD's 8 actions (basketball_signal, directing_traffic absent).
    assert set(res.values) == {"basketball", "jumping", "running", "soccer", "walking", "washwindow"}
    ms = load_cmu(CMU, step=2, warn=False)
    ws = test_windows(ms, "cmu", input_n=10, output_n=25, actions=["jumping"], warn=False)
    assert len(ws) == 8
    last = [w.input[-1:, list(CMU_USED_25)].astype(np.float32).astype(np.float64) for w in ws.windows]
    manual = np.mean([mpjpe_38(np.repeat(p, 25, 0), w.target, per_frame=True) for p, w in zip(last, ws.windows)],
                     axis=0)
    np.testing.assert_allclose(res.curves["jumping"], manual, rtol=1e-12)
    table = res.table()
    assert "CMU-Mocap test split" in table and "38-joint" in table
    assert "basketball_signal" in table and "absent" in table


def test_humomo_train_and_eval_front_door(tmp_path, capsys):
    """``python -m humomo train shortterm`` / ``eval shortterm`` are the humomo.train commands,
    on CMU, and an exported model evaluates through the Rust runtime."""
    pytest.importorskip("onnxruntime")
    from humomo.__main__ import main
    from humomo.export import onnx_metadata
    from humomo.train.__main__ import main as train_main

    out = tmp_path / "cmu"
    assert main(["train", "shortterm", "--model", "tim-gcn", "--dataset", "cmu", "--data", str(CMU),
                 "--out", str(out), "--output-n", "25", "--actions", "walking,jumping", "--epochs", "1",
                 "--steps-per-epoch", "2", "--batch-size", "4", "--num-stage", "1", "--threads", "1",
                 "--no-progress"]) == 0
    assert (out / "cmu.md").exists() and "CMU-Mocap test split" in (out / "cmu.md").read_text()
    onnx_path = tmp_path / "cmu.onnx"
    assert train_main(["export", "--checkpoint", str(out / "best.pt"), "--out", str(onnx_path)]) == 0
    meta = onnx_metadata(onnx_path)
    assert meta["humomo.joints"] == "25" and meta["humomo.dataset"] == "cmu"
    assert meta["humomo.joint_set"] == "humomo.kinematics.CMU_USED_25"
    # The model card is measured from the file, the run and the data.
    assert train_main(["card", "--model", str(onnx_path), "--run", str(out), "--data", str(CMU)]) == 0
    card = onnx_path.with_suffix(".md").read_text()
    assert "Under-trained CPU model" in card and "2 optimiser steps" in card
    assert "CMU-Mocap test split" in card and "Zero velocity" in card and "--dataset cmu" in card
    parity = float(card.split("max difference ")[1].split(" mm")[0])
    assert parity <= 2.5e-4  # float32: one or two steps of ~1.2e-4 mm for CMU coordinates beyond 1024 mm
    capsys.readouterr()
    assert main(["eval", "shortterm", "--model", str(onnx_path), "--data", str(CMU), "--protocol", "cmu",
                 "--layout", "rows"]) == 0
    onnx_table = capsys.readouterr().out
    assert main(["eval", "shortterm", "--checkpoint", str(out / "best.pt"), "--data", str(CMU), "--protocol", "cmu",
                 "--layout", "rows"]) == 0
    torch_table = capsys.readouterr().out
    # Same numbers through torch and through the Rust runtime (one decimal in the table).
    row = [ln for ln in onnx_table.splitlines() if ln.startswith("| average")][0].split("|")[2:-1]
    row_t = [ln for ln in torch_table.splitlines() if ln.startswith("| average")][0].split("|")[2:-1]
    assert row == row_t and len(row) == 6
    assert "LTD (DCT-GCN) published" in onnx_table
    assert main(["eval", "shortterm", "--model", "no-such-model", "--data", str(CMU)]) == 2
    assert "no model named" in capsys.readouterr().err
    assert main(["eval", "nosuch"]) == 2  # not an eval kind
    with pytest.raises(SystemExit) as e:  # a kind (the keypose protocol), but --data is missing: argparse
        main(["eval", "longterm"])
    assert e.value.code == 2 and "--data" in capsys.readouterr().err
    assert main(["train"]) == 2
