"""The GCN refiner of the keypose futures (thesis ch. 5, the optional "interpolator" of the
long-term predictor; the original's ``KP_Interpolator``, ``utils/interpolator/model.py``).

The sampler's futures are piecewise-linear: straight lines between cluster centres
(:mod:`humomo_infer::longterm`, synthesis). The refiner maps such a window of ``frames`` (125)
frames, the last observed pose first, to a motion that looks captured: an LTD-style GCN over the
``dims`` (66 / 75) pose coordinates as graph nodes, each node's trajectory over the window as its
features (no DCT), ``stages`` residual :class:`~humomo.models.gcn.GCBlock` s of width ``hidden``.

``forward(x (B, frames, dims)) -> (B, frames, dims)``, mm in and out. Two choices differ from the
original (``shared/research/ORIGINALS.md`` 3, ``LONGTERM.md`` 1.1) and are options here:

* ``residual=True``: the network predicts a correction added to its input (the original returns
  the network's output itself, "without residual"); an untrained refiner is then near the
  identity, and a short CPU training run cannot make the futures worse than the interpolation.
* ``scale=1000``: the GCN sees metres (``x / scale``), not millimetres, so its tanh units are not
  saturated by coordinates of a few hundred mm; the output is scaled back.

Frame 0 of the output is always the input's frame 0: the observed pose is known.
"""

from __future__ import annotations

import torch
from torch import nn

from .gcn import Dropout, GCBlock, GraphConv, NodeBatchNorm, check_int

__all__ = ["KPRefiner", "refiner_loss"]


class KPRefiner(nn.Module):
    """GCN refiner (module docstring). Defaults: 125 frames of the 66 Human3.6M coordinates,
    hidden 256, 4 stages, dropout 0.2 (the original: hidden 512, 10 stages; 5 on CMU)."""

    def __init__(self, dims: int = 66, frames: int = 125, *, hidden: int = 256, stages: int = 4,
                 dropout: float = 0.2, residual: bool = True, scale: float = 1000.0):
        super().__init__()
        self.dims = check_int("dims", dims, 1)
        self.frames = check_int("frames", frames, 2)
        self.hidden = check_int("hidden", hidden, 1)
        self.stages = check_int("stages", stages, 0)
        if not 0.0 <= float(dropout) < 1.0:
            raise ValueError(f"dropout: expected a probability in [0, 1), got {dropout!r}")
        if not (isinstance(scale, (int, float)) and float(scale) > 0):
            raise ValueError(f"scale: expected a number > 0, got {scale!r}")
        self.residual = bool(residual)
        self.scale = float(scale)
        self.hparams = dict(dims=self.dims, frames=self.frames, hidden=self.hidden, stages=self.stages,
                            dropout=float(dropout), residual=self.residual, scale=self.scale)
        self.gc1 = GraphConv(self.frames, self.hidden, self.dims)
        self.bn1 = NodeBatchNorm(self.dims, self.hidden)
        self.blocks = nn.ModuleList(GCBlock(self.hidden, self.dims, float(dropout)) for _ in range(self.stages))
        self.gc7 = GraphConv(self.hidden, self.frames, self.dims)
        if self.residual:  # start at the identity: the correction is zero until trained
            nn.init.zeros_(self.gc7.weight)
            nn.init.zeros_(self.gc7.bias)
        self.act = nn.Tanh()
        self.drop = Dropout(float(dropout))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not (torch.jit.is_tracing() or torch.compiler.is_compiling()):
            if not isinstance(x, torch.Tensor) or x.ndim != 3 or x.shape[1] != self.frames or x.shape[2] != self.dims:
                shape = tuple(x.shape) if isinstance(x, torch.Tensor) else type(x).__name__
                raise ValueError(f"x: expected (B, {self.frames}, {self.dims}) interpolated frames in mm, got {shape}")
        z = x.transpose(1, 2) / self.scale  # (B, dims, frames): nodes x trajectory
        y = self.drop(self.act(self.bn1(self.gc1(z))))
        for block in self.blocks:
            y = block(y)
        y = self.gc7(y)
        if self.residual:
            y = y + z
        y = y.transpose(1, 2) * self.scale
        return torch.cat([x[:, :1], y[:, 1:]], dim=1)


def refiner_loss(pred: torch.Tensor, target: torch.Tensor, *, mse_weight: float = 0.1, velocity_weight: float = 100.0,
                 bone_weight: float = 1e-6, bones: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
    """The original's loss (``interpolator_loss_function``), mm: ``0.1 x`` mean squared error of
    the positions + ``100 x`` that of the frame-to-frame velocities + ``1e-6 x`` the squared
    difference of squared bone lengths (``bones (M, 2)`` joint pairs; the target's mean over the
    batch and frames as reference). ``pred``, ``target``: ``(B, frames, 3 J)``. Returns a dict of
    ``loss`` and its parts."""
    B, T, D = pred.shape
    p = pred.reshape(B, T, D // 3, 3)
    t = target.reshape(B, T, D // 3, 3)
    mse = ((p - t) ** 2).mean()
    vel = (((p[:, 1:] - p[:, :-1]) - (t[:, 1:] - t[:, :-1])) ** 2).mean()
    loss = mse_weight * mse + velocity_weight * vel
    out = {"mse": mse, "velocity": vel}
    if bones is not None and bone_weight > 0:
        bl_t = ((t[:, :, bones[:, 0]] - t[:, :, bones[:, 1]]) ** 2).mean(dim=3).mean(dim=(0, 1))
        bl_p = ((p[:, :, bones[:, 0]] - p[:, :, bones[:, 1]]) ** 2).mean(dim=3)
        bone = ((bl_p - bl_t) ** 2).mean()
        loss = loss + bone_weight * bone
        out["bone"] = bone
    out["loss"] = loss
    return out
