"""Error curves: error against prediction horizon, one line per method."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ._common import _PALETTE, _figure, _save

__all__ = ["plot_error_curves"]


# --------------------------------------------------------------------------------------
# curves and trajectories


def plot_error_curves(
    horizons_ms: Sequence[float] | np.ndarray,
    errors: Mapping[str, Sequence[float] | np.ndarray],
    path: str | Path | None = None,
    *,
    title: str | None = None,
    ylabel: str = "MPJPE (mm)",
    xlabel: str = "prediction horizon (ms)",
    colors: Mapping[str, Any] | None = None,
    figsize: tuple[float, float] = (5.0, 3.4),
    dpi: float = 100,
) -> Any:
    """Error against prediction horizon, one line per method. ``errors[method]`` has one value
    per horizon (NaN leaves a gap). Returns the Figure."""
    h = np.asarray(horizons_ms, dtype=np.float64) if not isinstance(horizons_ms, (str, bytes)) else np.array([[]])
    if h.ndim != 1 or h.size == 0 or not np.isfinite(h).all():
        raise ValueError(f"horizons_ms: expected a 1-D array of finite horizons, got {horizons_ms!r:.80}")
    if not isinstance(errors, Mapping) or not errors:
        raise ValueError("errors: expected a non-empty mapping {method: errors per horizon}")
    curves = {}
    for name, e in errors.items():
        try:
            v = np.asarray(e, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"errors[{name!r}]: expected numbers") from None
        if v.shape != h.shape:
            raise ValueError(f"errors[{name!r}]: expected {h.size} values (one per horizon), got shape {v.shape}")
        if np.isinf(v).any():
            raise ValueError(f"errors[{name!r}]: contains inf")
        curves[str(name)] = v
    fig = _figure(figsize, dpi)
    ax = fig.add_subplot()
    markers = "osD^vP*X"
    for i, (name, v) in enumerate(curves.items()):
        c = (colors or {}).get(name, _PALETTE[i % len(_PALETTE)])
        ax.plot(h, v, marker=markers[i % len(markers)], ms=4, lw=1.5, color=c, label=name)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=10)
    ax.set_xticks(h)
    ax.tick_params(axis="x", labelsize=8)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, frameon=False)
    fig.tight_layout()
    _save(fig, path)
    return fig

