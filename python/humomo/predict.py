"""Short-term motion prediction with exported ONNX models, run from Rust (no torch).

A predictor maps past poses ``(T, J, 3)`` or ``(B, T, J, 3)`` in mm to the next ``horizon``
frames, ``(horizon, J, 3)`` or ``(B, horizon, J, 3)``, float32. Inference runs in
``humomo._core`` through ONNX Runtime (the ``libonnxruntime.so`` of the ``onnxruntime``
package, found automatically; ``ORT_DYLIB_PATH`` overrides) with the GIL released.

The ONNX contract: input ``past`` ``(B, T_in, J*3)`` float32 with a dynamic batch axis, output
``future`` ``(B, T_out, J*3)``, and ``metadata_props`` ``humomo.input_frames``,
``humomo.output_frames``, ``humomo.joints`` and ``humomo.name``. Horizons beyond ``T_out`` are
rolled out autoregressively (the last ``T_in`` frames of past + predicted are fed back in).

The joints ``J`` are the model's joint set (metadata ``humomo.joint_set``): for the Human3.6M
models the 22 of ``humomo.kinematics.H36M_USED_22`` (ascending index of the 32-joint skeleton),
for ``tim-gcn-cmu`` the 25 of ``humomo.kinematics.CMU_USED_25`` (of the 38-joint CMU skeleton,
60 fps).

>>> from humomo import predict
>>> p = predict.load("path/to/model.onnx")            # or a name from predict.available()
>>> future = p.predict(past, horizon=25)               # past (50, 22, 3) mm -> (25, 22, 3)
"""

from __future__ import annotations

import os

from . import _predictor
from ._predictor import Predictor, onnxruntime_library

__all__ = ["MODELS_DIR", "Predictor", "available", "load", "onnxruntime_library"]

#: Committed model files, loaded by name: ``MODELS_DIR / f"{name}.onnx"`` (read at each call,
#: so it may be pointed elsewhere).
MODELS_DIR = _predictor.MODELS_DIR


def available() -> list[str]:
    """Names of the committed models in :data:`MODELS_DIR` (empty if the folder is absent)."""
    return _predictor.available(MODELS_DIR)


def load(name_or_path: str | os.PathLike[str], *, intra_threads: int = 1) -> Predictor:
    """Load a predictor: a committed model by name (``python/humomo/models_onnx/<name>.onnx``,
    see :func:`available`) or any ``.onnx`` file by path. FileNotFoundError when it does not
    exist, ValueError when the file is not a predictor model, ImportError without onnxruntime."""
    return _predictor.load(name_or_path, intra_threads=intra_threads, models_dir=MODELS_DIR)
