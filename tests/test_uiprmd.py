"""UI-PRMD: loader counts on the real release, the text parser's refusals, the preprocessing
invariants, the joint map, and soft-DTW pairing against a brute-force numpy soft-DTW."""

from __future__ import annotations

import gzip
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, seed, settings
from hypothesis import strategies as st

from humomo.data import (
    COMMON_JOINTS,
    DataIntegrityWarning,
    RepKey,
    kinect_to_common,
    load_uiprmd,
    pair_repetitions,
    pair_sequences,
    preprocess_repetition,
    read_kinect_repetition,
    read_uiprmd_text,
)
from humomo.data.skeletons import (
    BODY25_TO_COMMON,
    COMMON_SKELETON,
    KINECT_SKELETON,
    KINECT_TO_COMMON,
    MIN_FRAMES,
    bone_lengths,
    compute_template,
)
from humomo.data.uiprmd import MAX_FILE_BYTES, MOVEMENTS

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "uiprmd"
needs_data = pytest.mark.skipif(not (DATA / "uiprmd_kinect_joints.npz").exists(), reason="shared/data/uiprmd not present")
RAW = DATA / "raw"


@pytest.fixture(scope="module")
def kinect():
    return load_uiprmd(DATA)


def _yaw(deg: float) -> np.ndarray:
    a = math.radians(deg)
    return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])


# --- the loader on the real files -----------------------------------------------------------


@needs_data
def test_kinect_counts_and_metadata(kinect):
    assert len(kinect) == 2000 and kinect.missing == [] and kinect.release_lacks == []
    assert kinect.modality == "kinect" and kinect.units == "mm" and kinect.fps == 30.0
    assert kinect.counts() == {(m, c): 100 for m in range(1, 11) for c in (True, False)}
    for m in range(1, 11):
        for s in range(1, 11):
            for c in (True, False):
                reps = kinect.select(movement=m, subject=s, correct=c)
                assert [r.episode for r in reps] == list(range(1, 11))
    lengths = [r.frames for r in kinect.values()]
    assert sum(lengths) == 151158 and min(lengths) == 28 and max(lengths) == 179
    r = kinect[RepKey(1, 1, 1, True)]
    assert r.label == "correct" and r.movement_name == "Deep squat" and r.angles is None
    assert r.positions.shape == (73, 22, 3) and r.positions.dtype == np.float64
    assert kinect[(1, 1, 1, False)].frames == 84
    # FORMAT.md test vector, row 0 frame 0, in cm -> mm
    np.testing.assert_allclose(r.positions[0, [0, 9, 21]] / 10, [[-3.503, 85.598, -235.882], [45.888, 170.306, -232.030], [-30.547, 3.608, -234.850]], atol=6e-4)
    assert str(r.key) == "cor/m01_s01_e01" and MOVEMENTS[9] == "Standing shoulder scaption"


@needs_data
def test_vicon_counts_report_what_the_release_lacks():
    with pytest.warns(DataIntegrityWarning, match="ABSENT FROM THE RELEASE"):
        v = load_uiprmd(DATA, "vicon")
    assert len(v) == 580 and v.fps == 25.0 and v.parents is None and len(v.joint_names) == 39
    assert v.counts() == {(1, True): 100, (1, False): 100, (3, True): 90, (3, False): 90, (4, True): 100, (4, False): 100}
    assert set(v.release_lacks) == {RepKey(3, 3, e, c) for e in range(1, 11) for c in (True, False)}
    assert len(v.missing) == 7 * 200 + 20  # m02, m05-m10 not in this copy, + m03_s03
    assert "m02 (all 200)" in v.report()
    miss = sum(int(r.missing.sum()) for r in v.values())
    assert miss == 702
    assert all(np.array_equal(np.isnan(r.positions).any(axis=2), r.missing) for r in v.values())


@needs_data
def test_text_release_matches_the_npz(kinect):
    with pytest.warns(DataIntegrityWarning, match="MISSING HERE"):
        txt = load_uiprmd(RAW)
    assert set(txt) == {RepKey(1, 1, 1, True), RepKey(1, 1, 1, False)}
    for k, r in txt.items():
        np.testing.assert_allclose(r.positions, kinect[k].positions, atol=5e-4)  # float32 cm in the npz
        assert r.angles.shape == r.positions.shape and r.fps == 30.0
    vt = load_uiprmd(RAW, "vicon", movements=[1], subjects=[1], warn=False)
    v = load_uiprmd(DATA, "vicon", movements=[1], subjects=[1], warn=False)
    assert vt.fps == 100.0 and vt[(1, 1, 1, True)].frames == 191 and vt[(1, 1, 1, False)].frames == 217
    for k, r in vt.items():
        np.testing.assert_allclose(r.positions[::4], v[k].positions, atol=1e-3)
    pos, ang = read_kinect_repetition(RAW / "kinect" / "m01_s01_e01_positions_inc.txt")
    assert pos.shape == ang.shape == (84, 22, 3)


def _raw_copy(tmp_path: Path, *, index: int | None = None) -> Path:
    d = tmp_path / "Segmented Movements" / "Kinect"
    (d / "Positions").mkdir(parents=True)
    (d / "Angles").mkdir()
    shutil.copy(RAW / "kinect" / "m01_s01_e01_positions.txt", d / "Positions")
    shutil.copy(RAW / "kinect" / "m01_s01_e01_angles.txt", d / "Angles")
    if index is not None:
        entry = {"key": "cor/m01_s01_e01", "frames_30hz": index}
        (tmp_path / "uiprmd_index.json").write_text(json.dumps({"kinect": [entry]}))
    return d


@needs_data
def test_truncated_files_are_refused(tmp_path):
    d = _raw_copy(tmp_path / "a", index=73)
    s = load_uiprmd(tmp_path / "a", movements=[1], subjects=[1], warn=False)  # release layout, sibling Angles
    assert list(s) == [RepKey(1, 1, 1, True)] and s[(1, 1, 1, True)].frames == 73
    pos = d / "Positions" / "m01_s01_e01_positions.txt"
    text = pos.read_bytes()
    pos.write_bytes(text[: len(text) // 2])  # cut inside a line
    with pytest.raises(ValueError, match=r"m01_s01_e01_positions\.txt:37: expected 66 comma-separated values"):
        load_uiprmd(tmp_path / "a", warn=False)
    pos.write_bytes(b"".join(text.splitlines(keepends=True)[:70]))  # cut at a line end: the angles disagree
    with pytest.raises(ValueError, match="70 rows but .*angles.txt has 73"):
        load_uiprmd(tmp_path / "a", warn=False)
    ang = d / "Angles" / "m01_s01_e01_angles.txt"
    ang.write_bytes(b"".join(ang.read_bytes().splitlines(keepends=True)[:70]))  # both cut: the index knows
    with pytest.raises(ValueError, match="70 frames, but the release index says 73"):
        load_uiprmd(tmp_path / "a", warn=False)
    d = _raw_copy(tmp_path / "b")
    (d / "Angles" / "m01_s01_e01_angles.txt").unlink()
    with pytest.raises(FileNotFoundError, match="no matching _angles file"):
        load_uiprmd(tmp_path / "b", warn=False)
    # gzipped text as in the source repository, and a truncated gzip
    d = _raw_copy(tmp_path / "c")
    for f in (d / "Positions" / "m01_s01_e01_positions.txt", d / "Angles" / "m01_s01_e01_angles.txt"):
        f.with_name(f.name + ".gz").write_bytes(gzip.compress(f.read_bytes()))
        f.unlink()
    s = load_uiprmd(tmp_path / "c", movements=[1], subjects=[1], warn=False)
    assert s[(1, 1, 1, True)].frames == 73
    gz = d / "Positions" / "m01_s01_e01_positions.txt.gz"
    gz.write_bytes(gz.read_bytes()[:-40])
    with pytest.raises(ValueError, match="positions.txt.gz: unreadable"):
        load_uiprmd(tmp_path / "c", warn=False)


@needs_data
def test_files_that_are_not_repetitions(tmp_path):
    with pytest.raises(ValueError, match="no 'joints' array"):
        load_uiprmd(DATA / "uiprmd_vicon_markers_m01m03m04_25hz.npz")
    h36m = DATA.parent / "h36m" / "h36m_expmap_25fps.npz"
    if h36m.exists():
        with pytest.raises(ValueError, match="no 'joints' array"):
            load_uiprmd(h36m)
    (tmp_path / "fake.npz").write_bytes(b"PK\x03\x04 not a zip")
    with pytest.raises(ValueError, match=r"fake\.npz: not a readable npz"):
        load_uiprmd(tmp_path / "fake.npz")
    np.savez(tmp_path / "partial.npz", joints=np.zeros((3, 22, 3)))
    with pytest.raises(ValueError, match=r"partial\.npz: lacks \['correct'"):
        load_uiprmd(tmp_path / "partial.npz")
    with pytest.raises(FileNotFoundError, match="no uiprmd_kinect_joints.npz and no kinect"):
        load_uiprmd(tmp_path)
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(ValueError, match="is a file but not an npz"):
        load_uiprmd(tmp_path / "notes.txt")
    # a Vicon file under a name the Kinect reader takes: 117 columns, not 66
    d = tmp_path / "mixed"
    d.mkdir()
    shutil.copy(RAW / "vicon" / "m01_s01_e01_positions.txt", d / "m01_s01_e01_positions.txt")
    shutil.copy(RAW / "vicon" / "m01_s01_e01_positions.txt", d / "m01_s01_e01_angles.txt")
    with pytest.raises(ValueError, match=r"m01_s01_e01_positions\.txt:1: expected 66 comma-separated values, got 117"):
        load_uiprmd(d, warn=False)
    with pytest.raises(ValueError, match="modality"):
        load_uiprmd(DATA, "mocap")
    with pytest.raises(ValueError, match="subjects"):
        load_uiprmd(DATA, subjects=[11])


# --- the parser on bad input (no data needed) --------------------------------------------------


@pytest.mark.parametrize(
    "content, match",
    [
        (b"", r"bad\.txt:1: no data rows \(empty file\)"),
        (b"\n\n  \n", r"bad\.txt:1: no data rows"),
        (b"1,2,3\n4,5\n", r"bad\.txt:2: expected 3 comma-separated values, got 2"),
        (b"1,2,3\n4,5,6,7\n", r"bad\.txt:2: expected 3 comma-separated values, got 4"),
        (b"1,2,3\n4,x,6\n", r"bad\.txt:2: value 2 is not a decimal number: 'x'"),
        (b"1,2,3\n4,nan,6\n", r"bad\.txt:2: value 2 is not a decimal number: 'nan'"),
        (b"1,2,3\n\n4,5,inf\n", r"bad\.txt:3: value 3 is not a decimal number: 'inf'"),
        (b"1,2,3\n4,5,1e999\n", r"bad\.txt:2: value out of range"),
        (b"1,2,3\n4,1_0,6\n", r"bad\.txt:2: value 2 is not a decimal number"),
        (b"1,2,3\n4,0x1,6\n", r"bad\.txt:2: value 2 is not a decimal number"),
        (b"1,2,3\n\x89PNG\x00\xff\n", r"bad\.txt:2: not a text file"),
        (b"1,2,3,\n", r"bad\.txt:1: expected 3 comma-separated values, got 4"),
    ],
)
def test_parser_refuses_malformed_text(tmp_path, content, match):
    f = tmp_path / "bad.txt"
    f.write_bytes(content)
    with pytest.raises(ValueError, match=match):
        read_uiprmd_text(f, 3)


def test_parser_reads_good_text_and_checks_sizes(tmp_path):
    f = tmp_path / "ok.txt"
    f.write_bytes(b"1.5,-2,3e2\r\n\n.5, +4.,6\n")
    np.testing.assert_array_equal(read_uiprmd_text(f, 3), [[1.5, -2, 300], [0.5, 4, 6]])
    with pytest.raises(ValueError, match=r"ok\.txt: 23 bytes, over the limit of 10 bytes"):
        read_uiprmd_text(f, 3, max_bytes=10)
    gz = tmp_path / "bomb.txt.gz"
    gz.write_bytes(gzip.compress(b"1,2,3\n" * 1000))
    with pytest.raises(ValueError, match="more than the limit of 100 bytes .* once decompressed"):
        read_uiprmd_text(gz, 3, max_bytes=100)
    with pytest.raises(FileNotFoundError, match="no such file"):
        read_uiprmd_text(tmp_path / "absent.txt", 3)
    with pytest.raises(ValueError, match="not a regular file"):
        read_uiprmd_text(tmp_path, 3)
    assert MAX_FILE_BYTES == 1 << 30


def test_parser_honours_the_memory_budget(tmp_path):
    import humomo

    f = tmp_path / "ok.txt"
    f.write_bytes(b"1,2,3\n" * 50)  # 300 bytes
    humomo.set_memory_limit(1000)
    try:
        with pytest.raises(MemoryError, match=r"ok\.txt: parsing 300 bytes needs about 1200 bytes, over the memory budget of 1000"):
            read_uiprmd_text(f, 3)
        gz = tmp_path / "ok.txt.gz"
        gz.write_bytes(gzip.compress(f.read_bytes()))
        with pytest.raises(MemoryError, match="over the memory budget"):
            read_uiprmd_text(gz, 3)
    finally:
        humomo.set_memory_limit(None)
    assert read_uiprmd_text(f, 3).shape == (50, 3)


ALPHABET = "0123456789,,,.-+eE \n\r\tnaif_x\x00\xe9"


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


@seed(20231)
@settings(max_examples=150)
@given(text=st.text(alphabet=ALPHABET, max_size=400) | st.binary(max_size=200).map(lambda b: b.decode("latin-1")), columns=st.sampled_from([1, 2, 3, 66]))
def test_parser_fuzz_raises_only_value_errors(fuzz_dir, text, columns):
    f = fuzz_dir / "fuzz.txt"
    f.write_bytes(text.encode("utf-8"))
    try:
        a = read_uiprmd_text(f, columns)
    except (ValueError, OSError):
        return
    assert a.ndim == 2 and a.shape[1] == columns and a.shape[0] >= 1 and np.isfinite(a).all()


# --- preprocessing ---------------------------------------------------------------------------


@needs_data
def test_template_constants_follow_the_rule(kinect):
    seqs = [r.positions for r in kinect.values()]
    np.testing.assert_allclose(compute_template(seqs, "kinect"), KINECT_SKELETON.template, atol=0.051)
    np.testing.assert_allclose(compute_template([kinect_to_common(s) for s in seqs], "common"), COMMON_SKELETON.template, atol=0.051)


def _check_invariants(out: np.ndarray, sk) -> None:
    np.testing.assert_allclose(bone_lengths(out, sk), np.broadcast_to(sk.template, out.shape[:2]), rtol=1e-10, atol=1e-9)
    assert np.all(out[:, sk.root] == 0.0)
    hip = (out[:, sk.left_hip] - out[:, sk.right_hip]).mean(axis=0)
    assert hip[0] > 0 and abs(hip[2]) < 1e-9 * abs(hip[0])  # subject's left = +x, facing +z
    toes = out[:, [sk.left_toe, sk.right_toe], 2] - out[:, [sk.left_ankle, sk.right_ankle], 2]
    assert np.median(toes) > 0


@needs_data
@pytest.mark.parametrize("joints", ["kinect", "common"])
def test_preprocessing_invariants_on_real_data(kinect, joints):
    sk = KINECT_SKELETON if joints == "kinect" else COMMON_SKELETON
    for r in list(kinect.values())[::20]:
        p = r.positions if joints == "kinect" else kinect_to_common(r.positions)
        out = preprocess_repetition(p, joints)
        assert out.shape == p.shape and out.dtype == np.float64
        _check_invariants(out, sk)
        head = out[:, sk.joints.index("Neck")]
        assert np.median(head[:, 1]) > 300  # y is up: the neck sits well above the hip


@needs_data
def test_preprocessing_removes_position_heading_units_and_axes(kinect):
    p = kinect[(3, 4, 2, False)].positions  # an inline lunge, filmed at an angle
    ref = preprocess_repetition(p)
    moved = p @ _yaw(137.0).T + np.array([500.0, -20.0, 3000.0])
    np.testing.assert_allclose(preprocess_repetition(moved), ref, atol=1e-8)
    np.testing.assert_allclose(preprocess_repetition(p / 10.0), ref, atol=1e-8)  # cm in, mm out
    z_up = p @ np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]).T  # y -> z
    np.testing.assert_allclose(preprocess_repetition(z_up, up="+z"), ref, atol=1e-8)
    np.testing.assert_allclose(preprocess_repetition(p.reshape(len(p), 66)), ref)
    # already-normalised input: the transform undoes exactly when nothing else changed
    out, tr = preprocess_repetition(moved, median_window=1, return_transform=True)
    again, tr2 = preprocess_repetition(tr.undo(out), median_window=1, return_transform=True)
    np.testing.assert_allclose(tr2.undo(again), tr.undo(out), atol=1e-8)
    # one rotation per repetition: a trunk twist within it survives
    twist = kinect[(8, 1, 1, True)].positions
    o = preprocess_repetition(twist)
    ang = np.degrees(np.arctan2(o[:, 14, 2] - o[:, 18, 2], o[:, 14, 0] - o[:, 18, 0]))
    assert np.ptp(ang) > 0.5


@needs_data
def test_preprocessing_bad_input(kinect):
    p = kinect[(1, 1, 1, True)].positions
    with pytest.raises(ValueError, match=r"expected shape \(frames, 22, 3\) or \(frames, 66\), got \(73, 21, 3\)"):
        preprocess_repetition(p[:, :21])
    with pytest.raises(ValueError, match=f"5 frames; a repetition needs at least {MIN_FRAMES}"):
        preprocess_repetition(p[:5])
    bad = p.copy()
    bad[7, 3, 1] = np.nan
    with pytest.raises(ValueError, match="NaN or infinite value at frame 7, joint 3"):
        preprocess_repetition(bad)
    bad[7, 3, 1] = np.inf
    with pytest.raises(ValueError, match="frame 7, joint 3"):
        preprocess_repetition(bad)
    with pytest.raises(TypeError, match="numeric"):
        preprocess_repetition(np.full((20, 22, 3), "a"))
    with pytest.raises(ValueError, match="no facing direction"):
        preprocess_repetition(np.zeros((20, 22, 3)))
    hips_only = np.zeros((20, 22, 3))
    hips_only[:, 14, 0], hips_only[:, 18, 0] = 80.0, -80.0
    with pytest.raises(ValueError, match="bone Waist -> Spine has zero length in every frame"):
        preprocess_repetition(hips_only)
    mirrored = p * np.array([-1.0, 1, 1])  # a left-handed frame (or left/right swapped)
    with pytest.raises(ValueError, match="toes point backward"):
        preprocess_repetition(mirrored)
    with pytest.raises(ValueError, match="skeleton"):
        preprocess_repetition(p, "smpl")
    with pytest.raises(ValueError, match="up"):
        preprocess_repetition(p, up="y")
    with pytest.raises(ValueError, match="median_window"):
        preprocess_repetition(p, median_window=4)
    with pytest.raises(ValueError, match=r"\(frames, 17, 3\)"):
        preprocess_repetition(p, "common")


def test_joint_map_is_consistent():
    assert len(COMMON_JOINTS) == 17 == len(KINECT_TO_COMMON)
    rng = np.random.default_rng(0)
    k = rng.normal(size=(12, 22, 3))
    c = kinect_to_common(k)
    np.testing.assert_array_equal(c[:, COMMON_JOINTS.index("MidHip")], k[:, 0])
    np.testing.assert_allclose(c[:, COMMON_JOINTS.index("Nose")], k[:, [4, 5]].mean(axis=1))
    np.testing.assert_array_equal(c[:, COMMON_JOINTS.index("LBigToe")], k[:, 17])
    # every common bone is one of EC3D's (data/skeleton_uniform.py, BODY_25 indices)
    ec3d_bones = {(0, 1), (1, 2), (2, 3), (3, 4), (1, 5), (5, 6), (6, 7), (1, 8), (8, 9), (9, 10), (10, 11), (8, 12), (12, 13), (13, 14), (14, 19), (11, 22)}
    assert {tuple(sorted((BODY25_TO_COMMON[p], BODY25_TO_COMMON[j]))) for p, j in COMMON_SKELETON.bones} == {tuple(sorted(b)) for b in ec3d_bones}
    assert sorted(COMMON_SKELETON.order) == list(range(17))
    assert {COMMON_JOINTS[a] for a, _ in COMMON_SKELETON.mirror_pairs()} == {"LShoulder", "LElbow", "LWrist", "LHip", "LKnee", "LAnkle", "LBigToe"}


# --- pairing ---------------------------------------------------------------------------------


def _soft_dtw_numpy(x: np.ndarray, y: np.ndarray, gamma: float) -> float:
    """Brute-force soft-DTW (Cuturi & Blondel 2017), squared Euclidean cost, no band."""
    cost = ((x[:, None, :] - y[None, :, :]) ** 2).sum(axis=2).tolist()
    n, m = len(x), len(y)
    inf = float("inf")
    prev = [0.0] + [inf] * m
    for i in range(n):
        cur = [inf] * (m + 1)
        ci = cost[i]
        for j in range(1, m + 1):
            a, b, c = prev[j - 1], prev[j], cur[j - 1]
            lo = min(a, b, c)
            s = sum(math.exp(-(v - lo) / gamma) for v in (a, b, c) if v != inf)
            cur[j] = ci[j - 1] + lo - gamma * math.log(s)
        prev = cur
    return prev[m]


def _divergence_numpy(x, y, gamma):
    return _soft_dtw_numpy(x, y, gamma) - 0.5 * (_soft_dtw_numpy(x, x, gamma) + _soft_dtw_numpy(y, y, gamma))


def test_pair_sequences_against_brute_force_small():
    rng = np.random.default_rng(3)
    seqs = {f"s{i}": rng.normal(size=(int(rng.integers(4, 12)), 5)) * 3 for i in range(9)}
    groups = {k: i % 2 for i, k in enumerate(seqs)}
    correct = {k: i < 5 for i, k in enumerate(seqs)}
    out = pair_sequences(seqs, groups, correct, gamma=1.0)
    assert set(out) == {"s5", "s6", "s7", "s8"} and out.batch_size == 2 * 3 + 2 * 2 + 9
    for k, p in out.items():
        assert set(p.candidates) == {c for c in seqs if correct[c] and groups[c] == groups[k]}
        for c, v in p.candidates.items():
            assert v == pytest.approx(_divergence_numpy(seqs[k], seqs[c], 1.0), rel=1e-10, abs=1e-10)
        assert p.correct == min(p.candidates, key=p.candidates.get)
    lonely = pair_sequences({"a": seqs["s5"]}, {"a": 0}, {"a": False})
    assert len(lonely) == 0 and lonely.unpaired == ["a"]
    with pytest.raises(ValueError, match="gamma"):
        pair_sequences(seqs, groups, correct, gamma=0.0)


@needs_data
def test_pairing_against_brute_force_on_real_repetitions(kinect):
    reps = kinect.select(movement=1, subject=1) + kinect.select(movement=7, subject=2)
    out = pair_repetitions(reps)
    assert len(out) == 20 and out.gamma == 0.01 and out.batch_size == 2 * 100 + 40 and "mm" in out.representation
    pre = {r.key: preprocess_repetition(r.positions).reshape(r.frames, -1) for r in reps}
    for k in [RepKey(1, 1, e, False) for e in (1, 4, 9)]:
        p = out[k]
        assert len(p.candidates) == 10
        assert all(c.correct and (c.movement, c.subject) == (k.movement, k.subject) for c in p.candidates)
        brute = {c: _divergence_numpy(pre[k], pre[c], 0.01) for c in p.candidates}
        for c, v in brute.items():
            assert p.candidates[c] == pytest.approx(v, rel=1e-9)
        assert p.correct == min(brute, key=brute.get) and p.divergence == pytest.approx(min(brute.values()), rel=1e-9) and p.divergence > 0
    for k, p in out.items():
        assert (p.correct.movement, p.correct.subject) == (k.movement, k.subject) and p.correct.correct
    common = pair_repetitions(reps, joints="common")
    assert set(common) == set(out)


@needs_data
def test_pairing_all_of_uiprmd_kinect_in_one_call(kinect):
    out = pair_repetitions(kinect)
    assert len(out) == 1000 and out.unpaired == [] and out.batch_size == 100 * 10 * 10 + 2000
    assert all((p.correct.movement, p.correct.subject) == (k.movement, k.subject) and p.correct.correct for k, p in out.items())
    assert all(p.divergence == min(p.candidates.values()) and p.divergence > 0 for p in out.values())
    used = {p.correct for p in out.values()}
    print(f"\npairing all 1000 incorrect UI-PRMD Kinect repetitions: {out.seconds:.2f} s in all, "
          f"{out.kernel_seconds:.2f} s in one soft_dtw_batch call of {out.batch_size} pairs; "
          f"{len(used)} of 1000 correct repetitions used as targets")  # fmt: skip
