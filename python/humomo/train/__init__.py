"""Training of the motion-prediction models: one loop shared by all of them.

- :mod:`humomo.train.loop`: :class:`TrainConfig`, :func:`train` (seeded batch order, Adam with
  the thesis' step decay, gradient clipping, per-epoch S11 validation, best-checkpoint
  selection, atomic checkpoints, bit-identical resume), :func:`load_checkpoint`,
  :func:`save_atomic`, :func:`load_training_data`.
- :mod:`humomo.train.shortterm`: the published recipes (:data:`RECIPES`) and the CLI glue.

Command line: ``python -m humomo.train shortterm|eval|export ...`` (``--help`` for each);
see ``docs/SHORTTERM.md``. Needs torch (and tqdm for the progress bar).
"""

from .loop import (
    CHECKPOINT_FORMAT,
    TrainConfig,
    TrainData,
    TrainResult,
    Windows,
    epoch_order,
    joint_l2,
    load_checkpoint,
    load_training_data,
    make_windows,
    mpjpe32_torch,
    mpjpe_full_torch,
    save_atomic,
    train,
)
from .shortterm import RECIPES, recipe

__all__ = [
    "CHECKPOINT_FORMAT",
    "RECIPES",
    "TrainConfig",
    "TrainData",
    "TrainResult",
    "Windows",
    "epoch_order",
    "joint_l2",
    "load_checkpoint",
    "load_training_data",
    "make_windows",
    "mpjpe32_torch",
    "mpjpe_full_torch",
    "recipe",
    "save_atomic",
    "train",
]
