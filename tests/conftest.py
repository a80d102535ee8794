"""Shared fixtures, helpers and hypothesis profile for the humomo test suite."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "humomo",
    deadline=None,
    max_examples=40,
    suppress_health_check=[HealthCheck.too_slow],
    derandomize=True,
)
settings.register_profile("humomo-long", deadline=None, max_examples=500)
# The long fuzzing runs of benches/fuzz_python_entrypoints.py: random (not derandomized), as
# many examples as HUMOMO_FUZZ_EXAMPLES asks, no example database.
settings.register_profile("humomo-fuzz", deadline=None, database=None, suppress_health_check=list(HealthCheck),
                          max_examples=int(os.environ.get("HUMOMO_FUZZ_EXAMPLES", "10000")))
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "humomo"))

#: The real datasets the data tests read (``../shared/data`` beside the repository).
SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def pytest_configure(config: pytest.Config) -> None:
    # Locally the data tests skip when the datasets are absent; under CI that would hide
    # a broken checkout, so a missing data folder fails the run instead.
    if os.environ.get("CI") and not (SHARED_DATA / "MANIFEST.md").exists():
        pytest.exit(f"CI is set but the shared datasets are not at {SHARED_DATA}", returncode=1)


#: The Rust test command of ``make test-rs`` (Makefile). The ``cli_binary`` fixture builds with
#: exactly these arguments: the same packages give the same resolved features, so after
#: ``make test-rs`` nothing is compiled again (``cargo build -p humomo-cli`` would resolve the
#: dependencies' features differently and rebuild about a hundred crates).
CARGO_TEST_RS = ("test", "--workspace", "--exclude", "humomo-py")


#: Test files that take minutes (a clean virtualenv with torch; the README's examples as written).
#: They are collected first so that, under ``make test``'s two pytest-xdist workers
#: (``--dist loadfile``), one worker starts on them while the other runs everything else.
SLOW_FIRST = ("test_readme.py",)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    items.sort(key=lambda item: item.path.name not in SLOW_FIRST)  # stable: order kept otherwise


@pytest.fixture(scope="session")
def cli_binary() -> Path:
    """The standalone ``humomo`` binary (debug build of crates/humomo-cli, built for its
    integration tests in crates/humomo-cli/tests)."""
    import shutil
    import subprocess

    cargo = shutil.which("cargo")
    if cargo is None:
        pytest.skip("cargo is not on PATH")
    root = Path(__file__).resolve().parents[1]
    subprocess.run([cargo, *CARGO_TEST_RS, "--no-run", "--quiet"], cwd=root, check=True, timeout=1800,
                   stdout=subprocess.DEVNULL)
    target = Path(os.environ.get("CARGO_TARGET_DIR") or root / "target")
    if not target.is_absolute():
        target = root / target
    exe = target / "debug" / ("humomo.exe" if os.name == "nt" else "humomo")
    assert exe.is_file(), exe
    return exe


def torch_one_thread():
    """Fixture body: run a test with torch on one thread, restored afterwards."""
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def walking_training_data():
    """Training windows of S1 walking, validation windows of S11 walking (every 20th), 10 -> 10:
    the real data of the training-loop tests (needs torch and the shared Human3.6M release)."""
    from humomo.train import load_training_data

    return load_training_data(SHARED_DATA / "h36m", input_n=10, output_n=10, train_subjects=["S1"],
                              val_subjects=["S11"], actions=["walking"], val_stride=20)


def tiny_train_config(**kw):
    """A one-GC-block TIM-GCN run of 3 epochs x 6 steps of 8 windows, one thread, checkpoints
    every 2 steps; ``kw`` overrides any field."""
    from humomo.train import TrainConfig

    base = dict(model="tim-gcn", model_kwargs={"num_stage": 1}, epochs=3, steps_per_epoch=6, batch_size=8,
                progress=False, threads=1, checkpoint_every=2)
    base.update(kw)
    return TrainConfig(**base)


def quiet(_: str) -> None:
    """A ``log=`` callback that drops the training loop's messages."""


# (n, m) length pairs, including degenerate single-frame sequences.
LENGTHS = [(1, 1), (1, 7), (7, 1), (20, 35), (35, 20)]
DIMS = [1, 3, 66]
BANDS = [0, 1, 5, 50]


def make_pair(n: int, m: int, d: int, seed: int = 0, dtype=np.float64) -> tuple[np.ndarray, np.ndarray]:
    """A reproducible random pair of sequences of shapes (n, d) and (m, d)."""
    rng = np.random.default_rng([seed, n, m, d])
    x = rng.normal(size=(n, d)).astype(dtype)
    y = (rng.normal(size=(m, d)) + 0.3).astype(dtype)
    return x, y


def make_seqs(lengths, d: int, seed: int = 0) -> list[np.ndarray]:
    """A reproducible list of random sequences with the given frame counts."""
    rng = np.random.default_rng([seed, d, len(lengths)])
    return [rng.normal(size=(n, d)) for n in lengths]


def layouts(a: np.ndarray) -> dict[str, np.ndarray]:
    """The same values in C order, F order and as a non-contiguous strided view."""
    big = np.zeros((2 * a.shape[0], 3 * a.shape[1]), dtype=a.dtype)
    big[::2, 1::3] = a
    strided = big[::2, 1::3]
    if a.size > 1:
        assert not strided.flags.c_contiguous and not strided.flags.f_contiguous
    np.testing.assert_array_equal(strided, a)
    reversed_view = np.ascontiguousarray(a[::-1, ::-1])[::-1, ::-1]  # negative strides
    np.testing.assert_array_equal(reversed_view, a)
    return {
        "C": np.ascontiguousarray(a),
        "F": np.asfortranarray(a),
        "strided": strided,
        "negative_strides": reversed_view,
    }
