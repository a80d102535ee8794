"""humomo.viz and ``python -m humomo plot``: files written, shapes checked, real data drawn.

Small pictures (few frames, low dpi) so that the whole file runs in a few seconds.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")
PIL = pytest.importorskip("PIL")
from PIL import Image  # noqa: E402

from conftest import SHARED_DATA  # noqa: E402
from humomo import viz  # noqa: E402
from humomo.kinematics import MPI15_BONES  # noqa: E402

H36M = SHARED_DATA / "h36m"
BVH = SHARED_DATA / "cmu_raw_mocap" / "02_01.bvh"
needs_data = pytest.mark.skipif(not (H36M / "h36m_expmap_25fps.npz").exists(), reason="shared/data not present")


def _walker(frames: int = 6, joints: int = 15) -> np.ndarray:
    """A moving MPI-15-shaped pose sequence (x, z, y layout: column 2 up), in mm."""
    rng = np.random.default_rng(0)
    base = rng.normal(scale=150.0, size=(joints, 3))
    base[:, 2] = np.linspace(800.0, -900.0, joints)
    t = np.arange(frames)[:, None, None]
    return base[None] + 40.0 * np.sin(0.7 * t + np.arange(joints)[None, :, None])


def _png_ok(path: Path) -> tuple[int, int]:
    with Image.open(path) as im:
        im.verify()
    with Image.open(path) as im:
        return im.size


# --- import and tables ----------------------------------------------------------------


def test_import_does_not_load_matplotlib():
    code = "import sys, humomo, humomo.viz; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_parent_tables_match_the_skeleton_notes():
    assert len(viz.H36M_PARENTS) == 32 and len(viz.H36M_JOINT_NAMES) == 32
    assert len(viz.CMU_PARENTS) == 38 and len(viz.CMU_JOINT_NAMES) == 38
    for parents in (viz.H36M_PARENTS, viz.CMU_PARENTS):
        assert parents[0] == -1 and all(0 <= p < j for j, p in enumerate(parents) if j)
    # MPI-15: the same tree as the bone list.
    bones = {frozenset((viz.MPI15_PARENTS[j], j)) for j in range(15) if viz.MPI15_PARENTS[j] >= 0}
    assert bones == {frozenset(b) for b in MPI15_BONES}
    np.testing.assert_array_equal(viz.skeleton_parents("mpi15"), viz.MPI15_PARENTS)
    assert viz.skeleton_names("h36m")[8] == "l_ankle"


@needs_data
def test_h36m_parents_give_rigid_bones_on_real_data():
    from humomo.data import load_cmu, load_h36m

    pos = load_h36m(H36M, subjects=["S1"], actions=["walking"], warn=False)[("S1", "walking", 1)][:50]
    cmu = load_cmu(SHARED_DATA / "cmu", warn=False)[("test", "walking", 1)][:50]
    for p, parents in ((pos, viz.H36M_PARENTS), (cmu, viz.CMU_PARENTS)):
        for j, q in enumerate(parents):
            if q >= 0:
                length = np.linalg.norm(p[:, j] - p[:, q], axis=-1)
                np.testing.assert_allclose(length, length[0], atol=1e-6)
    # Column 2 is up: the head is above the ankles.
    assert (pos[:, 15, 2] > pos[:, 3, 2] + 1000).all()


# --- animations -----------------------------------------------------------------------


def test_animate_gif_frame_count_and_duration(tmp_path):
    seq = _walker(7)
    out = viz.animate(seq, "mpi15", tmp_path / "a.gif", fps=20, dpi=30, size=2)
    assert out == tmp_path / "a.gif"
    with Image.open(out) as im:
        assert im.format == "GIF" and im.n_frames == 7
        assert im.info["duration"] == 50


def test_animate_side_overlay_stride_and_parents_array(tmp_path):
    a, b = _walker(9), _walker(5) + 30.0  # the shorter one holds its last frame
    viz.animate([a, b], "mpi15", tmp_path / "s.gif", layout="side", labels=["gt", "pred"], title="t", stride=2, dpi=30, size=2)
    with Image.open(tmp_path / "s.gif") as im:
        assert im.n_frames == 5
        side_w = im.size[0]
    viz.animate(np.stack([a, a + 5]), viz.MPI15_PARENTS, tmp_path / "o.gif", layout="overlay", labels=["x", "y"],
                colors=["k", "tab:red"], dpi=30, size=2)
    with Image.open(tmp_path / "o.gif") as im:
        assert im.n_frames == 9 and im.size[0] < side_w
    # Flattened (T, 45) input and the auto stride that keeps a GIF at <= 50 fps.
    viz.animate(_walker(12).reshape(12, 45), "mpi15", tmp_path / "f.gif", fps=120, dpi=30, size=2)
    with Image.open(tmp_path / "f.gif") as im:
        assert im.n_frames == 3


def test_animate_bad_inputs(tmp_path):
    seq = _walker(4)
    with pytest.raises(ValueError, match="skeleton"):
        viz.animate(seq, "smpl", tmp_path / "a.gif")
    with pytest.raises(ValueError, match="skeleton"):
        viz.animate(seq, [0, 0, 1], tmp_path / "a.gif")  # joint 0 its own parent
    with pytest.raises(ValueError, match="skeleton: the parents of joint 0 form a cycle"):
        viz.animate(seq, [1, 0], tmp_path / "a.gif")
    with pytest.raises(ValueError, match=r"seqs: expected \(T, 32, 3\)"):
        viz.animate(seq, "h36m", tmp_path / "a.gif")
    with pytest.raises(ValueError, match=r"seqs\[1\]"):
        viz.animate([seq, seq[:, :14]], "mpi15", tmp_path / "a.gif")
    with pytest.raises(ValueError, match="layout"):
        viz.animate(seq, "mpi15", tmp_path / "a.gif", layout="grid")
    with pytest.raises(ValueError, match="labels"):
        viz.animate([seq, seq], "mpi15", tmp_path / "a.gif", labels=["one"])
    with pytest.raises(ValueError, match="colors"):
        viz.animate(seq, "mpi15", tmp_path / "a.gif", colors=["notacolour"])
    with pytest.raises(ValueError, match="path"):
        viz.animate(seq, "mpi15", tmp_path / "a.avi")
    with pytest.raises(ValueError, match="stride"):
        viz.animate(seq, "mpi15", tmp_path / "a.gif", fps=120, stride=1)
    with pytest.raises(ValueError, match="fps"):
        viz.animate(seq, "mpi15", tmp_path / "a.gif", fps=0)
    with pytest.raises(ValueError, match="up"):
        viz.animate(seq, "mpi15", tmp_path / "a.gif", up="x")
    with pytest.raises(ValueError, match="seqs: contains inf"):
        viz.animate(np.full_like(seq, np.inf), "mpi15", tmp_path / "a.gif")
    with pytest.raises(FileNotFoundError, match="path"):
        viz.animate(seq, "mpi15", tmp_path / "nope" / "a.gif")
    assert not list(tmp_path.iterdir())


def test_mp4_needs_ffmpeg(tmp_path):
    from matplotlib import animation

    seq = _walker(4)
    if animation.writers.is_available("ffmpeg"):
        viz.animate(seq, "mpi15", tmp_path / "a.mp4", dpi=30, size=2)
        assert (tmp_path / "a.mp4").stat().st_size > 0
    else:
        with pytest.raises(RuntimeError, match="ffmpeg"):
            viz.animate(seq, "mpi15", tmp_path / "a.mp4")


def test_plot_pose_png(tmp_path):
    fig = viz.plot_pose([_walker(5), _walker(5)], "mpi15", tmp_path / "p.png", frame=-1, labels=["a", "b"], fps=25, dpi=40)
    assert fig.axes and _png_ok(tmp_path / "p.png")[0] > 0
    with pytest.raises(ValueError, match="frame"):
        viz.plot_pose(_walker(5), "mpi15", frame=5)
    with pytest.raises(ValueError, match="view"):
        viz.plot_pose(_walker(5), "mpi15", view=(10,))


# --- static plots ---------------------------------------------------------------------


def test_plot_keyposes(tmp_path):
    import humomo

    seq = _walker(40)
    idx = humomo.keyposes(seq.reshape(40, -1), threshold=50.0)
    fig = viz.plot_keyposes(seq, idx, 3, tmp_path / "k.png", fps=25, dpi=40)
    assert len(fig.axes) == 1 and _png_ok(tmp_path / "k.png")
    # Without the reconstruction any increasing indices do.
    viz.plot_keyposes(seq, [3, 10, 20], 0, reconstruction=False)
    with pytest.raises(ValueError, match="indices"):
        viz.plot_keyposes(seq, [3, 10, 20], 0)  # reconstruction needs 0 and T-1
    with pytest.raises(ValueError, match="indices"):
        viz.plot_keyposes(seq, [0, 5, 5, 39], 0)
    with pytest.raises(ValueError, match="joint"):
        viz.plot_keyposes(seq, idx, 15)
    with pytest.raises(ValueError, match="seq"):
        viz.plot_keyposes(seq[:, :, :2], idx, 0)


def test_plot_cluster_grid(tmp_path):
    centers = _walker(5)
    fig = viz.plot_cluster_grid(centers.reshape(5, -1), "mpi15", tmp_path / "g.png", ncols=3, counts=[5, 4, 3, 2, 1], dpi=30, title="k=5")
    assert len(fig.axes) == 5 and _png_ok(tmp_path / "g.png")
    with pytest.raises(ValueError, match="centers"):
        viz.plot_cluster_grid(centers, "h36m")
    with pytest.raises(ValueError, match="counts"):
        viz.plot_cluster_grid(centers, "mpi15", counts=[1, 2])
    with pytest.raises(ValueError, match="ncols"):
        viz.plot_cluster_grid(centers, "mpi15", ncols=0)
    with pytest.raises(ValueError, match="skeleton"):
        viz.plot_cluster_grid(centers, "nope")


def test_plot_error_curves(tmp_path):
    h = [80, 160, 320, 400, 560, 1000]
    fig = viz.plot_error_curves(h, {"zero velocity": [10, 20, 40, 50, 60, 80], "ours": [8, 15, np.nan, 30, 45, 60]},
                                tmp_path / "e.png", title="walking", dpi=40)
    assert fig.axes[0].get_ylabel() == "MPJPE (mm)" and _png_ok(tmp_path / "e.png")
    with pytest.raises(ValueError, match=r"errors\['ours'\]"):
        viz.plot_error_curves(h, {"ours": [1, 2, 3]})
    with pytest.raises(ValueError, match="horizons_ms"):
        viz.plot_error_curves([[80, 160]], {"ours": [1, 2]})
    with pytest.raises(ValueError, match="errors"):
        viz.plot_error_curves(h, {})


def test_plot_trajectories(tmp_path):
    th = np.linspace(0, 2 * np.pi, 50)
    ring = np.c_[3 * np.cos(th), 3 * np.sin(th), np.full_like(th, 2.0)]
    fig = viz.plot_trajectories({"constant rotation": ring, "random": ring[:, :2] * 0.5}, tmp_path / "t.png",
                                subject=np.zeros((50, 15, 3)), dpi=40)
    assert fig.axes and _png_ok(tmp_path / "t.png")
    viz.plot_trajectories({"a": ring}, subject=[0.0, 0.0])
    with pytest.raises(ValueError, match=r"trajectories\['a'\]"):
        viz.plot_trajectories({"a": ring[:, :1]})
    with pytest.raises(ValueError, match="subject"):
        viz.plot_trajectories({"a": ring}, subject=[1.0])
    with pytest.raises(ValueError, match="trajectories"):
        viz.plot_trajectories([])


# --- the command line on real data ----------------------------------------------------


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "humomo", "plot", *args], capture_output=True, text=True)


@needs_data
def test_cli_skeleton_keyposes_clusters(tmp_path):
    r = _cli("skeleton", "--data", str(H36M), "--subject", "S5", "--action", "walking", "--subaction", "1",
             "--frames", "0:8", "--dpi", "30", "--size", "2", "--out", str(tmp_path / "w.gif"))
    assert r.returncode == 0, r.stderr
    with Image.open(tmp_path / "w.gif") as im:
        assert im.n_frames == 8
    r = _cli("keyposes", "--data", str(H36M), "--subject", "S1", "--action", "walking", "--joint", "8",
             "--threshold", "500", "--frames", "0:100", "--out", str(tmp_path / "kp.png"))
    assert r.returncode == 0, r.stderr
    assert "keyposes" in r.stdout and _png_ok(tmp_path / "kp.png")
    r = _cli("clusters", "--data", str(H36M), "--subject", "S1", "--action", "walking", "eating", "--k", "4",
             "--ncols", "4", "--out", str(tmp_path / "c.png"))
    assert r.returncode == 0, r.stderr
    assert _png_ok(tmp_path / "c.png")


@needs_data
def test_cli_bvh(tmp_path):
    r = _cli("bvh", str(BVH), "--frames", "0:40", "--dpi", "30", "--size", "2", "--out", str(tmp_path / "b.gif"))
    assert r.returncode == 0, r.stderr
    with Image.open(tmp_path / "b.gif") as im:
        assert im.n_frames == 8  # 40 frames at 120 fps, every 5th: 24 fps
    r = _cli("bvh", str(BVH), "--frames", "5", "--center", "--out", str(tmp_path / "b.png"))
    assert r.returncode == 0, r.stderr
    assert _png_ok(tmp_path / "b.png")


@needs_data
@pytest.mark.parametrize(
    "args, message",
    [
        (["skeleton", "--data", "/nonexistent/h36m", "--subject", "S5", "--action", "walking"], "does not exist"),
        (["skeleton", "--data", str(H36M), "--subject", "S5", "--action", "discussion"], "missing from this release"),
        (["skeleton", "--data", str(H36M), "--subject", "S99", "--action", "walking"], "subjects"),
        (["skeleton", "--data", str(H36M), "--subject", "S5", "--action", "walking", "--frames", "a:b"], "--frames"),
        (["keyposes", "--data", str(H36M), "--subject", "S1", "--action", "walking", "--joint", "40", "--threshold", "500"], "--joint"),
        (["clusters", "--data", str(H36M), "--subject", "S1", "--action", "walking", "--k", "0"], "--k"),
        (["bvh", "/nonexistent.bvh"], "nonexistent"),
    ],
)
def test_cli_errors(tmp_path, args, message):
    r = _cli(*args, "--out", str(tmp_path / "x.png"))
    assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "x.png").exists()


@needs_data
def test_cli_data_summary_finds_h36m_beside_its_raw_texts():
    # The h36m folder also holds raw/S*/<action>_<sub>.txt, which must not make it look like CMU.
    r = subprocess.run([sys.executable, "-m", "humomo", "data", "summary", str(H36M)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    # `python -m humomo data summary` is the Rust inventory (the one `humomo` command line).
    assert r.stdout.startswith("Human3.6M: 189 sequences")
