"""humomo: fast, real human motion analysis and synthesis.

The kernels live in Rust (``humomo._core``) and take numpy arrays of shape
``(frames, features)`` (float32 or float64, any memory order). Results are
float64. ``import humomo`` never imports torch; the torch losses live in
:mod:`humomo.losses`, imported on first use.
"""

from __future__ import annotations

import importlib
from typing import Any

from ._core import (
    EXAMPLE_JOINTS,
    EXAMPLE_MOTIONS,
    __version__,
    assign,
    dct_matrix,
    dtw,
    dtw_batch,
    dtw_cdist,
    dtw_path,
    example_motion,
    interpolate,
    keyposes,
    keyposes_batch,
    kmeans,
    memory_limit,
    prune_keyposes,
    set_memory_limit,
    soft_dtw,
    soft_dtw_alignment,
    soft_dtw_batch,
    soft_dtw_batch_padded,
    soft_dtw_divergence,
    soft_dtw_divergence_grad,
    soft_dtw_grad,
)

__all__ = [
    "EXAMPLE_JOINTS",
    "EXAMPLE_MOTIONS",
    "__version__",
    "assign",
    "dct_matrix",
    "dtw",
    "dtw_batch",
    "dtw_cdist",
    "dtw_path",
    "example_motion",
    "interpolate",
    "keyposes",
    "keyposes_batch",
    "kmeans",
    "memory_limit",
    "prune_keyposes",
    "set_memory_limit",
    "soft_dtw",
    "soft_dtw_alignment",
    "soft_dtw_batch",
    "soft_dtw_batch_padded",
    "soft_dtw_divergence",
    "soft_dtw_divergence_grad",
    "soft_dtw_grad",
]

# Not in __all__, so that `from humomo import *` does not import torch.
_LAZY_SUBMODULES = {"losses"}


def __getattr__(name: str) -> Any:
    # Submodules that need heavy optional dependencies (torch) load on first use.
    if name in _LAZY_SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'humomo' has no attribute {name!r}")
