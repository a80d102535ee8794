"""BVH motion files (parsed and forward-kinematised in Rust)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import _core


@dataclass(frozen=True)
class BvhMotion:
    """A BVH motion: hierarchy, raw channels and joint positions (file units)."""

    path: str
    names: list[str]
    parents: np.ndarray  # (J,) int64, -1 for the root
    offsets: np.ndarray  # (J, 3)
    end_sites: np.ndarray  # (J, 3), NaN where a joint has no End Site
    channels: list[list[str]]
    frame_time: float  # seconds
    motion: np.ndarray  # (T, C) channel values, degrees for rotations
    positions: np.ndarray  # (T, J, 3) in file units

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    def joint(self, name: str) -> int:
        """Index of the joint called ``name``."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"name: no joint {name!r} in {self.path}") from None


def load_bvh(path: str | Path) -> BvhMotion:
    """Load a BVH file. Errors: ``FileNotFoundError``; ``ValueError`` naming file and line
    for malformed content (unbalanced blocks, wrong channel counts, bad numbers, NaN,
    a frame count that does not match the motion lines, values so large that forward
    kinematics would overflow) and for a path that is not a regular file;
    ``MemoryError`` (naming the file and the bytes) when the file, or the positions of a
    well-formed file, would not fit the memory budget (``humomo.set_memory_limit``).
    Sizes read from the file are checked against the file before anything is allocated."""
    d = _core.load_bvh(str(path))
    return BvhMotion(path=str(path), **d)
