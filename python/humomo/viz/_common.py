"""What every picture of :mod:`humomo.viz` shares: matplotlib (imported lazily), figures and
saving, the named skeletons and their parsing, pose-array checks, colours, the 3D panel setup
and skeleton line artists, and small argument checks (views, frame rates, GIF strides).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..data.skeletons import KINECT_JOINTS, KINECT_PARENTS
from ..kinematics import MPI15_NAMES

#: Parent of each of the 32 Human3.6M joints (shared/data/h36m/SKELETON.md).
H36M_PARENTS: tuple[int, ...] = (
    -1, 0, 1, 2, 3, 4, 0, 6, 7, 8, 9, 0, 11, 12, 13, 14,
    12, 16, 17, 18, 19, 20, 19, 22, 12, 24, 25, 26, 27, 28, 27, 30,
)
#: Parent of each of the 38 CMU-Mocap exp-map joints (shared/data/cmu/SKELETON.md).
CMU_PARENTS: tuple[int, ...] = (
    -1, 0, 1, 2, 3, 4, 5, 0, 7, 8, 9, 10, 11, 0, 13, 14, 15, 16, 17, 18,
    15, 20, 21, 22, 23, 24, 25, 23, 27, 15, 29, 30, 31, 32, 33, 34, 32, 36,
)
#: Parent of each MPI-15 joint (the tree of :data:`humomo.kinematics.MPI15_BONES`, rooted at spine1, 14).
MPI15_PARENTS: tuple[int, ...] = (1, 14, 1, 2, 3, 1, 5, 6, 14, 8, 9, 14, 11, 12, -1)

#: Roles of the 32 Human3.6M joints (SKELETON.md's common naming; ``l_``/``r_`` = side).
H36M_JOINT_NAMES: tuple[str, ...] = (
    "hip", "r_hip", "r_knee", "r_ankle", "r_toe_base", "r_toe_end",
    "l_hip", "l_knee", "l_ankle", "l_toe_base", "l_toe_end",
    "spine_root", "spine", "thorax", "neck", "head",
    "l_arm_root", "l_shoulder", "l_elbow", "l_wrist", "l_hand", "l_thumb", "l_hand_end", "l_hand_site",
    "r_arm_root", "r_shoulder", "r_elbow", "r_wrist", "r_hand", "r_thumb", "r_hand_end", "r_hand_site",
)
#: Roles of the 38 CMU-Mocap joints ("left" = the ASF ``l*`` bones).
CMU_JOINT_NAMES: tuple[str, ...] = (
    "root", "l_leg_root", "l_hip", "l_knee", "l_ankle", "l_toe_base", "l_toe_end",
    "r_leg_root", "r_hip", "r_knee", "r_ankle", "r_toe_base", "r_toe_end",
    "spine_root", "lower_back", "thorax", "thorax_copy", "lower_neck", "upper_neck", "head",
    "l_clavicle_root", "l_shoulder", "l_elbow", "l_wrist", "l_hand", "l_hand_end", "l_fingers_end",
    "l_thumb_root", "l_thumb_end",
    "r_clavicle_root", "r_shoulder", "r_elbow", "r_wrist", "r_hand", "r_hand_end", "r_fingers_end",
    "r_thumb_root", "r_thumb_end",
)
#: Roles of UI-PRMD's 22 Kinect joints (``humomo.data.skeletons.KINECT_JOINTS``, side prefixed).
KINECT_JOINT_NAMES: tuple[str, ...] = tuple(
    n.lower().replace("left ", "l_").replace("right ", "r_").replace(" ", "_") for n in KINECT_JOINTS)
#: The named skeletons.
SKELETON_NAMES: tuple[str, ...] = ("h36m", "cmu", "mpi15", "kinect")

_NAMED: dict[str, tuple[tuple[int, ...], tuple[str, ...]]] = {
    "h36m": (H36M_PARENTS, H36M_JOINT_NAMES),
    "cmu": (CMU_PARENTS, CMU_JOINT_NAMES),
    "mpi15": (MPI15_PARENTS, MPI15_NAMES),
    "kinect": (KINECT_PARENTS, KINECT_JOINT_NAMES),
}
_PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf")
_GIF_MAX_FPS = 50.0  # GIF delays are in 1/100 s and viewers slow down anything under 2/100 s


# --------------------------------------------------------------------------------------
# matplotlib, imported lazily


def _mpl() -> Any:
    try:
        import matplotlib
        from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: F401
        from matplotlib.figure import Figure  # noqa: F401
        from mpl_toolkits.mplot3d import Axes3D  # noqa: F401  (registers the 3d projection)
    except ImportError as e:  # pragma: no cover - exercised only without matplotlib
        raise ImportError("humomo.viz needs matplotlib and pillow: pip install humomo[viz]") from e
    return matplotlib


def _animation_writer(suffix: str, fps: float, arg: str) -> Any:
    """The matplotlib writer of an animation file: pillow for ``.gif``, ffmpeg (h264) otherwise;
    a clear error naming ``arg`` when the one needed is missing."""
    mpl = _mpl()
    from matplotlib import animation

    if suffix == ".gif":
        try:
            import PIL  # noqa: F401
        except ImportError as e:  # pragma: no cover
            raise ImportError("writing a GIF needs pillow: pip install humomo[viz]") from e
        return animation.PillowWriter(fps=fps)
    if not animation.writers.is_available("ffmpeg"):
        raise RuntimeError(
            f"{arg}: writing .mp4 needs ffmpeg, which matplotlib did not find "
            f"(animation.ffmpeg_path = {mpl.rcParams['animation.ffmpeg_path']!r}); install ffmpeg or write a .gif"
        )
    return animation.FFMpegWriter(fps=fps, codec="h264", extra_args=["-pix_fmt", "yuv420p"])


def _figure(figsize: tuple[float, float], dpi: float) -> Any:
    _mpl()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, path: str | Path | None, dpi: float | None = None) -> None:
    if path is not None:
        p = Path(path)
        if not p.parent.exists():
            raise FileNotFoundError(f"path: folder {p.parent} does not exist")
        fig.savefig(p, dpi=dpi if dpi is not None else fig.dpi)


# --------------------------------------------------------------------------------------
# skeletons and inputs


def skeleton_parents(skeleton: str | Sequence[int] | np.ndarray) -> np.ndarray:
    """The parents array (int64, -1 for roots) of a named skeleton, a parents array or a BvhMotion."""
    return _skeleton(skeleton)[0]


def skeleton_names(skeleton: str | Sequence[int] | np.ndarray) -> tuple[str, ...]:
    """Joint names of a named skeleton or a BvhMotion ("joint 3" style for a bare parents array)."""
    parents, _, names = _skeleton(skeleton)
    return names if names is not None else tuple(f"joint {j}" for j in range(parents.size))


def _skeleton(skeleton: Any) -> tuple[np.ndarray, np.ndarray | None, tuple[str, ...] | None]:
    """(parents, side per joint (+1 left, -1 right, 0 centre) or None, joint names or None)."""
    if hasattr(skeleton, "parents") and hasattr(skeleton, "names"):  # a BvhMotion
        parents = np.asarray(skeleton.parents, dtype=np.int64)
        names = tuple(str(n) for n in skeleton.names)
        return _skeleton(parents)[0], np.array([_bvh_side(n) for n in names]), names
    if isinstance(skeleton, str):
        key = skeleton.lower()
        if key not in _NAMED:
            raise ValueError(f"skeleton: unknown skeleton {skeleton!r}; expected one of {SKELETON_NAMES} or a parents array")
        parents, names = _NAMED[key]
        side = np.array([1 if n.startswith("l_") else -1 if n.startswith("r_") else 0 for n in names])
        return np.array(parents, dtype=np.int64), side, names
    try:
        arr = np.asarray(skeleton)
    except Exception as e:  # noqa: BLE001
        raise ValueError(f"skeleton: expected a name {SKELETON_NAMES} or a parents array, got {type(skeleton).__name__}") from e
    integral = np.issubdtype(arr.dtype, np.integer) or (
        np.issubdtype(arr.dtype, np.floating) and np.isfinite(arr).all() and np.all(arr == np.round(arr))
    )
    if arr.ndim != 1 or arr.size == 0 or arr.dtype == bool or not integral:
        raise ValueError(f"skeleton: expected a name {SKELETON_NAMES} or a 1-D integer parents array, got {skeleton!r:.80}")
    parents = arr.astype(np.int64)
    j = np.arange(parents.size)
    bad = (parents < -1) | (parents >= parents.size) | (parents == j)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise ValueError(f"skeleton: parents[{k}] = {parents[k]} is not -1 or another joint index in [0, {parents.size})")
    for k in range(parents.size):  # every chain must end in a root
        q, steps = k, 0
        while q >= 0 and steps <= parents.size:
            q, steps = int(parents[q]), steps + 1
        if q >= 0:
            raise ValueError(f"skeleton: the parents of joint {k} form a cycle (no root)")
    return parents, None, None


def _bvh_side(name: str) -> int:
    """+1 left, -1 right, 0 centre from a BVH joint name (LeftArm, LThumb, lhand, RHipJoint, ...)."""
    n = name.strip()
    low = n.lower()
    if low.startswith("left") or (len(n) > 1 and n[0] == "L" and n[1].isupper()) or (low.startswith("l") and low[1:] in ("hand", "fingers", "thumb")):
        return 1
    if low.startswith("right") or (len(n) > 1 and n[0] == "R" and n[1].isupper()) or (low.startswith("r") and low[1:] in ("hand", "fingers", "thumb")):
        return -1
    return 0


def _pose_seq(a: Any, joints: int, name: str, what: str) -> np.ndarray:
    """One sequence as float64 (T, J, 3); (J, 3) is one frame, (T, 3 J) is flattened."""
    try:
        x = np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name}: expected numeric positions, got {type(a).__name__}") from e
    if x.ndim == 2 and x.shape == (joints, 3):
        x = x[None]
    elif x.ndim == 2 and x.shape[1] == 3 * joints:
        x = x.reshape(x.shape[0], joints, 3)
    if x.ndim != 3 or x.shape[1:] != (joints, 3) or x.shape[0] == 0:
        raise ValueError(f"{name}: expected (T, {joints}, 3) positions of {what} (or (T, {3 * joints})), got shape {x.shape}")
    if np.isinf(x).any():
        raise ValueError(f"{name}: contains inf")
    if np.isnan(x).all():
        raise ValueError(f"{name}: all values are NaN")
    return x


def _pose_seqs(seqs: Any, joints: int, what: str) -> list[np.ndarray]:
    if isinstance(seqs, np.ndarray) and seqs.ndim == 4:
        items = list(seqs)
    elif isinstance(seqs, np.ndarray) or not isinstance(seqs, (list, tuple)):
        return [_pose_seq(seqs, joints, "seqs", what)]
    else:
        items = list(seqs)
    if not items:
        raise ValueError("seqs: no sequences given")
    return [_pose_seq(s, joints, f"seqs[{i}]", what) for i, s in enumerate(items)]


def _what(skeleton: Any) -> str:
    return f"the {skeleton} skeleton" if isinstance(skeleton, str) else "the skeleton"


def _to_plot(pos: np.ndarray, up: str) -> np.ndarray:
    """Data columns -> plot (X, Y, Z) with Z up, as a proper rotation (no mirror)."""
    if up == "z":  # (x, z, y) of a right-handed y-up frame: plot (x, -z, y)
        return np.stack([pos[..., 0], -pos[..., 1], pos[..., 2]], axis=-1)
    if up == "y":  # right-handed (x, y, z), y up: plot (x, -z, y)
        return np.stack([pos[..., 0], -pos[..., 2], pos[..., 1]], axis=-1)
    raise ValueError(f"up: expected 'z' (the papers' (x, z, y) FK layout) or 'y' (right-handed y-up, BVH), got {up!r}")


def _colors(colors: Any, n: int) -> list[Any]:
    if colors is None:
        return [_PALETTE[i % len(_PALETTE)] for i in range(n)]
    if isinstance(colors, str) or len(colors) != n:
        raise ValueError(f"colors: expected one colour per sequence ({n}), got {colors!r}")
    _mpl()
    from matplotlib.colors import is_color_like

    for i, c in enumerate(colors):
        if not is_color_like(c):
            raise ValueError(f"colors[{i}]: not a matplotlib colour: {c!r}")
    return list(colors)


def _labels(labels: Any, n: int) -> list[str] | None:
    if labels is None:
        return None
    if isinstance(labels, str) or len(labels) != n:
        raise ValueError(f"labels: expected one label per sequence ({n}), got {labels!r}")
    return [str(s) for s in labels]


def _shade(color: Any, factor: float) -> tuple[float, float, float]:
    from matplotlib.colors import to_rgb

    r, g, b = to_rgb(color)
    return (r * factor, g * factor, b * factor)


def _limits(points: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Equal-scale box around all points (plot coordinates): (lo, hi) per axis."""
    allp = np.concatenate([p.reshape(-1, 3) for p in points])
    lo, hi = np.nanmin(allp, axis=0), np.nanmax(allp, axis=0)
    height = max(hi[2] - lo[2], 1e-9)
    spans = np.maximum(hi[:2] - lo[:2], 0.6 * height)
    centre = (lo + hi) / 2
    pad = 0.04 * max(spans.max(), height)
    lo_out = np.array([centre[0] - spans[0] / 2 - pad, centre[1] - spans[1] / 2 - pad, lo[2]])
    hi_out = np.array([centre[0] + spans[0] / 2 + pad, centre[1] + spans[1] / 2 + pad, hi[2] + pad])
    return lo_out, hi_out


def _fit_3d(lo: np.ndarray, hi: np.ndarray, view: tuple[float, float], width: float, margin: float = 0.94) -> tuple[float, float]:
    """(height, zoom) of a 3D panel ``width`` wide that shows the box [lo, hi] as large as fits.

    A 3D axes draws in a square of side min(width, height); the box's projection (orthographic)
    is measured at zoom 1, the panel's height follows its aspect (within limits), and the zoom
    makes it fill the panel (the artists are drawn unclipped, so they may leave the square)."""
    import itertools

    from mpl_toolkits.mplot3d import proj3d

    fig = _figure((1.0, 1.0), 100)
    ax = fig.add_axes((0, 0, 1, 1), projection="3d")
    _setup_3d(ax, lo, hi, view, ground=False, zoom=1.0)
    c = np.array(list(itertools.product(*zip(lo, hi))))
    x, y, _ = proj3d.proj_transform(c[:, 0], c[:, 1], c[:, 2], ax.get_proj())
    pix = ax.transData.transform(np.c_[x, y]) / 100.0  # in units of the square's side
    a = 2 * np.abs(pix[:, 0] - 0.5).max()
    b = 2 * np.abs(pix[:, 1] - 0.5).max()
    height = width * float(np.clip(b / a, 0.45, 1.4))
    side = min(width, height)
    zoom = margin * min(width / (a * side), height / (b * side))
    return height, float(zoom)


def _even(inches: float, dpi: float) -> float:
    """Inches rounded to an even number of pixels (video encoders need even sizes)."""
    return max(2, 2 * round(inches * dpi / 2)) / dpi


def _setup_3d(ax: Any, lo: np.ndarray, hi: np.ndarray, view: tuple[float, float], ground: bool, zoom: float) -> None:
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(hi - lo), zoom=zoom)
    ax.set_proj_type("ortho")
    ax.view_init(elev=view[0], azim=view[1])
    ax.set_axis_off()
    ax.computed_zorder = False
    if ground:
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection

        z = lo[2]
        quad = [[(lo[0], lo[1], z), (hi[0], lo[1], z), (hi[0], hi[1], z), (lo[0], hi[1], z)]]
        ax.add_collection3d(Poly3DCollection(quad, facecolors=(0.85, 0.85, 0.85, 0.5), edgecolors="none", zorder=0, clip_on=False))
        for k in np.linspace(0, 1, 9):
            x = lo[0] + k * (hi[0] - lo[0])
            y = lo[1] + k * (hi[1] - lo[1])
            ax.plot([x, x], [lo[1], hi[1]], [z, z], color="0.7", lw=0.5, zorder=1, clip_on=False)
            ax.plot([lo[0], hi[0]], [y, y], [z, z], color="0.7", lw=0.5, zorder=1, clip_on=False)


class _Figure3D:
    """Line artists of one skeleton drawn per side group, updated frame by frame."""

    def __init__(self, ax: Any, parents: np.ndarray, side: np.ndarray | None, color: Any, lw: float, zorder: int):
        bones = [(int(p), j) for j, p in enumerate(parents) if p >= 0]
        groups: dict[int, list[tuple[int, int]]] = {}
        for p, j in bones:
            groups.setdefault(int(side[j]) if side is not None else 0, []).append((p, j))
        self.groups = []
        for s, bs in sorted(groups.items()):
            c = _shade(color, 0.55) if s < 0 else color
            (line,) = ax.plot([], [], [], color=c, lw=lw, marker="o", ms=lw * 0.9, solid_capstyle="round", zorder=zorder, clip_on=False)
            idx = np.array(bs, dtype=np.int64)
            self.groups.append((line, idx))

    def update(self, pose: np.ndarray) -> None:
        for line, idx in self.groups:
            seg = np.full((idx.shape[0], 3, 3), np.nan)
            seg[:, 0] = pose[idx[:, 0]]
            seg[:, 1] = pose[idx[:, 1]]
            flat = seg.reshape(-1, 3)
            line.set_data_3d(flat[:, 0], flat[:, 1], flat[:, 2])



def _view(view: Any) -> tuple[float, float]:
    try:
        elev, azim = (float(v) for v in view)
    except (TypeError, ValueError):
        raise ValueError(f"view: expected (elevation, azimuth) in degrees, got {view!r}") from None
    if not (math.isfinite(elev) and math.isfinite(azim)):
        raise ValueError(f"view: expected finite angles, got {view!r}")
    return elev, azim


def _auto_stride(suffix: str, fps: float) -> int:
    """1, or for a GIF of fast data the stride that plays it at about 25 fps."""
    return 1 if suffix.lower() != ".gif" or fps <= _GIF_MAX_FPS else math.ceil(fps / 25.0)


def _check_fps(fps: Any) -> float:
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not math.isfinite(fps) or fps <= 0:
        raise ValueError(f"fps: expected a positive frame rate, got {fps!r}")
    return float(fps)

