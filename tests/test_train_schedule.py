"""Issue 12: annealed learning-rate schedules, bf16 autocast, runs in pieces (``max_minutes``)
and named run folders that the training command continues. Real Human3.6M windows (S1 / S11
walking), tiny models."""

from __future__ import annotations

import csv
import math

import pytest

torch = pytest.importorskip("torch")
from conftest import SHARED_DATA, quiet, tiny_train_config, torch_one_thread, walking_training_data  # noqa: E402

from humomo.train import train  # noqa: E402
from humomo.train.loop import SCHEDULES, LRSchedule, StepDecay  # noqa: E402

H36M = SHARED_DATA / "h36m"
pytestmark = pytest.mark.skipif(not (H36M / "h36m_expmap_25fps.npz").exists(), reason="shared Human3.6M data absent")
_one_thread = pytest.fixture(autouse=True)(torch_one_thread)


@pytest.fixture(scope="module")
def walking():
    return walking_training_data()


tiny = tiny_train_config


# --------------------------------------------------------------------------- the schedules


def test_schedule_factors_by_hand():
    T = 1000
    cos, lin, comp = LRSchedule("cosine", T), LRSchedule("linear", T), LRSchedule("step-compressed", T)
    assert cos(0) == 1.0 and cos(T // 2) == pytest.approx(0.5) and cos(T) == pytest.approx(0.0, abs=1e-15)
    assert cos(T // 4) == pytest.approx(0.5 * (1 + math.cos(math.pi / 4)))
    assert lin(0) == 1.0 and lin(250) == pytest.approx(0.75) and lin(T) == 0.0
    # The recipe's 25 decays of x0.96 (50 epochs, every 2) squeezed into T steps.
    assert comp(0) == 1.0 and comp(T) == pytest.approx(0.96 ** 25) and comp(T // 2) == pytest.approx(0.96 ** 12.5)
    # Past the end the factor stays at its final value (a run never steps beyond T).
    assert lin(2 * T) == 0.0 and comp(2 * T) == pytest.approx(0.96 ** 25)
    warm = LRSchedule("cosine", T, warmup=10)
    assert warm(0) == pytest.approx(0.1 * cos(0)) and warm(4) == pytest.approx(0.5 * cos(4)) and warm(9) == cos(9)
    assert StepDecay(0.96, 2)(0) == 1.0 and StepDecay(0.96, 2)(1) == 0.96
    with pytest.raises(ValueError, match="schedule"):
        LRSchedule("step", T)


def test_schedule_config_errors():
    with pytest.raises(ValueError, match="schedule"):
        tiny(schedule="exponential")
    with pytest.raises(ValueError, match="warmup_steps: only with an annealed"):
        tiny(warmup_steps=5)
    with pytest.raises(ValueError, match="warmup_steps"):
        tiny(schedule="cosine", warmup_steps=-1)
    with pytest.raises(ValueError, match="bf16"):
        tiny(bf16=1)
    assert set(SCHEDULES) == {"step", "step-compressed", "cosine", "linear"}


@pytest.mark.parametrize("kind", ["cosine", "linear", "step-compressed"])
def test_annealed_schedule_is_applied_per_step(tmp_path, walking, kind):
    """The logged learning rate of each epoch is the factor at that epoch's first step; the
    optimiser ends at the factor of step T = epochs x steps (zero for cosine and linear)."""
    cfg = tiny(schedule=kind, warmup_steps=3)
    res = train(cfg, tmp_path / "run", data=walking, log=quiet)
    f = LRSchedule(kind, 18, 3)
    assert [r["lr"] for r in res.history] == pytest.approx([cfg.lr * f(t) for t in (0, 6, 12)])
    last = torch.load(tmp_path / "run" / "last.pt", weights_only=True)
    assert last["optimizer"]["param_groups"][0]["lr"] == pytest.approx(cfg.lr * f(18), abs=1e-12)


def test_annealed_run_may_not_change_its_length(tmp_path, walking):
    out = tmp_path / "run"
    train(tiny(schedule="cosine", epochs=2), out, data=walking, log=quiet)
    with pytest.raises(ValueError, match=r"configuration differs.*epochs"):
        train(tiny(schedule="cosine", epochs=3), out, data=walking, resume=True, log=quiet)


def test_bf16_autocast_trains_and_differs_from_fp32(tmp_path, walking):
    a = train(tiny(epochs=2), tmp_path / "fp32", data=walking, log=quiet)
    b = train(tiny(epochs=2, bf16=True), tmp_path / "bf16", data=walking, log=quiet)
    la = [r["train_loss"] for r in a.history]
    lb = [r["train_loss"] for r in b.history]
    assert all(math.isfinite(v) for v in lb + [r["val_mean"] for r in b.history])
    assert la != lb  # the autocast really ran: rounding to bf16 changes the losses ...
    assert lb == pytest.approx(la, rel=0.05)  # ... but not the training (same batches, same seed)
    for p in b.model.parameters():
        assert p.dtype == torch.float32


# --------------------------------------------------------------------------- pieces


def test_pieces_resume_bit_identically(tmp_path, walking):
    """A run cut into pieces by ``max_minutes`` (here: after every step) and continued each time
    ends with the weights, optimiser, scheduler and log of an uninterrupted run, and its
    checkpoint lists every piece with its span."""
    cfg = tiny(schedule="cosine", warmup_steps=2, epochs=2, steps_per_epoch=3)
    ref = tmp_path / "ref"
    train(cfg, ref, data=walking, log=quiet)
    out = tmp_path / "pieces"
    res = train(cfg, out, data=walking, log=quiet, max_minutes=1e-9)
    assert not res.finished
    n = 1
    while not res.finished:
        res = train(cfg, out, data=walking, resume=True, log=quiet, max_minutes=1e-9)
        n += 1
        assert n < 20
    a = torch.load(ref / "last.pt", weights_only=True)
    b = torch.load(out / "last.pt", weights_only=True)
    for key in ("model", "optimizer", "scheduler"):
        for k, v in a[key].items():
            if isinstance(v, torch.Tensor):
                assert torch.equal(v, b[key][k]), f"{key}.{k}"
    for x, y in zip(a["model"].values(), b["model"].values()):
        assert torch.equal(x, y)
    assert [{k: v for k, v in r.items() if k != "seconds"} for r in a["history"]] == \
        [{k: v for k, v in r.items() if k != "seconds"} for r in b["history"]]
    pieces = b["pieces"]
    assert len(pieces) == n == len(res.pieces)
    assert pieces[0]["from"] == [0, 0] and pieces[-1]["to"] == [2, 0]
    for p, q in zip(pieces, pieces[1:]):
        assert q["from"] == p["to"]  # each piece starts where the last one stopped
    assert all(p["seconds"] > 0 and p["threads"] == 1 and p["cpu"] for p in pieces)
    assert len(a["pieces"]) == 1


def test_max_minutes_must_be_positive(tmp_path, walking):
    with pytest.raises(ValueError, match="max_minutes"):
        train(tiny(), tmp_path / "r", data=walking, log=quiet, max_minutes=0)


# --------------------------------------------------------------------------- named run folders (CLI)


def test_cli_named_run_is_continued_where_it_is_found(tmp_path, monkeypatch, capsys):
    from humomo.train.__main__ import main

    runs = tmp_path / "runs"
    monkeypatch.setenv("HUMOMO_RUNS", str(runs))
    args = ["shortterm", "--model", "tim-gcn", "--data", str(H36M), "--actions", "walking", "--steps-per-epoch", "2",
            "--batch-size", "4", "--num-stage", "1", "--max-val-windows", "16", "--threads", "1", "--no-progress",
            "--no-eval", "--schedule", "linear", "--bf16"]
    assert main(args + ["--epochs", "2", "--max-minutes", "1e-9"]) == 0
    out = capsys.readouterr().out
    run = runs / "tim-gcn-h36m-o10-linear-bf16"
    assert f"run folder: {run}" in out and "not finished" in out
    assert main(args + ["--epochs", "2"]) == 0  # the same command continues the run it finds
    out = capsys.readouterr().out
    assert "(continuing it)" in out and "piece(s)" in out
    assert [r["epoch"] for r in csv.DictReader(open(run / "log.csv"))] == ["1", "2"]
    assert len(torch.load(run / "last.pt", weights_only=True)["pieces"]) == 2
    # An annealed run's length is part of its schedule: extending it is refused, clearly.
    assert main(args + ["--epochs", "3"]) == 2
    assert "epochs" in capsys.readouterr().err
    # --runs-dir and --name choose the folder; --out and --name together are refused.
    assert main(args[:-3] + ["--epochs", "1", "--runs-dir", str(tmp_path / "other"), "--name", "mine"]) == 0
    assert (tmp_path / "other" / "mine" / "best.pt").exists()
    assert main(args + ["--epochs", "1", "--out", str(tmp_path / "x"), "--name", "y"]) == 2
    assert "not both" in capsys.readouterr().err
    assert main(args + ["--epochs", "1", "--name", "../escape"]) == 2
    assert "--name" in capsys.readouterr().err


# --------------------------------------------------------------------------- published tables


def test_published_tables_reproduce_the_thesis_averages():
    """The per-action transcription of Tables 4.2-4.4 averages to the thesis' own "average" rows.
    Every cell and every average is printed to one decimal: the mean of the printed cells is off
    the exact mean by at most 0.05 and the printed average by at most 0.05 more, so a difference
    above 0.1 mm means a mistyped cell."""
    from humomo.eval.published import TABLE_4_2, TABLE_4_3, TABLE_4_4, average_over

    printed = {
        ("4.2", "tim-gcn"): {80: 11.4, 160: 24.3, 320: 50.4, 400: 60.9},
        ("4.2", "dct-gcn"): {80: 12.1, 160: 25.0, 320: 51.0, 400: 61.3},
        ("4.2", "convseq2seq"): {80: 19.6, 160: 37.8, 320: 68.1, 400: 80.2},
        ("4.3", "tim-gcn"): {560: 49.6, 1000: 68.6},
        ("4.3", "dct-gcn"): {560: 50.4, 1000: 71.0},
        ("4.4", "tim-gcn"): {80: 10.8, 160: 19.5, 320: 36.9, 400: 46.2, 1000: 95.7},
        ("4.4", "dct-gcn"): {80: 11.5, 160: 20.4, 320: 37.8, 400: 46.8, 1000: 96.5},
        ("4.4", "convseq2seq"): {80: 12.5, 160: 22.2, 320: 40.7, 400: 49.7, 1000: 84.6},
    }
    tables = {"4.2": TABLE_4_2, "4.3": TABLE_4_3, "4.4": TABLE_4_4}
    assert [len(TABLE_4_2["tim-gcn"]), len(TABLE_4_3["tim-gcn"]), len(TABLE_4_4["tim-gcn"])] == [15, 4, 8]
    for (t, m), want in printed.items():
        got = average_over(t, m, tables[t][m], want)
        for h, v in want.items():
            assert abs(got[h] - v) <= 0.1 + 1e-9, (t, m, h, got[h], v)


def test_published_average_over_present_actions_and_errors():
    from humomo.eval.published import average_over

    assert average_over("4.2", "tim-gcn", ["walking", "smoking"], [80, 400]) == pytest.approx({80: 8.1, 400: 31.6})
    with pytest.raises(ValueError, match="no \\['flying'\\]"):
        average_over("4.2", "tim-gcn", ["walking", "flying"], [80])
    with pytest.raises(ValueError, match="horizons"):
        average_over("4.3", "tim-gcn", ["walking"], [80])
    with pytest.raises(ValueError, match="method"):
        average_over("4.3", "convseq2seq", ["walking"], [560])
    with pytest.raises(ValueError, match="table"):
        average_over("4.9", "tim-gcn", ["walking"], [560])
    with pytest.raises(ValueError, match="none given"):
        average_over("4.2", "tim-gcn", [], [80])
