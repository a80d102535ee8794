"""The one ``humomo`` command line: the console script, ``python -m humomo`` and the standalone
binary parse with the same Rust parser, and ``--help`` lists every subcommand."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SUBCOMMANDS = ("dtw", "data", "activemocap", "predict", "longterm", "demo", "plot", "train", "eval")


def _script() -> Path:
    exe = Path(sys.executable).with_name("humomo")
    if not exe.is_file():
        pytest.skip(f"no humomo console script beside {sys.executable} (install the package with pip)")
    return exe


def run(*args: str, exe: list[str] | None = None, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([*(exe or [str(_script())]), *args], capture_output=True, text=True, timeout=300, **kw)


@pytest.mark.parametrize("face", ["script", "module"])
def test_help_lists_every_subcommand(face):
    exe = [str(_script())] if face == "script" else [sys.executable, "-m", "humomo"]
    r = run("--help", exe=exe)
    assert r.returncode == 0, r.stderr
    listed = {line.split()[0] for line in r.stdout.splitlines() if line.startswith("  ") and line.split()}
    assert set(SUBCOMMANDS) <= listed, r.stdout
    assert run("--version", exe=exe).stdout.startswith("humomo ")


def test_python_subcommands_get_their_own_help_and_errors():
    r = run("plot", "--help")
    assert r.returncode == 0 and "usage: humomo plot" in r.stdout and "skeleton" in r.stdout
    r = run("train", "shortterm", "--help")
    assert r.returncode == 0 and "--epochs" in r.stdout
    r = run("demo", "--frames", "1")
    assert r.returncode == 2 and "--frames" in r.stderr
    r = run("plot", "skeleton")
    assert r.returncode == 2 and "required" in r.stderr


def test_rust_subcommands_and_usage_errors(tmp_path):
    x = np.random.default_rng(0).normal(size=(20, 3))
    np.save(tmp_path / "a.npy", x)
    np.save(tmp_path / "b.npy", x[::-1].copy())
    r = run("dtw", str(tmp_path / "a.npy"), str(tmp_path / "b.npy"), "--band", "3")
    assert r.returncode == 0, r.stderr
    import humomo
    import json

    assert json.loads(r.stdout)["dtw"] == humomo.dtw(x, x[::-1], band=3)
    r = run("nope")
    assert r.returncode == 2 and "unrecognized subcommand" in r.stderr
    r = run("dtw", str(tmp_path / "missing.npy"), str(tmp_path / "b.npy"))
    assert r.returncode == 2 and "missing.npy" in r.stderr and "Traceback" not in r.stderr
    # A .npy whose header promises more data than the file holds: a clear error, no allocation.
    bad = tmp_path / "bad.npy"
    raw = (tmp_path / "a.npy").read_bytes()
    bad.write_bytes(raw[:-8])  # header (20, 3), one value short
    r = run("dtw", str(bad), str(tmp_path / "b.npy"))
    assert r.returncode == 2 and "bad.npy" in r.stderr


def test_predict_finds_committed_models_by_name(tmp_path):
    from humomo import predict

    p = predict.load("tim-gcn-h36m-short")
    past = np.zeros((2, p.input_frames, p.joints, 3), np.float32)
    np.save(tmp_path / "past.npy", past)
    out = tmp_path / "future.npy"
    r = run("predict", "--model", "tim-gcn-h36m-short", "--input", str(tmp_path / "past.npy"), "--horizon", "12", "--out", str(out))
    assert r.returncode == 0, r.stderr
    np.testing.assert_array_equal(np.load(out), p.predict(past, 12))
    r = run("predict", "--model", "no-such-model", "--input", str(tmp_path / "past.npy"), "--out", str(tmp_path / "x.npy"))
    assert r.returncode == 2 and "no-such-model" in r.stderr
    assert not (tmp_path / "x.npy").exists()
    assert not [f for f in tmp_path.iterdir() if f.name.startswith(".")]  # no temporary file left


@pytest.fixture(scope="module")
def standalone(cli_binary) -> Path:
    return cli_binary


def test_standalone_binary_parses_the_same_and_hands_python_commands_on(standalone):
    r = run("--help", exe=[str(standalone)])
    assert r.returncode == 0
    listed = {line.split()[0] for line in r.stdout.splitlines() if line.startswith("  ") and line.split()}
    assert set(SUBCOMMANDS) <= listed
    # Its own demo is the kernel table (no Python).
    r = run("demo", "--frames", "30", exe=[str(standalone)])
    assert r.returncode == 0 and "dtw [m^2]" in r.stdout
    # plot runs through $HUMOMO_PYTHON -m humomo.
    env = {**os.environ, "HUMOMO_PYTHON": sys.executable}
    r = run("plot", "--help", exe=[str(standalone)], env=env)
    assert r.returncode == 0 and "humomo plot [-h] {skeleton,keyposes,clusters,futures,bvh}" in r.stdout
    env["HUMOMO_PYTHON"] = "/nonexistent/python"
    r = run("plot", "--help", exe=[str(standalone)], env=env)
    assert r.returncode == 2 and "HUMOMO_PYTHON" in r.stderr
