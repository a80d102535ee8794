"""Exercise feedback: the classifier + corrector GCN on DCT coefficients (thesis chapter 6).

Re-implemented from ``Jacoo-Zhao/3D-Pose-Based-Feedback-For-Physical-Exercises`` (HEAD 1c8d28d)
``models.py``, as summarised in ``shared/research/ORIGINALS.md`` section 4, for UI-PRMD's Kinect
skeleton (22 joints, 20 classes: 10 movements x correct / incorrect) or any other joint set.

Input and output
----------------
``forward(positions, lengths=None, feedback_labels=None)``:

- ``positions``: ``(B, T, joints, 3)`` float, **mm**, the output of
  :func:`humomo.data.skeletons.preprocess_repetition` (root at 0, facing +z), **zero-padded**
  to a common ``T``; ``lengths`` ``(B,)`` the frames of each repetition (all ``T`` when None).
  Each repetition keeps its own length: nothing is resampled, and the padding never reaches the
  network (values beyond a length are ignored, NaN there included).
- returns :class:`FeedbackOutput` ``(log_probs (B, classes), corrected (B, T, joints, 3) mm,
  feedback (B,))``: log-softmax class scores; the corrected repetition (zero beyond each length);
  the label that the feedback module passed to the corrector. A separated classifier has no
  ``corrected``, a separated corrector no ``log_probs`` (None).

Inside, positions are in **metres** (x 1e-3): the scale at which the original's loss weights
(soft-DTW gamma 0.01, smoothness 1e-3) act on frame costs of order 0.01-1 (EC3D's unit is not
documented; its soft-DTW divergences, 1.4-3.5 in Table 6.3, are of that order). Graph nodes are
the ``3 x joints`` coordinates in **xyz-major** order (all x, then all y, then all z), as the
original flattens EC3D's ``(frames, 3, joints)`` poses; the pooled classifier relies on it.

DCT (``dct=``)
--------------
``"time"`` (default): each coordinate's trajectory of ``T_b`` frames is replaced by its first
``dct_n`` (25, as the original) orthonormal DCT-II coefficients at its own length (the basis of
:func:`humomo.dct_matrix`), divided by ``sqrt(T_b)`` so that the same movement done faster or
slower gives about the same coefficients. A repetition shorter than ``dct_n`` frames has
``T_b`` coefficients and zeros after them (the original zero-pads the *signal* to 25 frames).
The corrector's ``dct_n`` outputs times ``delta_scale`` are coefficient deltas; their inverse
DCT at length ``T_b`` (coefficients beyond ``dct_n`` zero) is added to the input frames:
``corrected = positions + iDCT(delta)``: the correction is smooth; the input's detail is kept.

``"time+joints"``: the original's ``dct_2d``, which also transforms the node axis (the 66
"nodes" become DCT coefficients over the coordinate axis; ORIGINALS.md: *inferred* unintended,
but invertible, and the loss undoes both axes). Here with the orthonormal
``humomo.dct_matrix(3 * joints)``; the original uses the unnormalised DCT-II (torch-dct
``norm=None``), i.e. per-coefficient constant factors on both axes.

``delta_scale`` (0.01): the original's unnormalised DCT-II (torch-dct ``norm=None``) makes its
coefficients ``sqrt(2) T`` times these (``2 T`` for k = 0), so one unit of its corrector's
output moves the positions ``1 / (sqrt(2) T)`` as far as one unit here: about 0.01 at
UI-PRMD's median of 72 frames. The factor restores that gain, with which the original's Adam
learning rate (0.01) trains; without it the corrector's first steps overshoot by metres.

Architectures (thesis Table 6.4; :data:`VARIANTS` names each row)
-----------------------------------------------------------------
Shared trunk (``GCN_corr_class_ours``): ``GraphConv(dct_n -> hidden)`` (learnable
``nodes x nodes`` adjacency, :class:`~humomo.models.gcn.GraphConv`), BatchNorm over
``nodes * hidden``, ReLU, dropout.

- classifier, ``classifier="pooled"`` (``GCN_class`` / the combined model's branch): average-pool
  the features by 2 (``hidden / 2``), view as ``(3, joints, hidden / 2)``, ``Conv2d(3 -> 3,
  kernel 1 x 3, padding (0, 1), no bias)``, ``GraphConv(hidden / 2 -> dct_n)``, BatchNorm, ReLU,
  dropout, ``Linear(nodes * dct_n -> classes)``, log-softmax.
- classifier, ``classifier="simple"`` (``GCN_class_simple``): ``GraphConv(hidden -> dct_n)``,
  BatchNorm, ReLU, dropout, ``Linear``, log-softmax.
- corrector: ``corrector_blocks`` (2) residual GC blocks (:class:`~humomo.models.gcn.GCBlock`
  with ReLU, as the original's ``GC_Block``), then ``GraphConv(-> dct_n)``: the DCT deltas.
  **Feedback module** (``feedback="label"``): the one-hot label goes through
  ``Linear(classes -> nodes)`` and is prepended as one more feature channel before the last
  block (``hidden + 1`` features from there on).

``architecture="combined"`` has both branches on the shared trunk; ``"classifier"`` /
``"corrector"`` only one (the separated models of Table 6.4; the separated corrector is
``GCN_corr``: trunk + 2 blocks + output, no label). ``feedback``:

- ``"label"``: the corrector receives ``feedback_labels`` when given (training: the ground truth,
  the original's curriculum) else the classifier's prediction (argmax; always at test);
- ``"random"``: as ``"label"``, but instead of the prediction a class drawn uniformly among the
  others ("combined with random incorrect feedback"; the original's
  ``utils.generate_random_one_hot`` builds its batch in reverse order, so its labels are not
  always different from the prediction; these always are);
- ``"none"``: no feedback channel ("combined without feedback"). Here this is the full model
  minus the feedback channel; the original's ``GCN_corr_class`` also applies one GC block three
  times with shared weights and feeds the classifier after it, which this ablation does not copy.

The smoothness ablation ("combined without smoothness") is a loss option (:data:`VARIANTS`).

Differences from the original besides the above: the corrector's output layer starts at zero
(weight and bias; the untrained corrector returns its input); the classifier's BatchNorm is applied at any
batch size (the original skips it for a batch of one, also in eval mode); modules the original
builds but never uses (``gcin2``, ``gcout_class``, the sigmoid attention head ``gcatt``, ...)
are left out, so parameter counts are those of the computation.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
import torch
from torch import nn

from .._core import dct_matrix
from ._checks import check_repetitions
from .gcn import Dropout, GCBlock, GraphConv, NodeBatchNorm, check_int

__all__ = [
    "ARCHITECTURES",
    "CLASSIFIERS",
    "DCT_MODES",
    "FEEDBACK_MODES",
    "MIN_FRAMES",
    "VARIANTS",
    "FeedbackGCN",
    "FeedbackOutput",
    "build_feedback_model",
    "dct_analysis",
    "dct_synthesis",
    "random_other_class",
]

#: Shortest repetition accepted (frames); equal to ``humomo.data.skeletons.MIN_FRAMES``.
MIN_FRAMES = 10
DCT_MODES = ("time", "time+joints")
ARCHITECTURES = ("combined", "classifier", "corrector")
FEEDBACK_MODES = ("label", "random", "none")
CLASSIFIERS = ("pooled", "simple")

#: Thesis Table 6.4 rows -> (model keywords, loss keywords for :func:`humomo.train.feedback.feedback_loss`).
#: Table 6.4 (EC3D, classification % / correction %): separated classification 89.8 / -;
#: separated correction - / 83.5; combined without feedback 82.3 / 85.3; combined with random
#: incorrect feedback 90.9 / 87.3; combined without smoothness 93.4 / 87.5; full model 90.9 / 94.2.
VARIANTS: dict[str, tuple[dict[str, Any], dict[str, Any]]] = {
    "full": (dict(architecture="combined", feedback="label"), {}),
    "separated-classifier-simple": (dict(architecture="classifier", classifier="simple"), {}),
    "separated-classifier": (dict(architecture="classifier", classifier="pooled"), {}),
    "separated-corrector": (dict(architecture="corrector"), {}),
    "combined-no-feedback": (dict(architecture="combined", feedback="none"), {}),
    "combined-random-feedback": (dict(architecture="combined", feedback="random"), {}),
    "combined-no-smoothness": (dict(architecture="combined", feedback="label"), dict(smooth_weight=0.0)),
}


class FeedbackOutput(NamedTuple):
    """``log_probs (B, classes)`` or None (separated corrector); ``corrected (B, T, joints, 3)``
    mm, zero beyond each length, or None (separated classifier); ``feedback (B,)`` the class fed
    to the corrector, or None (no feedback channel)."""

    log_probs: torch.Tensor | None
    corrected: torch.Tensor | None
    feedback: torch.Tensor | None


def _basis(lengths: torch.Tensor, frames: int, dct_n: int, dtype: torch.dtype) -> torch.Tensor:
    """``(B, dct_n, frames)``: row ``k`` of the orthonormal DCT-II matrix of size ``lengths[b]``
    (``humomo.dct_matrix``), zero for ``t >= lengths[b]`` and for ``k >= lengths[b]``.

    The cosine's argument is reduced modulo its period in integers, so float32 keeps ~1e-7."""
    L = lengths.to(torch.int64).view(-1, 1, 1)
    k = torch.arange(dct_n, dtype=torch.int64, device=lengths.device).view(1, -1, 1)
    t = torch.arange(frames, dtype=torch.int64, device=lengths.device).view(1, 1, -1)
    m = torch.remainder(k * (2 * t + 1), 4 * L)  # cos(pi m / 2L) has period 4L in m
    Lf = L.to(dtype)
    c = torch.cos(math.pi * m.to(dtype) / (2.0 * Lf))
    w = torch.where(k == 0, torch.rsqrt(Lf), torch.sqrt(2.0 / Lf))
    keep = (t < L) & (k < L)
    return torch.where(keep, c * w, torch.zeros((), dtype=dtype))


def dct_analysis(x: torch.Tensor, lengths: torch.Tensor, dct_n: int) -> torch.Tensor:
    """``(B, dct_n, D)`` coefficients of ``x (B, T, D)``: the first ``dct_n`` orthonormal DCT-II
    coefficients of each ``x[b, :lengths[b]]``, divided by ``sqrt(lengths[b])``."""
    B = _basis(lengths, x.shape[1], dct_n, x.dtype)
    return torch.matmul(B, x) * torch.rsqrt(lengths.to(x.dtype)).view(-1, 1, 1)


def dct_synthesis(coef: torch.Tensor, lengths: torch.Tensor, frames: int) -> torch.Tensor:
    """Inverse of :func:`dct_analysis`: ``(B, frames, D)`` from ``coef (B, dct_n, D)``, the
    coefficients beyond ``dct_n`` taken as zero; zero beyond each length."""
    B = _basis(lengths, frames, coef.shape[1], coef.dtype)
    return torch.matmul(B.transpose(1, 2), coef) * torch.sqrt(lengths.to(coef.dtype)).view(-1, 1, 1)


def random_other_class(predicted: torch.Tensor, classes: int, generator: torch.Generator | None = None) -> torch.Tensor:
    """For each ``predicted`` class, a class drawn uniformly among the ``classes - 1`` others."""
    r = torch.randint(0, classes - 1, predicted.shape, generator=generator, device=predicted.device)
    return r + (r >= predicted).to(r.dtype)


def _relu_block(features: int, nodes: int, dropout: float) -> GCBlock:
    """The original's ``GC_Block``: :class:`GCBlock` with ReLU instead of tanh (same parameters)."""
    block = GCBlock(features, nodes, dropout)
    block.act = nn.ReLU()
    return block


class FeedbackGCN(nn.Module):
    """Classifier + corrector GCN with the feedback module (thesis chapter 6, Fig. "combined
    model"; Tables 6.2-6.4). See the module docstring for shapes, units and the options.

    Parameters: ``joints`` (22, UI-PRMD Kinect), ``classes`` (20: movement x correct /
    incorrect), ``dct_n`` (25), ``hidden`` (256, even), ``dropout`` (0.5), ``dct``
    ("time" | "time+joints"), ``architecture`` ("combined" | "classifier" | "corrector"),
    ``feedback`` ("label" | "random" | "none"; default "label" for the combined model, "none"
    otherwise), ``classifier`` ("pooled" | "simple"), ``corrector_blocks`` (2, >= 1; the feedback
    channel enters before the last one), ``delta_scale`` (0.01, the corrector's output unit; see
    the module docstring). With the defaults: 517,976 parameters."""

    def __init__(self, joints: int = 22, classes: int = 20, *, dct_n: int = 25, hidden: int = 256, dropout: float = 0.5,
                 dct: str = "time", architecture: str = "combined", feedback: str | None = None,
                 classifier: str = "pooled", corrector_blocks: int = 2, delta_scale: float = 0.01):
        super().__init__()
        self.joints = check_int("joints", joints, 1)
        self.classes = check_int("classes", classes, 2)
        self.dct_n = check_int("dct_n", dct_n, 1)
        self.hidden = check_int("hidden", hidden, 2)
        self.corrector_blocks = check_int("corrector_blocks", corrector_blocks, 1)
        if not 0.0 <= float(dropout) < 1.0:
            raise ValueError(f"dropout: expected a probability in [0, 1), got {dropout!r}")
        if not (isinstance(delta_scale, (int, float)) and math.isfinite(delta_scale) and delta_scale > 0):
            raise ValueError(f"delta_scale: expected a positive number, got {delta_scale!r}")
        self.delta_scale = float(delta_scale)
        for name, value, allowed in (("dct", dct, DCT_MODES), ("architecture", architecture, ARCHITECTURES),
                                     ("classifier", classifier, CLASSIFIERS)):
            if value not in allowed:
                raise ValueError(f"{name}: expected one of {allowed}, got {value!r}")
        if feedback is None:
            feedback = "label" if architecture == "combined" else "none"
        if feedback not in FEEDBACK_MODES:
            raise ValueError(f"feedback: expected one of {FEEDBACK_MODES}, got {feedback!r}")
        if architecture != "combined" and feedback != "none":
            raise ValueError(f"feedback: {feedback!r} needs both branches (architecture='combined'); "
                             f"a separated {architecture} has no feedback")
        if classifier == "pooled" and self.hidden % 2:
            raise ValueError(f"hidden: the pooled classifier halves the features; expected an even number, got {hidden}")
        self.dct, self.architecture, self.feedback_mode, self.classifier_kind = dct, architecture, feedback, classifier
        self.nodes = 3 * self.joints
        self.has_classifier = architecture in ("combined", "classifier")
        self.has_corrector = architecture in ("combined", "corrector")
        self.hparams = dict(joints=self.joints, classes=self.classes, dct_n=self.dct_n, hidden=self.hidden,
                            dropout=float(dropout), dct=dct, architecture=architecture, feedback=feedback,
                            classifier=classifier, corrector_blocks=self.corrector_blocks, delta_scale=self.delta_scale)
        n, h, K = self.nodes, self.hidden, self.dct_n
        if dct == "time+joints":
            d = torch.tensor(np.asarray(dct_matrix(n), dtype=np.float64), dtype=torch.float32)
            self.register_buffer("node_dct", d, persistent=False)
        else:
            self.node_dct = None

        # shared trunk
        self.gcin = GraphConv(K, h, n)
        self.bn_in = NodeBatchNorm(n, h)
        self.act = nn.ReLU()
        self.drop = Dropout(float(dropout))
        # classifier branch
        if self.has_classifier:
            if classifier == "pooled":
                self.pool = nn.AvgPool1d(kernel_size=2, stride=2)
                self.conv = nn.Conv2d(3, 3, kernel_size=(1, 3), padding=(0, 1), bias=False)
                self.gc_cls = GraphConv(h // 2, K, n)
            else:
                self.gc_cls = GraphConv(h, K, n)
            self.bn_cls = NodeBatchNorm(n, K)
            self.lin = nn.Linear(n * K, self.classes)
        # corrector branch
        if self.has_corrector:
            fb = feedback != "none"
            self.blocks = nn.ModuleList(
                _relu_block(h + (1 if fb and i == self.corrector_blocks - 1 else 0), n, float(dropout))
                for i in range(self.corrector_blocks))
            self.fb = nn.Linear(self.classes, n) if fb else None
            self.gc_out = GraphConv(h + (1 if fb else 0), K, n)
            # The untrained corrector is the identity (zero deltas). With the original's uniform
            # init its deltas are metres here (soft-DTW loss ~1e6 m^2 at the first step).
            nn.init.zeros_(self.gc_out.weight)
            nn.init.zeros_(self.gc_out.bias)

    # ------------------------------------------------------------------ checks and transforms

    def _check(self, positions: torch.Tensor, lengths: torch.Tensor | None) -> torch.Tensor:
        tracing = torch.jit.is_tracing() or torch.compiler.is_compiling()
        return check_repetitions(positions, lengths, self.joints, MIN_FRAMES, tracing=tracing)

    def _nodes(self, positions: torch.Tensor) -> torch.Tensor:
        """(B, T, J, 3) -> (B, T, 3J) xyz-major."""
        return positions.transpose(2, 3).flatten(2)

    def _positions(self, nodes: torch.Tensor) -> torch.Tensor:
        """(B, T, 3J) xyz-major -> (B, T, J, 3)."""
        return nodes.unflatten(2, (3, self.joints)).transpose(2, 3)

    def time_coefficients(self, positions: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """``(B, nodes, dct_n)``: the time-DCT coefficients (metres, xyz-major nodes) of checked,
        masked positions: the input of :meth:`core` (and of the exported ONNX graph)."""
        x = self._nodes(positions) * 1e-3
        return dct_analysis(x, lengths, self.dct_n).transpose(1, 2)

    def time_synthesis(self, coef: torch.Tensor, lengths: torch.Tensor, frames: int) -> torch.Tensor:
        """Inverse of :meth:`time_coefficients` (up to the ``dct_n`` kept): ``(B, frames, joints, 3)`` mm."""
        return self._positions(dct_synthesis(coef.transpose(1, 2), lengths, frames)) * 1e3

    def encode(self, positions: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """The network's input ``(B, nodes, dct_n)``: DCT coefficients (metres) of checked,
        masked positions (time DCT, then the node DCT for ``dct="time+joints"``)."""
        coef = self.time_coefficients(positions, lengths)
        if self.node_dct is not None:
            coef = torch.matmul(self.node_dct, coef)
        return coef

    def decode(self, coef: torch.Tensor, lengths: torch.Tensor, frames: int) -> torch.Tensor:
        """Inverse of :meth:`encode` (up to the ``dct_n`` kept): ``(B, frames, joints, 3)`` mm."""
        if self.node_dct is not None:
            coef = torch.matmul(self.node_dct.T, coef)
        return self.time_synthesis(coef, lengths, frames)

    # ------------------------------------------------------------------ the network

    def classify(self, y: torch.Tensor) -> torch.Tensor:
        """Classifier branch on trunk features ``(B, nodes, hidden)`` -> log-probs ``(B, classes)``."""
        if self.classifier_kind == "pooled":
            z = self.pool(y)  # (B, nodes, hidden / 2)
            z = self.conv(z.unflatten(1, (3, self.joints))).flatten(1, 2)
        else:
            z = y
        z = self.drop(self.act(self.bn_cls(self.gc_cls(z))))
        return torch.log_softmax(self.lin(z.flatten(1)), dim=1)

    def classify_positions(self, positions: torch.Tensor, lengths: torch.Tensor | None = None) -> torch.Tensor:
        """The classifier branch alone on ``positions (B, T, joints, 3)`` mm -> log-probs
        ``(B, classes)`` (the same scores as :meth:`forward`'s, without running the corrector).
        Used to judge a corrected repetition and by the guidance loss of
        :func:`humomo.train.feedback.guidance_loss`."""
        if not self.has_classifier:
            raise ValueError(f"classify_positions: a separated {self.architecture} has no classifier")
        lengths = self._check(positions, lengths)
        T = positions.shape[1]
        valid = (torch.arange(T, device=positions.device)[None, :] < lengths[:, None])[:, :, None, None]
        positions = torch.where(valid, positions, torch.zeros((), dtype=positions.dtype))
        coef = self.time_coefficients(positions, lengths)
        if self.node_dct is not None:
            coef = torch.matmul(self.node_dct, coef)
        return self.classify(self.drop(self.act(self.bn_in(self.gcin(coef)))))

    def forward(self, positions: torch.Tensor, lengths: torch.Tensor | None = None,
                feedback_labels: torch.Tensor | None = None, *,
                generator: torch.Generator | None = None) -> FeedbackOutput:
        """See the module docstring. ``feedback_labels (B,)``: the classes the feedback module
        passes to the corrector instead of the prediction (teacher forcing); ignored without a
        feedback channel. ``generator``: for ``feedback="random"``."""
        lengths = self._check(positions, lengths)
        T = positions.shape[1]
        valid = (torch.arange(T, device=positions.device)[None, :] < lengths[:, None])[:, :, None, None]
        positions = torch.where(valid, positions, torch.zeros((), dtype=positions.dtype))
        log_probs, delta, fed = self.core(self.time_coefficients(positions, lengths), feedback_labels,
                                          generator=generator)
        if delta is None:
            return FeedbackOutput(log_probs, None, None)
        corrected = positions + self.time_synthesis(delta, lengths, T)
        return FeedbackOutput(log_probs, corrected, fed)

    def core(self, coef: torch.Tensor, feedback_labels: torch.Tensor | None = None, *,
             generator: torch.Generator | None = None
             ) -> tuple[torch.Tensor | None, torch.Tensor | None, torch.Tensor | None]:
        """The network on time-DCT coefficients, length-free: ``coef (B, nodes, dct_n)`` metres
        (:meth:`time_coefficients`) -> ``(log_probs (B, classes) | None, delta (B, nodes, dct_n)
        | None, fed (B,) | None)``: the corrector's time-DCT coefficient deltas (metres; the node
        DCT of ``dct="time+joints"`` applied and undone inside) and the class fed to it. This is
        the graph :func:`humomo.export.export_feedback_onnx` writes; the Rust runtime does the
        time DCT of each repetition at its own length around it."""
        if self.node_dct is not None:
            coef = torch.matmul(self.node_dct, coef)
        y = self.drop(self.act(self.bn_in(self.gcin(coef))))
        log_probs = self.classify(y) if self.has_classifier else None
        if not self.has_corrector:
            return log_probs, None, None
        z = y
        fed = None
        for i, block in enumerate(self.blocks):
            if self.fb is not None and i == len(self.blocks) - 1:
                fed = self._feedback(log_probs, feedback_labels, generator)
                classes = torch.arange(self.classes, device=fed.device)
                one_hot = (fed[:, None] == classes[None, :]).to(z.dtype)  # exports as plain ops
                z = torch.cat([self.fb(one_hot).unsqueeze(2), z], dim=2)  # (B, nodes, hidden + 1)
            z = block(z)
        delta = self.gc_out(z) * self.delta_scale  # (B, nodes, dct_n)
        if self.node_dct is not None:
            delta = torch.matmul(self.node_dct.T, delta)
        return log_probs, delta, fed

    def _feedback(self, log_probs: torch.Tensor, labels: torch.Tensor | None,
                  generator: torch.Generator | None) -> torch.Tensor:
        if labels is not None:
            labels = torch.as_tensor(labels, dtype=torch.int64, device=log_probs.device)
            if not (torch.jit.is_tracing() or torch.compiler.is_compiling()):
                if labels.shape != log_probs.shape[:1]:
                    raise ValueError(f"feedback_labels: expected ({log_probs.shape[0]},), got {tuple(labels.shape)}")
                if bool(((labels < 0) | (labels >= self.classes)).any()):
                    raise ValueError(f"feedback_labels: expected classes 0..{self.classes - 1}, got {labels.tolist()}")
            return labels
        predicted = log_probs.detach().argmax(dim=1)
        if self.feedback_mode == "random":
            return random_other_class(predicted, self.classes, generator)
        return predicted


def build_feedback_model(variant: str = "full", **overrides: Any) -> FeedbackGCN:
    """The model of one :data:`VARIANTS` row (Table 6.4), with keyword ``overrides``."""
    if variant not in VARIANTS:
        raise ValueError(f"variant: expected one of {sorted(VARIANTS)}, got {variant!r}")
    kwargs = {**VARIANTS[variant][0], **overrides}
    try:
        return FeedbackGCN(**kwargs)
    except TypeError as e:
        raise ValueError(f"variant {variant!r}: bad hyper-parameters {sorted(overrides)} ({e})") from None
