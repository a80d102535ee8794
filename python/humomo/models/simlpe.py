"""siMLPe (Guo et al., *Back to MLP: A Simple Baseline for Human Motion Prediction*, WACV 2023).

Re-implemented from the paper's description (``shared/research/PEERS.md``: a 0.14 M-parameter
MLP of 48 blocks without activations, on a 50-frame input, DCT + last-frame residual + velocity
loss, trained for 10 output frames and rolled out autoregressively to 25), with the details the
paper gives and its released configuration confirms:

- DCT-II (orthonormal, ``humomo.dct_matrix(50)``) of the 50 input frames along time;
- ``fc_in``: Linear 66 -> 66 on each frame's pose vector (spatial);
- 48 blocks, each ``x + LN_spatial(FC_temporal(x))``: a Linear 50 -> 50 along the (DCT) time
  axis, then a LayerNorm over the 66 pose channels with learnable per-channel scale/shift, then
  the residual. No activation anywhere. The temporal FC is initialised near zero (xavier, gain
  1e-8, bias 0), so every block starts as the identity;
- ``fc_out``: Linear 66 -> 66 (near-zero init), inverse DCT, keep the first ``step`` (10) frames
  and add the last observed frame.

Note on LayerNorm: the paper's blocks *do* contain a LayerNorm (its abstract: "fully-connected
layers, layer normalization and transpose operation"; the released H3.6M run uses
``--with-normalization`` over the spatial axis). ``layernorm=True`` (default) is that model;
``layernorm=False`` gives the LayerNorm-free ablation (the paper reports it worse).

Parameters with the defaults: 4,422 (fc_in) + 48 * (2,550 + 132) + 4,422 (fc_out) = 137,580.

Forward contract: ``past (B, input_n, 66)`` mm -> ``(B, output_n, 66)`` mm, **future frames
only** (``returns_input = False``). For ``output_n > step`` the model feeds its own ``step``
predictions back (sliding the 50-frame window) as the paper's evaluation does; training uses
one step (:meth:`SiMLPe.step_forward`, ``train_output_n = step``).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from .._core import dct_matrix  # the Rust core's orthonormal DCT-II
from .gcn import check_int, check_past

__all__ = ["SpatialLayerNorm", "MLPBlock", "SiMLPe"]


class SpatialLayerNorm(nn.Module):
    """LayerNorm over dim 1 of ``(B, channels, T)`` with per-channel scale and shift."""

    def __init__(self, channels: int, eps: float = 1e-5):
        super().__init__()
        self.eps = eps
        self.weight = nn.Parameter(torch.ones(1, channels, 1))
        self.bias = nn.Parameter(torch.zeros(1, channels, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        mean = x.mean(dim=1, keepdim=True)
        var = (x - mean).pow(2).mean(dim=1, keepdim=True)
        return (x - mean) / torch.sqrt(var + self.eps) * self.weight + self.bias


class MLPBlock(nn.Module):
    """``x + norm(Linear_T(x))`` on ``(B, channels, T)``: the temporal update."""

    def __init__(self, channels: int, frames: int, layernorm: bool = True):
        super().__init__()
        self.fc = nn.Linear(frames, frames)
        self.norm = SpatialLayerNorm(channels) if layernorm else nn.Identity()
        nn.init.xavier_uniform_(self.fc.weight, gain=1e-8)
        nn.init.zeros_(self.fc.bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.norm(self.fc(x))


class SiMLPe(nn.Module):
    """siMLPe. ``forward(past (B, input_n, dim)) -> (B, output_n, dim)`` (future only, mm).

    ``input_n`` (50) frames in, ``step`` (10) frames per pass, ``output_n`` frames out
    (autoregressive for ``output_n > step``); ``num_blocks`` (48); ``layernorm`` (True, as
    the paper); ``dim`` (66).
    """

    returns_input = False

    def __init__(self, input_n: int = 50, output_n: int = 10, *, step: int = 10, num_blocks: int = 48,
                 layernorm: bool = True, dim: int = 66):
        super().__init__()
        self.input_n = check_int("input_n", input_n, 1)
        self.output_n = check_int("output_n", output_n, 1)
        self.step = check_int("step", step, 1)
        if self.step > self.input_n:
            raise ValueError(f"step: {self.step} frames per pass, more than the {self.input_n} the inverse DCT gives")
        self.num_blocks = check_int("num_blocks", num_blocks, 0)
        self.nodes = self.dim = check_int("dim", dim, 1)
        self.train_output_n = self.step
        self.hparams = dict(input_n=self.input_n, output_n=self.output_n, step=self.step,
                            num_blocks=self.num_blocks, layernorm=bool(layernorm), dim=self.dim)
        d = np.asarray(dct_matrix(self.input_n), dtype=np.float64)
        self.register_buffer("dct", torch.tensor(d, dtype=torch.float32), persistent=False)
        self.register_buffer("idct", torch.tensor(d.T[: self.step], dtype=torch.float32), persistent=False)
        self.fc_in = nn.Linear(self.dim, self.dim)
        self.blocks = nn.Sequential(*(MLPBlock(self.dim, self.input_n, bool(layernorm)) for _ in range(self.num_blocks)))
        self.fc_out = nn.Linear(self.dim, self.dim)
        nn.init.xavier_uniform_(self.fc_out.weight, gain=1e-8)
        nn.init.zeros_(self.fc_out.bias)

    def step_forward(self, past: torch.Tensor) -> torch.Tensor:
        """One pass: ``(B, input_n, dim)`` -> the next ``step`` frames ``(B, step, dim)``."""
        y = self.fc_in(torch.matmul(self.dct, past))  # (B, input_n, dim), DCT along time
        y = self.blocks(y.transpose(1, 2)).transpose(1, 2)
        y = self.fc_out(y)
        return torch.matmul(self.idct, y) + past[:, -1:]  # first `step` frames of the inverse DCT

    def forward(self, past: torch.Tensor) -> torch.Tensor:
        check_past(past, self.input_n, self.dim)
        outs = []
        have = 0
        window = past
        while have < self.output_n:  # static number of passes: unrolled in an exported graph
            y = self.step_forward(window)
            outs.append(y)
            have += self.step
            if have < self.output_n:
                window = torch.cat([window[:, self.step:], y], dim=1)
        out = outs[0] if len(outs) == 1 else torch.cat(outs, dim=1)
        return out[:, : self.output_n]
