"""Keypose pictures: one joint's track with its keyposes (thesis Fig. 5.2) and the grid of
cluster-centre poses (thesis Fig. 5.3)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._core import interpolate
from ._common import (
    CMU_JOINT_NAMES,
    H36M_JOINT_NAMES,
    MPI15_NAMES,
    _check_fps,
    _figure,
    _Figure3D,
    _fit_3d,
    _limits,
    _save,
    _setup_3d,
    _skeleton,
    _to_plot,
    _view,
    _what,
)

__all__ = ["plot_keyposes", "plot_cluster_grid"]


# --------------------------------------------------------------------------------------
# keyposes


def plot_keyposes(
    seq: np.ndarray,
    indices: Sequence[int] | np.ndarray,
    joint: int,
    path: str | Path | None = None,
    *,
    reconstruction: bool = True,
    fps: float | None = None,
    up: str = "z",
    skeleton: str | None = None,
    unit: str = "mm",
    title: str | None = None,
    figsize: tuple[float, float] = (7.0, 3.6),
    dpi: float = 100,
) -> Any:
    """One joint's coordinates over time with the keyposes marked (thesis Fig. 5.2).

    ``seq`` ``(T, J, 3)``; ``indices``: keypose frames, strictly increasing (from
    :func:`humomo.keyposes`); with ``reconstruction`` the linear interpolation between the
    keyposes (:func:`humomo.interpolate`, which needs the first and last frame among the
    indices) is drawn dashed. ``fps`` turns the time axis into seconds. ``skeleton`` (or
    J = 32 / 38 / 15) names the joint in the title. Returns the Figure."""
    x = np.asarray(seq, dtype=np.float64)
    if x.ndim == 2 and x.shape[1] % 3 == 0 and x.shape[1] > 0:
        x = x.reshape(x.shape[0], -1, 3)
    if x.ndim != 3 or x.shape[2] != 3 or x.shape[0] == 0 or x.shape[1] == 0:
        raise ValueError(f"seq: expected (T, J, 3) positions, got shape {np.shape(seq)}")
    if not np.isfinite(x).all():
        raise ValueError("seq: contains NaN or inf")
    T, J, _ = x.shape
    if isinstance(joint, bool) or not isinstance(joint, (int, np.integer)) or not 0 <= joint < J:
        raise ValueError(f"joint: expected a joint index in [0, {J}), got {joint!r}")
    idx = np.asarray(indices)
    if idx.ndim != 1 or idx.size == 0 or not np.issubdtype(idx.dtype, np.integer):
        raise ValueError(f"indices: expected a 1-D array of frame indices, got {indices!r:.80}")
    if idx.min() < 0 or idx.max() >= T or (np.diff(idx) <= 0).any():
        raise ValueError(f"indices: expected strictly increasing frame indices in [0, {T}), got {idx.tolist()!r:.120}")
    if reconstruction and (idx[0] != 0 or idx[-1] != T - 1):
        raise ValueError(f"indices: the reconstruction needs the first (0) and last ({T - 1}) frame among the keyposes")
    if up not in ("z", "y"):
        raise ValueError(f"up: expected 'z' or 'y', got {up!r}")
    names = None
    if skeleton is not None:
        names = _skeleton(skeleton)[2]
    else:
        names = {32: H36M_JOINT_NAMES, 38: CMU_JOINT_NAMES, 15: MPI15_NAMES}.get(J)
    jname = f" ({names[joint]})" if names is not None and len(names) == J else ""
    if fps is not None:
        fps = _check_fps(fps)
    time = np.arange(T) / fps if fps else np.arange(T)
    fig = _figure(figsize, dpi)
    ax = fig.add_subplot()
    track = x[:, joint, :]
    coord = ["x", "y", "z"]
    upi = 2 if up == "z" else 1
    coord[upi] += " (up)"
    cols = ("#1f77b4", "#2ca02c", "#d62728")
    for i in range(3):
        ax.plot(time, track[:, i], color=cols[i], lw=1.4, label=coord[i])
    if reconstruction:
        rec = interpolate(x[idx].reshape(idx.size, -1), idx, T).reshape(T, J, 3)[:, joint, :]
        for i in range(3):
            ax.plot(time, rec[:, i], color=cols[i], lw=1.1, ls="--", label="linear reconstruction" if i == 0 else None)
    for k in idx:
        ax.axvline(time[k], color="0.6", lw=0.6, zorder=0)
    for i in range(3):
        ax.plot(time[idx], track[idx, i], ls="none", marker="o", ms=3.5, color=cols[i], zorder=5,
                label="keyposes" if i == 0 else None)
    ax.set_xlim(time[0], time[-1] if T > 1 else time[0] + 1)
    ax.set_xlabel("time (s)" if fps else "frame")
    ax.set_ylabel(f"position ({unit})" if unit else "position")
    ax.set_title(title if title is not None else f"joint {joint}{jname}: {idx.size} keyposes in {T} frames", fontsize=10)
    ax.legend(fontsize=8, ncol=5, loc="upper center", bbox_to_anchor=(0.5, -0.16), frameon=False)
    ax.grid(alpha=0.25)
    fig.subplots_adjust(left=0.1, right=0.98, top=0.9, bottom=0.27)
    _save(fig, path)
    return fig


# --------------------------------------------------------------------------------------
# cluster centres


def plot_cluster_grid(
    centers: np.ndarray,
    skeleton: str | Sequence[int] | np.ndarray,
    path: str | Path | None = None,
    *,
    ncols: int = 4,
    counts: Sequence[int] | np.ndarray | None = None,
    up: str = "z",
    view: tuple[float, float] = (12.0, -60.0),
    cell: float = 1.6,
    dpi: float = 100,
    color: Any = "#1f77b4",
    title: str | None = None,
    floor: bool = True,
) -> Any:
    """A grid of small skeleton renders, one per cluster centre (thesis Fig. 5.3), all from
    the same viewpoint and at the same scale. ``centers`` ``(K, J, 3)`` or ``(K, 3 J)``;
    ``counts`` (members per cluster) go into the cell titles. With ``floor`` each centre is
    shifted vertically to stand on the ground (root-relative poses of sitting people would
    otherwise float). Returns the Figure."""
    parents, side, _ = _skeleton(skeleton)
    c = np.asarray(centers, dtype=np.float64) if not isinstance(centers, (str, bytes)) else np.array([])
    J = parents.size
    if c.ndim == 2 and c.shape[1] == 3 * J:
        c = c.reshape(c.shape[0], J, 3)
    if c.ndim != 3 or c.shape[1:] != (J, 3) or c.shape[0] == 0:
        raise ValueError(f"centers: expected (K, {J}, 3) or (K, {3 * J}) poses of {_what(skeleton)}, got shape {np.shape(centers)}")
    if not np.isfinite(c).all():
        raise ValueError("centers: contains NaN or inf")
    K = c.shape[0]
    if isinstance(ncols, bool) or not isinstance(ncols, (int, np.integer)) or ncols < 1:
        raise ValueError(f"ncols: expected an integer >= 1, got {ncols!r}")
    if counts is not None:
        cnt = np.asarray(counts)
        if cnt.shape != (K,):
            raise ValueError(f"counts: expected {K} counts (one per centre), got shape {cnt.shape}")
    view = _view(view)
    ncols = min(int(ncols), K)
    nrows = math.ceil(K / ncols)
    pts = _to_plot(c, up)
    if floor:
        pts = pts.copy()
        pts[..., 2] -= pts[..., 2].min(axis=1, keepdims=True)
    lo, hi = _limits([pts])
    cell_h, zoom = _fit_3d(lo, hi, view, cell)
    label_h = 0.22
    top_pad = 0.4 if title else 0.0
    row_h = cell_h + label_h
    H = row_h * nrows + top_pad
    fig = _figure((cell * ncols, H), dpi)
    lw = max(1.0, 1.6 * cell / 1.6)
    for k in range(K):
        r, q = divmod(k, ncols)
        y0 = 1.0 - (top_pad + (r + 1) * row_h) / H
        ax = fig.add_axes((q / ncols, y0, 1.0 / ncols, cell_h / H), projection="3d")
        _setup_3d(ax, lo, hi, view, ground=True, zoom=zoom)
        _Figure3D(ax, parents, side, color, lw, zorder=10).update(pts[k])
        label = f"#{k}" + (f"  n={int(cnt[k])}" if counts is not None else "")
        fig.text((q + 0.5) / ncols, y0 + cell_h / H, label, ha="center", va="bottom", fontsize=8)
    if title:
        fig.suptitle(title, fontsize=11, y=1.0 - 0.08 / H)
    _save(fig, path)
    return fig

