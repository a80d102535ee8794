"""Typed stub of the Rust extension ``humomo._core``.

Sequences are arrays of shape ``(frames, features)``, float32 or float64 (other
integer/float dtypes are converted), C- or F-ordered. Results are float64.
Errors: ``ValueError`` for bad shapes, empty sequences, NaN/inf, ``gamma <= 0``
or a negative band; ``TypeError`` for non-numeric input; ``MemoryError`` (with the
bytes needed) when a result or work matrix would exceed the memory budget, before
anything is allocated. Messages name the argument (``x``, ``ys[3]``, ``gamma``, ...).
DTW values (``dtw``, ``dtw_batch``, ``dtw_cdist``) need O(m) memory; ``dtw_path`` and
the soft-DTW family need the n x m matrix.
"""

from collections.abc import Sequence
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

_Seq = npt.ArrayLike
_Seqs = Sequence[npt.ArrayLike] | npt.NDArray[np.floating]
_F64_1 = np.ndarray[tuple[int], np.dtype[np.float64]]
_F64_2 = np.ndarray[tuple[int, int], np.dtype[np.float64]]
_I64_2 = np.ndarray[tuple[int, int], np.dtype[np.int64]]

__version__: str
EXAMPLE_MOTIONS: list[str]
EXAMPLE_JOINTS: list[str]

def cli_main(argv: list[str], prog: str = "humomo") -> int | tuple[str, list[str]]:
    """Run the ``humomo`` command line (the Rust parser). Returns the exit status, or
    ``(command, args)`` for a subcommand the Python package runs (demo, plot, train, eval)."""

def set_memory_limit(nbytes: int | None) -> None:
    """Memory budget of kernels and parsers in bytes (None: ``HUMOMO_MAX_MEMORY`` or the
    memory available). Larger requests raise ``MemoryError`` before allocating."""

def memory_limit() -> int | None:
    """The memory budget now, in bytes (None when the system does not report it)."""

def dtw(x: _Seq, y: _Seq, *, band: int | None = None) -> float:
    """Exact DTW cost (squared Euclidean local cost, no square root).

    Equals ``tslearn.metrics.dtw(x, y) ** 2``. ``band=r`` is a Sakoe-Chiba radius
    in tslearn's convention (|i - j| <= r, widened by |n - m|)."""

def dtw_path(x: _Seq, y: _Seq, *, band: int | None = None) -> tuple[float, _I64_2]:
    """Exact DTW cost and optimal path, an (L, 2) int64 array from (0, 0) to (n-1, m-1)."""

def dtw_batch(xs: _Seqs, ys: _Seqs, *, band: int | None = None) -> _F64_1:
    """DTW costs of the pairs (xs[k], ys[k]), multithreaded; shape (B,)."""

def dtw_cdist(xs: _Seqs, ys: _Seqs | None = None, *, band: int | None = None) -> _F64_2:
    """All-pairs DTW costs, shape (len(xs), len(ys)); ys=None fills the symmetric matrix once."""

def soft_dtw(x: _Seq, y: _Seq, *, gamma: float) -> float:
    """Soft-DTW value (Cuturi & Blondel 2017), equal to ``tslearn.metrics.soft_dtw``."""

def soft_dtw_grad(x: _Seq, y: _Seq, *, gamma: float) -> tuple[float, _F64_2]:
    """Soft-DTW value and its gradient with respect to x, shape (n, d)."""

def soft_dtw_alignment(x: _Seq, y: _Seq, *, gamma: float) -> tuple[float, _F64_2]:
    """Soft-DTW value and expected alignment E, shape (n, m)."""

def soft_dtw_divergence(x: _Seq, y: _Seq, *, gamma: float) -> float:
    """Soft-DTW divergence D(x, y) - (D(x, x) + D(y, y)) / 2 (>= 0, = 0 at x = y)."""

def soft_dtw_divergence_grad(x: _Seq, y: _Seq, *, gamma: float) -> tuple[float, _F64_2]:
    """Soft-DTW divergence and its gradient with respect to x, shape (n, d)."""

def soft_dtw_batch(
    xs: _Seqs,
    ys: _Seqs,
    *,
    gamma: float,
    divergence: bool = False,
    grad: bool | Literal["x", "y", "both"] = True,
) -> tuple[_F64_1, list[_F64_2] | None, list[_F64_2] | None]:
    """Batched soft-DTW (or divergence) over pairs of variable-length sequences, multithreaded.

    Returns (values (B,), grads_x, grads_y). grad=True or "both" computes both gradient
    lists; "x" or "y" only that side (the other is None); False neither."""

def soft_dtw_batch_padded(
    x: np.ndarray,
    y: np.ndarray,
    x_lengths: Sequence[int],
    y_lengths: Sequence[int],
    *,
    gamma: float,
    divergence: bool = False,
    grad: bool | Literal["x", "y", "both"] = True,
) -> tuple[_F64_1, np.ndarray | None, np.ndarray | None]:
    """Soft-DTW over padded float64 batches x (B, N, d), y (B, M, d); pair k is
    x[k, :x_lengths[k]] vs y[k, :y_lengths[k]]. Returns (values (B,), grad_x (B, N, d),
    grad_y (B, M, d)), zero beyond each length; a side not asked for is None."""

def dct_matrix(n: int) -> _F64_2:
    """Orthonormal DCT-II matrix (n, n); its transpose is its inverse."""

def example_motion(name: str, *, frames: int = 100, fps: float = 25.0, tempo: float = 1.0) -> _F64_2:
    """A built-in *synthetic* example motion ('walk', 'squat', 'wave'): (frames, 45) positions in mm
    of the 15 joints in EXAMPLE_JOINTS (x, y, z each)."""

def forward_kinematics(expmap: _Seq, *, skeleton: Literal["h36m", "cmu"]) -> np.ndarray[tuple[int, int, int], np.dtype[np.float64]]:
    """Forward kinematics of exp-map rows (T, 3 + 3J): root-centred positions (T, J, 3), float64.

    skeleton="h36m": J = 32, mm; skeleton="cmu": J = 38, ASF units x 70 (~mm). Axes (x, z, y)."""

# --- keyposes and k-means (crates/humomo-py/src/cluster.rs) ---------------------

_Ints = Sequence[int] | npt.NDArray[np.integer]
_I64_1 = np.ndarray[tuple[int], np.dtype[np.int64]]

def keyposes(seq: _Seq, *, threshold: float) -> _I64_1:
    """Keyposes by recursive linear-interpolation error: frame indices (strictly increasing,
    with 0 and T-1; [0] for one frame) such that linear interpolation between them is within
    ``threshold`` (Euclidean norm of the whole pose vector) of every frame. A frame is split
    off when its distance is strictly greater than ``threshold`` (finite, >= 0)."""

def keyposes_batch(seqs: _Seqs, *, threshold: float) -> list[_I64_1]:
    """``keyposes`` of every sequence, multithreaded; one int64 array per sequence."""

def interpolate(values: _Seq, indices: _Ints, length: int) -> _F64_2:
    """Linear reconstruction (length, d): ``values[k]`` is the pose at frame ``indices[k]``;
    indices strictly increasing from 0 to length - 1. Inverse of ``keyposes`` within the threshold."""

def prune_keyposes(indices: _Ints, labels: _Ints) -> _I64_1:
    """Positions (into the input arrays) of the keyposes kept: an interior keypose is dropped
    when its label equals both original neighbours' labels, or when its location is not
    strictly after the last kept one (and before the last); the first and last are always kept."""

def kmeans(
    points: _Seq, k: int, *, seed: int | None = 0, n_init: int = 5, max_iter: int = 300
) -> tuple[_F64_2, _I64_1, float]:
    """k-means of the rows of points (N, d): greedy k-means++ seeding (2 + floor(ln k)
    candidates a step, as scikit-learn), Lloyd iterations until the labels settle or the total
    squared centre shift is <= 1e-4 * mean feature variance, best of ``n_init`` by inertia;
    the winner is then refined by Hartigan moves (a point changes cluster whenever that
    lowers the inertia exactly) and Lloyd again, so labels are nearest centres and centres
    are means. Multithreaded, deterministic for a seed in [0, 2**64). Returns (centers (k, d) float64,
    labels (N,) int64, inertia)."""

def assign(points: _Seq, centers: _Seq) -> tuple[_I64_1, _F64_1]:
    """Nearest centre of every point (ties: lowest index) and its squared Euclidean distance:
    (labels (N,) int64, squared distances (N,) float64), multithreaded."""

def load_bvh(path: str) -> dict[str, object]:
    """Parse a BVH file and run its FK: names, parents, offsets, end_sites, channels, frame_time,
    motion (T, C) and positions (T, J, 3) in file units. Malformed files raise ValueError
    naming file and line; a missing file FileNotFoundError."""

# Active motion capture (humomo-capture); see humomo.activemocap.
ACTIVEMOCAP_BONES: list[tuple[int, int]]
def activemocap_simulate(
    motion: npt.ArrayLike, *, fps: float, mode: str, policy: str, seed: int, steps: int,
    pixel_noise: float | None = ..., lift_noise: float | None = ..., pixel_bias: float = ..., lift_bias: float = ...,
    hessian: str = ..., part: str = ...,
    weights: tuple[float, float, float, float] | None = ..., decision_weights: tuple[float, float, float, float] | None = ...,
    flight_model: bool = ..., record_scores: bool = ..., smoothness: str = ..., lift_debias: bool = ...,
    solver: str = ...,
) -> dict[str, object]: ...
def activemocap_bvh(path: str) -> tuple[npt.NDArray[np.float64], float]: ...
def activemocap_energy(
    x: npt.ArrayLike, *, rotations: npt.ArrayLike, centres: npt.ArrayLike, keypoints: npt.ArrayLike, lifts: npt.ArrayLike,
    bones: npt.ArrayLike, weights: tuple[float, float, float, float], intrinsics: tuple[float, float, float, float, float],
    hessian: str = ...,
) -> tuple[float, npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
def activemocap_decide(
    x0: npt.ArrayLike, *, rotations: npt.ArrayLike, centres: npt.ArrayLike, keypoints: npt.ArrayLike, lifts: npt.ArrayLike,
    bones: npt.ArrayLike, candidate_rotations: npt.ArrayLike, candidate_centres: npt.ArrayLike,
    intrinsics: tuple[float, float, float, float, float], weights: tuple[float, float, float, float],
    decision_weights: tuple[float, float, float, float], future: int = ..., hessian: str = ..., part: str = ...,
    repeat: int = ...,
) -> dict[str, object]: ...

# ONNX motion predictors run by ONNX Runtime from Rust (humomo-infer); see humomo.predict.
def onnxruntime_library(path: str | None = None) -> str:
    """Load ONNX Runtime once (``path``, else ORT_DYLIB_PATH, else this interpreter's
    onnxruntime package, the virtualenvs, python3 on PATH) and return the library file.
    ImportError when none is found."""

class OnnxPredictor:
    """ONNX predictor: input ``past`` (B, T_in, J*3), output ``future`` (B, T_out, J*3), mm."""
    def __init__(self, path: str, *, intra_threads: int = 1) -> None: ...
    @property
    def name(self) -> str: ...
    @property
    def input_frames(self) -> int: ...
    @property
    def output_frames(self) -> int: ...
    @property
    def joints(self) -> int: ...
    @property
    def path(self) -> str: ...
    @property
    def intra_threads(self) -> int: ...
    @property
    def metadata(self) -> dict[str, str]: ...
    def predict(self, past: npt.ArrayLike, horizon: int) -> npt.NDArray[np.float32]:
        """(T, J, 3) or (B, T, J, 3) mm -> float32 (horizon, J, 3) or (B, horizon, J, 3);
        GIL released while the model runs."""

class OnnxFeedback:
    """Exercise-feedback model (humomo.export.export_feedback_onnx): input ``coef`` (B, 3J, K),
    outputs ``log_probs``, ``delta``, ``feedback``; the time DCT is done in Rust."""
    def __init__(self, path: str, *, intra_threads: int = 1) -> None: ...
    @property
    def name(self) -> str: ...
    @property
    def joints(self) -> int: ...
    @property
    def class_names(self) -> list[str]: ...
    @property
    def dct_n(self) -> int: ...
    @property
    def min_frames(self) -> int: ...
    @property
    def fps(self) -> float: ...
    @property
    def skeleton(self) -> str: ...
    @property
    def path(self) -> str: ...
    @property
    def metadata(self) -> dict[str, str]: ...
    def assess(self, positions: npt.ArrayLike) -> tuple[npt.NDArray[np.float32], int, int, npt.NDArray[np.float32]]:
        """One preprocessed repetition (T, J, 3) mm -> (log_probs (C,), predicted, fed,
        corrected (T, J, 3) mm); GIL released while the model runs."""

class OnnxKeyposeSampler:
    """Keypose long-term model (humomo.export.export_kp_gru_onnx, ``humomo.task`` =
    ``keypose-sampler``): the tokens of a past and many sampled futures, run from Rust."""
    def __init__(self, path: str, *, intra_threads: int = 1) -> None: ...
    @property
    def info(self) -> dict[str, Any]:
        """name, dataset, clusters, hidden, layers, dims, joints, skeleton_joints, fps,
        threshold, tokens (keyposes / naive / naive-pruned / every-pose, Table 5.6), token_step
        (naive schemes only), token_temperature, observed, duration_frames, synth_frames."""
    @property
    def centres(self) -> npt.NDArray[np.float64]: ...
    @property
    def path(self) -> str: ...
    @property
    def metadata(self) -> dict[str, str]: ...
    def observe(self, past: npt.ArrayLike) -> dict[str, Any]:
        """Tokens of ``past`` (T, F) mm: labels, durations, frames, distributions (obs, K),
        last_pose (D,), padded."""
    def sample(self, past: npt.ArrayLike, *, n: int, frames: int, temperature: float, seed: int) -> dict[str, Any]:
        """``n`` futures of ``frames`` frames after ``past``: poses (n, frames, D) float32 mm,
        labels / classes / durations / uniforms per sample, observed tokens; GIL released."""

class OnnxKeyposeRefiner:
    """GCN refiner of keypose futures (humomo.export.export_kp_refiner_onnx, ``humomo.task`` =
    ``keypose-refiner``), run from Rust in windows of ``frames - 1`` future frames."""
    def __init__(self, path: str, *, intra_threads: int = 1) -> None: ...
    @property
    def info(self) -> dict[str, Any]:
        """name, dataset, frames (the window, start pose included), dims."""
    @property
    def path(self) -> str: ...
    @property
    def metadata(self) -> dict[str, str]: ...
    def refine(self, poses: npt.NDArray[np.float32], last_pose: npt.NDArray[np.float64]) -> npt.NDArray[np.float32]:
        """Refined copy of ``poses (n, frames, D)`` float32 mm, the frames after ``last_pose (D,)``;
        GIL released."""
