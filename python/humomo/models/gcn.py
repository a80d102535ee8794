"""Graph convolutions over the 66 joint coordinates, and the DCT + GCN baseline (LTD).

``GraphConv`` and ``GCBlock`` follow LearnTrajDep's ``GraphConvolution`` / ``GC_Block`` (which
TIM-GCN reuses unchanged): a dense learnable ``N x N`` adjacency ``att`` (no skeleton prior),
``y = att @ (x @ W) + b`` on node features ``(B, N, F)``; a block is two of them, each
followed by BatchNorm over all ``N * F`` features, tanh and dropout, plus a residual.

:class:`DCTGCN` is Mao et al., *Learning Trajectory Dependencies for Human Motion Prediction*
(ICCV 2019, "LTD"): the observed frames are padded to ``input_n + output_n`` by repeating the
last one, each coordinate's trajectory is replaced by its ``dct_n`` DCT-II coefficients
(``humomo.dct_matrix``, orthonormal), a residual GCN maps coefficients to coefficients, and
the inverse DCT gives the whole window back.

Forward contract (both here and in :mod:`humomo.models`): ``past`` is ``(B, input_n, 66)``
float32, millimetres, the 22 used joints of ``humomo.kinematics.H36M_USED_22`` x (x, y, z);
the result is ``(B, input_n + output_n, 66)`` (input reconstruction, then the future).
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

from .._core import dct_matrix  # the Rust core's orthonormal DCT-II

__all__ = ["Dropout", "GraphConv", "GCBlock", "NodeBatchNorm", "DCTGCN", "check_int", "check_past"]


def check_int(name: str, value: object, minimum: int) -> int:
    """``value`` as an int, or a ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{name}: expected an integer >= {minimum}, got {value!r}")
    return int(value)


def check_past(past: torch.Tensor, input_n: int, nodes: int) -> None:
    """Raise unless ``past`` is a floating-point ``(B, input_n, nodes)`` tensor (skipped while
    tracing for export, where shapes are symbolic)."""
    if torch.jit.is_tracing() or torch.compiler.is_compiling():
        return
    if not isinstance(past, torch.Tensor):
        raise TypeError(f"past: expected a torch.Tensor (B, {input_n}, {nodes}), got {type(past).__name__}")
    if past.ndim != 3 or past.shape[1] != input_n or past.shape[2] != nodes:
        raise ValueError(f"past: expected shape (B, {input_n}, {nodes}) (batch, frames, 22 joints x xyz in mm), "
                         f"got {tuple(past.shape)}")
    if not past.is_floating_point():
        raise TypeError(f"past: expected a floating-point tensor, got {past.dtype}")


class GraphConv(nn.Module):
    """``att @ (x @ weight) + bias`` on ``x`` of shape ``(B, nodes, in_features)``."""

    def __init__(self, in_features: int, out_features: int, nodes: int, bias: bool = True):
        super().__init__()
        self.in_features, self.out_features, self.nodes = in_features, out_features, nodes
        self.weight = nn.Parameter(torch.empty(in_features, out_features))
        self.att = nn.Parameter(torch.empty(nodes, nodes))
        self.bias = nn.Parameter(torch.empty(out_features)) if bias else None
        self.reset_parameters()

    def reset_parameters(self) -> None:
        # LTD / TIM: every tensor uniform in +-1/sqrt(out_features).
        stdv = 1.0 / math.sqrt(self.out_features)
        nn.init.uniform_(self.weight, -stdv, stdv)
        nn.init.uniform_(self.att, -stdv, stdv)
        if self.bias is not None:
            nn.init.uniform_(self.bias, -stdv, stdv)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = torch.matmul(self.att, torch.matmul(x, self.weight))
        return y if self.bias is None else y + self.bias

    def extra_repr(self) -> str:
        return f"{self.in_features} -> {self.out_features}, nodes={self.nodes}"


class NodeBatchNorm(nn.BatchNorm1d):
    """BatchNorm over all ``nodes * features`` values of ``(B, nodes, features)`` (LTD's
    ``bn(y.view(b, -1)).view(b, n, f)``), written without batch-size constants so that the
    ONNX graph keeps a dynamic batch axis."""

    def __init__(self, nodes: int, features: int):
        super().__init__(nodes * features)
        self.shape = (nodes, features)

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # type: ignore[override]
        return super().forward(x.flatten(1)).unflatten(1, self.shape)


class Dropout(nn.Module):
    """Inverted dropout, as ``nn.Dropout``: in training, each value is kept with probability
    ``1 - p`` and scaled by ``1 / (1 - p)``; in eval mode the identity.

    The keep mask is drawn as ``uniform(0, 1) >= p`` (``torch.rand_like``), the same Bernoulli
    distribution that ``nn.Dropout`` draws with ``bernoulli_``, which is slower on the CPU and took a
    large share of a TIM-GCN training step in a profile. No parameters, so
    the state dict is that of ``nn.Dropout``."""

    def __init__(self, p: float = 0.5):
        super().__init__()
        if not 0.0 <= float(p) < 1.0:
            raise ValueError(f"dropout: expected a probability in [0, 1), got {p!r}")
        self.p = float(p)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.training or self.p == 0.0:
            return x
        keep = torch.rand_like(x) >= self.p
        return x * keep * (1.0 / (1.0 - self.p))

    def extra_repr(self) -> str:
        return f"p={self.p}"


class GCBlock(nn.Module):
    """Residual block: (GraphConv -> BN -> tanh -> dropout) x 2, plus the input."""

    def __init__(self, features: int, nodes: int, dropout: float):
        super().__init__()
        self.gc1 = GraphConv(features, features, nodes)
        self.bn1 = NodeBatchNorm(nodes, features)
        self.gc2 = GraphConv(features, features, nodes)
        self.bn2 = NodeBatchNorm(nodes, features)
        self.act = nn.Tanh()
        self.drop = Dropout(dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.drop(self.act(self.bn1(self.gc1(x))))
        y = self.drop(self.act(self.bn2(self.gc2(y))))
        return y + x


class DCTGCN(nn.Module):
    """LTD: DCT over time, residual GCN on the coefficients, inverse DCT.

    ``forward(past (B, input_n, nodes)) -> (B, input_n + output_n, nodes)``, mm in and out.

    Parameters: ``dct_n`` coefficients kept (default ``input_n + output_n``, i.e. all; LTD's
    H3.6M runs keep 20 of 20 for 10 -> 10 and 35 of 35 for 10 -> 25), ``hidden`` GCN width
    (256), ``num_stage`` residual blocks (12), ``dropout`` (0.5), ``nodes`` (66 = 22 x 3).
    About 2.55 M parameters with the defaults and output_n = 10.
    """

    returns_input = True

    def __init__(self, input_n: int = 10, output_n: int = 10, *, dct_n: int | None = None, hidden: int = 256,
                 num_stage: int = 12, dropout: float = 0.5, nodes: int = 66):
        super().__init__()
        self.input_n = check_int("input_n", input_n, 1)
        self.output_n = check_int("output_n", output_n, 1)
        seq = self.input_n + self.output_n
        self.dct_n = seq if dct_n is None else check_int("dct_n", dct_n, 1)
        if self.dct_n > seq:
            raise ValueError(f"dct_n: {self.dct_n} coefficients for a window of {seq} frames (expected <= {seq})")
        self.hidden = check_int("hidden", hidden, 1)
        self.num_stage = check_int("num_stage", num_stage, 0)
        self.nodes = check_int("nodes", nodes, 1)
        if not 0.0 <= float(dropout) < 1.0:
            raise ValueError(f"dropout: expected a probability in [0, 1), got {dropout!r}")
        self.hparams = dict(input_n=self.input_n, output_n=self.output_n, dct_n=self.dct_n, hidden=self.hidden,
                            num_stage=self.num_stage, dropout=float(dropout), nodes=self.nodes)
        d = np.asarray(dct_matrix(seq), dtype=np.float64)
        self.register_buffer("dct", torch.tensor(d[: self.dct_n], dtype=torch.float32), persistent=False)
        self.register_buffer("idct", torch.tensor(d.T[:, : self.dct_n], dtype=torch.float32), persistent=False)
        pad = list(range(self.input_n)) + [self.input_n - 1] * self.output_n
        self.register_buffer("pad_index", torch.tensor(pad, dtype=torch.long), persistent=False)

        self.gc1 = GraphConv(self.dct_n, self.hidden, self.nodes)
        self.bn1 = NodeBatchNorm(self.nodes, self.hidden)
        self.blocks = nn.ModuleList(GCBlock(self.hidden, self.nodes, float(dropout)) for _ in range(self.num_stage))
        self.gc7 = GraphConv(self.hidden, self.dct_n, self.nodes)
        self.act = nn.Tanh()
        self.drop = Dropout(float(dropout))

    def forward(self, past: torch.Tensor) -> torch.Tensor:
        check_past(past, self.input_n, self.nodes)
        padded = torch.index_select(past, 1, self.pad_index)  # (B, seq, nodes): last frame repeated
        coef = torch.matmul(self.dct, padded).transpose(1, 2)  # (B, nodes, dct_n)
        y = self.drop(self.act(self.bn1(self.gc1(coef))))
        for block in self.blocks:
            y = block(y)
        y = self.gc7(y) + coef
        return torch.matmul(self.idct, y.transpose(1, 2))  # (B, seq, nodes)
