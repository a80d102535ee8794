"""HCN motion-only action classifier: MOAC of the keypose long-term paper (thesis chapter 5).

Re-implemented from ``senakicir/keypose-prediction`` (``utils/action_recognition/model.py``
``HCN`` with ``motion_only=True``, itself adapted from ``huguyuehuhu/HCN-pytorch``, Li et al.
IJCAI 2018; options from ``utils/opt.py``: ``ar_seq_len`` 125, ``ar_window_size`` 32;
``shared/research/LONGTERM.md`` section 1.2). The original calls it **OMAC**. Torch only, no file
I/O; training is :mod:`humomo.train.moac`.

Input
-----
``windows (B, frames, joints, 3)`` float, **mm**: root-centred joint positions, the pose vectors
of :func:`humomo.data.keypose_tokens.pose_vectors` reshaped ``(T, J, 3)``: Human3.6M ``J = 22``
(``humomo.kinematics.H36M_USED_22``), CMU-Mocap ``J = 25`` (``CMU_USED_25``); ``frames`` = 125
(5 s at 25 fps on Human3.6M, about 2 s at 60 fps on CMU). The original's 5-D ``(N, C, T, V, M)``
layout with one person (``M = 1``) is ``windows.permute(0, 3, 1, 2)[..., None]``.

Network (:class:`HCN`; shapes for 125 frames, any ``J``)
--------------------------------------------------------
::

    motion   = x[:, 1:] - x[:, :-1]                  (B, 3, 124, J)  frame differences
    motion   = bilinear resize to (125, J)           (B, 3, 125, J)  align_corners=False (time only)
    conv1m   Conv2d(3 -> 64, 1x1) + ReLU             (B, 64, 125, J) point level
    conv2m   Conv2d(64 -> 32, (3, 1), pad (1, 0))    (B, 32, 125, J)
    permute  joints -> channels                      (B, J, 125, 32) global level
    conv3m   Conv2d(J -> 32, 3x3, pad 1) + MaxPool2  (B, 32, 62, 16)
    conv4m   Conv2d(32 -> 64, 3x3) + Dropout2d(0.5) + MaxPool2          (B, 64, 31, 8)
    conv5    Conv2d(64 -> 128, 3x3) + ReLU + Dropout2d(0.5) + MaxPool2  (B, 128, 15, 4)
    conv6    Conv2d(128 -> 256, 3x3) + ReLU + Dropout2d(0.5) + MaxPool2 (B, 256, 7, 2)
    fc7      Linear(3584 -> 512) + ReLU + Dropout(0.5)
    fc8      Linear(512 -> classes)                  logits

No ReLU after conv2m, conv3m, conv4m (as HCN). The FC input is ``4 channels x (window // 16) x
(frames // 16)`` = 256 x 2 x 7 = **3584** (:func:`fc_input_size`; the original's formula
``(out_channel * 4) * (window_size // 16) * (seq_len // 16)``, equal to the size after four
floor-halving pools). It does not depend on the joint count, which only sets conv3m's input
channels. Classes: 15 (Human3.6M, :data:`H36M_CLASSES` order of ``humomo.data.h36m.ACTIONS`` =
the original's ``actions_h36m``) or 6 (CMU, ``humomo.data.protocols.CMU_KEYPOSE_ACTIONS`` =
``actions_cmu``). 2,243,535 parameters for J = 22, C = 15; 2,239,782 for J = 25, C = 6.

Weights start as the original's ``initial_model_weight``: Glorot-uniform (``sqrt(6 / (fan_in +
fan_out))``, fans including the kernel size) for every convolution and linear layer, zero biases.

One deliberate difference: ``fc7``'s dropout is ``nn.Dropout(0.5)``. The original wrote
``nn.Dropout2d`` on the ``(B, 512)`` features; the PyTorch of its time applied that element-wise
(no spatial dims), while current PyTorch reads a 2-D input as unbatched ``(C, L)`` and would drop
whole samples. Element-wise dropout is the behaviour the original trained with.

Motion only: a constant offset added to every frame (the 30 mm training augmentation, a global
translation) cancels in the frame differences, so in eval mode it does not change the output.

Accuracy helpers (pure functions, importable by the eval layer): :func:`classify` (log-probs of
many windows, eval mode, no gradient, batched) and :func:`topk_accuracy` (top-1/2/3/5 as the
original's ``update_conf_mat_and_acc``: the label among the ``k`` highest scores), and
:func:`moac_windows` (full-skeleton FK positions -> the classifier's input).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ..data.keypose_tokens import DATASETS as _KP_DATASETS
from ..data.keypose_tokens import pose_vectors
from .gcn import check_int

__all__ = [
    "CMU_CLASSES",
    "CMU_JOINTS",
    "FRAMES",
    "H36M_CLASSES",
    "H36M_JOINTS",
    "HCN",
    "TOPK",
    "check_windows",
    "classify",
    "fc_input_size",
    "moac_windows",
    "motion_input",
    "topk_accuracy",
]

#: Frames of a classified window (``ar_seq_len``).
FRAMES = 125
#: Classes and joints of the two datasets.
H36M_CLASSES, H36M_JOINTS = 15, 22
CMU_CLASSES, CMU_JOINTS = 6, 25
#: The reported accuracies (``accuracy``, ``accuracy2``, ``accuracy3``, ``accuracy5``).
TOPK: tuple[int, ...] = (1, 2, 3, 5)


def fc_input_size(frames: int = FRAMES, window: int = 32, channels: int = 64) -> int:
    """Size of the flattened ``conv6`` output: ``4 channels x (window // 16) x (frames // 16)``
    (3584 for 125 frames, window 32, 64 channels). Independent of the joint count."""
    return 4 * channels * (window // 16) * (frames // 16)


def check_windows(windows: Any, joints: int, frames: int, *, arg: str = "windows") -> torch.Tensor:
    """``windows`` as a checked float tensor ``(B, frames, joints, 3)``; ValueError / TypeError
    naming ``arg``: not a tensor, wrong shape (joints, frames, coordinates), not floating point,
    an empty batch, NaN or inf (naming window, frame and joint). Skipped while tracing."""
    if not isinstance(windows, torch.Tensor):
        raise TypeError(f"{arg}: expected a torch.Tensor (batch, {frames}, {joints}, 3) in mm, "
                        f"got {type(windows).__name__}")
    if torch.jit.is_tracing():
        return windows
    if windows.ndim != 4 or windows.shape[3] != 3:
        raise ValueError(f"{arg}: expected shape (batch, {frames}, {joints}, 3) (joint positions in mm), "
                         f"got {tuple(windows.shape)}")
    if windows.shape[2] != joints:
        raise ValueError(f"{arg}: {windows.shape[2]} joints; this classifier takes {joints} "
                         f"(shape (batch, {frames}, {joints}, 3), got {tuple(windows.shape)})")
    if windows.shape[1] != frames:
        raise ValueError(f"{arg}: {windows.shape[1]} frames; this classifier takes windows of {frames} "
                         f"(shape (batch, {frames}, {joints}, 3), got {tuple(windows.shape)})")
    if not windows.is_floating_point():
        raise TypeError(f"{arg}: expected a floating-point tensor, got {windows.dtype}")
    if windows.shape[0] < 1:
        raise ValueError(f"{arg}: empty batch")
    bad = ~torch.isfinite(windows)
    if bool(bad.any()):
        b, t, j, _ = (int(v) for v in torch.nonzero(bad)[0])
        raise ValueError(f"{arg}: NaN or infinite value in window {b}, frame {t}, joint {j}")
    return windows


def motion_input(windows: torch.Tensor) -> torch.Tensor:
    """The motion stream's input ``(B, 3, T, J)`` of ``windows (B, T, J, 3)``: frame differences
    ``x[t + 1] - x[t]`` (``T - 1`` of them) bilinearly resized back to ``T`` frames
    (``F.interpolate(..., size=(T, J), mode="bilinear", align_corners=False)``; the joint axis
    keeps its size, so only time is interpolated: output frame ``i`` reads the differences at
    ``clamp((i + 0.5) (T - 1) / T - 0.5, 0)`` linearly). No checks."""
    T, J = windows.shape[1], windows.shape[2]
    d = (windows[:, 1:] - windows[:, :-1]).permute(0, 3, 1, 2)  # (B, 3, T - 1, J)
    return F.interpolate(d, size=(T, J), mode="bilinear", align_corners=False)


class HCN(nn.Module):
    """The motion-only HCN classifier (module docstring).

    ``forward(windows (B, frames, joints, 3) mm) -> logits (B, classes)``. Parameters:
    ``classes`` (15 Human3.6M, 6 CMU), ``joints`` (22 / 25), ``frames`` (125), ``channels`` (64:
    the original's ``out_channel``), ``window`` (32: ``ar_window_size``, conv2m's output channels,
    which become the last spatial axis), ``dropout`` (0.5). ``hparams`` rebuilds it:
    ``HCN(**m.hparams)``; ``fc_in`` is the FC input size."""

    def __init__(self, classes: int = H36M_CLASSES, joints: int = H36M_JOINTS, frames: int = FRAMES, *,
                 channels: int = 64, window: int = 32, dropout: float = 0.5):
        super().__init__()
        self.classes = check_int("classes", classes, 2)
        self.joints = check_int("joints", joints, 1)
        self.frames = check_int("frames", frames, 16)
        channels = check_int("channels", channels, 2)
        window = check_int("window", window, 16)
        if channels % 2:
            raise ValueError(f"channels: expected an even integer, got {channels}")
        if isinstance(dropout, bool) or not isinstance(dropout, (int, float)) or not 0.0 <= float(dropout) < 1.0:
            raise ValueError(f"dropout: expected a probability in [0, 1), got {dropout!r}")
        p = float(dropout)
        self.hparams: dict[str, Any] = dict(classes=self.classes, joints=self.joints, frames=self.frames,
                                            channels=channels, window=window, dropout=p)
        self.fc_in = fc_input_size(self.frames, window, channels)
        c = channels
        self.conv1m = nn.Sequential(nn.Conv2d(3, c, kernel_size=1), nn.ReLU())
        self.conv2m = nn.Conv2d(c, window, kernel_size=(3, 1), padding=(1, 0))
        self.conv3m = nn.Sequential(nn.Conv2d(self.joints, c // 2, kernel_size=3, padding=1), nn.MaxPool2d(2))
        self.conv4m = nn.Sequential(nn.Conv2d(c // 2, c, kernel_size=3, padding=1), nn.Dropout2d(p), nn.MaxPool2d(2))
        self.conv5 = nn.Sequential(nn.Conv2d(c, 2 * c, kernel_size=3, padding=1), nn.ReLU(), nn.Dropout2d(p),
                                   nn.MaxPool2d(2))
        self.conv6 = nn.Sequential(nn.Conv2d(2 * c, 4 * c, kernel_size=3, padding=1), nn.ReLU(), nn.Dropout2d(p),
                                   nn.MaxPool2d(2))
        self.fc7 = nn.Sequential(nn.Linear(self.fc_in, 512), nn.ReLU(), nn.Dropout(p))
        self.fc8 = nn.Linear(512, self.classes)
        for m in self.modules():
            if isinstance(m, (nn.Conv2d, nn.Linear)):
                nn.init.xavier_uniform_(m.weight)
                nn.init.zeros_(m.bias)

    def features(self, motion: torch.Tensor) -> torch.Tensor:
        """``(B, 3, frames, joints)`` motion (:func:`motion_input`) -> flattened conv6 output
        ``(B, fc_in)``."""
        out = self.conv2m(self.conv1m(motion))  # (B, window, T, J)
        out = out.permute(0, 3, 2, 1).contiguous()  # (B, J, T, window): joints as channels
        out = self.conv6(self.conv5(self.conv4m(self.conv3m(out))))
        return out.flatten(1)

    def forward(self, windows: torch.Tensor) -> torch.Tensor:
        """Logits ``(B, classes)`` of ``windows (B, frames, joints, 3)`` mm (checked:
        :func:`check_windows`)."""
        x = check_windows(windows, self.joints, self.frames)
        return self.fc8(self.fc7(self.features(motion_input(x))))


# --------------------------------------------------------------------------- accuracy helpers


def classify(model: HCN, windows: Any, *, batch_size: int = 256) -> torch.Tensor:
    """Log-probabilities ``(N, classes)`` float32 of ``windows (N, frames, joints, 3)`` mm (a
    tensor or an array; ``(N, frames, 3 joints)`` pose vectors are reshaped). Eval mode (dropout
    off), no gradient, in batches of ``batch_size``; the model's mode is restored. ``argmax`` /
    :func:`topk_accuracy` of the result equal those of the logits."""
    if not isinstance(model, nn.Module) or not hasattr(model, "joints") or not hasattr(model, "frames"):
        raise TypeError(f"model: expected an HCN classifier, got {type(model).__name__}")
    batch_size = check_int("batch_size", batch_size, 1)
    if isinstance(windows, np.ndarray):
        if not (np.issubdtype(windows.dtype, np.floating) or np.issubdtype(windows.dtype, np.integer)):
            raise TypeError(f"windows: expected a numeric array, got dtype {windows.dtype}")
        windows = torch.from_numpy(np.ascontiguousarray(windows, dtype=np.float32))
    elif not isinstance(windows, torch.Tensor):
        raise TypeError(f"windows: expected a tensor or array (N, {model.frames}, {model.joints}, 3), "
                        f"got {type(windows).__name__}")
    if windows.ndim == 3 and windows.shape[2] == 3 * model.joints:
        windows = windows.reshape(windows.shape[0], windows.shape[1], model.joints, 3)
    if windows.ndim == 4 and windows.shape[0] == 0 and windows.shape[1:] == (model.frames, model.joints, 3):
        return torch.zeros((0, model.classes), dtype=torch.float32)
    param = next(model.parameters())
    windows = check_windows(windows.to(param.dtype) if windows.is_floating_point() else windows,
                            model.joints, model.frames)
    was = model.training
    model.eval()
    out = []
    try:
        with torch.no_grad():
            for i in range(0, windows.shape[0], batch_size):
                x = windows[i:i + batch_size].to(param.device)
                out.append(torch.log_softmax(model(x), dim=1).float().cpu())
    finally:
        model.train(was)
    return torch.cat(out)


def topk_accuracy(scores: Any, labels: Any, ks: Iterable[int] = TOPK) -> dict[int, float]:
    """``{k: fraction of rows whose label is among the k highest scores}`` for ``scores (N, C)``
    (logits or log-probs, ``-inf`` allowed, NaN not; tensor or array) and integer ``labels (N,)``
    in ``[0, C)``. As the
    original, top-k counts ``torch.topk``'s first k indices. ``k`` must be in ``[1, C]``; an
    empty batch gives NaN."""
    s = torch.as_tensor(np.asarray(scores) if not isinstance(scores, torch.Tensor) else scores)
    y = torch.as_tensor(np.asarray(labels) if not isinstance(labels, torch.Tensor) else labels)
    if s.ndim != 2 or not s.is_floating_point():
        raise ValueError(f"scores: expected a floating-point (N, classes) array, got shape {tuple(s.shape)} {s.dtype}")
    N, C = s.shape
    if y.shape != (N,) or y.is_floating_point() or y.dtype == torch.bool:
        raise ValueError(f"labels: expected ({N},) integers, got shape {tuple(y.shape)} {y.dtype}")
    if N and (int(y.min()) < 0 or int(y.max()) >= C):
        raise ValueError(f"labels: expected class indices in [0, {C}), got values in [{int(y.min())}, {int(y.max())}]")
    if N and bool(torch.isnan(s).any()):
        raise ValueError("scores: contains NaN")
    ks = [check_int("ks", k, 1) for k in ks]
    if not ks:
        raise ValueError("ks: expected at least one k")
    if max(ks) > C:
        raise ValueError(f"ks: k = {max(ks)} exceeds the {C} classes")
    if N == 0:
        return {k: math.nan for k in ks}
    top = torch.topk(s, max(ks), dim=1).indices  # (N, kmax), highest first
    hit = top == y.to(torch.int64)[:, None]
    return {k: float(hit[:, :k].any(dim=1).float().mean()) for k in ks}


def moac_windows(positions: Any, dataset: str) -> np.ndarray:
    """The classifier's input ``(N, T, J, 3)`` float32 mm from windows of full-skeleton FK
    positions ``(N, T, 32, 3)`` (``dataset`` "h36m") / ``(N, T, 38, 3)`` ("cmu"), e.g. the
    ``target`` of :func:`humomo.data.protocols.test_windows` or a predicted future: the pose
    vectors of :func:`humomo.data.keypose_tokens.pose_vectors` (the 22 / 25 used joints; Human3.6M
    frames with the head below the right foot flipped vertically, frame by frame). Windows that
    already hold the used joints ``(N, T, J, 3)`` are returned as float32."""
    if dataset not in _KP_DATASETS:
        raise ValueError(f"dataset: expected one of {sorted(_KP_DATASETS)}, got {dataset!r}")
    cfg = _KP_DATASETS[dataset]
    a = np.asarray(positions.detach().cpu().numpy() if isinstance(positions, torch.Tensor) else positions)
    if a.ndim != 4 or a.shape[3] != 3 or a.shape[2] not in (cfg.skeleton_joints, len(cfg.joints)):
        raise ValueError(f"positions: expected (N, frames, {cfg.skeleton_joints}, 3) {dataset} FK positions or "
                         f"(N, frames, {len(cfg.joints)}, 3) used joints, got shape {a.shape}")
    N, T = a.shape[0], a.shape[1]
    if a.shape[2] == len(cfg.joints):
        return np.ascontiguousarray(a, dtype=np.float32)
    if N * T == 0:
        return np.zeros((N, T, len(cfg.joints), 3), np.float32)
    v = pose_vectors(a.reshape(N * T, cfg.skeleton_joints, 3), dataset, arg="positions")
    return v.reshape(N, T, len(cfg.joints), 3).astype(np.float32)
