"""A training run killed with SIGKILL in the middle of an epoch resumes bit-identically.

The run is a separate process (``python -m humomo train shortterm ...`` on real Human3.6M
walking), killed by the operating system's SIGKILL, so nothing in the process gets a chance to
clean up: only what the atomic checkpoints left on disk survives. ``--resume`` then finishes
it, and the final weights, optimiser and scheduler state equal an uninterrupted run's bit for
bit."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

torch = pytest.importorskip("torch")

from conftest import SHARED_DATA  # noqa: E402

H36M = SHARED_DATA / "h36m"
pytestmark = [
    pytest.mark.skipif(not (H36M / "h36m_expmap_25fps.npz").exists(), reason="shared Human3.6M data absent"),
    pytest.mark.skipif(os.name != "posix", reason="SIGKILL is POSIX"),
]

EPOCHS, STEPS, EVERY = 3, 60, 10


def _cmd(out) -> list[str]:
    return [sys.executable, "-m", "humomo", "train", "shortterm", "--model", "tim-gcn", "--data", str(H36M),
            "--actions", "walking", "--num-stage", "1", "--epochs", str(EPOCHS), "--steps-per-epoch", str(STEPS),
            "--batch-size", "8", "--threads", "1", "--checkpoint-every", str(EVERY), "--max-val-windows", "16",
            "--no-eval", "--no-progress", "--seed", "3", "--out", str(out)]


def _position(ck) -> tuple[int, int]:
    """(epochs finished, steps into the next epoch) of a checkpoint."""
    return int(ck["epoch"]), int(ck.get("step", 0) or 0)


def test_sigkill_mid_epoch_then_resume_is_bit_identical(tmp_path):
    ref, run = tmp_path / "ref", tmp_path / "run"
    subprocess.run(_cmd(ref), check=True, capture_output=True, timeout=600)

    p = subprocess.Popen(_cmd(run), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    last = run / "last.pt"
    deadline = time.monotonic() + 300
    try:
        # Wait for the second mid-epoch checkpoint of epoch 2, then kill at once.
        while time.monotonic() < deadline and p.poll() is None:
            if last.exists():
                try:
                    ck = torch.load(last, weights_only=True, map_location="cpu")
                except Exception:  # noqa: BLE001 - being replaced right now (atomic rename): retry
                    ck = None
                if ck is not None and _position(ck) >= (1, 2 * EVERY):
                    break
            time.sleep(0.005)
        assert p.poll() is None, f"the run ended before it could be killed: {p.stderr.read().decode()[-2000:]}"
        os.kill(p.pid, signal.SIGKILL)
        p.wait(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == -signal.SIGKILL
    killed_at = _position(torch.load(last, weights_only=True, map_location="cpu"))
    assert (1, 2 * EVERY) <= killed_at < (EPOCHS, 0), killed_at  # mid-run, mid-epoch

    r = subprocess.run([*_cmd(run), "--resume"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    a = torch.load(ref / "last.pt", weights_only=True, map_location="cpu")
    b = torch.load(last, weights_only=True, map_location="cpu")
    assert a["epoch"] == b["epoch"] == EPOCHS
    for key in ("model", "optimizer", "scheduler"):
        _assert_equal(a[key], b[key], key)
    _assert_equal(torch.load(ref / "best.pt", weights_only=True)["model"], torch.load(run / "best.pt", weights_only=True)["model"], "best")
    # No temporary files are left behind by the kill.
    assert not [f for f in run.iterdir() if f.name.startswith(".") or f.suffix == ".tmp"]


def _assert_equal(a, b, where: str) -> None:
    if isinstance(a, torch.Tensor):
        assert isinstance(b, torch.Tensor) and a.dtype == b.dtype and torch.equal(a, b), where
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            _assert_equal(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_equal(x, y, f"{where}[{i}]")
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"
