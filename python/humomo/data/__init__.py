"""Motion data: loaders with integrity reports, returning joint positions in mm.

- :func:`load_h36m`: Human3.6M exp-map release (npz or text), ``(T, 32, 3)`` at 25 fps,
  with ``mode="as released"`` (default) or ``"clean"`` (drops training copies of test data).
- :func:`load_cmu`: CMU-Mocap exp-map release (npz or text), ``(T, 38, 3)`` at 120 Hz / step.

- :func:`load_bvh`: a BVH file (hierarchy, channels, positions in file units).
- :func:`load_uiprmd`: UI-PRMD exercise repetitions (Kinect joints or Vicon markers, mm, labels
  correct/incorrect); :func:`preprocess_repetition` is the exercise-feedback preprocessing;
  :func:`pair_repetitions` pairs incorrect with correct repetitions by soft-DTW.
- :func:`load_ec3d`: EC3D's ``data_3D.pickle`` through a restricted unpickler.

The first two return a :class:`MotionSet` (a mapping with ``report()`` and ``summary_table()``).
"""

from ._motionset import MotionSet, SequenceInfo
from .activemocap import ACTIVEMOCAP_MOTIONS, CaptureMotion, activemocap_motion
from .bvh import BvhMotion, load_bvh
from ._text import read_expmap_text
from .cmu import load_cmu
from .ec3d import Ec3dKey, Ec3dSequence, Ec3dSet, SafeUnpickler, UnsafePickleError, load_ec3d
from .h36m import DataIntegrityWarning, load_h36m
from .pairing import Pair, Pairing, pair_repetitions, pair_sequences
from .protocols import (
    PROTOCOLS,
    ProtocolSpec,
    Window,
    WindowSet,
    all_windows,
    cmu_windows,
    longterm_windows,
    srnn_windows,
    test_windows,
    windows_256,
)
from .skeletons import (
    COMMON_JOINTS,
    KINECT_JOINTS,
    SKELETONS,
    Skeleton,
    ec3d_to_common,
    kinect_to_common,
    preprocess_repetition,
)
from .uiprmd import MOVEMENTS as UIPRMD_MOVEMENTS
from .uiprmd import RepKey, Repetition, UiprmdSet, load_uiprmd, read_kinect_repetition, read_uiprmd_text

__all__ = [
    "ACTIVEMOCAP_MOTIONS",
    "CaptureMotion",
    "activemocap_motion",
    "BvhMotion",
    "DataIntegrityWarning",
    "MotionSet",
    "PROTOCOLS",
    "ProtocolSpec",
    "SequenceInfo",
    "Window",
    "WindowSet",
    "all_windows",
    "cmu_windows",
    "load_bvh",
    "load_cmu",
    "load_h36m",
    "longterm_windows",
    "read_expmap_text",
    "srnn_windows",
    "test_windows",
    "windows_256",
    # exercise feedback (UI-PRMD, EC3D)
    "COMMON_JOINTS",
    "Ec3dKey",
    "Ec3dSequence",
    "Ec3dSet",
    "KINECT_JOINTS",
    "Pair",
    "Pairing",
    "RepKey",
    "Repetition",
    "SKELETONS",
    "SafeUnpickler",
    "Skeleton",
    "UIPRMD_MOVEMENTS",
    "UiprmdSet",
    "UnsafePickleError",
    "ec3d_to_common",
    "kinect_to_common",
    "load_ec3d",
    "load_uiprmd",
    "pair_repetitions",
    "pair_sequences",
    "preprocess_repetition",
    "read_kinect_repetition",
    "read_uiprmd_text",
]
