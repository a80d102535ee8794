"""humomo.viz.longterm: pictures of sampled long-term futures (fan, animation, label timeline).

Futures are built directly (humomo.longterm.Futures) from real Human3.6M frames when
shared/data is present, else from forward kinematics of a smooth synthetic motion. Small
pictures (few samples, 2-second futures, low dpi) so that the file runs in a few seconds.
"""

from __future__ import annotations

import gc
import subprocess
import sys
import weakref
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")
pytest.importorskip("PIL")
from PIL import Image  # noqa: E402

from conftest import SHARED_DATA  # noqa: E402
from humomo.kinematics import H36M_USED_22, h36m_fk  # noqa: E402
from humomo.longterm import Futures  # noqa: E402
from humomo.viz import longterm as vl  # noqa: E402

H36M = SHARED_DATA / "h36m"
FPS = 25.0
FRAMES = 50  # 2 s futures
PAST = 40


def _motion(frames: int) -> np.ndarray:
    """(frames, 22, 3) mm root-centred poses of the model's joints."""
    if (H36M / "h36m_expmap_25fps.npz").exists():
        from humomo.data.h36m import load_h36m
        from humomo.data.keypose_tokens import pose_vectors

        ms = load_h36m(H36M, subjects=["S1"], actions=["walking"], warn=False)
        x = ms[("S1", "walking", 1)][:frames]
        return pose_vectors(x, "h36m").reshape(-1, 22, 3)
    t = np.arange(frames)[:, None] / FPS
    rows = np.zeros((frames, 99))
    swing = 0.6 * np.sin(2 * np.pi * 0.8 * t)
    rows[:, 3 + 3 * 2] = swing[:, 0]  # r_knee-ish joints: a walking-like swing
    rows[:, 3 + 3 * 7] = -swing[:, 0]
    rows[:, 3 + 3 * 18] = 0.8 * swing[:, 0]
    rows[:, 3 + 3 * 26] = -0.8 * swing[:, 0]
    return h36m_fk(rows)[:, list(H36M_USED_22)]


def _tokens(rng: np.random.Generator, frames: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    classes, durs = [], []
    while sum(durs) < frames:
        c = int(rng.integers(0, 4))
        classes.append(c)
        durs.append((3, 6, 12, 16)[c])
    labels = rng.integers(0, 40, len(durs))
    return labels.astype(np.int64), np.array(classes, np.int64), np.array(durs, np.int64)


@pytest.fixture(scope="module")
def motion() -> np.ndarray:
    return _motion(PAST + 6 * 8 + FRAMES + 1)


def _futures(motion: np.ndarray, n: int = 6, *, observed: bool = True) -> Futures:
    rng = np.random.default_rng(1)
    poses = np.stack([motion[PAST + 8 * b : PAST + 8 * b + FRAMES] for b in range(n)]).astype(np.float32)
    toks = [_tokens(rng, FRAMES) for _ in range(n)]
    obs: dict = {}
    if observed:
        frames = np.array([0, 0, 0, 11, 20, 32, PAST - 1])  # two padded copies of the first
        durations = np.r_[10, 10, 10, np.diff(frames[2:])]
        obs = {"labels": np.array([3, 3, 3, 7, 7, 12, 5]), "durations": durations, "frames": frames,
               "padded": 2, "last_pose": motion[PAST - 1].ravel().astype(np.float64)}
    return Futures(poses=poses, labels=[t[0] for t in toks], classes=[t[1] for t in toks],
                   durations=[t[2] for t in toks], observed=obs, fps=FPS, joints=H36M_USED_22)


@pytest.fixture(scope="module")
def futures(motion: np.ndarray) -> Futures:
    return _futures(motion)


def _png(path: Path, min_kb: float = 8.0) -> tuple[int, int]:
    assert path.is_file() and path.stat().st_size > min_kb * 1024, path.stat().st_size
    with Image.open(path) as im:
        im.verify()
    with Image.open(path) as im:
        colours = im.convert("RGB").getcolors(maxcolors=1 << 20)
        assert colours is None or len(colours) > 10  # a picture, not a blank page
        return im.size


def _no_temp_files(folder: Path) -> None:
    assert not [p.name for p in folder.iterdir() if p.name.startswith(".")]


# --- the fan ---------------------------------------------------------------------------


def test_fan_png_with_past_and_ground_truth(tmp_path, futures, motion):
    out = tmp_path / "fan.png"
    got = vl.plot_fan(futures, out, past=motion[:PAST], ground_truth=motion[PAST : PAST + FRAMES], samples=3, dpi=60)
    assert got == out
    w, h = _png(out)
    # 2 past poses + now + 4 future poses (0.5 .. 2 s) per row; 4 rows
    assert w > h > 0
    small = vl.plot_fan(futures, tmp_path / "fan1.png", samples=1, dpi=60)
    w1, h1 = _png(small, min_kb=2)
    assert h1 < h and w1 < w  # fewer rows; no past columns
    _no_temp_files(tmp_path)


def test_fan_rows_follow_samples(tmp_path, futures):
    a = vl.plot_fan(futures, tmp_path / "a.png", samples=[4, 1], dpi=50, title="")
    b = vl.plot_fan(futures, tmp_path / "b.png", samples=2, dpi=50, title="")
    _png(a, 2), _png(b, 2)
    assert a.read_bytes() != b.read_bytes()  # other samples drawn


def test_fan_vector_formats(tmp_path, futures):
    pdf = vl.plot_fan(futures, tmp_path / "fan.pdf", samples=2, every=1.0)
    svg = vl.plot_fan(futures, tmp_path / "fan.svg", samples=2, every=1.0)
    assert pdf.read_bytes()[:5] == b"%PDF-" and pdf.stat().st_size > 2000
    assert b"<svg" in svg.read_bytes()[:2000]


def test_fan_accepts_full_skeleton_past(tmp_path, futures, motion):
    full = vl._Skeleton.of(H36M_USED_22).expand(motion[:PAST])
    a = vl.plot_fan(futures, tmp_path / "a.png", past=full, samples=1, dpi=50)
    b = vl.plot_fan(futures, tmp_path / "b.png", past=motion[:PAST].reshape(PAST, -1), samples=1, dpi=50)
    assert a.read_bytes() == b.read_bytes()


# --- the animation ---------------------------------------------------------------------


def test_animation_gif_frames(tmp_path, futures, motion):
    out = vl.animate_futures(futures, tmp_path / "a.gif", samples=2, ground_truth=motion[PAST : PAST + 20], fps=10, dpi=40, size=2.0)
    assert out.stat().st_size > 5000
    with Image.open(out) as im:
        assert im.n_frames == 21  # now + 2 s at 10 fps
        three = im.size
    # Without the tokens' last pose the clip starts one frame after now.
    bare = _futures(motion, 2, observed=False)
    out2 = vl.animate_futures(bare, tmp_path / "b.gif", samples=1, fps=5, dpi=40, size=2.0)
    with Image.open(out2) as im:
        assert im.n_frames == 10
        assert three[0] == 3 * im.size[0]  # three panels side by side, one camera and scale
    _no_temp_files(tmp_path)


def test_animation_mp4_needs_ffmpeg(tmp_path, futures):
    from matplotlib import animation

    out = tmp_path / "a.mp4"
    if animation.writers.is_available("ffmpeg"):
        vl.animate_futures(futures, out, samples=1, fps=5, dpi=40, size=2.0)
        assert out.stat().st_size > 1000
    else:
        with pytest.raises(RuntimeError, match="ffmpeg"):
            vl.animate_futures(futures, out, samples=1, fps=5, dpi=40, size=2.0)
        assert not out.exists()
    _no_temp_files(tmp_path)


# --- the timeline ----------------------------------------------------------------------


def test_timeline_png(tmp_path, futures):
    out = vl.plot_timeline(futures, tmp_path / "t.png", samples=6, dpi=60)
    w, h = _png(out, min_kb=5)
    named = vl.plot_timeline(futures, tmp_path / "n.png", samples=6, dpi=60,
                             cluster_names={k: f"c{k}" for k in range(40)})
    assert _png(named, min_kb=5) == (w, h)
    fewer = vl.plot_timeline(futures, tmp_path / "f.png", samples=[0], dpi=60)
    assert _png(fewer, min_kb=2)[1] < h
    _no_temp_files(tmp_path)


def test_timeline_without_observed_tokens(tmp_path, motion):
    out = vl.plot_timeline(_futures(motion, 3, observed=False), tmp_path / "t.svg", samples=3)
    assert b"<svg" in out.read_bytes()[:2000]


def test_label_colours_are_fixed():
    assert vl._label_color(17) == vl._label_color(17)
    cols = {vl._label_color(k) for k in range(200)}
    assert len(cols) == 200
    assert all(0 <= c <= 1 for rgb in cols for c in rgb)


def test_observed_tokens_drop_padding(futures):
    lab, dur, rel = vl._observed_tokens(futures.observed)
    assert lab.tolist() == [3, 7, 7, 12, 5]
    assert rel[-1] == 0 and (np.diff(rel) > 0).all()
    assert (rel[1:] - dur[1:] == rel[:-1]).all()  # each segment starts at the previous keypose


# --- skeleton ----------------------------------------------------------------------------


def test_used_joints_rebuild_the_full_skeleton():
    rng = np.random.default_rng(0)
    full = h36m_fk(rng.normal(scale=0.4, size=(5, 99)))  # root rotation/translation are zeroed
    sk = vl._Skeleton.of(H36M_USED_22)
    back = sk.expand(full[:, list(H36M_USED_22)])
    np.testing.assert_allclose(back, full, atol=1e-6)
    assert len(sk.bones) == 31  # every joint but the root hangs from its parent


@pytest.mark.skipif(not (SHARED_DATA / "cmu" / "cmu_expmap.npz").exists(), reason="shared/data not present")
def test_cmu_used_joints_rebuild_the_full_skeleton():
    from humomo.data.cmu import load_cmu
    from humomo.kinematics import CMU_USED_25

    full = next(iter(load_cmu(SHARED_DATA / "cmu", step=8, warn=False).values()))[:30]
    sk = vl._Skeleton.of(CMU_USED_25)
    np.testing.assert_allclose(sk.expand(full[:, list(CMU_USED_25)]), full, atol=1e-6)


def test_other_joint_subsets_draw_what_they_have(tmp_path, futures):
    sub = (0, 1, 2, 3, 12, 13, 14, 15, 25, 26, 27)
    idx = [H36M_USED_22.index(j) for j in sub if j in H36M_USED_22]
    poses = np.concatenate([np.zeros((futures.n, futures.frames, 1, 3), np.float32), futures.poses[:, :, idx]], axis=2)
    f = Futures(poses=poses, labels=futures.labels, classes=futures.classes, durations=futures.durations,
                observed={}, fps=FPS, joints=(0,) + tuple(j for j in sub if j in H36M_USED_22))
    sk = vl._Skeleton.of(f.joints)
    assert (12, 13) in {tuple(b) for b in sk.bones.tolist()} and (0, 2) not in {tuple(b) for b in sk.bones.tolist()}
    assert (1, 2) in {tuple(b) for b in sk.bones.tolist()}  # the hip is a fixed joint, filled in
    _png(vl.plot_fan(f, tmp_path / "sub.png", samples=2, dpi=50), min_kb=2)


# --- resources ---------------------------------------------------------------------------


def test_figures_are_released(tmp_path, futures, monkeypatch):
    made = []
    real = vl._figure

    def tracking(*a, **k):
        fig = real(*a, **k)
        made.append(weakref.ref(fig))
        return fig

    monkeypatch.setattr(vl, "_figure", tracking)
    vl.plot_fan(futures, tmp_path / "f.png", samples=1, dpi=40)
    vl.plot_timeline(futures, tmp_path / "t.png", samples=2, dpi=40)
    vl.animate_futures(futures, tmp_path / "a.gif", samples=1, fps=5, dpi=30, size=1.5)
    with pytest.raises(ValueError):
        vl.animate_futures(futures, tmp_path / "b.gif", samples=1, ground_truth=np.zeros((3, 5, 3)))
    gc.collect()
    assert len(made) == 3 and all(r() is None for r in made)
    assert "matplotlib.pyplot" not in sys.modules or not __import__("matplotlib.pyplot").pyplot.get_fignums()


def test_import_does_not_load_matplotlib():
    code = "import sys, humomo.viz.longterm; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# --- bad arguments -------------------------------------------------------------------------


def _bad(futures: Futures, **change) -> Futures:
    fields = dict(poses=futures.poses, labels=futures.labels, classes=futures.classes, durations=futures.durations,
                  observed=futures.observed, fps=futures.fps, joints=futures.joints)
    fields.update(change)
    return Futures(**fields)


@pytest.mark.parametrize("fn", [vl.plot_fan, vl.plot_timeline, vl.animate_futures])
def test_bad_futures(tmp_path, futures, fn):
    out = tmp_path / ("x.gif" if fn is vl.animate_futures else "x.png")
    with pytest.raises(TypeError, match="futures"):
        fn(np.asarray(futures.poses), out)
    with pytest.raises(ValueError, match=r"futures\.poses"):
        fn(_bad(futures, poses=futures.poses[0]), out)
    nan = np.array(futures.poses)
    nan[0, 3, 2, 1] = np.nan
    with pytest.raises(ValueError, match=r"futures\.poses"):
        fn(_bad(futures, poses=nan), out)
    with pytest.raises(ValueError, match=r"futures\.joints"):
        fn(_bad(futures, joints=futures.joints[:-1]), out)
    with pytest.raises(ValueError, match=r"futures\.fps"):
        fn(_bad(futures, fps=0.0), out)
    with pytest.raises(ValueError, match="samples"):
        fn(futures, out, samples=0)
    with pytest.raises(ValueError, match="samples"):
        fn(futures, out, samples=futures.n + 1)
    with pytest.raises(ValueError, match="samples"):
        fn(futures, out, samples=[0, futures.n])
    with pytest.raises(ValueError, match="samples"):
        fn(futures, out, samples=[1, 1])
    with pytest.raises(TypeError, match="samples"):
        fn(futures, out, samples=1.5)
    with pytest.raises(TypeError, match="samples"):
        fn(futures, out, samples=True)
    with pytest.raises(ValueError, match="out"):
        fn(futures, tmp_path / "x.jpg")
    with pytest.raises(FileNotFoundError, match="out"):
        fn(futures, tmp_path / "missing" / out.name)
    with pytest.raises(TypeError, match="title"):
        fn(futures, out, title=3)
    assert not list(tmp_path.iterdir())  # nothing written, no temporary file left


def test_bad_fan_arguments(tmp_path, futures, motion):
    out = tmp_path / "x.png"
    with pytest.raises(ValueError, match="every"):
        vl.plot_fan(futures, out, every=0)
    with pytest.raises(ValueError, match="every"):
        vl.plot_fan(futures, out, every=0.01)  # less than a frame at 25 fps
    with pytest.raises(ValueError, match="every"):
        vl.plot_fan(futures, out, every=0.001 / 4)  # 400 poses per row of a 100 s future
    with pytest.raises(TypeError, match="every"):
        vl.plot_fan(futures, out, every="0.5")
    with pytest.raises(ValueError, match="ground_truth"):
        vl.plot_fan(futures, out, ground_truth=motion[:10, :20])
    with pytest.raises(ValueError, match="past"):
        vl.plot_fan(futures, out, past=np.full((5, 22, 3), np.inf))
    with pytest.raises(TypeError, match="past"):
        vl.plot_fan(futures, out, past="past.npy")
    with pytest.raises(ValueError, match="past_poses"):
        vl.plot_fan(futures, out, past_poses=-1)
    with pytest.raises(ValueError, match="view"):
        vl.plot_fan(futures, out, view=(1.0,))
    assert not out.exists()


def test_bad_animation_arguments(tmp_path, futures):
    out = tmp_path / "x.gif"
    with pytest.raises(ValueError, match="fps"):
        vl.animate_futures(futures, out, fps=50.0)  # the futures have 25
    with pytest.raises(ValueError, match="fps"):
        vl.animate_futures(futures, out, fps=-1)
    with pytest.raises(ValueError, match="out"):
        vl.animate_futures(futures, tmp_path / "x.png")
    with pytest.raises(ValueError, match="size"):
        vl.animate_futures(futures, out, size=0)
    assert not out.exists()


def test_bad_timeline_arguments(tmp_path, futures):
    out = tmp_path / "x.png"
    with pytest.raises(ValueError, match=r"futures\.durations"):
        vl.plot_timeline(_bad(futures, durations=futures.durations[:-1]), out)
    with pytest.raises(ValueError, match=r"futures\.durations\[0\]"):
        vl.plot_timeline(_bad(futures, durations=[d[:-1] for d in futures.durations]), out)
    with pytest.raises(ValueError, match=r"futures\.durations\[0\]"):
        vl.plot_timeline(_bad(futures, durations=[d * 0 for d in futures.durations]), out)
    with pytest.raises(ValueError, match=r"futures\.labels"):
        vl.plot_timeline(_bad(futures, labels=[np.array(["a"] * d.size) for d in futures.durations]), out)
    with pytest.raises(ValueError, match=r"futures\.observed"):
        vl.plot_timeline(_bad(futures, observed={"labels": np.array([1, 2]), "durations": np.array([1]), "frames": np.array([0, 1])}), out)
    with pytest.raises(TypeError, match=r"futures\.observed"):
        vl.plot_timeline(_bad(futures, observed=[1, 2]), out)
    with pytest.raises(ValueError, match="cluster_names"):
        vl.plot_timeline(futures, out, cluster_names=["a", "b"])
    with pytest.raises(TypeError, match="cluster_names"):
        vl.plot_timeline(futures, out, cluster_names="abc")
    assert not out.exists()
