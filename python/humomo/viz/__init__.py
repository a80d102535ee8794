"""Pictures of motion: skeleton animations, keypose plots, cluster grids, error curves.

Needs matplotlib and pillow (``pip install humomo[viz]``). They are imported on first use,
so ``import humomo.viz`` is cheap and works without them. Everything draws on a plain
:class:`matplotlib.figure.Figure` with the Agg canvas (headless; pyplot's global state and
backend are never touched). Static plots return the Figure and write it to ``path`` when one
is given (the format follows the suffix: ``.png``, ``.pdf``, ``.svg``, ...).

Skeletons are ``"h36m"`` (32 joints), ``"cmu"`` (38), ``"mpi15"`` (15, the active-capture set),
any parents array (``parents[j]`` is the parent of joint ``j``, -1 for a root), or a
:class:`humomo.data.BvhMotion` (its parents, with sides from its joint names). Positions are
``(T, J, 3)`` (or ``(T, 3 J)``); a list or an ``(N, T, J, 3)`` array holds several sequences.
The vertical axis is given by ``up``:

- ``up="z"`` (the default): the papers' FK layout, columns ``(x, z, y)`` of a right-handed
  y-up frame (what :mod:`humomo.kinematics` and :mod:`humomo.data` return, and
  :func:`humomo.kinematics.to_mpi15` keeps). Column 2 is up.
- ``up="y"``: a right-handed y-up frame, as in BVH files and Kinect data. Column 1 is up.

Both are drawn as a rotation of the data, never a mirror, so left stays left. In skeleton
pictures the person's left side is drawn in the sequence's colour and the right side in a
darker shade of it (for the named skeletons and BVH; a bare parents array has no sides).
Views are orthographic, with equal scale on all axes.

Functions: :func:`animate` (GIF / MP4), :func:`plot_pose` (one frame of it),
:func:`plot_keyposes`, :func:`plot_cluster_grid`, :func:`plot_error_curves`,
:func:`plot_trajectories`; for long-term futures (:mod:`humomo.longterm`) :func:`plot_fan`
(the thesis' Fig. 5.6), :func:`animate_futures` and :func:`plot_timeline`; for active capture (:mod:`humomo.activemocap`)
:func:`plot_uncertainty_ring`, :func:`plot_score_vs_error` (with :func:`per_step_spearman`)
and :func:`plot_step_errors`. The command line draws real data: ``python -m humomo plot
{skeleton,keyposes,clusters,bvh,futures} --help``.

The package is split by picture family: :mod:`~humomo.viz.skeleton` (animations, frames),
:mod:`~humomo.viz.keyposes` (keyposes, cluster grids), :mod:`~humomo.viz.curves` (error
curves), :mod:`~humomo.viz.longterm` (sampled futures), :mod:`~humomo.viz.capture` (active capture), on :mod:`~humomo.viz._common` (figures,
skeletons, colours); every name is re-exported here, so use ``humomo.viz.<name>``.
"""

from __future__ import annotations

from ._common import (
    CMU_JOINT_NAMES,
    CMU_PARENTS,
    H36M_JOINT_NAMES,
    H36M_PARENTS,
    MPI15_PARENTS,
    SKELETON_NAMES,
    _auto_stride,  # noqa: F401  (used by python -m humomo plot)
    _figure,  # noqa: F401  (used by benches/activemocap_figures.py and the tests)
    skeleton_names,
    skeleton_parents,
)
from .capture import (
    _ellipse_axes,  # noqa: F401  (tested directly)
    _ranks,  # noqa: F401  (tested directly)
    per_step_spearman,
    plot_score_vs_error,
    plot_step_errors,
    plot_trajectories,
    plot_uncertainty_ring,
)
from .curves import plot_error_curves
from .keyposes import plot_cluster_grid, plot_keyposes
from .longterm import animate_futures, plot_fan, plot_timeline
from .skeleton import animate, plot_pose

__all__ = [
    "H36M_PARENTS",
    "CMU_PARENTS",
    "MPI15_PARENTS",
    "H36M_JOINT_NAMES",
    "CMU_JOINT_NAMES",
    "SKELETON_NAMES",
    "skeleton_parents",
    "skeleton_names",
    "animate",
    "plot_pose",
    "plot_keyposes",
    "plot_cluster_grid",
    "plot_error_curves",
    "plot_trajectories",
    "plot_uncertainty_ring",
    "plot_score_vs_error",
    "plot_step_errors",
    "per_step_spearman",
    "plot_fan",
    "animate_futures",
    "plot_timeline",
]
