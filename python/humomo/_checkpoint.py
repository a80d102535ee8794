"""Reading ``humomo.train`` checkpoints (layer 3, beside train / eval / export).

The checkpoint format is written by :func:`humomo.train.train`; reading it lives here so that
evaluation (:func:`humomo.eval.shortterm.evaluate_checkpoint`) and training both use it without
:mod:`humomo.eval` importing :mod:`humomo.train` (which imports eval). The public names are
``humomo.train.load_checkpoint`` and ``humomo.train.CHECKPOINT_FORMAT``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch
from torch import nn

from .models import build_model

__all__ = ["CHECKPOINT_FORMAT", "MOAC_FORMAT", "MOAC_LAST_FORMAT", "load_checkpoint", "load_moac_checkpoint",
           "read_torch_checkpoint"]

CHECKPOINT_FORMAT = "humomo.train/1"


def _read_checkpoint(path: str | os.PathLike[str], fmt: str = CHECKPOINT_FORMAT) -> dict[str, Any]:
    """The dict of a humomo checkpoint of format ``fmt`` (FileNotFoundError, or ValueError for
    a truncated, foreign or other-format file)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint: {path} does not exist")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # truncated or foreign file
        raise ValueError(f"checkpoint: {path} is not a readable torch checkpoint ({type(e).__name__}: {e})") from None
    if not isinstance(ckpt, dict) or ckpt.get("format") != fmt:
        raise ValueError(f"checkpoint: {path} is not a {fmt} checkpoint")
    return ckpt


def load_checkpoint(path: str | os.PathLike[str]) -> tuple[nn.Module, dict[str, Any]]:
    """Model (eval mode) and metadata from ``best.pt`` or ``last.pt``.

    Metadata keys: ``model_name``, ``hparams``, ``epoch`` (epochs completed when written),
    ``val`` (validation error of those weights, when known), ``config``, ``data``, ``kind``."""
    ckpt = _read_checkpoint(path)
    model = build_model(ckpt["model_name"], **ckpt["hparams"])
    model.load_state_dict(ckpt["model"])
    model.eval()
    meta = {k: v for k, v in ckpt.items() if k not in ("model", "optimizer", "scheduler", "rng")}
    return model, meta


#: Formats of the MOAC classifier's ``best.pt`` / ``last.pt`` (:mod:`humomo.train.moac`).
MOAC_FORMAT = "humomo-moac-1"
MOAC_LAST_FORMAT = "humomo-moac-1/last"


def load_moac_checkpoint(path: str | os.PathLike[str]) -> tuple[nn.Module, dict[str, Any]]:
    """The MOAC classifier (:class:`humomo.models.hcn.HCN`, eval mode) and metadata of a
    ``best.pt`` / ``last.pt`` of :mod:`humomo.train.moac`. FileNotFoundError for a missing file,
    ValueError for a truncated or foreign one."""
    from .models.hcn import HCN

    p = Path(path)
    ckpt = read_torch_checkpoint(p, (MOAC_FORMAT, MOAC_LAST_FORMAT), MOAC_FORMAT)
    try:
        model = HCN(**ckpt["hparams"])
        model.load_state_dict(ckpt["state_dict"])
    except (KeyError, TypeError, RuntimeError) as e:
        raise ValueError(f"checkpoint: {p} is a damaged {MOAC_FORMAT} checkpoint ({type(e).__name__}: {e})") from None
    model.eval()
    meta = {k: v for k, v in ckpt.items() if k not in ("state_dict", "optimizer", "rng")}
    return model, meta


def read_torch_checkpoint(path: str | os.PathLike[str], formats: tuple[str, ...], what: str) -> dict[str, Any]:
    """The dict of a torch checkpoint whose ``format`` is one of ``formats`` (tensors and plain
    data only: ``weights_only``). FileNotFoundError for a missing file, ValueError for a
    truncated, foreign or other-format one (``what`` names the expected kind)."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"checkpoint: {p} does not exist")
    try:
        ckpt = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as e:
        raise ValueError(f"checkpoint: {p} is not a readable torch checkpoint ({type(e).__name__}: {e})") from None
    if not isinstance(ckpt, dict) or ckpt.get("format") not in formats:
        raise ValueError(f"checkpoint: {p} is not a {what} checkpoint")
    return ckpt
