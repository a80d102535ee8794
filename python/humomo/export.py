"""torch -> ONNX export of the motion-prediction models, with the contract the Rust runtime loads.

The graph (opset 17) has one input and one output:

- ``past``   ``(batch, input_frames, 3 * joints)`` float32: observed frames, mm, root-centred,
  the used joints as ``x, y, z`` each: the 22 of ``humomo.kinematics.H36M_USED_22`` for
  Human3.6M models, the 25 of ``humomo.kinematics.CMU_USED_25`` for CMU-Mocap models (the
  CLI export records which in ``humomo.dataset`` and ``humomo.joint_set``);
- ``future`` ``(batch, output_frames, 3 * joints)`` float32: the predicted frames only (the
  models that also reconstruct the input are cut to their last ``output_frames`` frames).

``batch`` is dynamic; the frame counts are fixed. ``metadata_props`` carry
``humomo.input_frames``, ``humomo.output_frames``, ``humomo.joints`` and ``humomo.name``
(strings, as ONNX requires), plus ``humomo.fps`` (25) and ``humomo.units`` (mm).

The model is exported in eval mode (dropout off, BatchNorm with running statistics), with
torch's TorchScript-based exporter (``dynamo=False``; no ``onnxscript`` needed) and checked with
``onnx.checker``. :func:`onnx_parity` runs the file in onnxruntime and compares with torch.
"""

from __future__ import annotations

import io
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ._atomic import save_atomic

__all__ = ["OPSET", "export_onnx", "onnx_metadata", "onnx_parity"]

OPSET = 17


def _future_module(model: Any) -> Any:
    import torch
    from torch import nn

    from .models import predict_future

    class Future(nn.Module):
        def __init__(self, inner: nn.Module):
            super().__init__()
            self.inner = inner

        def forward(self, past: torch.Tensor) -> torch.Tensor:
            return predict_future(self.inner, past)

    return Future(model)


def export_onnx(model: Any, path: str | os.PathLike[str], *, input_n: int, output_n: int, joints: int = 22,
                name: str, opset: int = OPSET, metadata: dict[str, str] | None = None) -> Path:
    """Write ``model`` (a :mod:`humomo.models` model) to ``path`` as ONNX; returns the path.

    ``input_n``, ``output_n`` and ``joints`` must match the model (they are checked, and
    recorded in the metadata with ``name``). ``metadata`` adds further string properties. The
    file is written atomically (temporary file, then rename)."""
    import onnx
    import torch
    from torch import nn

    if not isinstance(model, nn.Module):
        raise TypeError(f"model: expected a torch.nn.Module, got {type(model).__name__}")
    for what, v in (("input_n", input_n), ("output_n", output_n), ("joints", joints)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"{what}: expected an integer >= 1, got {v!r}")
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"name: expected a non-empty string, got {name!r}")
    m_in, m_out = getattr(model, "input_n", None), getattr(model, "output_n", None)
    dims = getattr(model, "nodes", None)
    if m_in != input_n or m_out != output_n:
        raise ValueError(f"input_n/output_n: {input_n}/{output_n} given, but the model maps {m_in} -> {m_out} frames")
    if dims != 3 * joints:
        raise ValueError(f"joints: {joints} joints = {3 * joints} values a frame, but the model takes {dims}")
    path = Path(path)
    if path.suffix != ".onnx":
        raise ValueError(f"path: expected a .onnx file name, got {path}")

    wrapper = _future_module(model)
    was = model.training
    model.eval()
    example = torch.zeros(2, input_n, 3 * joints)
    buf = io.BytesIO()
    try:
        with torch.no_grad(), warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation notice
            torch.onnx.export(
                wrapper, (example,), buf, dynamo=False, opset_version=opset, input_names=["past"],
                output_names=["future"], dynamic_axes={"past": {0: "batch"}, "future": {0: "batch"}},
                do_constant_folding=True,
            )
    finally:
        model.train(was)
    proto = onnx.load_from_string(buf.getvalue())
    props = {
        "humomo.input_frames": str(input_n),
        "humomo.output_frames": str(output_n),
        "humomo.joints": str(joints),
        "humomo.name": name,
        "humomo.fps": "25",
        "humomo.units": "mm",
        **{str(k): str(v) for k, v in (metadata or {}).items()},
    }
    del proto.metadata_props[:]
    for k, v in props.items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = k, v
    proto.producer_name = "humomo"
    proto.doc_string = (f"{name}: past (batch, {input_n}, {3 * joints}) float32 mm -> future (batch, {output_n}, "
                        f"{3 * joints}) float32 mm, 25 fps")
    onnx.checker.check_model(proto)
    save_atomic(proto.SerializeToString(), path, writer=lambda b, f: f.write(b))
    return path


def onnx_metadata(path: str | os.PathLike[str]) -> dict[str, str]:
    """The ``metadata_props`` of an ONNX file."""
    import onnx

    return {p.key: p.value for p in onnx.load(os.fspath(path), load_external_data=False).metadata_props}


def onnx_parity(path: str | os.PathLike[str], model: Any, past: np.ndarray) -> float:
    """Largest absolute difference (mm) between onnxruntime on ``path`` and the torch model in
    eval mode, on ``past (N, input_n, 66)``."""
    import onnxruntime as ort
    import torch

    from .models import predict_future

    x = np.ascontiguousarray(past, dtype=np.float32)
    sess = ort.InferenceSession(os.fspath(path), providers=["CPUExecutionProvider"])
    (got,) = sess.run(["future"], {"past": x})
    was = model.training
    model.eval()
    try:
        with torch.no_grad():
            want = predict_future(model, torch.from_numpy(x)).numpy()
    finally:
        model.train(was)
    if got.shape != want.shape:
        raise ValueError(f"onnx: output shape {got.shape} differs from torch's {want.shape}")
    return float(np.max(np.abs(got.astype(np.float64) - want.astype(np.float64))))
