"""EC3D loader: a file generated in the documented format, malicious pickles refused unrun,
malformed files refused with a clear error, and the joint map to the shared joint set."""

from __future__ import annotations

import os
import pickle
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, seed, settings
from hypothesis import strategies as st

from humomo.data import UnsafePickleError, ec3d_to_common, kinect_to_common, load_ec3d, preprocess_repetition
from humomo.data.ec3d import SafeUnpickler, safe_load_pickle
from humomo.data.skeletons import BODY25_JOINTS, BODY25_TO_COMMON, EC3D_USED, KINECT_TO_COMMON

UIPRMD = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "uiprmd" / "uiprmd_kinect_joints.npz"

# (exercise, subject, label, repetition, frames)
SEQS = [("SQUAT", "alice", 1, 1, 7), ("SQUAT", "alice", 4, 1, 5), ("SQUAT", "bob", 1, 2, 6), ("Lunges", "bob", 6, 3, 4), ("Plank", "carl", 8, 1, 3)]


def _ec3d_file(path: Path, *, protocol: int = 4, seed_: int = 0) -> tuple[Path, dict]:
    """A data_3D.pickle in the documented layout: poses (N, 3, 25) float64, labels (N, 5) <U6,
    rows of different sequences interleaved and frames out of order."""
    rng = np.random.default_rng(seed_)
    rows, poses, truth = [], [], {}
    for ex, sub, lab, rep, t in SEQS:
        seq = rng.normal(size=(t, 25, 3))
        truth[(ex, sub, lab, rep)] = seq
        for f in range(t):
            rows.append([ex, sub, str(lab), str(rep), str(100 + f)])
            poses.append(seq[f].T)  # (xyz, joint)
    order = rng.permutation(len(rows))
    data = {"poses": np.array(poses)[order], "labels": np.array(rows, dtype="<U6")[order]}
    assert data["poses"].shape == (sum(s[-1] for s in SEQS), 3, 25) and data["labels"].dtype == np.dtype("<U6")
    path.write_bytes(pickle.dumps(data, protocol=protocol))
    return path, truth


@pytest.mark.parametrize("protocol", [2, 3, 4, 5])
def test_load_generated_file(tmp_path, protocol):
    path, truth = _ec3d_file(tmp_path / "data_3D.pickle", protocol=protocol)
    ds = load_ec3d(path)
    assert len(ds) == len(SEQS) and ds.fps == 30.0 and ds.joint_names == BODY25_JOINTS
    for key, want in truth.items():
        s = ds[key]
        np.testing.assert_array_equal(s.positions, want)
        assert s.positions.shape == (len(want), 25, 3) and s.positions.dtype == np.float64
        assert list(s.frame_ids) == list(range(100, 100 + len(want)))
    assert ds[("SQUAT", "alice", 1, 1)].correct and not ds[("SQUAT", "alice", 4, 1)].correct
    assert ds[("SQUAT", "alice", 4, 1)].label_name == "not low enough"
    assert ds[("Plank", "carl", 8, 1)].label_name == "hunched back"
    assert "Lunges label 6 (knee passes toe): 1" in ds.report()


class _Evil:
    def __init__(self, target: str, marker: Path):
        self.target, self.marker = target, marker

    def __reduce__(self):
        if self.target == "os.system":
            return (os.system, (f"touch {self.marker}",))
        if self.target == "subprocess":
            return (subprocess.call, (["touch", str(self.marker)],))
        if self.target == "eval":
            return (eval, (f"open({str(self.marker)!r}, 'w').close()",))
        raise AssertionError(self.target)


@pytest.mark.parametrize("target, refused", [("os.system", r"(posix|os|nt)\.system"), ("subprocess", r"(subprocess|commands)\.call"), ("eval", r"(builtins|__builtin__)\.eval")])
@pytest.mark.parametrize("protocol", [0, 2, 4, 5])
def test_malicious_pickle_is_refused_without_running(tmp_path, target, refused, protocol):
    marker = tmp_path / "pwned"
    payload = {"poses": np.zeros((2, 3, 25)), "labels": np.array([["SQUAT", "a", "1", "1", "0"]] * 2), "x": _Evil(target, marker)}
    path = tmp_path / "data_3D.pickle"
    path.write_bytes(pickle.dumps(payload, protocol=protocol))
    with pytest.raises(UnsafePickleError, match=rf"{path.name}: refused to load global {refused}"):
        load_ec3d(path)
    assert not marker.exists()
    assert issubclass(UnsafePickleError, ValueError)


def test_hand_written_gadgets_are_refused(tmp_path):
    marker = tmp_path / "pwned"
    gadgets = {
        "getattr": b"cbuiltins\ngetattr\n(cbuiltins\nobject\nS'x'\ntR.",
        "posix": f"cposix\nsystem\n(S'touch {marker}'\ntR.".encode(),
        "numpy.load": b"cnumpy\nload\n(S'/etc/passwd'\ntR.",
        "copyreg": b"ccopyreg\n_reconstructor\n(cbuiltins\nobject\ncbuiltins\nobject\nNtR.",
        "numpy.core.multiarray.nonexistent": b"cnumpy.core.multiarray\nfromfile\n(S'/etc/passwd'\ntR.",
    }
    for name, blob in gadgets.items():
        f = tmp_path / f"{name}.pickle"
        f.write_bytes(blob)
        with pytest.raises(UnsafePickleError, match=f"{f.name}: refused to load global"):
            load_ec3d(f)
    persistent = tmp_path / "pid.pickle"
    persistent.write_bytes(b"P1\n.")
    with pytest.raises(UnsafePickleError, match="persistent id"):
        safe_load_pickle(persistent)
    assert not marker.exists()


def test_allowed_globals_are_only_numpy_and_containers():
    u = SafeUnpickler(__import__("io").BytesIO(b""), name="x")
    mods = {m for m, _ in u._allowed}
    assert mods <= {"numpy", "numpy.core.multiarray", "numpy._core.multiarray", "numpy.core.numeric", "numpy._core.numeric", "builtins", "__builtin__", "_codecs"}
    assert not {n for m, n in u._allowed if m in ("builtins", "__builtin__")} - {"dict", "list", "tuple", "set", "frozenset", "bytearray", "bytes"}


def _dump(tmp_path: Path, obj, name="bad.pickle") -> Path:
    f = tmp_path / name
    f.write_bytes(pickle.dumps(obj))
    return f


def test_malformed_files_are_refused(tmp_path):
    good = {"poses": np.zeros((3, 3, 25)), "labels": np.array([["SQUAT", "a", "1", "1", str(i)] for i in range(3)])}
    cases = [
        ([1, 2, 3], "expected a dict with 'poses' and 'labels', got list"),
        ({"poses": good["poses"]}, r"expected a dict with 'poses' and 'labels', got \['poses'\]"),
        ({**good, "poses": np.zeros((3, 25, 3))}, r"'poses' must be a numeric array \(frames, 3, 25\)"),
        ({**good, "poses": [[0.0]]}, "'poses' must be a numeric array"),
        ({**good, "labels": good["labels"][:2]}, r"'labels' must be a string array \(3, 5\)"),
        ({**good, "poses": np.full((3, 3, 25), np.nan)}, "poses row 0 holds NaN/inf"),
        ({**good, "labels": np.array([["SQUAT", "a", "one", "1", "0"]] * 3)}, "labels row 0: label, repetition and frame must be integers"),
        ({**good, "labels": np.array([["SQUAT", "a", "1", "1", "0"]] * 3)}, r"sequence \('SQUAT', 'a', 1, 1\) repeats frame id 0"),
        ({"poses": np.zeros((0, 3, 25)), "labels": np.zeros((0, 5), dtype="<U6")}, "no frames"),
    ]
    for obj, match in cases:
        with pytest.raises(ValueError, match=match):
            load_ec3d(_dump(tmp_path, obj))
    f = _dump(tmp_path, good, "trunc.pickle")
    f.write_bytes(f.read_bytes()[:-30])
    with pytest.raises(ValueError, match=r"trunc\.pickle: not a readable pickle"):
        load_ec3d(f)
    with pytest.raises(ValueError, match="over the limit of 100 bytes"):
        load_ec3d(_dump(tmp_path, good), max_bytes=100)
    with pytest.raises(FileNotFoundError):
        load_ec3d(tmp_path / "absent.pickle")
    (tmp_path / "text.pickle").write_text("-3.5,85.6,-235.9\n")  # a UI-PRMD text file is not a pickle
    with pytest.raises(ValueError, match="not a readable pickle"):
        load_ec3d(tmp_path / "text.pickle")


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("ec3d_fuzz")


@seed(31337)
@settings(max_examples=120)
@given(blob=st.binary(max_size=300) | st.builds(lambda n, cut: pickle.dumps({"poses": np.zeros((n, 3, 25)), "labels": np.full((n, 5), "1")})[:cut], st.integers(0, 3), st.integers(0, 2000)))
def test_random_bytes_raise_only_value_errors(fuzz_dir, blob):
    f = fuzz_dir / "fuzz.pickle"
    f.write_bytes(blob)
    try:
        load_ec3d(f)
    except (ValueError, OSError):
        pass


def test_joint_map_accepts_body25_and_the_models_19():
    rng = np.random.default_rng(1)
    p = rng.normal(size=(6, 25, 3))
    c = ec3d_to_common(p)
    assert c.shape == (6, 17, 3)
    np.testing.assert_array_equal(c, p[:, list(BODY25_TO_COMMON)])
    np.testing.assert_array_equal(ec3d_to_common(p[:, list(EC3D_USED)]), c)
    with pytest.raises(ValueError, match=r"\(frames, 25, 3\)"):
        ec3d_to_common(p[:, :20])


@pytest.mark.skipif(not UIPRMD.exists(), reason="shared/data/uiprmd not present")
def test_one_preprocessing_serves_both_datasets(tmp_path):
    """A UI-PRMD repetition written as an EC3D file (BODY_25, (frame, xyz, joint), z up) comes back
    through load_ec3d -> ec3d_to_common -> preprocess_repetition(up="+z") equal to the UI-PRMD path."""
    with np.load(UIPRMD) as z:
        n = int(z["seq_len"][0])
        kin = z["joints"][:n].astype(np.float64) * 10.0
    common = kinect_to_common(kin)
    body25 = np.zeros((n, 25, 3))
    body25[:, list(BODY25_TO_COMMON)] = common
    for j in range(25):  # joints with no Kinect analogue: park them on the neck
        if j not in BODY25_TO_COMMON:
            body25[:, j] = common[:, 1]
    z_up = body25 @ np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]).T
    labels = np.array([["SQUAT", "s01", "1", "1", str(f)] for f in range(n)], dtype="<U6")
    f = tmp_path / "data_3D.pickle"
    f.write_bytes(pickle.dumps({"poses": z_up.transpose(0, 2, 1).copy(), "labels": labels}))
    seq = load_ec3d(f)[("SQUAT", "s01", 1, 1)]
    out = preprocess_repetition(ec3d_to_common(seq.positions), "common", up="+z")
    np.testing.assert_allclose(out, preprocess_repetition(common, "common"), atol=1e-8)
    assert len(KINECT_TO_COMMON) == out.shape[1]
