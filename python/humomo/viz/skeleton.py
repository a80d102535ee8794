"""Skeleton animations (GIF / MP4) and single frames of them: sequences side by side or overlaid."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ._common import (
    _GIF_MAX_FPS,
    _auto_stride,
    _check_fps,
    _colors,
    _even,
    _figure,
    _Figure3D,
    _fit_3d,
    _labels,
    _limits,
    _animation_writer,
    _pose_seqs,
    _save,
    _setup_3d,
    _skeleton,
    _to_plot,
    _view,
    _what,
)

__all__ = ["animate", "plot_pose"]


class _Scene:
    """Skeleton sequences laid out side by side or overlaid in one figure."""

    def __init__(
        self,
        seqs: Any,
        skeleton: Any,
        *,
        layout: str,
        labels: Any,
        colors: Any,
        title: str | None,
        up: str,
        view: tuple[float, float],
        size: float,
        dpi: float,
        ground: bool,
        time_text: bool,
        fps: float | None,
        center: bool = False,
    ) -> None:
        parents, side, _ = _skeleton(skeleton)
        raw = _pose_seqs(seqs, parents.size, _what(skeleton))
        if layout not in ("side", "overlay"):
            raise ValueError(f"layout: expected 'side' or 'overlay', got {layout!r}")
        view = _view(view)
        n = len(raw)
        self.colors = _colors(colors, n)
        self.labels = _labels(labels, n)
        self.seqs = [_to_plot(s, up) for s in raw]
        if center:  # follow the subject: each frame's root at the origin of the ground plane
            root = int(np.flatnonzero(parents < 0)[0])
            self.seqs = [s - np.concatenate([s[:, root : root + 1, :2], np.zeros_like(s[:, root : root + 1, 2:])], axis=-1) for s in self.seqs]
        self.frames = max(s.shape[0] for s in self.seqs)
        self.fps = fps
        lo, hi = _limits(self.seqs)
        panels = n if layout == "side" else 1
        panel_h, zoom = _fit_3d(lo, hi, view, size)
        top_in = (0.4 if title else 0.0) + (0.3 if layout == "side" and self.labels else 0.0)
        W, H = _even(size * panels, dpi), _even(panel_h + top_in, dpi)
        fig = _figure((W, H), dpi)
        self.fig = fig
        self.skels: list[_Figure3D] = []
        w = 1.0 / panels
        top = panel_h / H
        axes = []
        for k in range(panels):
            ax = fig.add_axes((k * w, 0.0, w, top), projection="3d")
            _setup_3d(ax, lo, hi, view, ground, zoom)
            axes.append(ax)
        lw = max(1.2, 2.2 * size / 4)
        for i in range(n):
            ax = axes[i if layout == "side" else 0]
            self.skels.append(_Figure3D(ax, parents, side, self.colors[i], lw, zorder=10 + i))
            if layout == "side" and self.labels:
                fig.text((i + 0.5) * w, top, self.labels[i], ha="center", va="bottom", fontsize=10, color=self.colors[i])
        if layout == "overlay" and self.labels:
            from matplotlib.lines import Line2D

            handles = [Line2D([], [], color=c, lw=2) for c in self.colors]
            fig.legend(handles, self.labels, loc="upper right", bbox_to_anchor=(1.0, top), fontsize=8, frameon=False)
        if title:
            fig.suptitle(title, fontsize=11, y=1.0 - 0.08 / H)
        self.time = fig.text(0.01, 0.01, "", fontsize=8, color="0.35") if time_text else None

    def update(self, t: int) -> None:
        for skel, s in zip(self.skels, self.seqs):
            skel.update(s[min(t, s.shape[0] - 1)])
        if self.time is not None:
            self.time.set_text(f"frame {t}" + (f"   {t / self.fps:.2f} s" if self.fps else ""))



# --------------------------------------------------------------------------------------
# skeleton animations and frames


def animate(
    seqs: Sequence[np.ndarray] | np.ndarray,
    skeleton: str | Sequence[int] | np.ndarray,
    path: str | Path,
    *,
    fps: float = 25.0,
    layout: str = "side",
    labels: Sequence[str] | None = None,
    colors: Sequence[Any] | None = None,
    title: str | None = None,
    stride: int | None = None,
    up: str = "z",
    view: tuple[float, float] = (12.0, -60.0),
    size: float = 4.0,
    dpi: float = 80,
    ground: bool = True,
    center: bool = False,
) -> Path:
    """Write a 3D skeleton animation to ``path`` (``.gif`` with pillow, ``.mp4`` with ffmpeg).

    ``seqs``: one sequence ``(T, J, 3)``, or several (a list, or an ``(N, T, J, 3)`` array),
    drawn ``layout="side"`` by side (one panel each, same limits) or ``"overlay"``-ed in one
    panel (e.g. ground truth vs prediction). Shorter sequences hold their last frame.
    ``fps`` is the frame rate of the data; the file plays in real time at ``fps / stride``.
    ``stride=None`` picks 1, or the smallest stride that keeps a GIF at 50 fps or less.
    Limits are fixed over the whole clip with equal scale on all axes, and a ground plane is
    drawn at the lowest point. ``center=True`` follows a travelling subject (each frame's root
    moved to the middle of the ground plane). ``view`` is (elevation, azimuth) in degrees,
    ``size`` the panel size in inches. Returns the path written."""
    fps = _check_fps(fps)
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"path: expected a .gif or .mp4 file name, got {str(path)!r}")
    if not p.parent.exists():
        raise FileNotFoundError(f"path: folder {p.parent} does not exist")
    if stride is None:
        stride = _auto_stride(suffix, fps)
    if isinstance(stride, bool) or not isinstance(stride, (int, np.integer)) or stride < 1:
        raise ValueError(f"stride: expected an integer >= 1, got {stride!r}")
    out_fps = fps / int(stride)
    if suffix == ".gif" and out_fps > _GIF_MAX_FPS:
        raise ValueError(
            f"stride: a GIF cannot play at {out_fps:g} fps (at most {_GIF_MAX_FPS:g}); "
            f"use stride >= {math.ceil(fps / _GIF_MAX_FPS)} or stride=None"
        )
    scene = _Scene(
        seqs, skeleton, layout=layout, labels=labels, colors=colors, title=title, up=up, view=view,
        size=size, dpi=dpi, ground=ground, time_text=True, fps=fps, center=center,
    )
    writer = _animation_writer(suffix, out_fps, "path")
    with writer.saving(scene.fig, str(p), dpi):
        for t in range(0, scene.frames, int(stride)):
            scene.update(t)
            writer.grab_frame()
    return p


def plot_pose(
    seqs: Sequence[np.ndarray] | np.ndarray,
    skeleton: str | Sequence[int] | np.ndarray,
    path: str | Path | None = None,
    *,
    frame: int = 0,
    layout: str = "side",
    labels: Sequence[str] | None = None,
    colors: Sequence[Any] | None = None,
    title: str | None = None,
    up: str = "z",
    view: tuple[float, float] = (12.0, -60.0),
    size: float = 4.0,
    dpi: float = 100,
    ground: bool = True,
    fps: float | None = None,
    center: bool = False,
) -> Any:
    """One frame of the picture :func:`animate` draws (same layout, limits over the whole
    clip). ``frame`` indexes the longest sequence; with ``fps`` the time is printed in a
    corner, as in the animation. Returns the Figure."""
    scene = _Scene(
        seqs, skeleton, layout=layout, labels=labels, colors=colors, title=title, up=up, view=view,
        size=size, dpi=dpi, ground=ground, time_text=fps is not None, fps=None if fps is None else _check_fps(fps),
        center=center,
    )
    if isinstance(frame, bool) or not isinstance(frame, (int, np.integer)) or not -scene.frames <= frame < scene.frames:
        raise ValueError(f"frame: expected an index into {scene.frames} frames, got {frame!r}")
    scene.update(int(frame) % scene.frames)
    _save(scene.fig, path)
    return scene.fig

