"""Keypose tokens (humomo.data.keypose_tokens): against a plain numpy port of the original
code (senakicir/keypose-prediction: pline.recSubdivide, main_keypose.cluster_keyposes,
keypose_extract.load_keyposes, loss_funcs.dist_to_prob / categorize_durations /
decategorize_durations) on real Human3.6M and CMU sequences; the centres file; bad input."""

from __future__ import annotations

import json
import re
import zipfile
from pathlib import Path

import numpy as np
import pytest

from humomo.data import keypose_tokens as kt
from humomo.kinematics import CMU_USED_25, H36M_USED_22, cmu_fk, h36m_fk

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
H36M = DATA / "h36m" / "h36m_expmap_25fps.npz"
CMU = DATA / "cmu" / "cmu_expmap.npz"


def names(arg: str) -> str:
    return rf"(?<![\w\[]){re.escape(arg)}(?![\w\[])"


# --- the numpy reference (literal ports of the original) ----------------------------------


def ref_pose_vectors(pos: np.ndarray, dataset: str) -> np.ndarray:
    pos = np.array(pos, dtype=np.float64)
    if dataset == "h36m":  # load_human36m_full_data; vertical = index 2 in humomo's (x, z, y)
        flip = pos[:, 14, 2] < pos[:, 3, 2]
        pos[flip, :, 2] = -pos[flip, :, 2]
        used = H36M_USED_22
    else:
        used = CMU_USED_25
    return pos[:, list(used)].reshape(len(pos), -1)


def ref_keyposes(target: np.ndarray, eps: float) -> list[int]:
    """pline.recSubdivide / auxSubdivide / argMaxDist (robustP never reaches argMaxDist)."""
    mask = np.zeros(len(target))
    mask[0] = mask[-1] = 1

    def arg_max_dist(t0: int, t1: int) -> int:
        if t1 <= t0 + 1:
            return -1
        dt = 1.0 / (t1 - t0)
        n = t1 - t0  # t in range(t0, t1)
        p = np.add.accumulate(np.r_[0.0, np.full(n - 1, dt)])  # p += dt, sequentially
        q = np.subtract.accumulate(np.r_[1.0, np.full(n - 1, dt)])  # q -= dt
        d = np.linalg.norm(target[t0:t1] - (q[:, None] * target[t0] + p[:, None] * target[t1]), axis=1)
        k = int(np.argmax(d))  # first of the maxima, as the strict `d > maxD` update
        return t0 + k if d[k] > eps else -1

    def sub(t0: int, t1: int) -> None:
        t = arg_max_dist(t0, t1)
        if t >= 0:
            mask[t] = 1
            sub(t0, t)
            sub(t, t1)

    sub(0, len(target) - 1)
    return [t for t, m in enumerate(mask) if m > 0]


def ref_categorize(d: np.ndarray) -> np.ndarray:
    """categorize_durations (5 classes), in numpy."""
    d = np.asarray(d, dtype=np.float64).reshape(-1)
    c = np.zeros((len(d), 5))
    vs, s, l, vl = 5.0, 10.0, 14.0, 25.0
    m = d <= vs
    c[m, 0], c[m, 1] = 0.9, 0.1
    m = (d > vs) & (d <= s)
    c[m, 0], c[m, 1], c[m, 2] = 0.1, 0.8, 0.1
    m = (d > s) & (d <= l)
    c[m, 1], c[m, 2], c[m, 3] = 0.1, 0.8, 0.1
    m = (d > l) & (d <= vl)
    c[m, 2], c[m, 3], c[m, 4] = 0.1, 0.8, 0.1
    m = d > vl
    c[m, 3], c[m, 4] = 0.1, 0.9
    return c


def ref_tokens(vectors: np.ndarray, centres: np.ndarray, eps: float, split_at: int | None = None) -> dict:
    if split_at is None:
        locs = np.array(ref_keyposes(vectors, eps))
    else:  # main_keypose.py, test subject: past and future separately
        locs = np.r_[ref_keyposes(vectors[:split_at], eps), np.array(ref_keyposes(vectors[split_at:], eps)) + split_at]
    keyposes = vectors[locs]
    distances = np.linalg.norm(centres[np.newaxis, :, :] - keyposes[:, np.newaxis, :], axis=2)
    labels = np.argmin(distances, axis=1)
    keep_list = [0]
    for i in range(1, len(labels) - 1):
        keep = not (labels[i] == labels[i - 1] and labels[i] == labels[i + 1])
        if locs[i - 1] >= locs[i] or locs[i] >= locs[i + 1]:
            keep = False
        if keep:
            keep_list.append(i)
    keep_list.append(len(labels) - 1)
    keep_list = sorted(set(keep_list))  # one keypose: [0, 0] in the original
    durs = [10] + [int(locs[keep_list[i]] - locs[keep_list[i - 1]]) for i in range(1, len(keep_list))]
    return dict(frames=locs[keep_list], labels=labels[keep_list], durations=np.array(durs),
                classes=np.argmax(ref_categorize(durs), axis=1), distances=distances[keep_list], unpruned=len(locs))


def ref_dist_to_prob(distances: np.ndarray, kd_t: float, noise: np.ndarray | None = None) -> np.ndarray:
    mx = np.max(np.abs(distances), axis=-1, keepdims=True)
    s = -1.0 * distances / (mx + 1e-7)
    if noise is not None:
        s = s + noise
    z = s / kd_t
    e = np.exp(z - z.max(axis=-1, keepdims=True))
    return e / e.sum(axis=-1, keepdims=True)


# --- real data ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def h36m() -> dict[str, np.ndarray]:
    if not H36M.exists():
        pytest.skip(f"{H36M} not found")
    keys = ["S1/walking_1", "S6/eating_2", "S9/sittingdown_1", "S8/greeting_1", "S5/phoning_1"]
    with np.load(H36M) as z:
        out = {}
        for k in keys:
            e = np.array(z[k], dtype=np.float64)
            e[:, :6] = 0.0
            out[k] = h36m_fk(e)
    return out


@pytest.fixture(scope="module")
def cmu() -> dict[str, np.ndarray]:
    if not CMU.exists():
        pytest.skip(f"{CMU} not found")
    keys = ["train/basketball/basketball_1", "train/jumping/jumping_2", "train/soccer/soccer_3", "test/soccer/soccer_1"]
    with np.load(CMU) as z:
        return {k: cmu_fk(np.array(z[k], dtype=np.float64)[::2]) for k in keys}


@pytest.fixture(scope="module")
def h36m_centres(h36m):
    train = [v for k, v in h36m.items() if not k.startswith("S5")]
    return kt.fit_clusters(train, "h36m", clusters=40, seed=3, n_init=2, subjects=["S1", "S6", "S8", "S9"])


@pytest.fixture(scope="module")
def cmu_centres(cmu):
    train = [v for k, v in cmu.items() if k.startswith("train")]
    return kt.fit_clusters(train, "cmu", clusters=25, seed=1, n_init=2, subjects=["train"])


def check_tokens(tok: kt.KeyposeTokens, ref: dict, vectors: np.ndarray) -> None:
    np.testing.assert_array_equal(tok.frames, ref["frames"])
    np.testing.assert_array_equal(tok.labels, ref["labels"])
    np.testing.assert_array_equal(tok.durations, ref["durations"])
    np.testing.assert_array_equal(tok.classes, ref["classes"])
    np.testing.assert_array_equal(tok.poses, vectors[ref["frames"]])
    assert tok.unpruned == ref["unpruned"] and tok.length == len(vectors) and len(tok) == len(ref["frames"])
    for a in (tok.frames, tok.labels, tok.durations, tok.classes):
        assert a.dtype == np.int64
    assert np.all(np.diff(tok.frames) > 0) and tok.frames[0] == 0 and tok.frames[-1] == len(vectors) - 1


def test_pose_vectors_and_flip(h36m, cmu):
    for k, v in h36m.items():
        np.testing.assert_array_equal(kt.pose_vectors(v), ref_pose_vectors(v, "h36m"))
        assert kt.pose_vectors(v).shape == (len(v), 66)
    for k, v in cmu.items():
        np.testing.assert_array_equal(kt.pose_vectors(v, "cmu"), ref_pose_vectors(v, "cmu"))
    # Upside-down frames (head below the right foot) are flipped back on the vertical axis.
    v = h36m["S1/walking_1"][:50].copy()
    assert not (v[:, 14, 2] < v[:, 3, 2]).any()
    w = v.copy()
    w[10:20, :, 2] *= -1
    np.testing.assert_array_equal(kt.pose_vectors(w), kt.pose_vectors(v))
    np.testing.assert_array_equal(kt.pose_vectors(w), ref_pose_vectors(w, "h36m"))


def test_keyposes_match_reference(h36m, cmu):
    for v in list(h36m.values())[:3]:
        x = kt.pose_vectors(v)
        assert kt.extract_keyposes(x).tolist() == ref_keyposes(x, 500.0)
        assert kt.extract_keyposes(v).tolist() == ref_keyposes(x, 500.0)  # positions in, same
    for v in cmu.values():
        x = kt.pose_vectors(v)
        assert kt.extract_keyposes(x).tolist() == ref_keyposes(x, 250.0)


def test_tokens_match_reference_h36m(h36m, h36m_centres):
    centres, meta = h36m_centres
    for k, v in h36m.items():
        x = kt.pose_vectors(v)
        tok = kt.tokenize(v, centres)
        check_tokens(tok, ref_tokens(x, centres, 500.0), x)
        np.testing.assert_array_equal(kt.tokenize(x, centres).labels, tok.labels)  # pose vectors in
    # Test points: past and future extracted separately (split at the first predicted frame).
    x = kt.pose_vectors(h36m["S5/phoning_1"])
    for p in (175, 400, len(x) - 126):
        check_tokens(kt.tokenize(x, centres, split_at=p), ref_tokens(x, centres, 500.0, split_at=p), x)
    # Another threshold.
    x = kt.pose_vectors(h36m["S1/walking_1"])
    check_tokens(kt.tokenize(x, centres, threshold=200.0), ref_tokens(x, centres, 200.0), x)


def test_tokens_match_reference_cmu(cmu, cmu_centres):
    centres, _ = cmu_centres
    for v in cmu.values():
        x = kt.pose_vectors(v)
        check_tokens(kt.tokenize(v, centres), ref_tokens(x, centres, 250.0), x)
    x = kt.pose_vectors(cmu["test/soccer/soccer_1"])
    check_tokens(kt.tokenize(x, centres, split_at=200), ref_tokens(x, centres, 250.0, split_at=200), x)


def test_pruning_drops_runs(h36m):
    # With 2 clusters most neighbours share labels: pruning must act, and still match.
    x = kt.pose_vectors(h36m["S8/greeting_1"])
    centres, _ = kt.fit_clusters([x], "h36m", clusters=2, seed=0, n_init=1)
    tok = kt.tokenize(x, centres, threshold=150.0)
    assert tok.unpruned > len(tok) + 5
    check_tokens(tok, ref_tokens(x, centres, 150.0), x)


def test_fit_clusters(h36m, h36m_centres):
    centres, meta = h36m_centres
    train = [v for k, v in h36m.items() if not k.startswith("S5")]
    again, meta2 = kt.fit_clusters(train, "h36m", clusters=40, seed=3, n_init=2, subjects=["S1", "S6", "S8", "S9"])
    np.testing.assert_array_equal(again, centres)  # deterministic for a seed
    assert meta2 == meta
    other, _ = kt.fit_clusters(train, "h36m", clusters=40, seed=4, n_init=2)
    assert not np.array_equal(other, centres)
    assert centres.shape == (40, 66) and centres.dtype == np.float64
    np.testing.assert_array_equal(centres, centres.astype(np.float32))  # float32-exact
    n_kp = sum(len(ref_keyposes(kt.pose_vectors(v), 500.0)) for v in train)
    assert meta["keyposes"] == n_kp and meta["sequences"] == 4
    assert (meta["dataset"], meta["clusters"], meta["threshold"], meta["seed"], meta["units"]) == ("h36m", 40, 500.0, 3, "mm")
    assert meta["joints"] == list(H36M_USED_22) and meta["subjects"] == ["S1", "S6", "S8", "S9"]
    # Every keypose's nearest centre (labels are nearest centres after k-means).
    pts = np.concatenate([kt.pose_vectors(v)[ref_keyposes(kt.pose_vectors(v), 500.0)] for v in train])
    d = np.linalg.norm(pts[:, None] - centres[None], axis=2)
    assert len(np.unique(d.argmin(1))) == 40  # no empty cluster


# --- soft distribution ------------------------------------------------------------------------


def test_soft_distribution(h36m, h36m_centres):
    centres, _ = h36m_centres
    tok = kt.tokenize(h36m["S1/walking_1"], centres)
    p = kt.soft_distribution(tok.poses, centres)
    assert p.shape == (len(tok), 40) and p.dtype == np.float64
    np.testing.assert_allclose(p.sum(axis=1), 1.0, rtol=0, atol=1e-12)
    ref = ref_tokens(kt.pose_vectors(h36m["S1/walking_1"]), centres, 500.0)
    np.testing.assert_allclose(p, ref_dist_to_prob(ref["distances"], 0.03), rtol=1e-9, atol=1e-15)
    np.testing.assert_array_equal(p.argmax(axis=1), tok.labels)
    # Temperature, single pose, leading dims, noise.
    np.testing.assert_allclose(kt.soft_distribution(tok.poses, centres, 0.3), ref_dist_to_prob(ref["distances"], 0.3),
                               rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(kt.soft_distribution(tok.poses[3], centres), p[3], rtol=1e-12)
    three = kt.soft_distribution(np.stack([tok.poses[:4], tok.poses[4:8]]), centres)
    assert three.shape == (2, 4, 40)
    np.testing.assert_allclose(three.reshape(8, 40), p[:8], rtol=1e-12)
    noise = np.random.default_rng(0).normal(0, 0.1, size=p.shape)
    np.testing.assert_allclose(kt.soft_distribution(tok.poses, centres, noise=noise),
                               ref_dist_to_prob(ref["distances"], 0.03, noise), rtol=1e-9, atol=1e-15)
    # A centre itself: distance exactly 0 to its own centre (exact recompute of that cell).
    q = kt.label_distribution(np.array([0, 7, 39]), centres)
    dc = np.linalg.norm(centres[[0, 7, 39]][:, None] - centres[None], axis=2)
    np.testing.assert_allclose(q, ref_dist_to_prob(dc, 0.03), rtol=1e-9, atol=1e-15)
    assert q.argmax(axis=1).tolist() == [0, 7, 39]
    assert kt.label_distribution(5, centres).shape == (40,)


def test_soft_distribution_cmu(cmu, cmu_centres):
    centres, _ = cmu_centres
    x = kt.pose_vectors(cmu["train/jumping/jumping_2"])
    ref = ref_tokens(x, centres, 250.0)
    p = kt.soft_distribution(x[ref["frames"]], centres)
    np.testing.assert_allclose(p, ref_dist_to_prob(ref["distances"], 0.03), rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(p.sum(-1), 1.0, atol=1e-12)


# --- durations --------------------------------------------------------------------------------


def test_duration_class_edges():
    d = np.array([0, 1, 5, 5.0001, 6, 10, 10.5, 11, 14, 14.5, 15, 25, 25.5, 26, 300])
    want = [0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3, 3, 4, 4, 4]
    assert kt.duration_class(d).tolist() == want
    assert kt.duration_class(d).tolist() == np.argmax(ref_categorize(d), axis=1).tolist()
    np.testing.assert_array_equal(kt.duration_targets(d), ref_categorize(d))
    assert kt.duration_targets(7).shape == (5,)
    assert kt.duration_class(12) == 2 and isinstance(kt.duration_class(12), int)
    assert kt.duration_class(np.arange(1, 7, dtype=np.int32)).tolist() == [0, 0, 0, 0, 0, 1]
    assert kt.duration_class(np.array([[3, 30]])).shape == (1, 2)


def test_decode_duration_round_trip():
    assert kt.decode_duration(np.arange(5)).tolist() == [3, 6, 12, 16, 25]
    assert kt.decode_duration(2) == 12 and isinstance(kt.decode_duration(2), int)
    for c in range(4):
        assert kt.duration_class(kt.decode_duration(c)) == c
    # The original decodes class 4 (> 25 frames) to 25, which is itself in class 3 (14, 25].
    assert kt.duration_class(kt.decode_duration(4)) == 3
    for f in (1, 4, 7, 13, 20, 40):
        assert kt.decode_duration(kt.duration_class(f)) in kt.DURATION_FRAMES


# --- the centres file -------------------------------------------------------------------------


def test_save_load_round_trip(tmp_path, h36m_centres):
    centres, meta = h36m_centres
    path = kt.save_centres(tmp_path / "c.npz", centres, meta)
    back, meta_back = kt.load_centres(path, dataset="h36m")
    np.testing.assert_array_equal(back, centres)
    assert back.dtype == np.float64 and meta_back == meta
    with np.load(path) as z:
        assert z["centres"].dtype == np.float32 and json.loads(str(z["meta"]))["clusters"] == 40
    assert not list(tmp_path.glob(".*tmp"))  # atomic write left no temporary file
    # Overwrite in place; a failing save keeps the old file.
    with pytest.raises(ValueError, match="clusters"):
        kt.save_centres(path, centres[:10], meta)
    np.testing.assert_array_equal(kt.load_centres(path)[0], centres)


def _write(path: Path, **arrays) -> Path:
    with open(path, "wb") as f:
        np.savez(f, **arrays)
    return path


def test_load_refuses_bad_files(tmp_path, h36m_centres):
    centres, meta = h36m_centres
    good = kt.save_centres(tmp_path / "good.npz", centres, meta)
    raw = good.read_bytes()
    blob = json.dumps(meta)
    c32 = centres.astype(np.float32)
    cases = {
        "truncated": raw[: len(raw) // 2],
        "garbage": b"not a zip file at all",
    }
    for name, data in cases.items():
        p = tmp_path / f"{name}.npz"
        p.write_bytes(data)
        with pytest.raises(ValueError, match=re.escape(str(p))):
            kt.load_centres(p)
    nan = c32.copy()
    nan[3, 4] = np.nan
    m_bad_k = dict(meta, clusters=41)
    m_bad_joints = dict(meta, joints=meta["joints"][:-1])
    m_cmu = dict(meta, dataset="cmu")
    m_units = dict(meta, units="m")
    m_missing = {k: v for k, v in meta.items() if k != "seed"}
    bad = {
        "extra": dict(centres=c32, meta=np.array(blob), other=np.zeros(2)),
        "nometa": dict(centres=c32),
        "f64": dict(centres=centres, meta=np.array(blob)),
        "nan": dict(centres=nan, meta=np.array(blob)),
        "1d": dict(centres=c32[0], meta=np.array(blob)),
        "badjson": dict(centres=c32, meta=np.array("{not json")),
        "k": dict(centres=c32, meta=np.array(json.dumps(m_bad_k))),
        "joints": dict(centres=c32, meta=np.array(json.dumps(m_bad_joints))),
        "dataset": dict(centres=c32, meta=np.array(json.dumps(m_cmu))),
        "units": dict(centres=c32, meta=np.array(json.dumps(m_units))),
        "missing": dict(centres=c32, meta=np.array(json.dumps(m_missing))),
        "format": dict(centres=c32, meta=np.array(json.dumps(dict(meta, format="other/9")))),
    }
    for name, arrays in bad.items():
        p = _write(tmp_path / f"{name}.npz", **arrays)
        with pytest.raises(ValueError, match=re.escape(str(p))):
            kt.load_centres(p)
    # Pickled object arrays are never loaded.
    p = _write(tmp_path / "obj.npz", centres=c32, meta=np.array([{"a": 1}], dtype=object))
    with pytest.raises(ValueError, match=re.escape(str(p))):
        kt.load_centres(p)
    with pytest.raises(ValueError, match="expected 'cmu'"):
        kt.load_centres(good, dataset="cmu")
    with pytest.raises(FileNotFoundError, match="path"):
        kt.load_centres(tmp_path / "absent.npz")
    assert zipfile.is_zipfile(good)


def test_save_refuses_bad_input(tmp_path, h36m_centres):
    centres, meta = h36m_centres
    p = tmp_path / "x.npz"
    with pytest.raises(ValueError, match="joints"):
        kt.save_centres(p, centres[:, :63], meta)
    with pytest.raises(ValueError, match="centres"):
        kt.save_centres(p, np.where(np.eye(40, 66) > 0, np.nan, centres), meta)
    with pytest.raises(ValueError, match="lacks"):
        kt.save_centres(p, centres, {k: v for k, v in meta.items() if k != "threshold"})
    with pytest.raises(ValueError, match="JSON"):
        kt.save_centres(p, centres, dict(meta, extra=object()))
    with pytest.raises(ValueError, match="overflow"):
        kt.save_centres(p, np.full((40, 66), 1e300), meta)
    assert not p.exists()


def test_shipped_centres():
    for ds, k, d, thr in (("h36m", 1000, 66, 500.0), ("cmu", 100, 75, 250.0)):
        path = kt.shipped_centres_path(ds)
        if not path.exists():
            pytest.skip(f"{path} not built (benches/make_keypose_tokens.py)")
        c, meta = kt.load_shipped_centres(ds)
        assert c.shape == (k, d) and meta["threshold"] == thr and meta["clusters"] == k
        assert meta["dataset"] == ds and meta["units"] == "mm" and meta["seed"] == 0
        assert path.stat().st_size < 400_000
        assert path.with_suffix(".md").is_file()
        if ds == "h36m":
            assert meta["subjects"] == ["S1", "S6", "S7", "S8", "S9"]
            assert not any(f.startswith(("S5/", "S11/")) for f in meta["training_files"])
        else:
            assert all(f.startswith("train/") and not f.endswith("_5") for f in meta["training_files"])


def test_shipped_centres_tokens_match_reference(h36m):
    path = kt.shipped_centres_path("h36m")
    if not path.exists():
        pytest.skip(f"{path} not built")
    c, _ = kt.load_shipped_centres("h36m")
    x = kt.pose_vectors(h36m["S1/walking_1"])
    ref = ref_tokens(x, c, 500.0)
    check_tokens(kt.tokenize(x, c), ref, x)
    np.testing.assert_allclose(kt.soft_distribution(x[ref["frames"]], c), ref_dist_to_prob(ref["distances"], 0.03),
                               rtol=1e-9, atol=1e-15)


def test_token_statistics(h36m, h36m_centres):
    centres, _ = h36m_centres
    toks = [kt.tokenize(v, centres) for v in h36m.values()]
    st = kt.token_statistics(toks, fps=25, clusters=40)
    assert st["keyposes"] == sum(len(t) for t in toks)
    assert sum(st["duration_class_counts"]) == st["keyposes"] - len(toks)
    assert st["cluster_counts"].sum() == st["keyposes"] and 1 <= st["clusters_used"] <= 40
    assert st["keyposes_per_second"] == pytest.approx(st["keyposes"] * 25 / sum(t.length for t in toks))
    with pytest.raises(ValueError, match="tokens"):
        kt.token_statistics([], fps=25, clusters=40)


# --- bad input ----------------------------------------------------------------------------------


def test_bad_input(h36m_centres):
    centres, meta = h36m_centres
    rng = np.random.default_rng(0)
    pos = rng.normal(0, 300, size=(30, 32, 3))
    nan = pos.copy()
    nan[4, 7, 1] = np.nan
    cases = [
        (lambda: kt.tokenize(nan, centres), ValueError, "positions"),
        (lambda: kt.tokenize(pos[:, :30], centres), ValueError, "positions"),
        (lambda: kt.tokenize(np.zeros((0, 32, 3)), centres), ValueError, "positions"),
        (lambda: kt.tokenize(np.zeros((10, 65)), centres), ValueError, "positions"),
        (lambda: kt.tokenize(np.zeros(66), centres), ValueError, "positions"),
        (lambda: kt.tokenize(np.array([["a"] * 66] * 3), centres), TypeError, "positions"),
        (lambda: kt.tokenize(pos, centres[:, :30]), ValueError, "centres"),
        (lambda: kt.tokenize(pos, np.zeros((0, 66))), ValueError, "centres"),
        (lambda: kt.tokenize(pos, np.where(np.eye(40, 66) > 0, np.inf, centres)), ValueError, "centres"),
        (lambda: kt.tokenize(pos, centres, split_at=30), ValueError, "split_at"),
        (lambda: kt.tokenize(pos, centres, split_at=0), ValueError, "split_at"),
        (lambda: kt.tokenize(pos, centres, split_at=2.5), TypeError, "split_at"),
        (lambda: kt.tokenize(pos, centres, threshold=-1.0), ValueError, "threshold"),
        (lambda: kt.tokenize(pos, centres, threshold=float("nan")), ValueError, "threshold"),
        (lambda: kt.pose_vectors(pos, "cmu"), ValueError, "positions"),
        (lambda: kt.pose_vectors(pos, "amass"), ValueError, "dataset"),
        (lambda: kt.soft_distribution(np.zeros((3, 65)), centres), ValueError, "poses"),
        (lambda: kt.soft_distribution(np.zeros((0, 66)), centres), ValueError, "poses"),
        (lambda: kt.soft_distribution(np.full((2, 66), np.nan), centres), ValueError, "poses"),
        (lambda: kt.soft_distribution(np.zeros(66), centres, 0.0), ValueError, "temperature"),
        (lambda: kt.soft_distribution(np.zeros(66), centres, -0.1), ValueError, "temperature"),
        (lambda: kt.soft_distribution(np.zeros(66), centres, noise=np.zeros(39)), ValueError, "noise"),
        (lambda: kt.soft_distribution(np.zeros(66), centres, noise=np.full(40, np.nan)), ValueError, "noise"),
        (lambda: kt.label_distribution([0, 40], centres), ValueError, "labels"),
        (lambda: kt.label_distribution([0.0], centres), TypeError, "labels"),
        (lambda: kt.duration_class(-1), ValueError, "frames"),
        (lambda: kt.duration_class([3, np.nan]), ValueError, "frames"),
        (lambda: kt.duration_class([]), ValueError, "frames"),
        (lambda: kt.decode_duration(5), ValueError, "cls"),
        (lambda: kt.decode_duration(-1), ValueError, "cls"),
        (lambda: kt.decode_duration(2.0), TypeError, "cls"),
        (lambda: kt.decode_duration(True), TypeError, "cls"),
        (lambda: kt.fit_clusters([], "h36m"), ValueError, "sequences"),
        (lambda: kt.fit_clusters(pos, "h36m"), TypeError, "sequences"),
        (lambda: kt.fit_clusters([pos], "cmu"), ValueError, r"sequences\[0\]"),
        (lambda: kt.fit_clusters([pos, nan], "h36m"), ValueError, r"sequences\[1\]"),
        (lambda: kt.fit_clusters([pos], "h36m", clusters=1000), ValueError, "clusters"),
        (lambda: kt.fit_clusters([pos], "h36m", clusters=0), ValueError, "clusters"),
        (lambda: kt.fit_clusters([pos], "h36m", seed=-1), ValueError, "seed"),
        (lambda: kt.fit_clusters([pos], "xyz"), ValueError, "dataset"),
    ]
    for call, exc, arg in cases:
        with pytest.raises(exc, match=arg if arg.startswith("sequences") else names(arg)):
            call()


def test_training_sequences_splits():
    if not (DATA / "h36m" / "h36m_expmap_25fps.npz").exists() or not CMU.exists():
        pytest.skip("shared data not found")
    with pytest.raises(ValueError, match="S5"):
        kt.training_sequences(DATA / "h36m", "h36m", subjects=["S1", "S5"])
    cmu = kt.training_sequences(DATA / "cmu", "cmu")
    assert cmu and all(k[0] == "train" and k[2] != 5 and k[1] in kt.CMU_KEYPOSE_ACTIONS for k in cmu)
    assert all(v.shape[1:] == (38, 3) for v in cmu.values())
