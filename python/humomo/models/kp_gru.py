"""KP-GRU: the keypose sequence model of the long-term predictor (thesis chapter 5).

Re-implemented from ``senakicir/keypose-prediction`` @ 844886e (``utils/model/model_kp.py``
``KP_GRU_Prob`` = model "v1", ``utils/model/utils.py`` ``LayerNormGRUCell``,
``utils/run_value.py`` ``model_iter``, ``utils/loss_funcs.py``), as summarised in
``shared/research/ORIGINALS.md`` section 3 and ``shared/research/LONGTERM.md`` section 1.1. Torch
modules only (no file I/O); the tokens come from :mod:`humomo.data.keypose_tokens`.

Tokens (what one step reads)
----------------------------
A keypose is read as its **soft cluster distribution** ``(B, K)`` over the ``K`` k-means centres
(:func:`~humomo.data.keypose_tokens.soft_distribution`: heated softmax, T = 0.03, of the
max-scaled negative distances) and the time since the previous keypose as its **soft duration
vector** ``(B, 5)`` (:func:`~humomo.data.keypose_tokens.duration_targets`: 0.9 / 0.1 at the ends,
0.1 / 0.8 / 0.1 inside). ORIGINALS §3 calls the latter a "duration one-hot"; the code feeds the
soft vector (``categorize_durations``), as here. No pose vector is read: ``KP_GRU_Prob`` receives
one in its input tuple and ignores it.

One step (``KP_GRU_Prob.forward``; ORIGINALS §3 "Network")
---------------------------------------------------------
::

    h1 = cell1(label_dist,              h1)     # LayerNormGRUCell(K -> H)
    h2 = cell2([h1, duration_vector],   h2)     # LayerNormGRUCell(H + 5 -> H)
    h3 = cell3(h2,                      h3)     # LayerNormGRUCell(H -> H)
    label_logits    = label_head(h2 + h3)       # Linear(H -> K)   (original: linear1)
    duration_logits = duration_head(h2 + h3)    # Linear(H -> 5)   (original: linear2)

``H`` = 512 (``kp_hidden_size``; the ``kp_num_gru_layers = 2`` option is unused by "v1"). Step
``t`` reads token ``t`` and predicts token ``t + 1``: the label logits over the ``K`` clusters of
the next keypose and the logits over the 5 duration classes of the time until it (classes decode
to 3 / 6 / 12 / 16 / 25 frames, :func:`~humomo.data.keypose_tokens.decode_duration`). The hidden
state is one tensor ``(3, B, H)`` (cells 1-3), zeros at the start (``initHidden``).

Feeding predictions back (``model_iter``)
-----------------------------------------
When a step is not teacher-forced, its input is built from the previous step's prediction, as the
original does in training and at validation: the **argmax** label is replaced by the soft
distribution of its **centre** (``values_to_dist`` + ``dist_to_prob``, i.e.
:func:`~humomo.data.keypose_tokens.label_distribution`), not by the softmax of the logits; the
**argmax** duration class is decoded to frames and re-categorised
(``categorize_durations(decategorize_durations(.))``). Both are detached (argmax has no gradient
anyway). Quirk kept from the original: class 4 decodes to 25 frames, and 25 frames fall in class
3 (``(14, 25]``), so a predicted class 4 is fed back as class 3's vector ``[0, 0, .1, .8, .1]``
(the :attr:`KPGRU.duration_feedback` table; a sampler must do the same to match the training).

Scheduled sampling and noise (``main_3d.py``, ``run_value.py``, ``rng.py``)
--------------------------------------------------------------------------
The observed tokens (the original's 7 input keyposes, the last observed frame included) are always
read from the ground truth. Every later step is teacher-forced with probability ``p`` (one draw per
step for the whole batch, as ``rng.scheduled_sampling`` draws one number per step); the original's
schedule is ``p = k / (k + exp(max(0, epoch - 5) / k))``, ``k = 10`` (:func:`teacher_forcing_p`),
and validation / test use ``p = 0``. ``logit_noise`` (the original's ``input_noise_magnitude``
0.1, training only) is the standard deviation of Gaussian noise added to the max-scaled negative
distances of **every** fed label token before the T = 0.03 softmax: the ground-truth ones
(``label_gt_prob_noisy``) and the fed-back ones (``augment_output = True``). For ground-truth
tokens given as distributions this is :func:`add_logit_noise`, exactly
``soft_distribution(pose, centres, noise=n)``.

Loss (``Loss_Function_Manager.update_loss``, ``sum_losses``)
-------------------------------------------------------------
:func:`kp_gru_loss`: per step, the KL divergence of the predicted label distribution from the
soft target distribution + 0.1 x the soft cross-entropy of the duration logits with the soft
duration targets; steps weighted (the original's ``supervise_past``: ``min(t / (7 - 1), 1)``,
:func:`supervision_weights`) and masked, summed over steps, averaged over the batch. The original
computes the label term as the soft cross-entropy ``-sum p log q`` (named ``KL_div_loss``); that
is the KL plus the targets' entropy, a constant: same gradients, and the KL reads 0 at a perfect
fit. Its CMU run adds a hard cross-entropy with the nearest-centre labels (``crossentropy_lambda``
1.0; 0.0 for H3.6M): ``hard_label_weight``.

Initialisation: every parameter of a cell uniform in +-1/sqrt(H) (``reset_parameters``); the two
heads keep torch's ``nn.Linear`` default (the original's ``weights_init`` call is commented out).

Parameters at K = 1000, H = 512: 6,000,621 (cells 2,325,504 + 1,583,616 + 1,575,936, heads
513,000 + 2,565).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import torch
import torch.nn.functional as F
from torch import nn

from ..data.keypose_tokens import DURATION_FRAMES, TEMPERATURE, duration_targets

__all__ = [
    "DURATION_CLASSES",
    "HIDDEN_SIZE",
    "LOGIT_NOISE",
    "DURATION_WEIGHT",
    "LayerNormGRUCell",
    "KPGRU",
    "KPGRUOutput",
    "add_logit_noise",
    "kp_gru_loss",
    "supervision_weights",
    "teacher_forcing_p",
]

#: Number of duration classes (``duration_category_num``).
DURATION_CLASSES = len(DURATION_FRAMES)
#: Width of the three cells (``kp_hidden_size``).
HIDDEN_SIZE = 512
#: Standard deviation of the token logit noise in training (``input_noise_magnitude``).
LOGIT_NOISE = 0.1
#: Weight of the duration term (``duration_lambda``).
DURATION_WEIGHT = 0.1
_LAYERS = 3
_MAX_SCALE_EPS = 1e-7  # dist_to_prob: distances / (max + 1e-7)


def _tracing() -> bool:
    return torch.jit.is_tracing() or torch.compiler.is_compiling()


def _first_bad(x: torch.Tensor) -> tuple[int, ...] | None:
    bad = ~torch.isfinite(x)
    if bool(bad.any()):
        return tuple(int(i) for i in torch.nonzero(bad)[0])
    return None


def _check_tensor(x: object, arg: str, shape: Sequence[int | None], what: str) -> torch.Tensor:
    """``x`` must be a floating-point, finite tensor of ``shape`` (None: any size >= 1)."""
    x = _check_shape(x, arg, shape, what)
    bad = _first_bad(x)
    if bad is not None:
        raise ValueError(f"{arg}: contains NaN or inf (first at index {bad})")
    return x


def _check_shape(x: object, arg: str, shape: Sequence[int | None], what: str) -> torch.Tensor:
    """As :func:`_check_tensor` without the finiteness check."""
    want = "(" + ", ".join("?" if s is None else str(s) for s in shape) + ")"
    if not isinstance(x, torch.Tensor):
        raise TypeError(f"{arg}: expected a torch.Tensor {want} ({what}), got {type(x).__name__}")
    if not x.is_floating_point():
        raise TypeError(f"{arg}: expected a floating-point tensor, got {x.dtype}")
    if x.ndim != len(shape) or any(s is not None and x.shape[i] != s for i, s in enumerate(shape)):
        raise ValueError(f"{arg}: expected shape {want} ({what}), got {tuple(x.shape)}")
    if x.numel() == 0:
        raise ValueError(f"{arg}: is empty (shape {tuple(x.shape)})")
    return x


def _real(value: object, arg: str, lo: float, hi: float = math.inf) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{arg}: expected a number, got {type(value).__name__}")
    v = float(value)
    if not math.isfinite(v) or not lo <= v <= hi:
        rng = f"in [{lo}, {hi}]" if math.isfinite(hi) else f">= {lo}"
        raise ValueError(f"{arg}: must be finite and {rng}, got {value!r}")
    return v


def _pair(x: object, arg: str) -> tuple[object, object]:
    if not isinstance(x, (tuple, list)) or len(x) != 2:
        raise TypeError(f"{arg}: expected a pair (label_distributions, duration_vectors), got {type(x).__name__}"
                        + (f" of length {len(x)}" if isinstance(x, (tuple, list)) else ""))
    return x[0], x[1]


# --- the cell ---------------------------------------------------------------------------------


class LayerNormGRUCell(nn.Module):
    """GRU cell with LayerNorm on each pre-activation (``utils/model/utils.py::LayerNormGRUCell``,
    after ``ElektrischesSchaf/LayerNorm_GRU``).

    ``x (B, input_size)``, ``h (B, hidden_size)`` -> ``h' (B, hidden_size)``::

        z, r = sigmoid(LN_2H(W_zr x) + LN_2H(U_zr h))      # ln_i2h, ln_h2h (over the 2H values)
        n    = tanh(LN_H(W_n x) + r * LN_H(U_n h))         # ln_cell_1, ln_cell_2
        h'   = (1 - z) * h + z * n

    The four LayerNorms have no affine parameters (``elementwise_affine=False``, eps 1e-5); each
    linear map has a bias (applied before its norm). Note the gate convention: ``z`` weighs the
    *new* candidate (torch's ``nn.GRUCell`` weighs the old state by ``z``). The original's four
    ``Linear`` maps are stored as two: ``x2h`` rows ``[0, 2H)`` = its ``i2h`` (z rows then r
    rows), rows ``[2H, 3H)`` = its ``h_hat_W``; ``h2h`` rows ``[0, 2H)`` = its ``h2h``, rows
    ``[2H, 3H)`` = its ``h_hat_U`` (one matrix product per input instead of two; same function).
    Every parameter is initialised uniform in +-1/sqrt(hidden_size), as ``reset_parameters``."""

    def __init__(self, input_size: int, hidden_size: int, bias: bool = True, eps: float = 1e-5):
        super().__init__()
        self.input_size = _int(input_size, "input_size", 1)
        self.hidden_size = _int(hidden_size, "hidden_size", 1)
        self.eps = float(eps)
        self.x2h = nn.Linear(self.input_size, 3 * self.hidden_size, bias=bias)
        self.h2h = nn.Linear(self.hidden_size, 3 * self.hidden_size, bias=bias)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        std = 1.0 / math.sqrt(self.hidden_size)
        for w in self.parameters():
            nn.init.uniform_(w, -std, std)

    def forward(self, x: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
        H = self.hidden_size
        gx = self.x2h(x)
        gh = self.h2h(h)
        zr = torch.sigmoid(F.layer_norm(gx[:, : 2 * H], (2 * H,), eps=self.eps)
                           + F.layer_norm(gh[:, : 2 * H], (2 * H,), eps=self.eps))
        z, r = zr[:, :H], zr[:, H:]
        n = torch.tanh(F.layer_norm(gx[:, 2 * H:], (H,), eps=self.eps)
                       + r * F.layer_norm(gh[:, 2 * H:], (H,), eps=self.eps))
        return (1.0 - z) * h + z * n

    def extra_repr(self) -> str:
        return f"{self.input_size} -> {self.hidden_size}"


def _int(value: object, arg: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{arg}: expected an integer >= {minimum}, got {value!r}")
    return int(value)


# --- the network ------------------------------------------------------------------------------


class KPGRUOutput(NamedTuple):
    """What :meth:`KPGRU.forward` returns.

    ``label_logits (B, S, K)``, ``duration_logits (B, S, 5)``: step ``s`` predicts token ``s + 1``
    of the whole sequence (observed tokens, then targets); ``hidden (3, B, H)``: the state after
    the last step; ``teacher_forced (S,)`` bool: which steps read a ground-truth token (the
    observed steps always do)."""

    label_logits: torch.Tensor
    duration_logits: torch.Tensor
    hidden: torch.Tensor
    teacher_forced: torch.Tensor


class KPGRU(nn.Module):
    """The keypose GRU (``KP_GRU_Prob``, model "v1"): three stacked :class:`LayerNormGRUCell`.

    ``clusters``: K (1000 for Human3.6M, 100 for CMU); ``hidden_size``: width H of the three cells
    (512); ``centres``: the k-means centres ``(K, D)`` (mm), needed only to feed the model's own
    predictions back (``teacher_forcing_p < 1``): their scaled negative distances
    ``-d(c_i, c_j) / (max_j d(c_i, c_j) + 1e-7)`` are kept as the buffer ``token_logits (K, K)``
    (computed in float64), so that a fed-back label ``i`` reads
    ``softmax(token_logits[i] / temperature)`` =
    :func:`~humomo.data.keypose_tokens.label_distribution` ``(i)``; ``temperature``: the token
    temperature (0.03). See the module docstring for the wiring and what each choice follows."""

    def __init__(
        self,
        clusters: int,
        hidden_size: int = HIDDEN_SIZE,
        *,
        centres: torch.Tensor | npt.ArrayLike | None = None,
        temperature: float = TEMPERATURE,
    ):
        super().__init__()
        self.clusters = _int(clusters, "clusters", 2)
        self.hidden_size = _int(hidden_size, "hidden_size", 1)
        self.temperature = _real(temperature, "temperature", 0.0)
        if self.temperature <= 0:
            raise ValueError(f"temperature: must be > 0, got {temperature!r}")
        self.layers = _LAYERS
        K, H, C = self.clusters, self.hidden_size, DURATION_CLASSES
        self.cell1 = LayerNormGRUCell(K, H)        # original: cell_cc
        self.cell2 = LayerNormGRUCell(H + C, H)    # original: cell_concat
        self.cell3 = LayerNormGRUCell(H, H)        # original: cell_concat2
        self.label_head = nn.Linear(H, K)          # original: linear1
        self.duration_head = nn.Linear(H, C)       # original: linear2
        # Soft vector a predicted duration class is fed back as (categorize(decategorize(c))).
        table = duration_targets(np.asarray(DURATION_FRAMES))
        self.register_buffer("duration_feedback", torch.as_tensor(table, dtype=torch.float32), persistent=False)
        self.register_buffer("token_logits", None if centres is None else self._token_logits(centres))
        self.hparams = dict(clusters=self.clusters, hidden_size=self.hidden_size, temperature=self.temperature)

    # -- centres -------------------------------------------------------------------------------

    def _token_logits(self, centres: torch.Tensor | npt.ArrayLike) -> torch.Tensor:
        if isinstance(centres, torch.Tensor):
            c = centres.detach().to("cpu", torch.float64)
        else:
            a = np.asarray(centres)
            if a.dtype == object or not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
                raise TypeError(f"centres: expected a numeric array, got dtype {a.dtype}")
            c = torch.as_tensor(a, dtype=torch.float64)
        if c.ndim != 2 or c.shape[0] != self.clusters or c.shape[1] == 0:
            raise ValueError(f"centres: expected shape ({self.clusters}, D) (k-means centres, mm), got {tuple(c.shape)}")
        bad = _first_bad(c)
        if bad is not None:
            raise ValueError(f"centres: contains NaN or inf (first at index {bad})")
        d = torch.cdist(c, c, compute_mode="donot_use_mm_for_euclid_dist")  # exact: d(c_i, c_i) = 0
        s = -d / (d.abs().amax(dim=1, keepdim=True) + _MAX_SCALE_EPS)
        return s.to(torch.float32)

    def set_centres(self, centres: torch.Tensor | npt.ArrayLike) -> None:
        """Replace the centres the fed-back tokens are built from (``(K, D)``, mm)."""
        ref = next(self.parameters())
        self.token_logits = self._token_logits(centres).to(ref.device)

    # -- checks --------------------------------------------------------------------------------

    def _check_tokens(self, tokens: object, arg: str, batch: int | None = None,
                      steps: int | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Label distributions ``(B, T, K)`` and duration vectors ``(B, T, 5)`` (T >= 1)."""
        lab, dur = _pair(tokens, arg)
        lab = _check_tensor(lab, f"{arg}[0]", (batch, steps, self.clusters),
                            "batch, keyposes, soft cluster distribution")
        B, T = lab.shape[0], lab.shape[1]
        dur = _check_tensor(dur, f"{arg}[1]", (B, T, DURATION_CLASSES), "batch, keyposes, soft duration vector")
        return lab, dur

    def _check_hidden(self, hidden: object, batch: int) -> torch.Tensor:
        return _check_tensor(hidden, "hidden", (self.layers, batch, self.hidden_size), "cells, batch, hidden")

    # -- one step ------------------------------------------------------------------------------

    def initial_hidden(self, batch: int, *, device: torch.device | str | None = None,
                       dtype: torch.dtype | None = None) -> torch.Tensor:
        """The start state: zeros ``(3, batch, H)`` (``initHidden``)."""
        ref = next(self.parameters())
        return torch.zeros(self.layers, batch, self.hidden_size, device=device or ref.device, dtype=dtype or ref.dtype)

    def _step(self, labels: torch.Tensor, durations: torch.Tensor,
              hidden: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        h1 = self.cell1(labels, hidden[0])
        h2 = self.cell2(torch.cat([h1, durations.to(h1.dtype)], dim=1), hidden[1])
        h3 = self.cell3(h2, hidden[2])
        out = h2 + h3
        return self.label_head(out), self.duration_head(out), torch.stack([h1, h2, h3])

    def step(self, inputs: tuple[torch.Tensor, torch.Tensor],
             hidden: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """One keypose step (the graph the sampler exports).

        ``inputs = (label_dist (B, K), duration_vec (B, 5))``: the current keypose's soft cluster
        distribution and soft duration vector (frames since the previous keypose, as
        :func:`~humomo.data.keypose_tokens.duration_targets`); ``hidden (3, B, H)`` (zeros when
        None). Returns ``(label_logits (B, K), duration_logits (B, 5), hidden (3, B, H))``: the
        logits of the next keypose's cluster and of the duration class until it. No control flow
        depends on values and nothing is written in place; the checks are skipped while tracing."""
        labels, durations = _pair(inputs, "inputs")
        if not _tracing():
            labels = _check_tensor(labels, "inputs[0]", (None, self.clusters), "batch, soft cluster distribution")
            durations = _check_tensor(durations, "inputs[1]", (labels.shape[0], DURATION_CLASSES),
                                      "batch, soft duration vector")
            if hidden is not None:
                self._check_hidden(hidden, labels.shape[0])
        if hidden is None:
            hidden = self.initial_hidden(labels.shape[0], device=labels.device, dtype=labels.dtype)
        return self._step(labels, durations, hidden)

    # -- a sequence ----------------------------------------------------------------------------

    def forward(
        self,
        sequence_inputs: tuple[torch.Tensor, torch.Tensor],
        targets: tuple[torch.Tensor, torch.Tensor] | None = None,
        *,
        teacher_forcing_p: float = 1.0,
        logit_noise: float = 0.0,
        generator: torch.Generator | None = None,
        hidden: torch.Tensor | None = None,
    ) -> KPGRUOutput:
        """Run a token sequence with scheduled sampling (``run_value.py::model_iter``).

        ``sequence_inputs = (labels (B, T_obs, K), durations (B, T_obs, 5))``: the observed
        tokens, always read from the ground truth (the original: 7, the last observed frame
        inserted as the last). ``targets = (labels (B, T_fut, K), durations (B, T_fut, 5))``:
        the following ground-truth tokens (the original: 12), or None.

        Runs ``S = T_obs + T_fut - 1`` steps (``T_obs`` without targets); step ``s`` predicts
        token ``s + 1`` of ``cat(observed, targets)``, so its loss targets are
        ``cat(observed[:, 1:], targets)`` (:func:`kp_gru_loss`). Step ``s >= T_obs`` reads the
        ground-truth token ``s`` with probability ``teacher_forcing_p`` (one draw per step for
        the whole batch), else the token built from step ``s - 1``'s prediction (argmax label ->
        its centre's soft distribution; argmax duration class -> :attr:`duration_feedback`),
        which needs ``centres``. ``logit_noise``: std of N(0, sigma) added to the max-scaled
        negative distances of every fed label token (0.1 in the original's training; 0 for
        evaluation). Random draws (teacher-forcing decisions first, then each step's noise
        ``(B, K)``) come from ``generator`` (on its device), or torch's global generator.
        ``hidden``: the start state ``(3, B, H)``, zeros when None."""
        obs_l, obs_d = self._check_tokens(sequence_inputs, "sequence_inputs")
        B, T_obs = obs_l.shape[0], obs_l.shape[1]
        if targets is not None:
            fut_l, fut_d = self._check_tokens(targets, "targets", batch=B)
            if fut_l.device != obs_l.device:
                raise ValueError(f"targets: on {fut_l.device}, sequence_inputs on {obs_l.device}")
            gt_l, gt_d = torch.cat([obs_l, fut_l], dim=1), torch.cat([obs_d, fut_d], dim=1)
            steps = T_obs + fut_l.shape[1] - 1
        else:
            gt_l, gt_d, steps = obs_l, obs_d, T_obs
        p = _real(teacher_forcing_p, "teacher_forcing_p", 0.0, 1.0)
        sigma = _real(logit_noise, "logit_noise", 0.0)
        if generator is not None and not isinstance(generator, torch.Generator):
            raise TypeError(f"generator: expected a torch.Generator or None, got {type(generator).__name__}")
        if hidden is None:
            h = self.initial_hidden(B, device=obs_l.device, dtype=obs_l.dtype)
        else:
            h = self._check_hidden(hidden, B)
        free = steps - T_obs
        if p < 1.0 and free > 0 and self.token_logits is None:
            raise ValueError("teacher_forcing_p < 1 feeds the model's own predictions back as the soft distribution "
                             "of the predicted centre: build KPGRU(..., centres=...) or call set_centres first")
        gen_device = generator.device if generator is not None else torch.device("cpu")
        draws = torch.rand(free, generator=generator, device=gen_device) < p
        forced = [True] * T_obs + [bool(v) for v in draws.tolist()]

        def noise() -> torch.Tensor:
            n = torch.randn(B, self.clusters, generator=generator, device=gen_device)
            return (sigma * n).to(obs_l.device)

        label_out, dur_out = [], []
        for s in range(steps):
            if forced[s]:
                x_l, x_d = gt_l[:, s], gt_d[:, s]
                if sigma > 0:
                    x_l = add_logit_noise(x_l, noise(), self.temperature)
            else:
                lab = label_out[-1].detach().argmax(dim=1)
                z = self.token_logits[lab]
                if sigma > 0:
                    z = z + noise()
                x_l = torch.softmax(z / self.temperature, dim=1).to(obs_l.dtype)
                x_d = self.duration_feedback[dur_out[-1].detach().argmax(dim=1)].to(obs_d.dtype)
            lo, do, h = self._step(x_l, x_d, h)
            label_out.append(lo)
            dur_out.append(do)
        return KPGRUOutput(torch.stack(label_out, dim=1), torch.stack(dur_out, dim=1), h,
                           torch.tensor(forced[:steps], dtype=torch.bool))

    def extra_repr(self) -> str:
        return (f"clusters={self.clusters}, hidden_size={self.hidden_size}, temperature={self.temperature}, "
                f"centres={'yes' if self.token_logits is not None else 'no'}")


# --- tokens, schedule, loss -------------------------------------------------------------------


def add_logit_noise(distribution: torch.Tensor, noise: torch.Tensor, temperature: float = TEMPERATURE) -> torch.Tensor:
    """A soft cluster distribution with noise on its logits (the original's ``input_noise``).

    For ``p = softmax(s / T)`` (``s``: the max-scaled negative distances), returns
    ``softmax((s + noise) / T)`` = ``softmax(log p + noise / T)`` over the last axis: the same as
    :func:`~humomo.data.keypose_tokens.soft_distribution` ``(..., noise=noise)``. ``distribution``
    ``(..., K)``; ``noise`` broadcastable to it (e.g. ``0.1 * randn``); zero entries are floored
    at the dtype's smallest normal number before the log."""
    tiny = torch.finfo(distribution.dtype).tiny
    return torch.softmax(torch.log(distribution.clamp_min(tiny)) + noise.to(distribution.dtype) / temperature, dim=-1)


def teacher_forcing_p(epoch: int, k: float = 10.0, offset: float = 5.0) -> float:
    """The original's scheduled-sampling probability of teacher forcing at ``epoch`` (0-based):
    ``k / (k + exp(max(0, epoch - offset) / k))`` with ``ss_k = 10``, ``ss_offset = 5``
    (``main_3d.py``): 0.909 up to epoch 5, 0.5 at epoch 28, 0.0008 at epoch 99."""
    e = _int(epoch, "epoch", 0)
    k = _real(k, "k", 0.0)
    if k <= 0:
        raise ValueError(f"k: must be > 0, got {k!r}")
    return k / (k + math.exp(max(0.0, e - _real(offset, "offset", 0.0)) / k))


def supervision_weights(steps: int, observed: int) -> torch.Tensor:
    """Per-step loss weights ``(steps,)`` float32 of the original's ``supervise_past``:
    ``min(s / (observed - 1), 1)`` for step ``s`` (the steps predicting observed keyposes are
    down-weighted, the first not supervised at all); all ones for ``observed = 1``."""
    S = _int(steps, "steps", 1)
    n = _int(observed, "observed", 1)
    if n == 1:
        return torch.ones(S)
    return torch.clamp(torch.arange(S, dtype=torch.float32) / (n - 1), max=1.0)


def kp_gru_loss(
    label_logits: torch.Tensor,
    duration_logits: torch.Tensor,
    label_targets_soft: torch.Tensor,
    duration_targets_soft: torch.Tensor,
    *,
    mask: torch.Tensor | None = None,
    step_weights: torch.Tensor | None = None,
    duration_weight: float = DURATION_WEIGHT,
    hard_label_weight: float = 0.0,
) -> torch.Tensor:
    """The KP-GRU training loss, a scalar (float32, autograd-connected).

    ``label_logits (B, S, K)``, ``duration_logits (B, S, 5)``: :meth:`KPGRU.forward`'s outputs;
    ``label_targets_soft (B, S, K)``: the soft cluster distributions of the keyposes they predict
    (:func:`~humomo.data.keypose_tokens.soft_distribution`, no noise); ``duration_targets_soft
    (B, S, 5)``: their soft duration vectors (:func:`~humomo.data.keypose_tokens.duration_targets`,
    0.9 / 0.1). ``mask (B, S)`` (bool or 0/1, optional): which steps are real (padded steps
    contribute nothing, whatever their values); ``step_weights (S,)`` (optional): per-step
    weights, e.g. :func:`supervision_weights` (the original's past down-weighting).

    Per step: ``KL(target || softmax(label_logits)) + duration_weight * CE_soft(duration) +
    hard_label_weight * CE(label_logits, argmax target)``; weighted, masked, **summed over steps
    and averaged over the batch** (the original's ``sum_losses``: sums over steps and batch, /
    batch size; the scale matters with its Adam weight decay 0.01). The label KL equals the
    original's soft cross-entropy minus the targets' entropy (same gradient). Computed in float32
    (also under autocast)."""
    ll = _check_shape(label_logits, "label_logits", (None, None, None), "batch, steps, clusters")
    B, S, K = ll.shape
    dl = _check_shape(duration_logits, "duration_logits", (B, S, DURATION_CLASSES), "batch, steps, duration classes")
    lt = _check_shape(label_targets_soft, "label_targets_soft", (B, S, K), "batch, steps, soft cluster distribution")
    dt = _check_shape(duration_targets_soft, "duration_targets_soft", (B, S, DURATION_CLASSES),
                      "batch, steps, soft duration vector")
    lam_d = _real(duration_weight, "duration_weight", 0.0)
    lam_ce = _real(hard_label_weight, "hard_label_weight", 0.0)
    w = torch.ones(B, S, device=ll.device)
    if mask is not None:
        if not isinstance(mask, torch.Tensor) or mask.shape != (B, S):
            got = tuple(mask.shape) if isinstance(mask, torch.Tensor) else type(mask).__name__
            raise ValueError(f"mask: expected a ({B}, {S}) tensor (batch, steps; True = real step), got {got}")
        m = mask.to(device=ll.device, dtype=torch.float32)
        if not bool(torch.isfinite(m).all()) or bool(((m != 0) & (m != 1)).any()):
            raise ValueError("mask: expected booleans or 0 / 1 values")
        w = w * m
    if step_weights is not None:
        if not isinstance(step_weights, torch.Tensor) or step_weights.shape != (S,):
            got = tuple(step_weights.shape) if isinstance(step_weights, torch.Tensor) else type(step_weights).__name__
            raise ValueError(f"step_weights: expected a ({S},) tensor, got {got}")
        sw = step_weights.to(device=ll.device, dtype=torch.float32)
        if not bool(torch.isfinite(sw).all()) or bool((sw < 0).any()):
            raise ValueError("step_weights: must be finite and >= 0")
        w = w * sw[None, :]
    valid = (mask.to(device=ll.device) != 0) if mask is not None else torch.ones(B, S, dtype=torch.bool, device=ll.device)
    for name, x in (("label_logits", ll), ("duration_logits", dl), ("label_targets_soft", lt),
                    ("duration_targets_soft", dt)):
        bad = ~torch.isfinite(x) & valid[:, :, None]
        if bool(bad.any()):
            b, s, k = (int(i) for i in torch.nonzero(bad)[0])
            raise ValueError(f"{name}: NaN or inf at sequence {b}, step {s}, index {k}")
        if name.endswith("_soft"):
            neg = (x < 0) & valid[:, :, None]
            if bool(neg.any()):
                b, s, k = (int(i) for i in torch.nonzero(neg)[0])
                raise ValueError(f"{name}: probabilities must be >= 0, got {float(x[b, s, k])} at sequence {b}, "
                                 f"step {s}, index {k}")
    # Padded steps may hold anything (NaN included): zero them before the arithmetic.
    ll = torch.where(valid[:, :, None], ll.float(), torch.zeros((), device=ll.device))
    dl = torch.where(valid[:, :, None], dl.float(), torch.zeros((), device=ll.device))
    lt = torch.where(valid[:, :, None], lt.float(), torch.zeros((), device=ll.device))
    dt = torch.where(valid[:, :, None], dt.float(), torch.zeros((), device=ll.device))
    logq = torch.log_softmax(ll, dim=-1)
    kl = (torch.xlogy(lt, lt) - lt * logq).sum(-1)
    dur = -(dt * torch.log_softmax(dl, dim=-1)).sum(-1)
    per_step = kl + lam_d * dur
    if lam_ce > 0:
        per_step = per_step - lam_ce * logq.gather(-1, lt.argmax(-1, keepdim=True)).squeeze(-1)
    return (per_step * w).sum() / B
