"""Input checks shared by the exercise-feedback networks (FeedbackGCN, JudgeTCN)."""

from __future__ import annotations

import torch

__all__ = ["check_repetitions"]


def check_repetitions(positions: torch.Tensor, lengths, joints: int, min_frames: int, *,
                      tracing: bool = False) -> torch.Tensor:
    """Check a zero-padded batch of repetitions ``positions (B, T, joints, 3)`` (mm) and its
    ``lengths (B,)`` (None: all ``T``; anything ``torch.as_tensor`` takes); returns the lengths
    as int64. ValueError / TypeError naming the argument: wrong type or shape, an empty batch,
    fewer than ``min_frames`` frames, a length beyond ``T``, NaN/inf inside a length (naming
    repetition, frame and joint; values beyond a length are ignored). While tracing for export
    (``tracing``) only the conversion is done."""
    J = joints
    if not isinstance(positions, torch.Tensor):
        raise TypeError(f"positions: expected a torch.Tensor (batch, frames, {J}, 3), got {type(positions).__name__}")
    if not tracing:
        if positions.ndim != 4 or positions.shape[2] != J or positions.shape[3] != 3:
            raise ValueError(f"positions: expected shape (batch, frames, {J}, 3) (joint positions in mm), "
                             f"got {tuple(positions.shape)}")
        if not positions.is_floating_point():
            raise TypeError(f"positions: expected a floating-point tensor, got {positions.dtype}")
        if positions.shape[0] < 1:
            raise ValueError("positions: empty batch")
    B, T = positions.shape[0], positions.shape[1]
    if lengths is None:
        lengths = torch.full((B,), T, dtype=torch.int64, device=positions.device)
    elif not isinstance(lengths, torch.Tensor):
        lengths = torch.as_tensor(lengths, dtype=torch.int64, device=positions.device)
    if not tracing:
        if lengths.shape != (B,) or lengths.is_floating_point():
            raise ValueError(f"lengths: expected ({B},) integers, got {tuple(lengths.shape)} {lengths.dtype}")
        if T < min_frames:
            raise ValueError(f"positions: {T} frames; a repetition needs at least {min_frames}")
        lo, hi = int(lengths.min()), int(lengths.max())
        if lo < min_frames:
            raise ValueError(f"lengths: a repetition of {lo} frames; at least {min_frames} are needed")
        if hi > T:
            raise ValueError(f"lengths: {hi} frames but positions has {T}")
        valid = torch.arange(T, device=positions.device)[None, :] < lengths[:, None]
        bad = ~torch.isfinite(positions) & valid[:, :, None, None]
        if bool(bad.any()):
            b, t, j, _ = (int(v) for v in torch.nonzero(bad)[0])
            raise ValueError(f"positions: NaN or infinite value in repetition {b}, frame {t}, joint {j}")
    return lengths.to(torch.int64)
