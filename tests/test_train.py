"""humomo.train (loop, checkpoints, resume, CLI) and humomo.eval.shortterm on real Human3.6M
data (S1/S11 walking for training, S5 for the test protocols). Tiny models and budgets."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")
from conftest import quiet, tiny_train_config, torch_one_thread, walking_training_data  # noqa: E402

from conftest import SHARED_DATA  # noqa: E402

from humomo.kinematics import H36M_USED_22  # noqa: E402

H36M = SHARED_DATA / "h36m"
pytestmark = pytest.mark.skipif(not (H36M / "h36m_expmap_25fps.npz").exists(), reason="shared Human3.6M data absent")

from humomo.train import (  # noqa: E402
    TrainConfig,
    epoch_order,
    load_checkpoint,
    load_training_data,
    make_windows,
    mpjpe32_torch,
    save_atomic,
    train,
)
from humomo.train.loop import validate  # noqa: E402


_one_thread = pytest.fixture(autouse=True)(torch_one_thread)

@pytest.fixture(scope="module")
def walking():
    return walking_training_data()


tiny = tiny_train_config


def _assert_same_state(a: dict, b: dict, where: str = "") -> None:
    assert a.keys() == b.keys(), where
    for k in a:
        va, vb = a[k], b[k]
        if isinstance(va, torch.Tensor):
            assert torch.equal(va, vb), f"{where}{k}"
        elif isinstance(va, dict):
            _assert_same_state(va, vb, f"{where}{k}.")
        elif isinstance(va, (list, tuple)) and va and isinstance(va[0], dict):
            for i, (x, y) in enumerate(zip(va, vb)):
                _assert_same_state(x, y, f"{where}{k}[{i}].")
        else:
            assert va == vb, f"{where}{k}: {va!r} != {vb!r}"


def _history(rows):
    return [{k: v for k, v in r.items() if k != "seconds"} for r in rows]


# --------------------------------------------------------------------------- data and metrics


def test_windows_gather_equals_slices(walking):
    w = walking.train
    assert w.length == 20 and len(w) == walking.info["train_windows"] > 3000
    from humomo.data import load_h36m

    ms = load_h36m(H36M, subjects=["S1"], actions=["walking"], warn=False)
    seq = ms[("S1", "walking", 1)][:, list(H36M_USED_22)].reshape(-1, 66).astype(np.float32)
    got = w.batch(np.array([0, 5]))
    np.testing.assert_array_equal(got[1].numpy(), seq[5:25])
    # No window straddles two sequences: the last window of sequence 1 ends at its last frame.
    n1 = seq.shape[0] - 20 + 1
    np.testing.assert_array_equal(w.batch(np.array([n1 - 1]))[0].numpy(), seq[-20:])
    assert int(w.starts[n1]) == seq.shape[0]  # the next window starts sequence 2
    with pytest.raises(ValueError, match="expected"):
        make_windows({"x": np.zeros((5, 4, 4, 4))}, 3)


def test_mpjpe32_torch_matches_eval_convention():
    from humomo.data import load_h36m
    from humomo.eval import mpjpe_32

    seq = load_h36m(H36M, subjects=["S11"], actions=["walking"], warn=False)[("S11", "walking", 1)][:30]
    gt22 = seq[:, list(H36M_USED_22)]
    pred = gt22 + np.random.default_rng(0).normal(scale=20.0, size=gt22.shape)
    want = mpjpe_32(pred, seq, per_frame=True)
    got = mpjpe32_torch(torch.tensor(pred.reshape(1, 30, 66)), torch.tensor(gt22.reshape(1, 30, 66))).numpy()
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9)


def test_epoch_order_is_a_function_of_seed_and_epoch():
    a = epoch_order(3, 7, 1000, 20, 16)
    assert a.shape == (20, 16) and len(np.unique(a)) == 320  # no repeats within an epoch
    np.testing.assert_array_equal(a, epoch_order(3, 7, 1000, 20, 16))
    assert not np.array_equal(a, epoch_order(3, 8, 1000, 20, 16))
    assert not np.array_equal(a, epoch_order(4, 7, 1000, 20, 16))
    assert epoch_order(0, 0, 10, 3, 8).shape == (3, 8)  # more than one pass: consecutive permutations


# --------------------------------------------------------------------------- training


def test_short_training_lowers_the_error(tmp_path, walking):
    # 240 steps: over seeds 0-2, the validation gain is 7-8 % (75 steps gave 4-8 %, too close to the bar).
    cfg = tiny(epochs=4, steps_per_epoch=60, batch_size=16, lr=2e-3, checkpoint_every=0)
    torch.manual_seed(cfg.seed)
    before = float(validate(cfg.build_model(), walking.val, 10, 10).mean())
    res = train(cfg, tmp_path / "run", data=walking, log=quiet)
    h = res.history
    assert len(h) == 4
    assert h[-1]["train_loss"] < h[0]["train_loss"]
    # The untrained model is about the zero-velocity baseline (77.5 mm here).
    assert res.best_val < 0.95 * before, (before, [r["val_mean"] for r in h])
    # The log has one row per epoch with the per-horizon validation errors.
    rows = list(csv.DictReader(open(tmp_path / "run" / "log.csv")))
    assert [int(r["epoch"]) for r in rows] == [1, 2, 3, 4]
    assert {"train_loss", "val_80ms", "val_160ms", "val_320ms", "val_400ms", "val_mean", "lr", "seconds"} <= set(rows[0])
    assert float(rows[1]["lr"]) == pytest.approx(2e-3 * 0.96)  # x0.96 before epoch 2, as the original
    # best.pt holds the best epoch; load_checkpoint rebuilds it in eval mode.
    model, meta = load_checkpoint(tmp_path / "run" / "best.pt")
    assert meta["epoch"] == res.best_epoch and not model.training
    assert meta["val"] == pytest.approx(min(r["val_mean"] for r in h))


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory, walking):
    out = tmp_path_factory.mktemp("ref") / "run"
    train(tiny(), out, data=walking, log=quiet)
    return out


class Kill(Exception):
    pass


@pytest.mark.parametrize("kill_at", [(0, 0), (1, 2), (2, 5)])
def test_resume_after_kill_is_bit_identical(tmp_path, walking, uninterrupted, kill_at):
    """Interrupt at (epoch, step): before any mid-epoch checkpoint, just after one, and after the
    last step of the last epoch (before its validation and checkpoint); then resume from
    ``last.pt`` in a fresh model/optimiser. Final and best weights, optimiser and scheduler
    state and the log equal those of the uninterrupted run bit for bit."""
    out = tmp_path / "run"

    def on_step(epoch: int, step: int, loss: float) -> None:
        if (epoch, step) == kill_at:
            raise Kill

    with pytest.raises(Kill):
        train(tiny(), out, data=walking, on_step=on_step, log=quiet)
    torch.manual_seed(12345)  # the resumed run must not depend on the global RNG it inherits
    train(tiny(), out, data=walking, resume=True, log=quiet)
    a = torch.load(uninterrupted / "last.pt", weights_only=True)
    b = torch.load(out / "last.pt", weights_only=True)
    for key in ("model", "optimizer", "scheduler", "rng"):
        _assert_same_state(a[key], b[key], f"{key}.")
    assert a["epoch"] == b["epoch"] == 3 and a["best"] == b["best"]
    assert _history(a["history"]) == _history(b["history"])
    _assert_same_state(torch.load(uninterrupted / "best.pt", weights_only=True)["model"],
                       torch.load(out / "best.pt", weights_only=True)["model"])
    rows = list(csv.DictReader(open(out / "log.csv")))
    assert [int(r["epoch"]) for r in rows] == [1, 2, 3]


def test_resume_rules(tmp_path, walking, uninterrupted):
    with pytest.raises(ValueError, match="already holds a run"):
        train(tiny(), uninterrupted, data=walking, log=quiet)
    with pytest.raises(FileNotFoundError, match="no checkpoint"):
        train(tiny(), tmp_path / "none", data=walking, resume=True, log=quiet)
    with pytest.raises(ValueError, match=r"configuration differs.*lr"):
        train(tiny(lr=1e-3), uninterrupted, data=walking, resume=True, log=quiet)
    # Resuming a finished run with more epochs continues it (epochs may change).
    import shutil

    more = tmp_path / "more"
    shutil.copytree(uninterrupted, more)
    res = train(tiny(epochs=4), more, data=walking, resume=True, log=quiet)
    assert [r["epoch"] for r in res.history] == [1, 2, 3, 4]


def test_checkpoint_write_is_atomic(tmp_path, walking, monkeypatch):
    target = tmp_path / "ck.pt"
    save_atomic({"v": torch.arange(3)}, target)

    def broken(obj, f):
        f.write(b"partial bytes")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        save_atomic({"v": 0}, target, writer=broken)
    assert torch.equal(torch.load(target, weights_only=True)["v"], torch.arange(3))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ck.pt"]  # no temporary file left

    # An interruption inside torch.save during training leaves the previous last.pt intact.
    import humomo.train.loop as loop

    real = torch.save
    calls = {"n": 0}

    def dying_save(obj, f, *a, **k):
        calls["n"] += 1
        if calls["n"] == 3:
            f.write(b"\x00" * 100)
            raise KeyboardInterrupt
        return real(obj, f, *a, **k)

    monkeypatch.setattr(loop.torch, "save", dying_save)
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        train(tiny(), out, data=walking, log=quiet)
    monkeypatch.setattr(loop.torch, "save", real)
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]
    ck = torch.load(out / "last.pt", weights_only=True)
    assert (ck["epoch"], ck["step"]) == (0, 2)  # the checkpoint before the interrupted one
    train(tiny(), out, data=walking, resume=True, log=quiet)


def test_config_errors(tmp_path, walking):
    for kw, msg in [
        (dict(epochs=0), "epochs"),
        (dict(batch_size=-1), "batch_size"),
        (dict(model="rnn"), "unknown model"),
        (dict(lr=0.0), "lr"),
        (dict(steps_per_epoch=0), "steps_per_epoch"),
        (dict(reverse_prob=2.0), "reverse_prob"),
        (dict(model_kwargs={"num_stage": 1, "output_n": 25}), "contradicts"),
    ]:
        with pytest.raises(ValueError, match=msg):
            tiny(**kw)
    with pytest.raises(ValueError, match="windows of 20"):
        train(tiny(output_n=25), tmp_path / "x", data=walking, log=quiet)
    with pytest.raises(ValueError, match="test subject"):
        load_training_data(H36M, input_n=10, output_n=10, train_subjects=["S1", "S5"], actions=["walking"])
    with pytest.raises(FileNotFoundError):
        load_training_data(tmp_path / "nowhere", input_n=10, output_n=10)


def test_simlpe_trains_with_velocity_loss_and_reversal(tmp_path):
    data = load_training_data(H36M, input_n=50, output_n=10, train_subjects=["S1"], val_subjects=["S11"],
                              actions=["walking"], val_stride=50)
    cfg = TrainConfig(model="simlpe", model_kwargs={"num_blocks": 4}, epochs=1, steps_per_epoch=3, batch_size=8,
                      velocity_weight=1.0, reverse_prob=0.5, max_norm=None, progress=False)
    res = train(cfg, tmp_path / "s", data=data, log=quiet)
    assert math.isfinite(res.history[0]["val_mean"])


# --------------------------------------------------------------------------- evaluation


def test_evaluate_callable_matches_manual_mpjpe32():
    from humomo.data import load_h36m, test_windows
    from humomo.eval import mpjpe_32
    from humomo.eval.shortterm import evaluate

    ms = load_h36m(H36M, subjects=["S5"], warn=False)

    def zero_velocity(past: np.ndarray) -> np.ndarray:
        return np.repeat(past[:, -1:], 10, axis=1)

    res = evaluate(zero_velocity, ms, protocol="srnn", input_n=10, output_n=10, name="zero velocity")
    assert res.horizons == (80, 160, 320, 400)
    assert set(res.values) == {"walking", "eating", "smoking", "greeting", "phoning", "posing", "purchases",
                               "sitting", "takingphoto", "walkingdog", "walkingtogether"}
    ws = test_windows(ms, "srnn", input_n=10, output_n=10, actions=["walking"], warn=False)
    # evaluate() feeds float32 (the models' dtype), so the constant pose is the float32 last frame.
    last = [w.input[-1:, list(H36M_USED_22)].astype(np.float32).astype(np.float64) for w in ws.windows]
    manual = np.mean([mpjpe_32(np.repeat(p, 10, 0), w.target, per_frame=True) for p, w in zip(last, ws.windows)],
                     axis=0)
    np.testing.assert_allclose(res.curves["walking"], manual, rtol=1e-12)
    avg = [res.average[h] for h in res.horizons]
    assert avg == sorted(avg)  # a constant pose gets worse with the horizon
    table = res.table()
    assert "zero velocity" in table and "Absent from the data here" in table and "discussion" in table
    assert "TIM-GCN" not in table  # no published reference for a callable
    with pytest.raises(ValueError, match="input_n, output_n"):
        evaluate(zero_velocity, ms)
    with pytest.raises(ValueError, match="returned shape"):
        evaluate(lambda p: p[:, :5], ms, input_n=10, output_n=10)
    with pytest.raises(ValueError, match="protocol: expected one of"):
        evaluate(zero_velocity, ms, protocol="8-windows", input_n=10, output_n=10)
    with pytest.raises(ValueError, match="load_cmu"):  # Human3.6M data under the CMU protocol
        evaluate(zero_velocity, ms, protocol="cmu", input_n=10, output_n=10)


def test_evaluate_model_has_reference_row(uninterrupted):
    from humomo.eval.shortterm import evaluate_checkpoint

    res = evaluate_checkpoint(uninterrupted / "best.pt", H36M, protocol="srnn")
    text = res.table(fmt="text", layout="rows")
    assert "TIM-GCN published" in text and "11.4" in text and "different action set" in text
    assert len(res.windowset) == 88


# --------------------------------------------------------------------------- CLI


def test_cli_train_eval_export(tmp_path, capsys):
    pytest.importorskip("onnxruntime")
    from humomo.export import onnx_metadata
    from humomo.train.__main__ import main

    out = tmp_path / "cli"
    args = ["shortterm", "--model", "tim-gcn", "--data", str(H36M), "--out", str(out), "--actions", "walking",
            "--steps-per-epoch", "2", "--batch-size", "4", "--num-stage", "1",
            "--max-val-windows", "16", "--threads", "1", "--no-progress", "--no-eval"]
    assert main(args + ["--epochs", "1"]) == 0
    assert {"last.pt", "best.pt", "log.csv"} <= {p.name for p in out.iterdir()}
    assert main(args + ["--epochs", "1"]) == 2  # the run exists: refuse without --resume
    assert "already holds a run" in capsys.readouterr().err
    assert main(args + ["--epochs", "2", "--resume"]) == 0  # continue to epoch 2
    assert [r["epoch"] for r in csv.DictReader(open(out / "log.csv"))] == ["1", "2"]
    assert main(["eval", "--checkpoint", str(out / "best.pt"), "--data", str(H36M), "--format", "text"]) == 0
    assert "average (11)" in capsys.readouterr().out
    onnx_path = tmp_path / "m.onnx"
    assert main(["export", "--checkpoint", str(out / "best.pt"), "--out", str(onnx_path), "--name", "cli-test"]) == 0
    assert onnx_metadata(onnx_path)["humomo.name"] == "cli-test"
    assert main(["export", "--checkpoint", str(out / "best.pt"), "--out", str(tmp_path / "b.onnx"),
                 "--max-mb", "0.01"]) == 2
    assert not (tmp_path / "b.onnx").exists()


@pytest.mark.parametrize("argv,msg", [
    (["shortterm", "--model", "tim-gcn", "--data", "/nonexistent", "--out", "{tmp}/a"], "does not exist"),
    (["shortterm", "--model", "tim-gcn", "--data", str(H36M), "--out", "{tmp}/a", "--epochs", "0"], "epochs"),
    (["shortterm", "--model", "dct-gcn", "--data", str(H36M), "--out", "{tmp}/a", "--kernels", "constant"],
     "only for tim-gcn"),
    (["shortterm", "--model", "tim-gcn", "--data", str(H36M), "--out", "{tmp}/a", "--actions", "flying"],
     "unknown action"),
    (["shortterm", "--model", "tim-gcn", "--data", str(H36M), "--out", "{tmp}/a", "--resume"], "no checkpoint"),
    (["eval", "--checkpoint", "{tmp}/missing.pt", "--data", str(H36M)], "does not exist"),
    (["eval", "--checkpoint", "{tmp}/junk.pt", "--data", str(H36M)], "not a readable torch checkpoint"),
    (["export", "--checkpoint", "{tmp}/junk.pt", "--out", "{tmp}/x.onnx"], "not a readable torch checkpoint"),
])
def test_cli_bad_inputs(tmp_path, capsys, argv, msg):
    from humomo.train.__main__ import main

    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    assert main([a.replace("{tmp}", str(tmp_path)) for a in argv]) == 2
    err = capsys.readouterr().err
    assert "error:" in err and msg in err


def test_cli_unknown_model_is_an_argparse_error(capsys):
    from humomo.train.__main__ import main

    with pytest.raises(SystemExit) as e:
        main(["shortterm", "--model", "lstm", "--data", "x", "--out", "y"])
    assert e.value.code == 2
    assert "invalid choice" in capsys.readouterr().err
