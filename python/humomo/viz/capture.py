"""Active-capture pictures (:mod:`humomo.activemocap`): drone trajectories seen from above,
the uncertainty of each candidate viewpoint with its covariance ellipses (thesis Fig. 3.3), the
score against the true error (Fig. 3.5) and the error at each step of a run."""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..kinematics import MPI15_BONES
from ._common import _PALETTE, _figure, _mpl, _save, _shade

__all__ = ["plot_trajectories", "plot_uncertainty_ring", "plot_score_vs_error", "per_step_spearman", "plot_step_errors"]


# --------------------------------------------------------------------------------------
# trajectories


def plot_trajectories(
    trajectories: Mapping[str, np.ndarray],
    path: str | Path | None = None,
    *,
    subject: np.ndarray | None = None,
    title: str | None = None,
    unit: str = "m",
    colors: Mapping[str, Any] | None = None,
    figsize: tuple[float, float] = (4.6, 4.6),
    dpi: float = 100,
    errors: Mapping[str, float] | None = None,
    error_format: str = "{:.0f} mm",
    style: str = "line",
    ax: Any = None,
) -> Any:
    """Camera / drone paths seen from above, one per policy. ``trajectories[policy]`` is
    ``(T, 2)`` or ``(T, 3)``; the ground plane is columns (0, 1) (the capture chapter's world
    frame, z up). Start: circle, end: triangle. ``subject`` (optional): a position ``(2,)`` /
    ``(3,)``, a path ``(T, 2 | 3)``, or joint positions ``(T, J, 3)`` (their mean is used),
    drawn in grey (dotted, circle at its start, star at its last position).

    ``errors`` (optional): ``{policy: number}`` shown in the legend after the policy's name,
    formatted with ``error_format`` (the numbers are printed as given, so pass millimetres
    for the default ``"{:.0f} mm"``). ``style``: ``"line"`` joins the positions,
    ``"dots"`` draws each position as a dot on a faint line (teleporting drones jump).
    ``ax``: draw into this existing 2D Axes instead of a new figure (``figsize`` and
    ``dpi`` are then ignored, and the layout is left to the caller). Returns the Figure."""
    if not isinstance(trajectories, Mapping) or not trajectories:
        raise ValueError("trajectories: expected a non-empty mapping {policy: (T, 2 or 3) positions}")
    paths = {}
    for name, tr in trajectories.items():
        try:
            a = np.asarray(tr, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"trajectories[{name!r}]: expected numbers") from None
        if a.ndim != 2 or a.shape[1] not in (2, 3) or a.shape[0] == 0:
            raise ValueError(f"trajectories[{name!r}]: expected (T, 2) or (T, 3) positions, got shape {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"trajectories[{name!r}]: contains NaN or inf")
        paths[str(name)] = a[:, :2]
    subj = None
    if subject is not None:
        s = np.asarray(subject, dtype=np.float64)
        if s.ndim == 1 and s.shape[0] in (2, 3):
            s = s[None, :2]
        elif s.ndim == 2 and s.shape[1] in (2, 3) and s.shape[0] > 0:
            s = s[:, :2]
        elif s.ndim == 3 and s.shape[2] == 3 and s.shape[0] > 0 and s.shape[1] > 0:
            s = s.mean(axis=1)[:, :2]
        else:
            raise ValueError(f"subject: expected (2,), (3,), (T, 2 | 3) or (T, J, 3), got shape {s.shape}")
        if not np.isfinite(s).all():
            raise ValueError("subject: contains NaN or inf")
        subj = s
    labels = {name: name for name in paths}
    if errors is not None:
        if not isinstance(errors, Mapping):
            raise ValueError(f"errors: expected a mapping {{policy: error}}, got {type(errors).__name__}")
        for name, v in errors.items():
            if str(name) not in paths:
                raise ValueError(f"errors: {name!r} is not one of the trajectories {list(paths)}")
            try:
                text = error_format.format(v)
            except (ValueError, TypeError, IndexError, KeyError) as e:
                raise ValueError(f"error_format: cannot format errors[{name!r}] = {v!r} with {error_format!r}: {e}") from None
            labels[str(name)] = f"{name} ({text})"
    if style not in ("line", "dots"):
        raise ValueError(f"style: expected 'line' or 'dots', got {style!r}")
    if ax is None:
        fig = _figure(figsize, dpi)
        ax = fig.add_subplot()
        own = True
    else:
        if not hasattr(ax, "figure") or not hasattr(ax, "plot") or getattr(ax, "name", "rectilinear") == "3d":
            raise ValueError(f"ax: expected a 2D matplotlib Axes, got {type(ax).__name__}")
        fig = ax.figure
        own = False
    if subj is not None:
        if subj.shape[0] > 1:
            ax.plot(subj[:, 0], subj[:, 1], color="0.45", lw=1.2, ls=":", label="subject")
            ax.plot(subj[0, 0], subj[0, 1], marker="o", ms=5, mfc="white", color="0.3", ls="none")
            ax.plot(subj[-1, 0], subj[-1, 1], marker="*", ms=12, color="0.3", ls="none")
        else:
            ax.plot(subj[0, 0], subj[0, 1], marker="*", ms=12, color="0.3", ls="none", label="subject")
    for i, (name, a) in enumerate(paths.items()):
        c = (colors or {}).get(name, _PALETTE[i % len(_PALETTE)])
        if style == "line":
            ax.plot(a[:, 0], a[:, 1], color=c, lw=1.5, label=labels[name])
        else:
            ax.plot(a[:, 0], a[:, 1], color=c, lw=0.6, alpha=0.3)
            ax.plot(a[:, 0], a[:, 1], color=c, ls="none", marker=".", ms=5, alpha=0.8, label=labels[name])
        ax.plot(a[0, 0], a[0, 1], marker="o", ms=6, color=c, mec="k", mew=0.6, ls="none")
        ax.plot(a[-1, 0], a[-1, 1], marker="^", ms=7, color=c, mec="k", mew=0.6, ls="none")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(f"x ({unit})" if unit else "x")
    ax.set_ylabel(f"y ({unit})" if unit else "y")
    ax.set_title(title if title is not None else "trajectories seen from above (o start, ^ end)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, frameon=False, loc="best")
    if own:
        fig.tight_layout()
    _save(fig, path)
    return fig


# --------------------------------------------------------------------------------------
# active capture: uncertainty over candidates, score against error, errors per step


def _array(a: Any, name: str, what: str) -> np.ndarray:
    if a is None or isinstance(a, (str, bytes)):
        raise ValueError(f"{name}: expected {what}, got {a!r:.60}")
    try:
        return np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected {what} (numbers), got {type(a).__name__}") from None


def _index(v: Any, n: int, name: str) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 0 <= v < n:
        raise ValueError(f"{name}: expected an index in [0, {n}), got {v!r}")
    return int(v)


def _nice_factor(x: float) -> float:
    """The largest 1, 2 or 5 times a power of ten that is <= x (x > 0)."""
    e = math.floor(math.log10(x))
    for m in (5.0, 2.0, 1.0):
        if m * 10.0**e <= x * (1 + 1e-9):
            return m * 10.0**e
    return 10.0**e  # pragma: no cover


def _fmt_factor(f: float) -> str:
    return f"{f:.0e}".replace("e-0", "e-").replace("e+0", "e") if (f < 1e-3 or f >= 1e4) else f"{f:g}"


def _ellipse_axes(cov2: np.ndarray) -> tuple[float, float, float]:
    """(major std, minor std, angle of the major axis in degrees) of a 2 x 2 covariance."""
    c = 0.5 * (cov2 + cov2.T)
    w, v = np.linalg.eigh(c)
    w = np.clip(w, 0.0, None)
    return float(np.sqrt(w[1])), float(np.sqrt(w[0])), float(np.degrees(np.arctan2(v[1, 1], v[0, 1])))


def _bone_pairs(bones: Any, joints: int) -> list[tuple[int, int]]:
    if bones is None:
        if joints == 15:
            return [tuple(b) for b in MPI15_BONES]  # type: ignore[misc]
        return []
    try:
        b = np.asarray(bones)
    except Exception:  # noqa: BLE001
        raise ValueError(f"bones: expected (parent, child) joint pairs, got {bones!r:.60}") from None
    if b.size == 0:
        return []
    if b.ndim != 2 or b.shape[1] != 2 or not np.issubdtype(b.dtype, np.integer) or b.min() < 0 or b.max() >= joints:
        raise ValueError(f"bones: expected (B, 2) pairs of joint indices in [0, {joints}), got {bones!r:.80}")
    return [(int(p), int(c)) for p, c in b]


def plot_uncertainty_ring(
    candidates: np.ndarray,
    scores: np.ndarray,
    covariances: np.ndarray | None,
    subject: np.ndarray,
    chosen: int,
    drone: np.ndarray | None = None,
    path: str | Path | None = None,
    *,
    show: Sequence[int] | None = None,
    sigma: float = 2.0,
    scale: float | None = None,
    bones: Sequence[tuple[int, int]] | None = None,
    title: str | None = None,
    unit: str = "m",
    score_label: str = "uncertainty score (trace of inverse Hessian)",
    cmap: str = "viridis",
    dpi: float = 100,
) -> Any:
    """One planner decision seen from above (thesis Fig. 3.3): the candidate viewpoints
    coloured by their uncertainty score, the chosen one and the current drone position, and,
    for a few candidates, the ``sigma``-sigma ellipses of the x-y marginals of the
    future-frame joint covariances drawn around the subject's pose, one zoomed panel each.

    ``candidates`` ``(C, 2 | 3)`` positions; ``scores`` ``(C,)`` (``inf`` or NaN: invalid /
    not computed, drawn as grey crosses; at least one finite); ``covariances``
    ``(C, J, 3, 3)`` per-candidate joint covariances (:func:`humomo.activemocap.decide`'s
    ``covariances``) or None (the ring only); ``subject`` ``(J, 2 | 3)`` the pose the
    ellipses sit on; ``chosen``: the picked candidate's index; ``drone``: ``(2,)`` / ``(3,)``
    or None. ``show``: the candidates that get an ellipse panel (default: the best, the
    worst, and the two at a third and two thirds of the score ranking). ``scale``: factor
    applied to the ellipse axes (default: a round number that makes the largest ellipse
    about a quarter of the pose's extent); it is printed under the title when it is not 1.
    ``bones``: ``(parent, child)`` pairs (default: the 15-joint set's when J = 15). Returns
    the Figure."""
    cand = _array(candidates, "candidates", "(C, 2) or (C, 3) candidate positions")
    if cand.ndim != 2 or cand.shape[1] not in (2, 3) or cand.shape[0] == 0:
        raise ValueError(f"candidates: expected (C, 2) or (C, 3) positions, got shape {cand.shape}")
    if not np.isfinite(cand).all():
        raise ValueError("candidates: contains NaN or inf")
    C = cand.shape[0]
    sc = _array(scores, "scores", f"({C},) scores")
    if sc.shape != (C,):
        raise ValueError(f"scores: expected ({C},) scores (one per candidate), got shape {sc.shape}")
    valid = np.isfinite(sc)
    if not valid.any():
        raise ValueError("scores: no finite score (all inf / NaN)")
    subj = _array(subject, "subject", "(J, 2) or (J, 3) joint positions")
    if subj.ndim != 2 or subj.shape[1] not in (2, 3) or subj.shape[0] == 0:
        raise ValueError(f"subject: expected (J, 2) or (J, 3) joint positions, got shape {subj.shape}")
    if not np.isfinite(subj).all():
        raise ValueError("subject: contains NaN or inf")
    J = subj.shape[0]
    subj = subj[:, :2]
    chosen = _index(chosen, C, "chosen")
    dr = None
    if drone is not None:
        dr = _array(drone, "drone", "a (2,) or (3,) position")
        if dr.shape not in ((2,), (3,)) or not np.isfinite(dr).all():
            raise ValueError(f"drone: expected a finite (2,) or (3,) position, got {np.shape(drone)}")
        dr = dr[:2]
    cov = None
    if covariances is not None:
        cov = _array(covariances, "covariances", f"({C}, {J}, 3, 3) joint covariances")
        if cov.shape != (C, J, 3, 3):
            raise ValueError(f"covariances: expected ({C}, {J}, 3, 3) joint covariances (candidates, joints), got shape {cov.shape}")
    if not (isinstance(sigma, (int, float, np.floating, np.integer)) and np.isfinite(sigma) and sigma > 0):
        raise ValueError(f"sigma: expected a number > 0, got {sigma!r}")
    if scale is not None and not (isinstance(scale, (int, float, np.floating, np.integer)) and np.isfinite(scale) and scale > 0):
        raise ValueError(f"scale: expected a number > 0 or None, got {scale!r}")
    pairs = _bone_pairs(bones, J)
    order = np.flatnonzero(valid)[np.argsort(sc[valid], kind="stable")]
    if show is None:
        n = order.size
        picks = [order[0], order[n // 3], order[(2 * n) // 3], order[-1]]
        show_idx: list[int] = list(dict.fromkeys(int(k) for k in picks))
    else:
        if isinstance(show, (str, bytes)) or not hasattr(show, "__iter__"):
            raise ValueError(f"show: expected a sequence of candidate indices, got {show!r:.60}")
        show_idx = [_index(k, C, f"show[{i}]") for i, k in enumerate(show)]
        if len(set(show_idx)) != len(show_idx):
            raise ValueError(f"show: repeated candidate index in {show_idx}")
    if cov is None:
        show_idx = []
    axes2 = {}
    if show_idx:
        for k in show_idx:
            if not valid[k]:
                raise ValueError(f"show: candidate {k} has no finite score, so no covariance to draw")
            if not np.isfinite(cov[k]).all():
                raise ValueError(f"covariances[{k}]: contains NaN or inf")
            axes2[k] = np.array([_ellipse_axes(cov[k, j, :2, :2]) for j in range(J)])  # (J, 3)
    extent = float(max(np.ptp(subj[:, 0]), np.ptp(subj[:, 1]), 0.3))
    if show_idx:
        biggest = max(float(a[:, 0].max()) for a in axes2.values()) * sigma
        if scale is None:
            scale = _nice_factor(0.25 * extent / biggest) if biggest > 0 else 1.0
    else:
        scale = 1.0 if scale is None else scale

    _mpl()
    from matplotlib import colormaps
    from matplotlib.colors import Normalize
    from matplotlib.patches import Ellipse

    cm = colormaps[cmap] if isinstance(cmap, str) else cmap
    lo_s, hi_s = float(sc[valid].min()), float(sc[valid].max())
    norm = Normalize(lo_s, hi_s if hi_s > lo_s else lo_s + 1.0)
    npanel = len(show_idx)
    pcols = math.ceil(npanel / 2) if npanel else 0
    prow = 2 if npanel > 1 else 1
    ring_w = 5.6
    title = title if title is not None else "uncertainty of each candidate viewpoint"
    head = 0.12 + 0.2 * (str(title).count("\n") + 1) + (0.25 if npanel else 0.0) + 0.35  # inches above the axes
    H = 0.5 + 4.1 + head
    fig = _figure((ring_w + 2.45 * pcols + (0.2 if pcols else 0.0), H), dpi)
    W = fig.get_figwidth()
    bot, tall = 0.5 / H, 4.1 / H
    ax = fig.add_axes((0.62 / W, bot, 4.1 / W, tall))
    cax = fig.add_axes((4.9 / W, bot, 0.14 / W, tall))
    letters = {k: chr(ord("A") + i) for i, k in enumerate(show_idx)}
    centre = subj.mean(axis=0)
    for a, b in pairs:
        ax.plot(subj[[a, b], 0], subj[[a, b], 1], color="0.35", lw=1.0, zorder=2)
    ax.plot(subj[:, 0], subj[:, 1], "o", color="0.35", ms=1.5, zorder=2)
    for k in show_idx:
        ax.plot([centre[0], cand[k, 0]], [centre[1], cand[k, 1]], color="0.75", lw=0.7, ls="--", zorder=1)
    pts = ax.scatter(cand[valid, 0], cand[valid, 1], c=sc[valid], cmap=cm, norm=norm, s=70, edgecolors="k",
                     linewidths=0.6, zorder=4)
    if (~valid).any():
        ax.plot(cand[~valid, 0], cand[~valid, 1], "x", color="0.5", ms=7, mew=1.5, ls="none", zorder=4,
                label="invalid")
    best = int(order[0])
    ax.plot(cand[chosen, 0], cand[chosen, 1], "o", ms=17, mfc="none", mec="#d62728", mew=2.0, ls="none", zorder=5,
            label="chosen (min score)" if chosen == best else "chosen")
    if dr is not None:
        ax.plot(dr[0], dr[1], "s", ms=9, color="k", mfc="#ffdd57", mew=1.2, ls="none", zorder=6, label="drone now")
    span = np.abs(np.r_[cand[:, :2] - centre, (dr - centre)[None] if dr is not None else np.zeros((0, 2))]).max()
    span = max(float(span), extent)
    for k in show_idx:
        d = cand[k, :2] - centre
        nd = np.linalg.norm(d)
        off = d / nd * 0.11 * span if nd > 1e-9 else np.array([0.0, 0.11 * span])
        ax.text(cand[k, 0] + off[0], cand[k, 1] + off[1], letters[k], ha="center", va="center", fontsize=10,
                fontweight="bold", zorder=6)
    lim = 1.22 * span
    ax.set_xlim(centre[0] - lim, centre[0] + lim)
    ax.set_ylim(centre[1] - lim, centre[1] + lim)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(f"x ({unit})" if unit else "x")
    ax.set_ylabel(f"y ({unit})" if unit else "y")
    ax.grid(alpha=0.25)
    ax.legend(fontsize=8, loc="upper left", framealpha=0.85, borderaxespad=0.3)
    ax.set_title(f"{C} candidates seen from above", fontsize=9)
    cb = fig.colorbar(pts, cax=cax)
    cb.set_label(score_label, fontsize=8)
    cb.ax.tick_params(labelsize=7)
    if npanel:
        half = 0.5 * extent + max(float(a[:, 0].max()) for a in axes2.values()) * sigma * scale
        half *= 1.12
        x0 = (ring_w + 0.15) / W
        pw, ph = 2.15 / W, tall / prow - (0.38 / H if prow > 1 else 0.0)
        for i, k in enumerate(show_idx):
            r, q = divmod(i, pcols)
            pax = fig.add_axes((x0 + q * 2.45 / W, bot + (prow - 1 - r) * (tall / prow) + (0.1 / H if prow > 1 else 0.0), pw, ph))
            col = cm(norm(sc[k]))
            for a, b in pairs:
                pax.plot(subj[[a, b], 0], subj[[a, b], 1], color="0.3", lw=1.1, zorder=3)
            pax.plot(subj[:, 0], subj[:, 1], "o", color="0.3", ms=2, zorder=3)
            for j in range(J):
                major, minor, ang = axes2[k][j]
                pax.add_patch(Ellipse(subj[j], 2 * sigma * scale * major, 2 * sigma * scale * minor, angle=ang,
                                      facecolor=(*col[:3], 0.25), edgecolor=_shade(col, 0.75), lw=1.0, zorder=2))
            d = cand[k, :2] - centre
            nd = np.linalg.norm(d)
            if nd > 1e-9:
                tip = centre + d / nd * 0.92 * half
                pax.annotate("", xy=tip, xytext=centre, arrowprops=dict(arrowstyle="->", color="#d62728", lw=1.2),
                             zorder=4)
            if dr is not None:
                d = dr - centre
                nd = np.linalg.norm(d)
                if nd > 1e-9:
                    tip = centre + d / nd * 0.92 * half
                    pax.annotate("", xy=tip, xytext=centre,
                                 arrowprops=dict(arrowstyle="->", color="0.45", lw=1.0, ls="--"), zorder=4)
            pax.set_xlim(centre[0] - half, centre[0] + half)
            pax.set_ylim(centre[1] - half, centre[1] + half)
            pax.set_aspect("equal", adjustable="box")
            pax.set_xticks([])
            pax.set_yticks([])
            tag = " best" if k == best else " worst" if k == int(order[-1]) else ""
            pax.set_title(f"{letters[k]}: #{k}, score {sc[k]:.4g}{tag}", fontsize=8, color="k")
        fig.text(x0 + (pcols * 2.45 - 0.3) / W / 2, 0.2 / H,
                 "red arrow: towards the candidate; grey dashed: towards the drone now", ha="center", fontsize=7,
                 color="0.3")
    if npanel:
        note = f"{sigma:g}σ ellipses (x-y) of the future-frame joint covariances, one panel per lettered candidate"
        if scale != 1.0:
            note += f"; ellipse axes scaled ×{_fmt_factor(scale)}"
        fig.text(0.5, 1.0 - (0.12 + 0.2 * (str(title).count("\n") + 1) + 0.06) / H, note, ha="center", va="top",
                 fontsize=8.5)
    fig.suptitle(title, fontsize=10, y=1.0 - 0.08 / H, va="top")
    _save(fig, path)
    return fig


def _ranks(x: np.ndarray) -> np.ndarray:
    """Ranks 1..n with ties averaged."""
    o = np.argsort(x, kind="stable")
    r = np.empty(x.size, dtype=np.float64)
    r[o] = np.arange(1, x.size + 1)
    vals, inv, counts = np.unique(x, return_inverse=True, return_counts=True)
    if (counts > 1).any():
        sums = np.bincount(inv, weights=r)
        r = (sums / counts)[inv]
    return r


def _score_error_arrays(scores: Any, errors: Any) -> tuple[np.ndarray, np.ndarray]:
    s = _array(scores, "scores", "(S, C) scores")
    if s.ndim == 1:
        s = s[None]
    if s.ndim != 2 or s.size == 0:
        raise ValueError(f"scores: expected (S, C) scores (steps, candidates), got shape {np.shape(scores)}")
    e = _array(errors, "errors", f"{s.shape} errors")
    if e.ndim == 1:
        e = e[None]
    if e.shape != s.shape:
        raise ValueError(f"errors: expected shape {s.shape} like scores (steps, candidates), got {np.shape(errors)}")
    return s, e


def per_step_spearman(scores: np.ndarray, errors: np.ndarray) -> np.ndarray:
    """Spearman rank correlation between ``scores`` and ``errors`` ``(S, C)`` within each
    step (row), over the candidates where both are finite (ties get average ranks). NaN for
    a step with fewer than 3 such candidates or with constant values. Returns ``(S,)``."""
    s, e = _score_error_arrays(scores, errors)
    out = np.full(s.shape[0], np.nan)
    for i in range(s.shape[0]):
        ok = np.isfinite(s[i]) & np.isfinite(e[i])
        if ok.sum() < 3:
            continue
        a, b = _ranks(s[i, ok]), _ranks(e[i, ok])
        a, b = a - a.mean(), b - b.mean()
        den = math.sqrt(float((a * a).sum() * (b * b).sum()))
        if den > 0:
            out[i] = float((a * b).sum()) / den
    return out


def plot_score_vs_error(
    scores: np.ndarray,
    errors: np.ndarray,
    path: str | Path | None = None,
    *,
    normalise: str = "rank",
    step: int | None = None,
    angles: np.ndarray | None = None,
    title: str | None = None,
    score_label: str = "uncertainty score",
    error_label: str = "oracle error",
    figsize: tuple[float, float] = (10.0, 4.2),
    dpi: float = 100,
) -> Any:
    """Does the uncertainty score predict the true error? (thesis Fig. 3.5.)

    ``scores`` and ``errors`` ``(S, C)``: per step and candidate, the uncertainty score
    and the error the candidate would give (the oracle policy's ``oracle_errors``, run with
    ``record_scores``); pairs where either is not finite are left out. Left: every pair,
    normalised within its step (``normalise="rank"``: rank scaled to [0, 1]; ``"zscore"``:
    minus the step's mean, over its standard deviation), with the binned mean. Right: one
    step (``step``, default: the one whose rank correlation is closest to the mean) as
    curves over the candidates, score and error on twin axes, the minimum of each marked;
    ``angles`` ``(C,)`` or ``(S, C)`` (degrees) puts the candidates at their ring angles.
    The title gives the mean per-step Spearman correlation (:func:`per_step_spearman`).
    ``error_label`` should carry the unit of ``errors``. Returns the Figure."""
    s, e = _score_error_arrays(scores, errors)
    S, C = s.shape
    if normalise not in ("rank", "zscore"):
        raise ValueError(f"normalise: expected 'rank' or 'zscore', got {normalise!r}")
    rho = per_step_spearman(s, e)
    good = np.isfinite(rho)
    if not good.any():
        raise ValueError("scores: no step has 3 or more candidates with a finite score and error (and some spread)")
    mean_rho = float(np.nanmean(rho))
    if step is None:
        step = int(np.flatnonzero(good)[np.argmin(np.abs(rho[good] - mean_rho))])
    else:
        step = _index(step, S, "step")
        if not good[step]:
            raise ValueError(f"step: step {step} has fewer than 3 candidates with a finite score and error")
    ang = None
    if angles is not None:
        ang = _array(angles, "angles", f"({C},) or ({S}, {C}) angles in degrees")
        if ang.shape == (C,):
            ang = np.broadcast_to(ang, (S, C))
        if ang.shape != (S, C) or not np.isfinite(ang).all():
            raise ValueError(f"angles: expected finite ({C},) or ({S}, {C}) angles in degrees, got shape {np.shape(angles)}")
    xs, ys = [], []
    for i in np.flatnonzero(good):
        ok = np.isfinite(s[i]) & np.isfinite(e[i])
        a, b = s[i, ok], e[i, ok]
        if normalise == "rank":
            xs.append((_ranks(a) - 1) / (a.size - 1))
            ys.append((_ranks(b) - 1) / (b.size - 1))
        else:
            sa, sb = a.std(), b.std()
            if sa == 0 or sb == 0:
                continue
            xs.append((a - a.mean()) / sa)
            ys.append((b - b.mean()) / sb)
    x, y = np.concatenate(xs), np.concatenate(ys)
    fig = _figure(figsize, dpi)
    ax = fig.add_subplot(1, 2, 1)
    rng = np.random.default_rng(0)
    jit = 0.012 if normalise == "rank" else 0.0  # ranks repeat: a little jitter shows the density
    ax.scatter(x + rng.uniform(-jit, jit, x.size), y + rng.uniform(-jit, jit, y.size), s=6, alpha=0.25, color="#1f77b4",
               edgecolors="none", label="candidate at a step")
    edges = np.linspace(x.min(), x.max(), 11)
    which = np.clip(np.digitize(x, edges) - 1, 0, 9)
    mids = np.array([x[which == b].mean() for b in range(10) if (which == b).any()])
    means = np.array([y[which == b].mean() for b in range(10) if (which == b).any()])
    ax.plot(mids, means, "o-", color="#d62728", ms=4, lw=1.6, label="binned mean")
    if normalise == "rank":
        ax.plot([0, 1], [0, 1], ls="--", color="0.5", lw=0.8, label="perfect ranking")
        ax.plot([0, 1], [0.5, 0.5], ls=":", color="0.5", lw=0.8)
        ax.set_xlabel(f"{score_label}: rank within the step (0 = lowest)", fontsize=9)
        ax.set_ylabel(f"{error_label}: rank within the step", fontsize=9)
    else:
        ax.set_xlabel(f"{score_label}: z-score within the step", fontsize=9)
        ax.set_ylabel(f"{error_label}: z-score within the step", fontsize=9)
    ax.set_title(f"{int(good.sum())} steps × {C} candidates", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", framealpha=0.85)
    ax1 = fig.add_subplot(1, 2, 2)
    xv = ang[step] if ang is not None else np.arange(C, dtype=np.float64)
    o = np.argsort(xv, kind="stable")
    c_s, c_e = "#1f77b4", "#d62728"
    ax1.plot(xv[o], s[step, o], "o-", color=c_s, ms=4, lw=1.4, label=score_label)
    ax1.set_ylabel(score_label, color=c_s, fontsize=9)
    ax1.tick_params(axis="y", colors=c_s, labelsize=8)
    ax2 = ax1.twinx()
    ax2.plot(xv[o], e[step, o], "s-", color=c_e, ms=4, lw=1.4, label=error_label)
    ax2.set_ylabel(error_label, color=c_e, fontsize=9)
    ax2.tick_params(axis="y", colors=c_e, labelsize=8)
    fs, fe = np.isfinite(s[step]), np.isfinite(e[step])
    if fs.any():
        k = int(np.flatnonzero(fs)[np.argmin(s[step, fs])])
        ax1.axvline(xv[k], color=c_s, ls=":", lw=1.2)
    if fe.any():
        k = int(np.flatnonzero(fe)[np.argmin(e[step, fe])])
        ax1.axvline(xv[k], color=c_e, ls="--", lw=1.0)
    ax1.set_xlabel("candidate angle on the ring (deg)" if ang is not None else "candidate", fontsize=9)
    if ang is not None:
        ax1.set_xticks(np.arange(0, 361, 60))
    ax1.grid(alpha=0.3)
    ax1.set_title(f"step {step}: Spearman ρ = {rho[step]:.2f} (dotted: min score, dashed: min error)", fontsize=9)
    if title is None:
        title = (f"{score_label} vs {error_label} across candidates: mean per-step Spearman ρ = {mean_rho:.2f} "
                 f"(± {np.nanstd(rho):.2f} over {int(good.sum())} steps)")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    _save(fig, path)
    return fig


def plot_step_errors(
    errors: Mapping[str, np.ndarray],
    path: str | Path | None = None,
    *,
    rate: float | None = None,
    title: str | None = None,
    ylabel: str = "error (mm)",
    colors: Mapping[str, Any] | None = None,
    mean_format: str | None = "{:.0f}",
    smooth: int = 1,
    figsize: tuple[float, float] = (6.4, 3.4),
    dpi: float = 100,
) -> Any:
    """Error at each step of a run, one line per policy. ``errors[policy]``: ``(S,)`` (one
    run) or ``(R, S)`` (R runs, e.g. seeds: their mean is drawn, with the min-max band). The
    values are drawn as given (pass millimetres for the default ``ylabel``). ``rate``
    (steps per second) turns the x axis into seconds. The legend shows each policy's mean
    over all steps (and runs) with ``mean_format`` (None: names only). ``smooth`` > 1: the
    curves (and bands) are centred moving averages over that many steps, drawn over the raw
    mean in a faint line. Returns the Figure."""
    if not isinstance(errors, Mapping) or not errors:
        raise ValueError("errors: expected a non-empty mapping {policy: (S,) or (R, S) errors per step}")
    curves = {}
    for name, v in errors.items():
        a = _array(v, f"errors[{name!r}]", "(S,) or (R, S) errors per step")
        if a.ndim == 1:
            a = a[None]
        if a.ndim != 2 or a.size == 0:
            raise ValueError(f"errors[{name!r}]: expected (S,) or (R, S) errors per step, got shape {np.shape(v)}")
        if np.isinf(a).any():
            raise ValueError(f"errors[{name!r}]: contains inf")
        if np.isnan(a).all():
            raise ValueError(f"errors[{name!r}]: all values are NaN")
        curves[str(name)] = a
    if rate is not None and not (isinstance(rate, (int, float, np.floating, np.integer)) and np.isfinite(rate) and rate > 0):
        raise ValueError(f"rate: expected steps per second > 0, got {rate!r}")
    if isinstance(smooth, bool) or not isinstance(smooth, (int, np.integer)) or smooth < 1:
        raise ValueError(f"smooth: expected a window of >= 1 steps, got {smooth!r}")

    def _ma(v: np.ndarray) -> np.ndarray:
        if smooth == 1:
            return v
        k = np.ones(int(smooth))
        ok = np.isfinite(v)
        num = np.convolve(np.where(ok, v, 0.0), k, mode="same")
        den = np.convolve(ok.astype(np.float64), k, mode="same")
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(den > 0, num / np.maximum(den, 1), np.nan)

    fig = _figure(figsize, dpi)
    ax = fig.add_subplot()
    for i, (name, a) in enumerate(curves.items()):
        c = (colors or {}).get(name, _PALETTE[i % len(_PALETTE)])
        t = np.arange(a.shape[1], dtype=np.float64)
        if rate is not None:
            t = t / float(rate)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns stay NaN
            m = np.nanmean(a, axis=0)
        label = name
        if mean_format is not None:
            try:
                label = f"{name} (mean {mean_format.format(float(np.nanmean(a)))})"
            except (ValueError, TypeError, IndexError, KeyError) as e:
                raise ValueError(f"mean_format: cannot format a mean with {mean_format!r}: {e}") from None
        if a.shape[0] > 1:
            with np.errstate(invalid="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns stay NaN
                lo_, hi_ = np.nanmin(a, axis=0), np.nanmax(a, axis=0)
            ax.fill_between(t, _ma(lo_), _ma(hi_), color=c, alpha=0.13, lw=0)
        if smooth > 1:
            ax.plot(t, m, color=c, lw=0.6, alpha=0.35)
        ax.plot(t, _ma(m), color=c, lw=1.6 if smooth > 1 else 1.4, label=label)
    ax.set_xlabel("time (s)" if rate is not None else "step")
    ax.set_ylabel(ylabel)
    ax.set_ylim(bottom=0)
    ax.set_xlim(left=0)
    if title:
        ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, frameon=False, ncol=2 if len(curves) > 3 else 1)
    fig.tight_layout()
    _save(fig, path)
    return fig
