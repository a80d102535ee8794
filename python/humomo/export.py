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

Exercise-feedback models (:func:`export_feedback_onnx`, thesis chapter 6) have another contract:
the graph is :meth:`humomo.models.feedback.FeedbackGCN.core`, free of the repetition's length:

- ``coef`` ``(batch, 3 * joints, dct_n)`` float32: the first ``dct_n`` orthonormal time-DCT
  coefficients of each coordinate's trajectory at the repetition's own length ``T``, divided by
  ``sqrt(T)``, in **metres**, nodes xyz-major (all x, then all y, then all z) of positions
  preprocessed by :func:`humomo.data.skeletons.preprocess_repetition`;
- ``log_probs`` ``(batch, classes)``: log-softmax class scores;
- ``delta`` ``(batch, 3 * joints, dct_n)``: the corrector's coefficient deltas (metres, same
  basis): ``corrected = positions + 1000 * sqrt(T) * D_T[:dct_n]^T delta``;
- ``feedback`` ``(batch,)`` float32: the class the feedback module passed to the corrector.

The Rust runtime (``humomo_infer::feedback``) does both DCTs around it. Metadata:
``humomo.task`` = ``feedback``, ``humomo.joints``, ``humomo.classes``, ``humomo.dct_n``,
``humomo.class_names`` (``|``-separated), ``humomo.skeleton``, ``humomo.min_frames``,
``humomo.fps``, ``humomo.units`` (mm), ``humomo.name``.

Keypose models (:func:`export_kp_gru_onnx`, thesis chapter 5) export one step of the KP-GRU:
``labels (batch, K)``, ``durations (batch, 5)``, ``hidden (3, batch, H)`` -> ``label_logits``,
``duration_logits``, ``hidden_out``, with the cluster centres and token settings in the
metadata; the Rust sampler (``humomo_infer::longterm``) runs the sampling loop around it.
"""

from __future__ import annotations

import io
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ._atomic import save_atomic
from .data.keypose_tokens import SYNTH_FRAMES

__all__ = ["OPSET", "export_feedback_onnx", "export_kp_refiner_onnx", "export_onnx", "feedback_onnx_parity", "onnx_metadata", "onnx_parity"]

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
    import onnx  # noqa: F401 - fail before exporting when onnx is missing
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
    props = {
        "humomo.input_frames": str(input_n),
        "humomo.output_frames": str(output_n),
        "humomo.joints": str(joints),
        "humomo.name": name,
        "humomo.fps": "25",
        "humomo.units": "mm",
        **{str(k): str(v) for k, v in (metadata or {}).items()},
    }
    return _finish(buf.getvalue(), props, f"{name}: past (batch, {input_n}, {3 * joints}) float32 mm -> future (batch, "
                   f"{output_n}, {3 * joints}) float32 mm, 25 fps", path)


def _finish(onnx_bytes: bytes, props: dict[str, str], doc: str, path: Path) -> Path:
    """Set the metadata and doc string of an exported graph, check it, write it atomically."""
    import onnx

    proto = onnx.load_from_string(onnx_bytes)
    del proto.metadata_props[:]
    for k, v in props.items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = k, v
    proto.producer_name = "humomo"
    proto.doc_string = doc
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


def _feedback_core_module(model: Any) -> Any:
    from torch import nn

    class Core(nn.Module):
        def __init__(self, inner: nn.Module):
            super().__init__()
            self.inner = inner

        def forward(self, coef):
            log_probs, delta, fed = self.inner.core(coef)
            return log_probs, delta, fed.to(coef.dtype)

    return Core(model)


def export_feedback_onnx(model: Any, path: str | os.PathLike[str], *, name: str, class_names: list[str] | None = None,
                         skeleton: str = "kinect", fps: float = 30.0, opset: int = OPSET,
                         metadata: dict[str, str] | None = None) -> Path:
    """Write a combined exercise-feedback model (classifier + corrector with the feedback
    module, :class:`humomo.models.feedback.FeedbackGCN`, ``feedback="label"`` or ``"none"``) to
    ``path`` as ONNX with the contract of the module docstring; written atomically. ``class_names``
    (default ``humomo.eval.feedback.CLASS_NAMES`` for 20 classes) go into the metadata."""
    import onnx  # noqa: F401 - fail before exporting when onnx is missing
    import torch

    from .models.feedback import MIN_FRAMES, FeedbackGCN

    if not isinstance(model, FeedbackGCN):
        raise TypeError(f"model: expected a humomo.models.feedback.FeedbackGCN, got {type(model).__name__}")
    if model.architecture != "combined" or model.feedback_mode == "random":
        raise ValueError(f"model: only a combined model with feedback 'label' or 'none' is served; this one is "
                         f"{model.architecture!r} with feedback {model.feedback_mode!r}")
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"name: expected a non-empty string, got {name!r}")
    if class_names is None:
        from .eval.feedback import CLASS_NAMES

        class_names = list(CLASS_NAMES) if model.classes == len(CLASS_NAMES) else [str(c) for c in range(model.classes)]
    if len(class_names) != model.classes or any("|" in c or not c for c in class_names):
        raise ValueError(f"class_names: expected {model.classes} non-empty names without '|', got {class_names!r}")
    path = Path(path)
    if path.suffix != ".onnx":
        raise ValueError(f"path: expected a .onnx file name, got {path}")
    wrapper = _feedback_core_module(model)
    was = model.training
    model.eval()
    example = torch.zeros(2, model.nodes, model.dct_n)
    buf = io.BytesIO()
    try:
        with torch.no_grad(), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            torch.onnx.export(
                wrapper, (example,), buf, dynamo=False, opset_version=opset, input_names=["coef"],
                output_names=["log_probs", "delta", "feedback"],
                dynamic_axes={n: {0: "batch"} for n in ("coef", "log_probs", "delta", "feedback")},
                do_constant_folding=True,
            )
    finally:
        model.train(was)
    props = {
        "humomo.task": "feedback",
        "humomo.name": name,
        "humomo.joints": str(model.joints),
        "humomo.classes": str(model.classes),
        "humomo.dct_n": str(model.dct_n),
        "humomo.dct": model.dct,
        "humomo.class_names": "|".join(class_names),
        "humomo.skeleton": str(skeleton),
        "humomo.min_frames": str(MIN_FRAMES),
        "humomo.fps": f"{float(fps):g}",
        "humomo.units": "mm",
        **{str(k): str(v) for k, v in (metadata or {}).items()},
    }
    return _finish(buf.getvalue(), props, f"{name}: exercise feedback; coef (batch, {model.nodes}, {model.dct_n}) time-DCT "
                   f"coefficients, m -> log_probs (batch, {model.classes}), delta (batch, {model.nodes}, {model.dct_n}), "
                   "feedback (batch,)", path)


def feedback_onnx_parity(path: str | os.PathLike[str], model: Any, positions: np.ndarray) -> dict[str, float]:
    """Largest absolute differences between onnxruntime on ``path`` (through its Python package)
    and the torch model in eval mode on one repetition ``positions (T, joints, 3)`` mm
    (preprocessed): ``log_probs`` and ``corrected`` (mm)."""
    import onnxruntime as ort
    import torch

    x = torch.as_tensor(np.asarray(positions, dtype=np.float32))[None]
    was = model.training
    model.eval()
    try:
        with torch.no_grad():
            L = torch.tensor([x.shape[1]])
            coef = model.time_coefficients(x, L)
            want = model(x, L)
    finally:
        model.train(was)
    sess = ort.InferenceSession(os.fspath(path), providers=["CPUExecutionProvider"])
    lp, delta, _ = sess.run(["log_probs", "delta", "feedback"], {"coef": coef.numpy()})
    with torch.no_grad():
        corrected = x + model.time_synthesis(torch.from_numpy(delta), L, x.shape[1])
    return {"log_probs": float(np.abs(lp - want.log_probs.numpy()).max()),
            "corrected": float(np.abs(corrected.numpy() - want.corrected.numpy()).max())}


#: Frames each duration class spans in the synthesised motion of the original's evaluation
#: (:data:`humomo.data.keypose_tokens.SYNTH_FRAMES`).
ORIGINAL_SYNTH_FRAMES = SYNTH_FRAMES


class _KPGRUStep:
    """Factory of the exported step module (kept out of module scope so torch is imported lazily)."""

    @staticmethod
    def build(model: Any) -> Any:
        from torch import nn

        class Step(nn.Module):
            def __init__(self, inner: nn.Module):
                super().__init__()
                self.inner = inner

            def forward(self, labels, durations, hidden):
                return self.inner.step((labels, durations), hidden)

        return Step(model)


def int8_weights_as_uint8(graph: bytes) -> bytes:
    """The same int8-quantized ONNX graph with every ``MatMulInteger`` weight (and its zero
    point) stored as uint8 shifted by 128: ``(a - za) (w - zw)`` is unchanged to the bit.

    Why: on x86 CPUs without VNNI (AVX2 only), ONNX Runtime runs uint8 x int8 products with
    ``vpmaddubsw``, which saturates pairs of products at 16 bits, and a dynamically quantized
    KP-GRU step came out with logits 31 % of their range off (``tests/test_longterm.py``,
    measured on an AVX2 AMD EPYC); uint8 x uint8 products take the widening path, exact on
    every CPU. ``reduce_range`` (7-bit weights) avoids the saturation too, but costs a bit of
    precision; this keeps all 8 and the results of the int8 graph as run on a VNNI CPU.
    """
    import onnx
    from onnx import numpy_helper

    m = onnx.load_from_string(graph)
    inits = {t.name: t for t in m.graph.initializer}
    done: set[str] = set()
    for node in m.graph.node:
        if node.op_type != "MatMulInteger" or len(node.input) < 2:
            continue
        for k in (1, 3):  # B and its zero point
            name = node.input[k] if len(node.input) > k else ""
            t = inits.get(name)
            if t is None or name in done or t.data_type != onnx.TensorProto.INT8:
                continue
            v = numpy_helper.to_array(t).astype(np.int16) + 128
            t.CopyFrom(numpy_helper.from_array(v.astype(np.uint8), name))
            done.add(name)
        if len(node.input) > 1 and node.input[1] in done and not (len(node.input) > 3 and node.input[3] in done):
            raise ValueError(f"MatMulInteger {node.name!r}: an int8 weight without an int8 zero-point initializer")
    return m.SerializeToString()


def export_kp_gru_onnx(model: Any, path: str | os.PathLike[str], *, dataset: str, centres: np.ndarray, name: str,
                       synth_frames: tuple[int, ...] = ORIGINAL_SYNTH_FRAMES, quantize: bool = False,
                       opset: int = OPSET, metadata: dict[str, str] | None = None) -> Path:
    """Write one step of a :class:`humomo.models.kp_gru.KPGRU` as ONNX for the Rust sampler
    (``humomo_infer::longterm``; thesis chapter 5), written atomically.

    Graph: ``labels (batch, K)``, ``durations (batch, 5)``, ``hidden (3, batch, H)`` ->
    ``label_logits (batch, K)``, ``duration_logits (batch, 5)``, ``hidden_out (3, batch, H)``.
    Metadata: ``humomo.task`` = ``keypose-sampler``, ``humomo.dataset``, ``humomo.clusters``,
    ``humomo.hidden``, ``humomo.layers``, ``humomo.joints`` (comma-separated joints of the full
    skeleton in the pose vector), ``humomo.skeleton_joints``, ``humomo.fps``, ``humomo.threshold``
    (mm), ``humomo.token_temperature``, ``humomo.observed`` (7), ``humomo.duration_frames``
    (3,6,12,16,25: the fed-back decoding), ``humomo.synth_frames`` (the interpolation's; default
    the original's :data:`ORIGINAL_SYNTH_FRAMES`), ``humomo.centres_f32le`` (the (K, D) centres as
    hex of little-endian float32), ``humomo.centres_sha256``, ``humomo.units`` (mm), ``humomo.name``,
    ``humomo.weights`` (``float32`` or ``int8-dynamic``).

    ``quantize=True`` stores the matrix weights as int8 (ONNX Runtime's dynamic quantization:
    ``MatMulInteger`` with activations quantized per call; inputs and outputs stay float32): a
    quarter of the size and about 4x faster steps on CPUs with VNNI, at the price of logits that
    differ from torch's by the quantization error (the float32 export matches torch to ~1e-5)."""
    import hashlib

    import onnx  # noqa: F401 - fail before exporting when onnx is missing
    import torch

    from .data.keypose_tokens import DATASETS, DURATION_FRAMES
    from .data.keypose_windows import OBSERVED_KEYPOSES
    from .models.kp_gru import DURATION_CLASSES, KPGRU

    if not isinstance(model, KPGRU):
        raise TypeError(f"model: expected a humomo.models.kp_gru.KPGRU, got {type(model).__name__}")
    if dataset not in DATASETS:
        raise ValueError(f"dataset: expected one of {sorted(DATASETS)}, got {dataset!r}")
    cfg = DATASETS[dataset]
    c = np.asarray(centres, dtype=np.float32)
    if c.shape != (model.clusters, cfg.dims) or not np.isfinite(c).all():
        raise ValueError(f"centres: expected finite ({model.clusters}, {cfg.dims}) centres (mm), got shape {c.shape}")
    sf = tuple(int(v) for v in synth_frames)
    if len(sf) != DURATION_CLASSES or min(sf) < 1:
        raise ValueError(f"synth_frames: expected {DURATION_CLASSES} positive frame counts, got {synth_frames!r}")
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"name: expected a non-empty string, got {name!r}")
    path = Path(path)
    if path.suffix != ".onnx":
        raise ValueError(f"path: expected a .onnx file name, got {path}")
    wrapper = _KPGRUStep.build(model)
    was = model.training
    model.eval()
    B, K, H = 2, model.clusters, model.hidden_size
    example = (torch.full((B, K), 1.0 / K), torch.full((B, DURATION_CLASSES), 0.2), torch.zeros(model.layers, B, H))
    buf = io.BytesIO()
    try:
        with torch.no_grad(), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            torch.onnx.export(
                wrapper, example, buf, dynamo=False, opset_version=opset,
                input_names=["labels", "durations", "hidden"],
                output_names=["label_logits", "duration_logits", "hidden_out"],
                dynamic_axes={"labels": {0: "batch"}, "durations": {0: "batch"}, "hidden": {1: "batch"},
                              "label_logits": {0: "batch"}, "duration_logits": {0: "batch"},
                              "hidden_out": {1: "batch"}},
                do_constant_folding=True,
            )
    finally:
        model.train(was)
    raw = np.ascontiguousarray(c, dtype="<f4").tobytes()
    props = {
        "humomo.task": "keypose-sampler",
        "humomo.name": name,
        "humomo.dataset": dataset,
        "humomo.clusters": str(K),
        "humomo.hidden": str(H),
        "humomo.layers": str(model.layers),
        "humomo.joints": ",".join(str(j) for j in cfg.joints),
        "humomo.joint_set": cfg.joint_set,
        "humomo.skeleton_joints": str(cfg.skeleton_joints),
        "humomo.fps": f"{cfg.fps:g}",
        "humomo.threshold": f"{cfg.threshold:g}",
        "humomo.token_temperature": f"{model.temperature:g}",
        "humomo.observed": str(OBSERVED_KEYPOSES),
        "humomo.duration_frames": ",".join(str(d) for d in DURATION_FRAMES),
        "humomo.synth_frames": ",".join(str(d) for d in sf),
        "humomo.centres_f32le": raw.hex(),
        "humomo.centres_sha256": hashlib.sha256(raw).hexdigest(),
        "humomo.units": "mm",
        "humomo.weights": "int8-dynamic" if quantize else "float32",
        **{str(k): str(v) for k, v in (metadata or {}).items()},
    }
    graph = buf.getvalue()
    if quantize:
        import tempfile

        from onnxruntime.quantization import QuantType, quantize_dynamic

        with tempfile.TemporaryDirectory(dir=path.parent) as d, warnings.catch_warnings():
            warnings.simplefilter("ignore")
            src, dst = Path(d) / "fp32.onnx", Path(d) / "int8.onnx"
            src.write_bytes(graph)
            quantize_dynamic(str(src), str(dst), weight_type=QuantType.QInt8)
            graph = int8_weights_as_uint8(dst.read_bytes())
    return _finish(graph, props, f"{name}: one KP-GRU step (K = {K}, H = {H}); labels (batch, {K}), durations "
                   f"(batch, 5), hidden ({model.layers}, batch, {H}) -> label_logits, duration_logits, hidden_out", path)


def export_kp_refiner_onnx(model: Any, path: str | os.PathLike[str], *, dataset: str, name: str, opset: int = OPSET,
                           metadata: dict[str, str] | None = None) -> Path:
    """Write a :class:`humomo.models.kp_refiner.KPRefiner` as ONNX for the Rust sampler
    (``humomo_infer::refiner``; thesis chapter 5), written atomically.

    Graph: ``frames (batch, F, D)`` float32 mm (a window of interpolated keypose frames, the last
    observed pose first) -> ``refined (batch, F, D)`` float32 mm (frame 0 unchanged). Metadata:
    ``humomo.task`` = ``keypose-refiner``, ``humomo.name``, ``humomo.dataset``, ``humomo.frames``
    (F, 125), ``humomo.dims`` (D), ``humomo.joints``, ``humomo.hidden``, ``humomo.stages``,
    ``humomo.residual``, ``humomo.units`` (mm)."""
    import onnx  # noqa: F401 - fail before exporting when onnx is missing
    import torch

    from .data.keypose_tokens import DATASETS
    from .models.kp_refiner import KPRefiner

    if not isinstance(model, KPRefiner):
        raise TypeError(f"model: expected a humomo.models.kp_refiner.KPRefiner, got {type(model).__name__}")
    if dataset not in DATASETS:
        raise ValueError(f"dataset: expected one of {sorted(DATASETS)}, got {dataset!r}")
    cfg = DATASETS[dataset]
    if model.dims != cfg.dims:
        raise ValueError(f"model: {model.dims} pose values, but {dataset} pose vectors have {cfg.dims}")
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"name: expected a non-empty string, got {name!r}")
    path = Path(path)
    if path.suffix != ".onnx":
        raise ValueError(f"path: expected a .onnx file name, got {path}")
    was = model.training
    model.eval()
    example = torch.zeros(2, model.frames, model.dims)
    buf = io.BytesIO()
    try:
        with torch.no_grad(), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            torch.onnx.export(model, (example,), buf, dynamo=False, opset_version=opset, input_names=["frames"],
                              output_names=["refined"], dynamic_axes={"frames": {0: "batch"}, "refined": {0: "batch"}},
                              do_constant_folding=True)
    finally:
        model.train(was)
    props = {
        "humomo.task": "keypose-refiner",
        "humomo.name": name,
        "humomo.dataset": dataset,
        "humomo.frames": str(model.frames),
        "humomo.dims": str(model.dims),
        "humomo.joints": ",".join(str(j) for j in cfg.joints),
        "humomo.hidden": str(model.hidden),
        "humomo.stages": str(model.stages),
        "humomo.residual": str(model.residual).lower(),
        "humomo.units": "mm",
        **{str(k): str(v) for k, v in (metadata or {}).items()},
    }
    return _finish(buf.getvalue(), props, f"{name}: keypose refiner; frames (batch, {model.frames}, {model.dims}) "
                   f"float32 mm, the last observed pose first -> refined (batch, {model.frames}, {model.dims})", path)
