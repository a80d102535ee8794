"""The keypose sampling loop in PyTorch eager (thesis ch. 5): the reference the Rust sampler
(``humomo_infer::longterm``) is tested against, and the eager baseline it is timed against.

Same algorithm as the Rust module docs (``utils/run_value.py`` ``run`` / ``model_iter`` and
``utils/interpolator/interpolator_utils.py::linearly_interpolate_values`` of
``senakicir/keypose-prediction``): the observed tokens run once (batch 1), the state is copied
to the ``n`` samples, each step draws the next label and duration class from
``softmax(logits / temperature)`` by the inverse CDF of one uniform each (float64, label first),
feeds back the label's centre as its soft distribution and the class as the soft vector of its
decoded duration, until each sample covers ``frames`` (finished samples leave the batch); frames are the linear interpolation from
the last observed pose through the centres, ``synth_frames[class]`` frames per keypose. Torch
modules and arrays only, no file I/O.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from ..data.keypose_tokens import DURATION_FRAMES, SYNTH_FRAMES, duration_class, duration_targets, label_distribution
from .kp_gru import KPGRU

__all__ = ["TorchFutures", "draw", "sample_futures"]


@dataclass
class TorchFutures:
    """``poses (n, frames, D)`` float32 mm; per sample ``labels``, ``classes``, ``durations``
    (synthesis frames) and ``uniforms`` ``(m, 2)`` (label, duration) draws."""

    poses: np.ndarray
    labels: list[np.ndarray]
    classes: list[np.ndarray]
    durations: list[np.ndarray]
    uniforms: list[np.ndarray]


def draw(logits: np.ndarray, temperature: float, u: float) -> int:
    """Index drawn from ``softmax(logits / temperature)`` by the inverse CDF of ``u`` in [0, 1)
    (float64: ``cumsum(exp(z - max z))``, the first index whose sum exceeds ``u`` x the total)."""
    z = logits.astype(np.float64) / temperature
    c = np.cumsum(np.exp(z - z.max()))
    i = int(np.searchsorted(c, u * c[-1], side="right"))
    return min(i, logits.shape[0] - 1)


@torch.no_grad()
def sample_futures(
    model: KPGRU,
    distributions: np.ndarray,
    durations: Sequence[int],
    last_pose: np.ndarray,
    centres: np.ndarray,
    *,
    n: int,
    frames: int,
    temperature: float = 0.3,
    synth_frames: Sequence[int] = SYNTH_FRAMES,
    uniforms: Sequence[np.ndarray] | None = None,
    rng: np.random.Generator | None = None,
) -> TorchFutures:
    """Draw ``n`` futures of ``frames`` frames after the observed tokens.

    ``distributions (obs, K)`` and ``durations (obs,)`` (frames): the observed tokens
    (:func:`humomo.data.keypose_windows.observed_tokens`); ``last_pose (D,)`` mm;
    ``centres (K, D)``. Random draws: ``uniforms[b]`` ``(m_b, 2)`` replays sample ``b``'s draws
    (e.g. those the Rust sampler returns; running out is an error), else ``rng`` (default
    ``np.random.default_rng()``) draws them."""
    if n < 1 or frames < 1 or not temperature > 0:
        raise ValueError(f"n, frames, temperature: need n >= 1, frames >= 1, temperature > 0; got {n}, {frames}, {temperature}")
    if uniforms is not None and len(uniforms) != n:
        raise ValueError(f"uniforms: {len(uniforms)} streams for {n} samples")
    model.eval()
    K = model.clusters
    dist = torch.as_tensor(np.asarray(distributions, dtype=np.float32))
    dvec = torch.as_tensor(np.asarray(duration_targets(np.asarray(durations)), dtype=np.float32))
    h = model.initial_hidden(1)
    for s in range(dist.shape[0]):
        lo, do, h = model.step((dist[s:s + 1], dvec[s:s + 1]), h)
    h = h.expand(-1, n, -1).contiguous()
    lo, do = lo.expand(n, -1).numpy().copy(), do.expand(n, -1).numpy().copy()
    fed = torch.as_tensor(label_distribution(np.arange(K), centres).astype(np.float32))
    fed_dur = torch.as_tensor(np.asarray(duration_targets(np.asarray(DURATION_FRAMES)), dtype=np.float32))
    dur_cls = np.asarray(duration_class(np.asarray(DURATION_FRAMES)))  # class 4 -> 25 frames -> class 3's vector
    assert dur_cls[4] == 3
    gen = rng if rng is not None else np.random.default_rng()
    labels: list[list[int]] = [[] for _ in range(n)]
    classes: list[list[int]] = [[] for _ in range(n)]
    synth: list[list[int]] = [[] for _ in range(n)]
    drawn: list[list[tuple[float, float]]] = [[] for _ in range(n)]
    covered = np.zeros(n, dtype=np.int64)
    in_l = torch.zeros(n, K)
    in_d = torch.zeros(n, fed_dur.shape[1])
    for _ in range(frames // min(synth_frames) + 2):
        for b in range(n):
            if covered[b] >= frames:
                continue
            m = len(labels[b])
            if uniforms is not None:
                if m >= len(uniforms[b]):
                    raise ValueError(f"uniforms: sample {b} ran out of draws after {m} keyposes")
                ul, ud = (float(v) for v in uniforms[b][m])
            else:
                ul, ud = float(gen.random()), float(gen.random())
            lab, cls = draw(lo[b], temperature, ul), draw(do[b], temperature, ud)
            labels[b].append(lab)
            classes[b].append(cls)
            synth[b].append(int(synth_frames[cls]))
            drawn[b].append((ul, ud))
            covered[b] += synth_frames[cls]
            in_l[b] = fed[lab]
            in_d[b] = fed_dur[cls]
        active = np.flatnonzero(covered < frames)  # only unfinished samples run the next step
        if active.size == 0:
            break
        idx = torch.from_numpy(active)
        lo_t, do_t, h_t = model.step((in_l[idx], in_d[idx]), h[:, idx])
        lo[active], do[active] = lo_t.numpy(), do_t.numpy()
        h[:, idx] = h_t
    c = np.asarray(centres, dtype=np.float64)
    D = c.shape[1]
    poses = np.zeros((n, frames, D), dtype=np.float32)
    for b in range(n):
        prev = np.asarray(last_pose, dtype=np.float64).copy()
        t = 0
        for lab, d in zip(labels[b], synth[b]):
            w = np.arange(1, d + 1, dtype=np.float64)[:, None] / (d + 1)
            seg = prev[None] + w * (c[lab] - prev)[None]
            take = min(d, frames - t)
            poses[b, t:t + take] = seg[:take]
            t += take
            prev = c[lab]
            if t == frames:
                break
    return TorchFutures(poses, [np.asarray(v) for v in labels], [np.asarray(v) for v in classes],
                        [np.asarray(v) for v in synth], [np.asarray(v, dtype=np.float64).reshape(-1, 2) for v in drawn])
