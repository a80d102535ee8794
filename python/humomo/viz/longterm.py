"""Pictures of sampled long-term futures (thesis chapter 5, :mod:`humomo.longterm`).

- :func:`plot_fan`: the Fig. 5.6 picture. One row per sampled future (a first row for the
  ground truth when given), each a strip of skeletons at t = 0, 0.5, 1, ... s drawn side by
  side along a time axis in seconds; the observed poses (t <= 0) are grey.
- :func:`animate_futures`: several futures (and the ground truth) played side by side, one
  3D panel each, all from the same camera with the same limits.
- :func:`plot_timeline`: the keypose labels of each future as a bar of segments, one per
  sampled keypose, ``durations[b][i]`` frames long, coloured by cluster label; the observed
  keyposes (negative times) in grey.

Every function takes a :class:`humomo.longterm.Futures` (or any object with its fields) and
writes a file (written to a temporary name in the same folder and renamed, so an interrupted
write never leaves half a picture); it returns the path. The figures are plain Agg figures
(pyplot is never used), dropped once the file is written.

Poses are the model's joints (``futures.joints``: :data:`humomo.kinematics.H36M_USED_22` or
:data:`~humomo.kinematics.CMU_USED_25`, or any subset of the 32-joint Human3.6M / 38-joint CMU
skeleton), root-centred, axes (x, z, y) as humomo's forward kinematics gives them. For drawing
they are put back into the full skeleton: the joints the protocols drop copy the coincident
joints they are filled in from (:data:`humomo.kinematics.H36M_FILL_IN`, ``CMU_FILL_IN``), and the
pelvis joints, which do not move once the root rotation and translation are zeroed (hip, hip
joints, spine root; CMU also the leg roots), take their place in the rest pose of the forward
kinematics. Any other missing joint is skipped (its children hang from the nearest drawn
ancestor). ``past`` and ``ground_truth`` may be given in the model's joints or as full-skeleton
positions.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Callable, Mapping, Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from .._atomic import _umask
from ..kinematics import CMU_FILL_IN, CMU_USED_25, H36M_FILL_IN, H36M_USED_22
from ._common import (
    _GIF_MAX_FPS,
    _PALETTE,
    _auto_stride,
    _even,
    _figure,
    _Figure3D,
    _fit_3d,
    _limits,
    _animation_writer,
    _setup_3d,
    _shade,
    _skeleton,
    _to_plot,
    _view,
)

__all__ = ["plot_fan", "animate_futures", "plot_timeline"]

_STATIC = (".png", ".pdf", ".svg")
_MAX_COLUMNS = 200  # poses per row of plot_fan
_MAX_ROWS = 100  # rows of plot_fan / plot_timeline
# Joints that sit still in root-centred forward kinematics (root rotation and translation
# zeroed): the root and the joints hanging from it with no rotation of their own. Checked on
# the releases: constant over every frame, equal to the rest pose.
_FIXED = {"h36m": (0, 1, 6, 11), "cmu": (0, 1, 2, 7, 8, 13)}
_FULL = {"h36m": (32, H36M_USED_22, H36M_FILL_IN), "cmu": (38, CMU_USED_25, CMU_FILL_IN)}
_OBSERVED_COLOR = "0.55"
_NOW_COLOR = "0.35"
_GT_COLOR = "0.1"


# --------------------------------------------------------------------------------------
# inputs


class _Futures:
    """The checked fields of a Futures-like object."""

    def __init__(self, futures: Any, *, tokens: bool = False) -> None:
        if isinstance(futures, (np.ndarray, list, tuple, dict, str, bytes)) or not all(
            hasattr(futures, a) for a in ("poses", "fps", "joints")
        ):
            raise TypeError(
                f"futures: expected a humomo.longterm.Futures (poses, fps, joints, ...), got {type(futures).__name__}"
            )
        try:
            poses = np.asarray(futures.poses, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise TypeError(f"futures.poses: expected a numeric array, got {type(futures.poses).__name__}") from e
        if poses.ndim != 4 or poses.shape[3] != 3 or 0 in poses.shape:
            raise ValueError(f"futures.poses: expected (n, frames, joints, 3) positions, got shape {poses.shape}")
        if not np.isfinite(poses).all():
            raise ValueError("futures.poses: contains NaN or inf")
        fps = futures.fps
        if isinstance(fps, bool) or not isinstance(fps, (int, float, np.integer, np.floating)) or not math.isfinite(fps) or fps <= 0:
            raise ValueError(f"futures.fps: expected a positive frame rate, got {fps!r}")
        try:
            joints = tuple(int(j) for j in futures.joints)
        except (TypeError, ValueError) as e:
            raise TypeError(f"futures.joints: expected joint indices, got {futures.joints!r:.80}") from e
        if len(joints) != poses.shape[2]:
            raise ValueError(f"futures.joints: {len(joints)} joints but futures.poses has {poses.shape[2]} per pose")
        self.poses = poses
        self.n, self.frames, self.J = poses.shape[:3]
        self.fps = float(fps)
        self.skel = _Skeleton.of(joints)
        self.observed = getattr(futures, "observed", None)
        last = None
        if isinstance(self.observed, Mapping) and self.observed.get("last_pose") is not None:
            lp = np.asarray(self.observed["last_pose"], dtype=np.float64)
            if lp.size == 3 * self.J and np.isfinite(lp).all():
                last = lp.reshape(self.J, 3)
        self.last_pose = last
        if tokens:
            self.labels = self._int_lists(futures, "labels")
            self.durations = self._int_lists(futures, "durations")
            for b, (lab, dur) in enumerate(zip(self.labels, self.durations)):
                if lab.shape != dur.shape:
                    raise ValueError(f"futures.durations[{b}]: {dur.size} durations for {lab.size} labels")
                if (dur < 1).any():
                    raise ValueError(f"futures.durations[{b}]: durations must be >= 1 frame, got {dur.tolist()!r:.80}")
                if (lab < 0).any():
                    raise ValueError(f"futures.labels[{b}]: labels must be >= 0, got {lab.tolist()!r:.80}")

    def _int_lists(self, futures: Any, name: str) -> list[np.ndarray]:
        v = getattr(futures, name, None)
        if v is None or isinstance(v, (str, bytes)) or len(v) != self.n:
            got = "nothing" if v is None else f"{len(v)} entries" if hasattr(v, "__len__") else type(v).__name__
            raise ValueError(f"futures.{name}: expected one array per sample ({self.n}), got {got}")
        out = []
        for b, a in enumerate(v):
            arr = np.asarray(a)
            if arr.ndim != 1 or not (np.issubdtype(arr.dtype, np.integer) or arr.size == 0):
                raise ValueError(f"futures.{name}[{b}]: expected a 1-D integer array, got {a!r:.80}")
            out.append(arr.astype(np.int64))
        return out


class _Skeleton:
    """The full skeleton the model's joints come from, and how to draw them."""

    def __init__(self, name: str, joints: tuple[int, ...]) -> None:
        total, _, fill = _FULL[name]
        self.name, self.joints, self.total = name, joints, total
        self.parents, self.side, _ = _skeleton(name)
        have = set(joints)
        fill = {d: s for d, s in fill.items() if s in have}
        fixed = [j for j in _FIXED[name] if j not in have]
        self.fill = fill
        self.fixed = np.array(fixed, dtype=np.int64)
        self.rest = _rest_pose(name)[self.fixed]
        known = have | set(fill) | set(fixed)
        # Bones: each known joint hangs from its nearest known ancestor.
        bones = []
        for j in sorted(known):
            p = int(self.parents[j])
            while p >= 0 and p not in known:
                p = int(self.parents[p])
            if p >= 0:
                bones.append((p, j))
        self.bones = np.array(bones, dtype=np.int64).reshape(-1, 2)
        self.bone_side = np.array([self.side[j] for _, j in bones], dtype=np.int64)
        # A parents array of the known joints for _Figure3D (unknown joints stay NaN, no bone).
        par = np.full(total, -1, dtype=np.int64)
        for p, j in bones:
            par[j] = p
        self.draw_parents = par
        self.root = 0

    @staticmethod
    def of(joints: tuple[int, ...]) -> _Skeleton:
        if tuple(joints) == H36M_USED_22 or tuple(joints) == tuple(range(32)):
            return _Skeleton("h36m", joints)
        if tuple(joints) == CMU_USED_25 or tuple(joints) == tuple(range(38)):
            return _Skeleton("cmu", joints)
        if not joints or len(set(joints)) != len(joints) or min(joints) < 0 or max(joints) >= 38:
            raise ValueError(
                f"futures.joints: expected distinct joint indices of the 32-joint Human3.6M or 38-joint CMU skeleton, got {joints!r:.120}"
            )
        return _Skeleton("h36m" if max(joints) < 32 else "cmu", joints)

    def expand(self, poses: np.ndarray) -> np.ndarray:
        """Model joints ``(..., J, 3)`` -> full skeleton ``(..., total, 3)`` (NaN where unknown)."""
        out = np.full(poses.shape[:-2] + (self.total, 3), np.nan)
        out[..., list(self.joints), :] = poses
        for d, s in self.fill.items():
            out[..., d, :] = out[..., s, :]
        if self.fixed.size:
            out[..., self.fixed, :] = self.rest
        return out

    def poses(self, a: Any, name: str, J: int) -> np.ndarray:
        """``past`` / ``ground_truth``: ``(T, J, 3)`` / ``(T, 3 J)`` in the model's joints or
        ``(T, total, 3)`` full-skeleton positions -> full skeleton ``(T, total, 3)``."""
        if isinstance(a, (str, bytes)):
            raise TypeError(f"{name}: expected an array of poses, got {type(a).__name__}")
        try:
            x = np.asarray(a, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise TypeError(f"{name}: expected a numeric array of poses, got {type(a).__name__}") from e
        if x.ndim == 2 and x.shape[1] in (3 * J, 3 * self.total):
            x = x.reshape(x.shape[0], -1, 3)
        if x.ndim != 3 or x.shape[2] != 3 or x.shape[1] not in (J, self.total) or x.shape[0] == 0:
            raise ValueError(
                f"{name}: expected (frames, {J}, 3) poses in the model's joints or (frames, {self.total}, 3) "
                f"full-skeleton positions, got shape {np.shape(a)}"
            )
        if not np.isfinite(x).all():
            raise ValueError(f"{name}: contains NaN or inf")
        return self.expand(x) if x.shape[1] == J and J != self.total else x


@lru_cache(maxsize=2)
def _rest_pose(name: str) -> np.ndarray:
    from ..kinematics import cmu_fk, h36m_fk

    if name == "h36m":
        return np.asarray(h36m_fk(np.zeros((1, 99))), dtype=np.float64)[0]
    return np.asarray(cmu_fk(np.zeros((1, 117))), dtype=np.float64)[0]


def _samples(samples: Any, n: int, default: int, name: str = "samples") -> list[int]:
    """``samples``: how many (the first k) or which samples (a sequence of indices); ``None``:
    the first ``min(default, n)``."""
    if samples is None:
        return list(range(min(default, n)))
    if isinstance(samples, (bool, np.bool_)) or isinstance(samples, (float, str, bytes)):
        raise TypeError(f"{name}: expected an integer count or a sequence of sample indices, got {samples!r}")
    if isinstance(samples, (int, np.integer)):
        if not 1 <= samples <= n:
            raise ValueError(f"{name}: expected a count in [1, {n}] (futures has {n} samples), got {samples}")
        idx = list(range(int(samples)))
    else:
        try:
            items = list(samples)
        except TypeError:
            raise TypeError(f"{name}: expected an integer count or a sequence of sample indices, got {type(samples).__name__}") from None
        if not items:
            raise ValueError(f"{name}: no samples given")
        for i in items:
            if isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)):
                raise TypeError(f"{name}: expected integer sample indices, got {i!r}")
            if not 0 <= i < n:
                raise ValueError(f"{name}: sample index {i} is not in [0, {n})")
        if len(set(items)) != len(items):
            raise ValueError(f"{name}: sample indices repeat: {items!r:.80}")
        idx = [int(i) for i in items]
    if len(idx) > _MAX_ROWS:
        raise ValueError(f"{name}: at most {_MAX_ROWS} samples fit in one picture, got {len(idx)}")
    return idx


def _out(out: Any, suffixes: tuple[str, ...]) -> Path:
    if not isinstance(out, (str, os.PathLike)):
        raise TypeError(f"out: expected a file path, got {type(out).__name__}")
    p = Path(out)
    if p.suffix.lower() not in suffixes:
        raise ValueError(f"out: expected a file name ending in {' / '.join(suffixes)}, got {str(out)!r}")
    if not p.parent.exists():
        raise FileNotFoundError(f"out: folder {p.parent} does not exist")
    return p


def _title(title: Any) -> str | None:
    if title is not None and not isinstance(title, str):
        raise TypeError(f"title: expected a string or None, got {type(title).__name__}")
    return title


def _number(v: Any, name: str) -> float:
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name}: expected a number, got {type(v).__name__}")
    if not math.isfinite(v) or v <= 0:
        raise ValueError(f"{name}: must be finite and > 0, got {v!r}")
    return float(v)


def _write_atomic(p: Path, write: Callable[[Path], None]) -> Path:
    """``write(tmp)`` to a temporary file next to ``p`` (same suffix), then rename it onto ``p``."""
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.stem}.", suffix=p.suffix)
    os.close(fd)
    try:
        write(Path(tmp))
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp creates 0600; give the file the usual mode
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return p


def _save_static(fig: Any, p: Path, dpi: float) -> Path:
    try:
        return _write_atomic(p, lambda tmp: fig.savefig(tmp, dpi=dpi, format=p.suffix[1:].lower()))
    finally:
        fig.clear()


# --------------------------------------------------------------------------------------
# the fan of futures (Fig. 5.6)


def _projector(view: tuple[float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(right, up, towards the viewer) unit vectors of an orthographic camera at (elev, azim),
    in plot coordinates (Z up), as matplotlib's 3D view places it."""
    el, az = math.radians(view[0]), math.radians(view[1])
    right = np.array([-math.sin(az), math.cos(az), 0.0])
    up = np.array([-math.sin(el) * math.cos(az), -math.sin(el) * math.sin(az), math.cos(el)])
    eye = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    return right, up, eye


def plot_fan(
    futures: Any,
    out: str | os.PathLike[str],
    *,
    past: Any = None,
    samples: int | Sequence[int] | None = None,
    every: float = 0.5,
    ground_truth: Any = None,
    title: str | None = None,
    past_poses: int = 2,
    view: tuple[float, float] = (12.0, -60.0),
    cell: float = 0.75,
    dpi: float = 150,
) -> Path:
    """The fan of sampled futures (thesis Fig. 5.6), written to ``out`` (``.png``, ``.pdf``,
    ``.svg``).

    One row per future (``samples``: the first ``samples`` futures, or a sequence of sample
    indices; ``None``: the first 5, or all when there are fewer), a first row for ``ground_truth`` (the real continuation, frame 0 one frame after
    "now", as the futures) when given. Each row is a strip of skeletons at t = 0, ``every``,
    2 ``every``, ... up to the horizon, side by side along a time axis in seconds, all at one
    scale and from one camera (``view`` = (elevation, azimuth) in degrees, orthographic).
    The pose at t = 0 (the last observed one: ``past[-1]``, else the tokens' ``last_pose``) and,
    with ``past``, the ``past_poses`` poses before it (t = -``every``, ...) are grey. The
    person's left side is drawn in the row's colour, the right side darker; far bones are drawn
    first. ``cell`` is the width of one pose in inches. Returns the path written."""
    f = _Futures(futures)
    p = _out(out, _STATIC)
    rows = _samples(samples, f.n, 5)
    every = _number(every, "every")
    title = _title(title)
    view = _view(view)
    cell = _number(cell, "cell")
    dpi = _number(dpi, "dpi")
    if isinstance(past_poses, (bool, np.bool_)) or not isinstance(past_poses, (int, np.integer)) or past_poses < 0:
        raise ValueError(f"past_poses: expected an integer >= 0, got {past_poses!r}")
    step = every * f.fps
    if round(step) < 1:
        raise ValueError(f"every: {every:g} s is less than one frame at {f.fps:g} fps")
    cols = int(math.floor(f.frames / step + 1e-9)) + 1  # t = 0 .. horizon
    if cols > _MAX_COLUMNS:
        raise ValueError(f"every: {every:g} s gives {cols} poses per row (at most {_MAX_COLUMNS}); use a larger step")
    times = np.arange(cols) * every
    fidx = np.rint(times * f.fps).astype(np.int64)  # 0 = now, k = futures frame k - 1
    sk = f.skel
    past_full = sk.poses(past, "past", f.J) if past is not None else None
    gt_full = sk.poses(ground_truth, "ground_truth", f.J) if ground_truth is not None else None
    if past_full is not None:
        now = past_full[-1]
    elif f.last_pose is not None:
        now = sk.expand(f.last_pose)
    else:
        now = None
    # The observed poses: t = -k every (k = past_poses .. 1) and t = 0.
    obs: list[tuple[float, np.ndarray]] = []
    if past_full is not None:
        T = past_full.shape[0]
        for k in range(int(past_poses), 0, -1):
            i = T - 1 - int(round(k * step))
            if i >= 0:
                obs.append((-k * every, past_full[i]))
    if now is not None:
        obs.append((0.0, now))
    # Rows: (label, colour, [(t, pose, colour)]).
    strips: list[tuple[str, Any, list[tuple[float, np.ndarray, Any]]]] = []
    future_cols = [(t, k) for t, k in zip(times, fidx) if k >= 1]
    if gt_full is not None:
        items = [(t, pose, _OBSERVED_COLOR if t < 0 else _NOW_COLOR) for t, pose in obs]
        items += [(t, gt_full[k - 1], _GT_COLOR) for t, k in future_cols if k - 1 < gt_full.shape[0]]
        strips.append(("ground truth", _GT_COLOR, items))
    for r, b in enumerate(rows):
        color = _PALETTE[r % len(_PALETTE)]
        items = [(t, pose, _OBSERVED_COLOR if t < 0 else _NOW_COLOR) for t, pose in obs]
        sample_full = sk.expand(f.poses[b, fidx[fidx >= 1] - 1])
        items += [(t, sample_full[i], color) for i, (t, _) in enumerate(future_cols)]
        strips.append((f"sample {b}", color, items))

    right, up, eye = _projector(view)
    # Screen coordinates of every pose: x relative to its root, y absolute (one floor).
    proj = []
    for _, _, items in strips:
        row = []
        for t, pose, c in items:
            pts = _to_plot(pose, "z")
            sx, sy, depth = pts @ right, pts @ up, pts @ eye
            root = sx[sk.root] if np.isfinite(sx[sk.root]) else np.nanmean(sx)
            row.append((t, sx - root, sy, depth, c))
        proj.append(row)
    allx = np.concatenate([r[1] for row in proj for r in row])
    ally = np.concatenate([r[2] for row in proj for r in row])
    width = max(float(np.nanmax(allx) - np.nanmin(allx)), 1e-6)
    ylo, yhi = float(np.nanmin(ally)), float(np.nanmax(ally))
    height = max(yhi - ylo, 1e-6)
    spacing = 1.12 * width  # screen units per column (= per `every` seconds)
    scale = spacing / every  # screen units per second
    t_lo = min([t for row in proj for t, *_ in row] + [0.0])
    t_hi = float(times[-1])
    x_lo, x_hi = t_lo * scale - 0.6 * spacing, t_hi * scale + 0.6 * spacing
    pad = 0.06 * height
    y_lo, y_hi = ylo - pad, yhi + pad
    ncol = (x_hi - x_lo) / spacing
    row_h = cell * (y_hi - y_lo) / spacing
    left_in, right_in = 0.95, 0.15
    top_in = 0.45 if title != "" else 0.12
    bottom_in = 0.55
    W = left_in + right_in + cell * ncol
    H = top_in + bottom_in + row_h * len(strips)
    fig = _figure((W, H), dpi)
    from matplotlib.collections import LineCollection
    from matplotlib.colors import to_rgb

    lw = max(0.8, 1.5 * cell / 0.75)
    bones = sk.bones
    bone_side = sk.bone_side
    axes = []
    for r, ((label, color, _), row) in enumerate(zip(strips, proj)):
        y0 = (bottom_in + (len(strips) - 1 - r) * row_h) / H
        ax = fig.add_axes((left_in / W, y0, cell * ncol / W, row_h / H))
        axes.append(ax)
        segs, colours, depths = [], [], []
        for t, sx, sy, depth, c in row:
            x = sx + t * scale
            a, bb = bones[:, 0], bones[:, 1]
            s = np.stack([np.c_[x[a], sy[a]], np.c_[x[bb], sy[bb]]], axis=1)
            ok = np.isfinite(s).all(axis=(1, 2))
            dark, light = _shade(c, 0.55), to_rgb(c)
            segs.append(s[ok])
            colours.extend(dark if bone_side[i] < 0 else light for i in np.flatnonzero(ok))
            depths.append((depth[a] + depth[bb])[ok] / 2)
        seg = np.concatenate(segs)
        order = np.argsort(np.concatenate(depths), kind="stable")  # far bones first
        ax.add_collection(LineCollection(seg[order], colors=[colours[i] for i in order], linewidths=lw, capstyle="round"))
        ax.set_xlim(x_lo, x_hi)
        ax.set_ylim(y_lo, y_hi)
        ax.set_aspect("equal", adjustable="box", anchor="W")
        for s in ("top", "right", "left"):
            ax.spines[s].set_visible(False)
        ax.set_yticks([])
        ax.axvline(0.5 * every * scale, color="0.8", lw=0.6, ls="--", zorder=0)  # now | future
        ax.text(-0.01, 0.5, label, transform=ax.transAxes, ha="right", va="center", fontsize=8, color=color)
        tick_t = sorted({round(t, 9) for t, *_ in row} | {round(float(t), 9) for t in times})
        ax.set_xticks([t * scale for t in tick_t])
        if r == len(strips) - 1:
            ax.set_xticklabels([f"{t:g}" for t in tick_t], fontsize=7)
            ax.set_xlabel("time (s)", fontsize=8)
        else:
            ax.set_xticklabels([])
        ax.tick_params(axis="x", length=2, color="0.6")
        ax.spines["bottom"].set_color("0.75")
    if title != "":
        text = title if title is not None else f"{len(rows)} of {f.n} sampled futures" + (" and the ground truth" if gt_full is not None else "")
        fig.suptitle(text, fontsize=10, y=1.0 - 0.1 / H, va="top")
    return _save_static(fig, p, dpi)


# --------------------------------------------------------------------------------------
# animation of futures side by side


def _segment_of(durations: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """Index of the keypose each future frame (1-based) approaches: ``cum[i-1] < f <= cum[i]``
    (-1 for frame 0, "now")."""
    cum = np.cumsum(durations)
    seg = np.searchsorted(cum, frames, side="left")
    seg = np.minimum(seg, max(durations.size - 1, 0))
    return np.where(frames < 1, -1, seg)


def animate_futures(
    futures: Any,
    out: str | os.PathLike[str],
    *,
    samples: int | Sequence[int] | None = None,
    ground_truth: Any = None,
    fps: float | None = None,
    title: str | None = None,
    view: tuple[float, float] = (12.0, -60.0),
    size: float = 2.6,
    dpi: float = 80,
) -> Path:
    """Several sampled futures played side by side, written to ``out`` (``.gif`` with pillow,
    ``.mp4`` with ffmpeg).

    One 3D panel per future (``samples``: the first ``samples``, or a sequence of sample
    indices; ``None``: the first 4, or all when there are fewer), the ground truth first in its own panel when given; all panels share the camera
    (``view``) and the limits (equal scale, the ground plane at the lowest point of any pose).
    The first frame is "now" (the tokens' ``last_pose``, when the futures carry it), so frame k
    shows t = k / ``futures.fps``; a counter in the corner gives the time in seconds and each
    panel names the keypose label the future is heading for. ``fps`` is the frame rate of the
    file, in real time: frames are taken every ``futures.fps / fps`` frames (at most
    ``futures.fps``); ``None``: ``futures.fps``, or about 25 fps for a GIF of faster data.
    ``size``: panel width in inches. Returns the path written."""
    f = _Futures(futures)
    p = _out(out, (".gif", ".mp4"))
    cols = _samples(samples, f.n, 4)
    title = _title(title)
    view = _view(view)
    size = _number(size, "size")
    dpi = _number(dpi, "dpi")
    suffix = p.suffix.lower()
    if fps is None:
        out_fps = f.fps / _auto_stride(suffix, f.fps)
    else:
        out_fps = _number(fps, "fps")
        if out_fps > f.fps * (1 + 1e-9):
            raise ValueError(f"fps: the futures have {f.fps:g} frames per second; an animation of them plays at most at that rate, got {fps!r}")
        if suffix == ".gif" and out_fps > _GIF_MAX_FPS:
            raise ValueError(f"fps: a GIF cannot play at {out_fps:g} fps (at most {_GIF_MAX_FPS:g}); use fps=None or a lower rate")
    labels_tok = _token_lists(futures, f.n)
    sk = f.skel
    gt = sk.poses(ground_truth, "ground_truth", f.J) if ground_truth is not None else None
    now = sk.expand(f.last_pose) if f.last_pose is not None else None
    first = 0 if now is not None else 1  # future frame numbers: 0 = now, k = poses[k - 1]
    count = int(math.floor((f.frames - first) / f.fps * out_fps + 1e-9)) + 1
    frame_no = first + np.rint(np.arange(count) * f.fps / out_fps).astype(np.int64)
    frame_no = np.minimum(frame_no, f.frames)

    def seq(full_future: np.ndarray) -> np.ndarray:
        """Full-skeleton frames at frame_no (holding the last frame of a short ground truth)."""
        k = np.minimum(frame_no, full_future.shape[0]) - 1
        s = full_future[np.maximum(k, 0)]
        if now is not None:
            s[frame_no == 0] = now
        return _to_plot(s, "z")

    panels: list[tuple[str, Any, np.ndarray, int | None]] = []
    if gt is not None:
        panels.append(("ground truth", _GT_COLOR, seq(gt), None))
    for r, b in enumerate(cols):
        panels.append((f"sample {b}", _PALETTE[r % len(_PALETTE)], seq(sk.expand(f.poses[b])), b))
    lo, hi = _limits([s for _, _, s, _ in panels])
    panel_h, zoom = _fit_3d(lo, hi, view, size)
    label_in = 0.28
    top_in = label_in + (0.35 if title != "" else 0.0)
    bottom_in = 0.22
    n = len(panels)
    W, H = _even(size * n, dpi), _even(panel_h + top_in + bottom_in, dpi)
    fig = _figure((W, H), dpi)
    w = 1.0 / n
    lw = max(1.0, 2.0 * size / 3.0)
    skels = []
    heading = []
    for i, (label, color, _, b) in enumerate(panels):
        ax = fig.add_axes((i * w, bottom_in / H, w, panel_h / H), projection="3d")
        _setup_3d(ax, lo, hi, view, True, zoom)
        skels.append(_Figure3D(ax, sk.draw_parents, sk.side, color, lw, zorder=10))
        fig.text((i + 0.5) * w, (bottom_in + panel_h) / H + 0.02 / H, label, ha="center", va="bottom", fontsize=9, color=color)
        heading.append(fig.text((i + 0.5) * w, 0.04 / H, "", ha="center", va="bottom", fontsize=7, color="0.35") if b is not None and labels_tok is not None else None)
    if title != "":
        text = title if title is not None else f"{len(cols)} of {f.n} sampled futures" + (" and the ground truth" if gt is not None else "")
        fig.suptitle(text, fontsize=10, y=1.0 - 0.06 / H, va="top")
    clock = fig.text(0.005, 0.04 / H, "", fontsize=8, color="0.25", va="bottom", family="monospace")
    segs = {}
    if labels_tok is not None:
        lab_all, dur_all = labels_tok
        for _, _, _, b in panels:
            if b is not None and dur_all[b].size:
                segs[b] = (lab_all[b], _segment_of(dur_all[b], frame_no))
    writer = _animation_writer(suffix, out_fps, "out")

    def write(tmp: Path) -> None:
        with writer.saving(fig, str(tmp), dpi):
            for k in range(count):
                for skel, (_, _, s, _) in zip(skels, panels):
                    skel.update(s[k])
                clock.set_text(f"t = {frame_no[k] / f.fps:5.2f} s")
                for txt, (_, _, _, b) in zip(heading, panels):
                    if txt is not None and b in segs:
                        lab, seg = segs[b]
                        txt.set_text("now" if seg[k] < 0 else f"to keypose {int(lab[seg[k]])}")
                writer.grab_frame()

    try:
        return _write_atomic(p, write)
    finally:
        fig.clear()


def _token_lists(futures: Any, n: int) -> tuple[list[np.ndarray], list[np.ndarray]] | None:
    """labels and durations when the object has usable ones (the animation only annotates)."""
    try:
        lab = [np.asarray(a, dtype=np.int64).ravel() for a in futures.labels]
        dur = [np.asarray(a, dtype=np.int64).ravel() for a in futures.durations]
    except (AttributeError, TypeError, ValueError):
        return None
    if len(lab) != n or len(dur) != n or any(a.shape != d.shape for a, d in zip(lab, dur)):
        return None
    return lab, dur


# --------------------------------------------------------------------------------------
# label timeline


def _label_color(label: int) -> tuple[float, float, float]:
    """A fixed colour per cluster label: hues spread by the golden ratio (neighbouring labels
    differ), saturation and value cycling, so any number of clusters gets distinct-looking
    colours and equal labels always share one."""
    from matplotlib.colors import hsv_to_rgb

    h = (label * 0.6180339887498949) % 1.0
    s = (0.55, 0.75, 0.4)[label % 3]
    v = (0.92, 0.72)[(label // 3) % 2]
    r, g, b = hsv_to_rgb((h, s, v))
    return (float(r), float(g), float(b))


def _names(cluster_names: Any) -> Callable[[int], str]:
    if cluster_names is None:
        return lambda k: str(k)
    if isinstance(cluster_names, (str, bytes)):
        raise TypeError("cluster_names: expected a sequence or a mapping of names per cluster label, got a string")
    if isinstance(cluster_names, Mapping):
        names = {int(k): str(v) for k, v in cluster_names.items()}
        return lambda k: names.get(k, str(k))
    try:
        seq = [str(v) for v in cluster_names]
    except TypeError:
        raise TypeError(f"cluster_names: expected a sequence or a mapping of names per cluster label, got {type(cluster_names).__name__}") from None

    def name(k: int) -> str:
        if not 0 <= k < len(seq):
            raise ValueError(f"cluster_names: has {len(seq)} names but label {k} occurs")
        return seq[k]

    return name


def _observed_tokens(observed: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Non-padded observed tokens: (labels, durations, frames relative to the last frame)."""
    if observed is None:
        return None
    if not isinstance(observed, Mapping):
        raise TypeError(f"futures.observed: expected a dict of tokens, got {type(observed).__name__}")
    if observed.get("labels") is None:  # no tokens: nothing to draw before t = 0
        return None
    try:
        lab = np.asarray(observed["labels"]).astype(np.int64).ravel()
        dur = np.asarray(observed["durations"]).astype(np.int64).ravel()
        frm = np.asarray(observed["frames"]).astype(np.int64).ravel()
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"futures.observed: expected integer arrays labels, durations and frames ({e})") from e
    if not (lab.shape == dur.shape == frm.shape):
        raise ValueError(f"futures.observed: labels, durations and frames differ in length ({lab.size}, {dur.size}, {frm.size})")
    if lab.size == 0:
        return None
    padded = observed.get("padded", 0)
    if isinstance(padded, (bool, np.bool_)) or not isinstance(padded, (int, np.integer)) or not 0 <= padded < lab.size:
        raise ValueError(f"futures.observed: padded must be an integer in [0, {lab.size}), got {padded!r}")
    lab, dur, frm = lab[padded:], dur[padded:], frm[padded:]
    if (np.diff(frm) < 0).any() or (dur < 0).any():
        raise ValueError("futures.observed: frames must increase and durations be >= 0")
    return lab, dur, frm - frm[-1]


def plot_timeline(
    futures: Any,
    out: str | os.PathLike[str],
    *,
    samples: int | Sequence[int] | None = None,
    cluster_names: Sequence[str] | Mapping[int, str] | None = None,
    title: str | None = None,
    width: float = 9.0,
    dpi: float = 150,
) -> Path:
    """The keypose label timeline of sampled futures, written to ``out`` (``.png``, ``.pdf``,
    ``.svg``).

    One bar per future (``samples``: the first ``samples``, or a sequence of sample indices;
    ``None``: the first 10, or all when there are fewer):
    its sampled keyposes one after the other, keypose i a segment ``durations[b][i]`` frames
    long (the frames that move towards it), coloured by its cluster label (a fixed colour per
    label: equal labels share a colour in every row and every picture) and named by its label
    (``cluster_names[label]`` when given: a sequence indexed by label or a mapping) where the
    segment is wide enough. The time axis is in seconds, t = 0 "now"; the bars stop at the
    horizon. Before t = 0 the observed keyposes of ``futures.observed`` (the same for all
    futures; frames relative to the last observed frame) are drawn in grey, each segment the
    frames since the previous keypose. ``width`` in inches. Returns the path written."""
    f = _Futures(futures, tokens=True)
    p = _out(out, _STATIC)
    rows = _samples(samples, f.n, 10)
    names = _names(cluster_names)
    title = _title(title)
    width = _number(width, "width")
    dpi = _number(dpi, "dpi")
    obs = _observed_tokens(f.observed)
    horizon = f.frames / f.fps
    # Segments: (start s, length s, label) per row; the label names are checked up front.
    bars = []
    for b in rows:
        dur = f.durations[b]
        start = np.concatenate([[0], np.cumsum(dur)[:-1]]) if dur.size else np.zeros(0, np.int64)
        keep = start < f.frames
        end = np.minimum(start + dur, f.frames)
        bars.append([(int(s), int(e - s), int(lab)) for s, e, lab, k in zip(start, end, f.labels[b], keep) if k])
    texts = {lab: names(lab) for row in bars for _, _, lab in row}
    if obs is not None:
        texts.update({int(lab): names(int(lab)) for lab in obs[0]})
    t_lo = 0.0
    if obs is not None:
        t_lo = min(0.0, float((obs[2] - obs[1]).min()) / f.fps)
    row_h = 0.32
    top_in = 0.45 if title != "" else 0.15
    bottom_in = 0.55
    left_in = 0.85
    H = top_in + bottom_in + row_h * len(rows)
    fig = _figure((width, H), dpi)
    ax = fig.add_axes((left_in / width, bottom_in / H, (width - left_in - 0.2) / width, row_h * len(rows) / H))
    x_lo, x_hi = t_lo - 0.02 * (horizon - t_lo), horizon + 0.01 * (horizon - t_lo)
    ax.set_xlim(x_lo, x_hi)
    ax.set_ylim(len(rows) - 0.5, -0.5)
    inch_per_s = (width - left_in - 0.2) / (x_hi - x_lo)
    fontsize = 6.0
    char_in = 0.6 * fontsize / 72.0

    def label_text(x0: float, length: float, y: float, text: str, dark: bool) -> None:
        if length * inch_per_s > (len(text) + 0.6) * char_in:
            ax.text(x0 + length / 2, y, text, ha="center", va="center", fontsize=fontsize, color="white" if dark else "0.1", clip_on=True)

    for y, row in enumerate(bars):
        spans = [(s / f.fps, d / f.fps) for s, d, _ in row]
        colours = [_label_color(lab) for _, _, lab in row]
        ax.broken_barh(spans, (y - 0.38, 0.76), facecolors=colours, edgecolors="white", linewidths=0.5)
        for (x0, length), (_, _, lab), c in zip(spans, row, colours):
            label_text(x0, length, y, texts[lab], sum(c) < 1.5)
        if obs is not None:
            lab, dur, rel = obs
            ospans = [((r - d) / f.fps, d / f.fps) for r, d in zip(rel, dur)]
            shades = [("0.62", "0.78")[i % 2] for i in range(len(ospans))]
            ax.broken_barh(ospans, (y - 0.3, 0.6), facecolors=shades, edgecolors="white", linewidths=0.5)
            for (x0, length), lb in zip(ospans, lab):
                label_text(x0, length, y, texts[int(lb)], False)
    ax.axvline(0.0, color="0.2", lw=0.8)
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels([f"sample {b}" for b in rows], fontsize=7)
    ax.tick_params(axis="y", length=0)
    ax.tick_params(axis="x", labelsize=7)
    ax.set_xlabel("time (s)   (t < 0: observed keyposes, grey)" if obs is not None else "time (s)", fontsize=8)
    for s in ("top", "right", "left"):
        ax.spines[s].set_visible(False)
    ax.grid(axis="x", alpha=0.25)
    ax.set_axisbelow(True)
    if title != "":
        text = title if title is not None else f"keypose labels of {len(rows)} of {f.n} sampled futures"
        fig.suptitle(text, fontsize=10, y=1.0 - 0.08 / H, va="top")
    return _save_static(fig, p, dpi)
