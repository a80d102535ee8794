"""Short-term (and 1 s) evaluation of a deterministic predictor, as the papers do it.

:func:`evaluate` draws the test windows of a protocol (:func:`humomo.data.test_windows`): on
Human3.6M S5 ``"srnn"``, 8 windows per action, LTD/TIM-GCN; ``"256"``, HisRepItself/siMLPe;
``"all"``; on the CMU-Mocap test split ``"cmu"``, LTD's 8 windows per action at 60 fps, scored in
the 38-joint convention and labelled, as LTD does, with the 25 fps milliseconds),
predicts the future of each window, scores it with the 32-joint MPJPE convention
(:func:`humomo.eval.mpjpe_by_action`) and reports per-action errors at 80/160/320/400 ms (and
560/1000 ms when the predictor gives 25 frames). :meth:`ShortTermResult.table` renders them in
the papers' layout (:func:`humomo.eval.protocol_table`, actions as column groups) with the
published average of the matching method as a reference row and a footnote for every action
this release cannot evaluate.

Reference numbers: only averages are available in the project's research notes
(``shared/research/ORIGINALS.md`` section 2, ``PEERS.md`` section 1), so the reference row is the
published average over the 15 actions; the table says that it is taken over a different action
set from ours (11 of 15 actions have S5 data here).

A predictor is a model of :mod:`humomo.models` (run in eval mode under ``torch.no_grad``), a
checkpoint path (:func:`evaluate_checkpoint`), or any callable mapping ``past (N, input_n, 66)``
float32 mm to the future ``(N, output_n, 66)`` (numpy or torch).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..kinematics import CMU_USED_25, H36M_USED_22
from .metrics import SHORT_LONG_MS, mpjpe_by_action
from .tables import protocol_table, values_at_horizons

__all__ = ["PROTOCOLS", "REFERENCES", "ShortTermResult", "evaluate", "evaluate_checkpoint", "evaluate_onnx",
           "test_motionset", "horizons_for", "reference_for"]

#: protocol -> (dataset, used joints, full-skeleton convention of the score).
_SETUP: dict[str, tuple[str, tuple[int, ...], str]] = {
    "srnn": ("Human3.6M S5", H36M_USED_22, "32-joint"),
    "256": ("Human3.6M S5", H36M_USED_22, "32-joint"),
    "all": ("Human3.6M S5", H36M_USED_22, "32-joint"),
    "cmu": ("CMU-Mocap test split", CMU_USED_25, "38-joint"),
}
_LTD_CMU = {80: 9.3, 160: 17.1, 320: 33.0, 400: 40.9, 560: 55.8, 1000: 86.2}

#: Published averages (mm), keyed by (model, protocol, output_n): (label, {ms: mm}).
REFERENCES: dict[tuple[str, str, int], tuple[str, dict[int, float]]] = {
    ("tim-gcn", "srnn", 10): ("TIM-GCN published (README, 5-run mean, 15 actions)",
                              {80: 11.4, 160: 24.3, 320: 50.4, 400: 60.9}),
    ("tim-gcn", "srnn", 25): ("TIM-GCN long model (shipped CSV, epoch 50, 15 actions)",
                              {80: 12.1, 160: 25.2, 320: 51.6, 400: 62.0, 560: 77.7, 1000: 113.7}),
    ("tim-gcn", "all", 10): ("TIM-GCN (shipped CSV, epoch 50, all S5 windows, 15 actions)",
                             {80: 10.6, 160: 23.0, 320: 48.0, 400: 59.4}),
    ("simlpe", "256", 10): ("siMLPe paper (15 actions; verify before quoting)",
                            {80: 9.6, 160: 21.7, 320: 46.3, 400: 57.3}),
    ("simlpe", "256", 25): ("siMLPe paper (15 actions; verify before quoting)",
                            {80: 9.6, 160: 21.7, 320: 46.3, 400: 57.3, 560: 75.7, 1000: 109.4}),
    # CMU-Mocap: LTD's paper row (8 actions), as later tables re-quote it (PEERS.md). TIM-GCN's own CMU
    # numbers (thesis Table 4.4) are not in the project's notes, so the LTD row is the reference for both.
    ("dct-gcn", "cmu", 25): ("LTD (DCT-GCN) published (8 actions)", _LTD_CMU),
    ("dct-gcn", "cmu", 10): ("LTD (DCT-GCN) published (8 actions)", _LTD_CMU),
    ("tim-gcn", "cmu", 25): ("LTD (DCT-GCN) published (8 actions; TIM-GCN's Table 4.4 is not in our notes)", _LTD_CMU),
    ("tim-gcn", "cmu", 10): ("LTD (DCT-GCN) published (8 actions; TIM-GCN's Table 4.4 is not in our notes)", _LTD_CMU),
}

H36M_PROTOCOLS = ("srnn", "256", "all")
#: Every protocol :func:`evaluate` runs.
PROTOCOLS = (*H36M_PROTOCOLS, "cmu")


def horizons_for(output_n: int) -> tuple[int, ...]:
    """The reported horizons (ms) a prediction of ``output_n`` frames at 25 fps covers."""
    return tuple(h for h in SHORT_LONG_MS if h * 25 // 1000 <= output_n)


def reference_for(model: str | None, protocol: str, output_n: int) -> tuple[str, dict[int, float]] | None:
    """The published average for this model/protocol/length, if the research notes have one."""
    if model is None:
        return None
    return REFERENCES.get((model, protocol, output_n))


@dataclass
class ShortTermResult:
    """Per-action curves ``(output_n,)`` (mm per predicted frame) and the values at ``horizons``;
    ``inputs`` ``(N, input_n, 3U)`` and ``predictions`` ``(N, output_n, 3U)`` are what the
    predictor was given and returned, in the order of ``windowset``."""

    protocol: str
    input_n: int
    output_n: int
    horizons: tuple[int, ...]
    curves: dict[str, np.ndarray]
    values: dict[str, dict[float, float]]
    windowset: Any
    name: str = "ours"
    model: str | None = None
    inputs: np.ndarray | None = None
    predictions: np.ndarray | None = None

    @property
    def average(self) -> dict[float, float]:
        """Mean over the evaluated actions at each horizon."""
        return {h: float(np.mean([v[h] for v in self.values.values()])) for h in self.horizons}

    def table(self, fmt: str = "markdown", layout: str = "groups", reference: Mapping[float, float] | None | bool = True,
              reference_name: str | None = None, title: str | None = None) -> str:
        """The per-action table; ``reference=True`` uses :func:`reference_for` (when known)."""
        ref_rows = None
        ref_name = reference_name or "reference"
        if reference is True:
            found = reference_for(self.model, self.protocol, self.output_n)
            if found is not None:
                ref_name, vals = reference_name or found[0], found[1]
                ref_rows = {"average": {h: vals[h] for h in self.horizons if h in vals}}
        elif isinstance(reference, Mapping):
            ref_rows = {"average": dict(reference)}
        if title is None:
            n = len(self.windowset)
            where, _, convention = _SETUP[self.protocol]
            rate = "60 fps (ms labels at 25 fps, as LTD)" if self.protocol == "cmu" else "25 fps"
            title = (f"{where}, protocol {self.protocol!r} ({n} windows), {self.input_n} -> {self.output_n} "
                     f"frames at {rate}, MPJPE (mm, {convention} convention): {self.name}")
        return protocol_table(self.windowset, self.curves, list(self.horizons), fmt=fmt, layout=layout,
                              reference=ref_rows, reference_name=ref_name, name=self.name, title=title)


def _as_predict(predictor: Any, input_n: int | None, output_n: int | None, batch_size: int
                ) -> tuple[Callable[[np.ndarray], np.ndarray], int, int, str | None]:
    try:
        import torch
        from torch import nn
    except ImportError:  # a plain callable needs no torch
        torch = None  # type: ignore[assignment]
        nn = None  # type: ignore[assignment]
    if nn is not None and isinstance(predictor, nn.Module):
        from ..models import model_name, predict_future

        m_in, m_out = getattr(predictor, "input_n", None), getattr(predictor, "output_n", None)
        if m_in is None or m_out is None:
            raise ValueError("predictor: a torch module needs input_n and output_n attributes (a humomo.models model)")
        for what, given, have in (("input_n", input_n, m_in), ("output_n", output_n, m_out)):
            if given is not None and given != have:
                raise ValueError(f"{what}: {given} given, but the model has {what} = {have}")
        try:
            name: str | None = model_name(predictor)
        except ValueError:
            name = None

        def run(past: np.ndarray) -> np.ndarray:
            was = predictor.training
            predictor.eval()
            outs = []
            try:
                with torch.no_grad():
                    for i in range(0, past.shape[0], batch_size):
                        x = torch.from_numpy(np.ascontiguousarray(past[i:i + batch_size]))
                        outs.append(predict_future(predictor, x).numpy())
            finally:
                predictor.train(was)
            return np.concatenate(outs) if outs else np.empty((0, m_out, past.shape[2]), np.float32)

        return run, int(m_in), int(m_out), name
    if not callable(predictor):
        raise TypeError(f"predictor: expected a humomo model, a checkpoint path or a callable, got {type(predictor).__name__}")
    if input_n is None or output_n is None:
        raise ValueError("input_n, output_n: required for a plain callable predictor")

    def run_callable(past: np.ndarray) -> np.ndarray:
        y = predictor(past)
        if torch is not None and isinstance(y, torch.Tensor):
            y = y.detach().cpu().numpy()
        return np.asarray(y)

    return run_callable, int(input_n), int(output_n), None


def test_motionset(data: Any, protocol: str, mode: str = "as released") -> Any:
    """The test sequences ``protocol`` draws from: ``data`` itself if it is a loaded
    :class:`~humomo.data.MotionSet`, else the release at that path (Human3.6M S5, or CMU at 60 fps).
    Load once and pass the result to several :func:`evaluate` calls to read the data once."""
    from ..data import MotionSet, load_cmu, load_h36m

    if isinstance(data, MotionSet):
        return data
    if isinstance(data, (str, os.PathLike)):
        if protocol == "cmu":
            return load_cmu(Path(data), step=2, warn=False)
        return load_h36m(Path(data), mode=mode, subjects=["S5"], warn=False)
    what = "CMU-Mocap" if protocol == "cmu" else "Human3.6M"
    raise TypeError(f"data: expected a {what} folder/npz path or a MotionSet, got {type(data).__name__}")


def evaluate(
    predictor: Any,
    data: Any,
    *,
    protocol: str = "srnn",
    input_n: int | None = None,
    output_n: int | None = None,
    actions: Sequence[str] | None = None,
    mode: str = "as released",
    batch_size: int = 256,
    known_lengths: Mapping[tuple[str, str, int], int] | None = None,
    name: str = "ours",
) -> ShortTermResult:
    """Evaluate ``predictor`` with ``protocol``: ``"srnn"``, ``"256"`` or ``"all"`` on Human3.6M S5,
    ``"cmu"`` on the CMU-Mocap test split.

    ``data``: the release (path; CMU is read at 60 fps) or a loaded :class:`~humomo.data.MotionSet`
    that contains the test sequences (S5; CMU: ``load_cmu(root, step=2)``). For a model,
    ``input_n``/``output_n`` come from it (and must agree if given)."""
    from ..data import test_windows

    if protocol not in PROTOCOLS:
        raise ValueError(f"protocol: expected one of {PROTOCOLS} (short-term protocols), got {protocol!r}")
    run, input_n, output_n, model = _as_predict(predictor, input_n, output_n, batch_size)
    horizons = horizons_for(output_n)
    if not horizons:
        raise ValueError(f"output_n: {output_n} frames reach no reported horizon (80 ms needs 2)")
    ms = test_motionset(data, protocol, mode)
    used = np.asarray(_SETUP[protocol][1])
    ws = test_windows(ms, protocol, input_n=input_n, output_n=output_n, actions=actions,
                      known_lengths=known_lengths, warn=False)
    if len(ws) == 0:
        raise ValueError(f"data: protocol {protocol!r} draws no window here:\n{ws.report()}")
    past = ws.inputs()[:, :, used].reshape(len(ws), input_n, -1).astype(np.float32)
    pred = run(past)
    if pred.shape != (len(ws), output_n, past.shape[2]):
        raise ValueError(f"predictor: returned shape {pred.shape}, expected {(len(ws), output_n, past.shape[2])} "
                         f"(windows, future frames, {past.shape[2]})")
    if not np.all(np.isfinite(pred)):
        raise ValueError("predictor: returned non-finite values")
    skeleton = "cmu" if protocol == "cmu" else "h36m"
    curves = mpjpe_by_action(ws.windows, pred.reshape(len(ws), output_n, -1, 3).astype(np.float64), skeleton=skeleton)
    values = values_at_horizons(curves, horizons)
    return ShortTermResult(protocol, input_n, output_n, horizons, curves, values, ws, name=name, model=model,
                           inputs=past, predictions=pred)


def evaluate_checkpoint(path: str | os.PathLike[str], data: Any, *, protocol: str = "srnn", **kwargs: Any) -> ShortTermResult:
    """:func:`evaluate` of a ``humomo.train`` checkpoint (``best.pt`` / ``last.pt``)."""
    from .._checkpoint import load_checkpoint  # not humomo.train, which imports this module

    model, meta = load_checkpoint(path)
    kwargs.setdefault("name", f"{meta['model_name']} (epoch {meta.get('epoch')})")
    return evaluate(model, data, protocol=protocol, **kwargs)


def evaluate_onnx(model: str | os.PathLike[str], data: Any, *, protocol: str = "srnn", **kwargs: Any) -> ShortTermResult:
    """:func:`evaluate` of an exported model (a committed name or an ``.onnx`` path), run through
    the Rust runtime (:func:`humomo.predict.load`; no torch). The published reference row is the
    one of the model's ``humomo.model`` metadata (e.g. ``tim-gcn``)."""
    from .._predictor import load  # humomo.predict's implementation (predict is the front, above eval)

    p = load(model)
    joints = p.joints

    def run(past: np.ndarray) -> np.ndarray:
        out = p.predict(past.reshape(past.shape[0], past.shape[1], joints, 3), p.output_frames)
        return out.reshape(out.shape[0], out.shape[1], joints * 3)

    kwargs.setdefault("name", f"{p.name} (ONNX, Rust runtime)")
    res = evaluate(run, data, protocol=protocol, input_n=p.input_frames, output_n=p.output_frames, **kwargs)
    res.model = p.metadata.get("humomo.model")
    return res


test_motionset.__test__ = False  # type: ignore[attr-defined]  # not a pytest test despite its name
