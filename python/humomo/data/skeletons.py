"""Exercise skeletons, the UI-PRMD Kinect <-> EC3D joint map, and the one preprocessing step.

Two skeletons are known here (:data:`SKELETONS`):

- ``"kinect"``: the 22 joints of UI-PRMD's Kinect recordings (:data:`KINECT_JOINTS`, BVH-style:
  joint X sits at the proximal end of segment X; root ``Waist``).
- ``"common"``: the 17 joints that UI-PRMD's Kinect set and EC3D's OpenPose BODY_25 set share
  (:data:`COMMON_JOINTS`, in BODY_25 order, root ``MidHip``). One model code serves both
  datasets on this set: :func:`kinect_to_common` and :func:`ec3d_to_common` produce it.

Joint map (Kinect index -> common joint; "~" marks an approximation):

=============  ==========================  =============  =========================
common         Kinect                      common         Kinect
=============  ==========================  =============  =========================
Nose           ~ mean(Head, Head tip)      MidHip         Waist
Neck           Neck                        RHip, LHip     Right/Left upper leg
RShoulder      Right upper arm             RKnee, LKnee   Right/Left lower leg
RElbow         Right forearm               RAnkle, LAnkle Right/Left foot
RWrist         Right hand                  RBigToe        ~ Right leg toes (end site)
LShoulder      Left upper arm              LBigToe        ~ Left leg toes (end site)
LElbow         Left forearm
LWrist         Left hand
=============  ==========================  =============  =========================

Unmatched: Kinect ``Spine``, ``Chest`` (0.7 cm below ``Neck``), ``Left collar``, ``Right collar``
have no BODY_25 analogue; ``Head`` and ``Head tip`` only enter through the approximate ``Nose``
(the centre of the head, a few cm behind a real nose). BODY_25 ``LHeel``/``RHeel`` (used by the
EC3D model, which keeps 19 joints), ``LSmallToe``/``RSmallToe``, the eyes and the ears have no
Kinect analogue and are dropped.

Preprocessing (:func:`preprocess_repetition`), shared by the model and the user-facing tool:
input ``(T, J, 3)`` (or ``(T, 3J)``, x y z per joint) positions in any metric unit, a frame
whose vertical is ``up`` (UI-PRMD Kinect: ``+y``). Output ``(T, J, 3)`` float64 in **mm**, in the
frame **y up, +x the subject's left, +z the subject's forward** (right-handed), with:

1. the root (``Waist`` / ``MidHip``) at exactly 0 in every frame;
2. one rotation about the vertical for the whole repetition, so that the mean horizontal
   left-minus-right hip vector points along +x (the subject faces +z); the shoulders are the
   fallback when the hips are degenerate. Motion within the repetition (a trunk twist) is kept;
3. a temporal median filter (``median_window`` frames, default 5; removes UI-PRMD's 1-3-frame
   Kinect tracking spikes; 1 switches it off), per coordinate in this facing-normalised frame, so
   that the result does not depend on the camera's position or heading;
4. every bone set to the skeleton's template length (:attr:`Skeleton.template`, mm) along its
   measured direction, rebuilt outwards from the root, then a second (small) turn about the
   vertical so that step 2 holds exactly for the rescaled skeleton.

The output therefore does not depend on where the subject stood, which way the camera looked
about the vertical, or the input's unit (bones are rescaled to mm).
A check then requires the toes to lie ahead of the ankles (+z) over the repetition; otherwise
left and right are swapped or the input frame is left-handed, and a ``ValueError`` says so.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

#: UI-PRMD Kinect joints (the order of the release's 66 columns / 3).
KINECT_JOINTS: tuple[str, ...] = (
    "Waist", "Spine", "Chest", "Neck", "Head", "Head tip",
    "Left collar", "Left upper arm", "Left forearm", "Left hand",
    "Right collar", "Right upper arm", "Right forearm", "Right hand",
    "Left upper leg", "Left lower leg", "Left foot", "Left leg toes",
    "Right upper leg", "Right lower leg", "Right foot", "Right leg toes",
)  # fmt: skip
#: Parent of each Kinect joint (-1: root).
KINECT_PARENTS: tuple[int, ...] = (-1, 0, 1, 2, 3, 4, 2, 6, 7, 8, 2, 10, 11, 12, 0, 14, 15, 16, 0, 18, 19, 20)

#: OpenPose BODY_25, the joint order of EC3D's ``data_3D.pickle``.
BODY25_JOINTS: tuple[str, ...] = (
    "Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist", "MidHip",
    "RHip", "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle", "REye", "LEye", "REar", "LEar",
    "LBigToe", "LSmallToe", "LHeel", "RBigToe", "RSmallToe", "RHeel",
)  # fmt: skip
#: The 19 BODY_25 joints the EC3D model uses (``list(range(15)) + [19, 21, 22, 24]``).
EC3D_USED: tuple[int, ...] = tuple(range(15)) + (19, 21, 22, 24)

#: The joints UI-PRMD Kinect and EC3D share, in BODY_25 order.
COMMON_JOINTS: tuple[str, ...] = (
    "Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist", "MidHip",
    "RHip", "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle", "LBigToe", "RBigToe",
)  # fmt: skip
#: Parents in the common set (EC3D's bone list restricted to these joints).
COMMON_PARENTS: tuple[int, ...] = (1, 8, 1, 2, 3, 1, 5, 6, -1, 8, 9, 10, 8, 12, 13, 14, 11)
#: For each common joint, the Kinect joints whose mean it is.
KINECT_TO_COMMON: tuple[tuple[int, ...], ...] = (
    (4, 5), (3,), (11,), (12,), (13,), (7,), (8,), (9,), (0,),
    (18,), (19,), (20,), (14,), (15,), (16,), (17,), (21,),
)  # fmt: skip
#: For each common joint, its BODY_25 index.
BODY25_TO_COMMON: tuple[int, ...] = tuple(BODY25_JOINTS.index(n) for n in COMMON_JOINTS)
#: Kinect joints with no common analogue (Head and Head tip only enter through Nose).
KINECT_UNMATCHED: tuple[str, ...] = ("Spine", "Chest", "Left collar", "Right collar")
#: BODY_25 joints with no Kinect analogue.
BODY25_UNMATCHED: tuple[str, ...] = ("REye", "LEye", "REar", "LEar", "LSmallToe", "LHeel", "RSmallToe", "RHeel")

#: Shortest repetition accepted (0.33 s at UI-PRMD's 30 Hz; the release's shortest is 28 frames).
MIN_FRAMES = 10

# Template bone lengths (mm), bone = joint -> its parent, 0 for the root. Computed by
# compute_template() on all 2000 UI-PRMD Kinect repetitions (load_uiprmd(...) as loaded, no
# preprocessing): per repetition the median length over frames, then the median over
# repetitions, then left and right averaged, rounded to 0.1 mm. It uses no labels; it does use
# every subject, so every cross-subject fold sees the same 21 (16) numbers. tests/test_uiprmd.py
# recomputes both tuples from the data and checks them.
_KINECT_TEMPLATE: tuple[float, ...] = (
    0.0, 298.4, 219.5, 7.2, 64.7, 152.7, 16.8, 151.0, 252.5, 237.9, 16.8,
    151.0, 252.5, 237.9, 81.9, 361.4, 373.3, 114.1, 81.9, 361.4, 373.3, 114.1,
)  # fmt: skip
_COMMON_TEMPLATE: tuple[float, ...] = (
    139.4, 525.3, 169.0, 252.5, 237.9, 169.0, 252.5, 237.9, 0.0,
    81.9, 361.4, 373.3, 81.9, 361.4, 373.3, 114.1, 114.1,
)  # fmt: skip


@dataclass(frozen=True)
class Skeleton:
    """A joint tree with a template: names, parents, the joints that define facing, bone lengths.

    ``template[j]`` is the length in mm of the bone from joint ``j`` to its parent (0 for the root).
    """

    name: str
    joints: tuple[str, ...]
    parents: tuple[int, ...]
    left_hip: int
    right_hip: int
    left_shoulder: int
    right_shoulder: int
    left_toe: int
    right_toe: int
    left_ankle: int
    right_ankle: int
    template: tuple[float, ...]

    @property
    def root(self) -> int:
        return self.parents.index(-1)

    @cached_property
    def order(self) -> tuple[int, ...]:
        """Joints in breadth-first order from the root (every parent before its children)."""
        out = [self.root]
        for j in out:
            out.extend(k for k, p in enumerate(self.parents) if p == j)
        return tuple(out)

    @property
    def bones(self) -> tuple[tuple[int, int], ...]:
        """(parent, child) pairs."""
        return tuple((p, j) for j, p in enumerate(self.parents) if p >= 0)

    def mirror_pairs(self) -> tuple[tuple[int, int], ...]:
        """(left, right) joint pairs, by name ("Left x"/"Right x" or "Lx"/"Rx")."""
        pairs = []
        for i, n in enumerate(self.joints):
            for lp, rp in (("Left ", "Right "), ("L", "R")):
                if n.startswith(lp) and (rp + n[len(lp):]) in self.joints:
                    pairs.append((i, self.joints.index(rp + n[len(lp):])))
                    break
        return tuple(pairs)


def _skeleton(name, joints, parents, hips, shoulders, toes, ankles, template) -> Skeleton:
    return Skeleton(
        name, joints, parents, joints.index(hips[0]), joints.index(hips[1]), joints.index(shoulders[0]),
        joints.index(shoulders[1]), joints.index(toes[0]), joints.index(toes[1]), joints.index(ankles[0]),
        joints.index(ankles[1]), template,
    )  # fmt: skip


KINECT_SKELETON = _skeleton(
    "kinect", KINECT_JOINTS, KINECT_PARENTS, ("Left upper leg", "Right upper leg"),
    ("Left upper arm", "Right upper arm"), ("Left leg toes", "Right leg toes"), ("Left foot", "Right foot"),
    _KINECT_TEMPLATE,
)  # fmt: skip
COMMON_SKELETON = _skeleton(
    "common", COMMON_JOINTS, COMMON_PARENTS, ("LHip", "RHip"), ("LShoulder", "RShoulder"),
    ("LBigToe", "RBigToe"), ("LAnkle", "RAnkle"), _COMMON_TEMPLATE,
)  # fmt: skip
#: The skeletons :func:`preprocess_repetition` knows, by name.
SKELETONS: dict[str, Skeleton] = {"kinect": KINECT_SKELETON, "common": COMMON_SKELETON}

_AXES = {"+x": (0, 1.0), "-x": (0, -1.0), "+y": (1, 1.0), "-y": (1, -1.0), "+z": (2, 1.0), "-z": (2, -1.0)}


def get_skeleton(skeleton: str | Skeleton) -> Skeleton:
    """The :class:`Skeleton` called ``skeleton`` (or ``skeleton`` itself)."""
    if isinstance(skeleton, Skeleton):
        return skeleton
    try:
        return SKELETONS[skeleton]
    except (KeyError, TypeError):
        raise ValueError(f"skeleton: expected one of {sorted(SKELETONS)}, got {skeleton!r}") from None


def as_positions(positions, joints: int, *, what: str = "positions", min_frames: int = 1) -> np.ndarray:
    """``positions`` as a finite float64 ``(T, joints, 3)`` array (``(T, 3 joints)`` is reshaped,
    x y z per joint). ``ValueError`` names the shape, or the first frame and joint holding a
    NaN/inf; ``TypeError`` for non-numeric input."""
    try:
        a = np.asarray(positions)
    except (TypeError, ValueError) as e:
        raise TypeError(f"{what}: not a numeric array ({e})") from None
    if a.dtype.kind not in "iuf":
        raise TypeError(f"{what}: expected a numeric array, got dtype {a.dtype}")
    a = a.astype(np.float64, copy=False)
    if a.ndim == 2 and a.shape[1] == 3 * joints:
        a = a.reshape(a.shape[0], joints, 3)
    if a.ndim != 3 or a.shape[1:] != (joints, 3):
        raise ValueError(f"{what}: expected shape (frames, {joints}, 3) or (frames, {3 * joints}), got {a.shape}")
    if a.shape[0] < min_frames:
        raise ValueError(f"{what}: {a.shape[0]} frames; a repetition needs at least {min_frames}")
    bad = ~np.isfinite(a)
    if bad.any():
        t, j, _ = np.argwhere(bad)[0]
        raise ValueError(f"{what}: NaN or infinite value at frame {t}, joint {j} ({int(bad.any(axis=2).sum())} joint-frames in all)")
    return a


def kinect_to_common(positions) -> np.ndarray:
    """UI-PRMD Kinect ``(T, 22, 3)`` -> the common set ``(T, 17, 3)`` (same units and frame)."""
    p = as_positions(positions, len(KINECT_JOINTS))
    return np.stack([p[:, list(src)].mean(axis=1) for src in KINECT_TO_COMMON], axis=1)


def ec3d_to_common(positions) -> np.ndarray:
    """EC3D joints -> the common set ``(T, 17, 3)``: ``(T, 25, 3)`` in BODY_25 order, or the
    model's ``(T, 19, 3)`` (:data:`EC3D_USED` order). Frame and units unchanged (EC3D's axes
    are not documented here; give the vertical to :func:`preprocess_repetition` as ``up``)."""
    a = np.asarray(positions)
    if a.ndim == 3 and a.shape[1] == len(EC3D_USED):
        p = as_positions(a, len(EC3D_USED))
        return p[:, [EC3D_USED.index(b) for b in BODY25_TO_COMMON]]
    p = as_positions(a, len(BODY25_JOINTS))
    return p[:, list(BODY25_TO_COMMON)]


def bone_lengths(positions, skeleton: str | Skeleton = "kinect") -> np.ndarray:
    """Lengths ``(T, J)`` of the bone from each joint to its parent (0 for the root)."""
    sk = get_skeleton(skeleton)
    p = as_positions(positions, len(sk.joints))
    par = np.array([q if q >= 0 else j for j, q in enumerate(sk.parents)])
    return np.linalg.norm(p - p[:, par], axis=2)


def compute_template(sequences: Sequence[np.ndarray], skeleton: str | Skeleton = "kinect") -> tuple[float, ...]:
    """The template rule: for each bone, the median over ``sequences`` of each sequence's median
    length over its frames; left and right bones averaged; rounded to 0.1 (input units)."""
    sk = get_skeleton(skeleton)
    if not len(sequences):
        raise ValueError("sequences: empty")
    per_seq = np.stack([np.median(bone_lengths(s, sk), axis=0) for s in sequences])
    med = np.median(per_seq, axis=0)
    for left, right in sk.mirror_pairs():
        med[left] = med[right] = 0.5 * (med[left] + med[right])
    med[sk.root] = 0.0
    return tuple(round(float(v), 1) for v in med)


def median_filter(positions: np.ndarray, window: int) -> np.ndarray:
    """Median over ``window`` frames (odd), centred, edges padded with the first/last frame."""
    if window < 1 or window % 2 == 0:
        raise ValueError(f"median_window: expected an odd integer >= 1, got {window}")
    if window == 1:
        return positions.copy()
    h = window // 2
    padded = np.concatenate([np.repeat(positions[:1], h, 0), positions, np.repeat(positions[-1:], h, 0)])
    T = positions.shape[0]
    if window in (3, 5) and not np.isnan(positions).any():
        # Selection networks (exact: the median is one of the inputs), ~10x faster than a
        # partition of the strided window view; NaN would not propagate as np.partition's does.
        w = [padded[i:i + T] for i in range(window)]
        if window == 3:
            return _median3(*w)
        a, b, c, d, e = w
        return _median3(e, np.maximum(np.minimum(a, b), np.minimum(c, d)), np.minimum(np.maximum(a, b), np.maximum(c, d)))
    view = np.lib.stride_tricks.sliding_window_view(padded, window, axis=0)
    return np.partition(view, h, axis=-1)[..., h]  # the middle of an odd window: the median


def _median3(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    return np.maximum(np.minimum(x, y), np.minimum(np.maximum(x, y), z))


def _up_rotation(up: str) -> np.ndarray:
    """Proper rotation taking the ``up`` axis of the input to +y."""
    try:
        axis, sign = _AXES[up]
    except (KeyError, TypeError):
        raise ValueError(f"up: expected one of {sorted(_AXES)}, got {up!r}") from None
    if axis == 1:
        return np.diag([1.0, sign, sign])  # -y up: half turn about x
    if axis == 2:  # +-z up: quarter turn about x, z -> +y
        return np.array([[1.0, 0, 0], [0, 0, sign], [0, -sign, 0]])
    return np.array([[0, sign, 0], [-sign, 0, 0], [0, 0, 1.0]])  # +-x up: quarter turn about z


def _yaw(v: np.ndarray) -> np.ndarray:
    """Rotation about +y taking the horizontal vector (v_x, v_z) to +x."""
    a = np.arctan2(v[2], v[0])
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def _facing(p: np.ndarray, sk: Skeleton) -> np.ndarray:
    """The turn about +y that points the mean horizontal left-minus-right hip vector along +x
    (the shoulders when the hips give no horizontal direction)."""
    for a, b in ((sk.left_hip, sk.right_hip), (sk.left_shoulder, sk.right_shoulder)):
        v = (p[:, a] - p[:, b]).mean(axis=0)
        scale = float(np.linalg.norm(p[:, a] - p[:, b], axis=1).mean())
        if scale > 0 and np.hypot(v[0], v[2]) > 1e-3 * scale:
            return _yaw(v)
    raise ValueError("positions: no facing direction (the hip and shoulder axes are vertical or zero)")


@dataclass(frozen=True)
class Transform:
    """What :func:`preprocess_repetition` removed: ``out ~ (rotation @ (p - root).T).T`` with bones
    rescaled; ``root`` (T, 3) in input units and frame; ``rotation`` (3, 3), proper."""

    root: np.ndarray
    rotation: np.ndarray

    def undo(self, out: np.ndarray) -> np.ndarray:
        """Back to the input frame: ``rotation.T @ out + root`` (bone lengths stay the template's)."""
        return out @ self.rotation + self.root[:, None, :]


def preprocess_repetition(
    positions,
    skeleton: str | Skeleton = "kinect",
    *,
    up: str = "+y",
    median_window: int = 5,
    min_frames: int = MIN_FRAMES,
    return_transform: bool = False,
) -> np.ndarray | tuple[np.ndarray, Transform]:
    """The exercise-feedback preprocessing (see the module docstring for the conventions).

    ``positions``: ``(T, J, 3)`` or ``(T, 3J)`` joint positions of ``skeleton`` (``"kinect"``: 22
    joints, UI-PRMD as loaded, mm; ``"common"``: 17 joints from :func:`kinect_to_common` or
    :func:`ec3d_to_common`), ``up`` its vertical axis. Returns ``(T, J, 3)`` float64 mm: root at 0,
    bones of the template's lengths, y up, facing +z; with ``return_transform`` also the
    :class:`Transform` removed. ``ValueError`` for a wrong joint count, fewer than ``min_frames``
    frames, NaN/inf (naming frame and joint), a bone of zero length in every frame, a facing that
    cannot be found, or toes behind the ankles (left/right swapped or a left-handed frame)."""
    sk = get_skeleton(skeleton)
    if len(sk.template) != len(sk.joints):
        raise RuntimeError(f"skeleton {sk.name!r} has no template bone lengths")
    p = as_positions(positions, len(sk.joints), min_frames=max(int(min_frames), 1))
    window = int(median_window)
    if window < 1 or window % 2 == 0:
        raise ValueError(f"median_window: expected an odd integer >= 1, got {median_window}")
    r_up = _up_rotation(up)
    p = p @ r_up.T
    root = p[:, sk.root].copy()
    p = p - root[:, None, :]
    # Facing first, so that the (per-coordinate) median filter runs in a frame that does not depend
    # on where the camera stood; a second, small turn after the bone rescaling makes it exact.
    yaw1 = _facing(p, sk)
    p = median_filter(p @ yaw1.T, window)  # the root stays at 0 (the median of zeros)
    # Bones: template length along the measured direction, outwards from the root.
    child = np.array(sk.order[1:])
    parent = np.array([sk.parents[j] for j in child])
    d = p[:, child] - p[:, parent]  # (T, B, 3)
    n = np.linalg.norm(d, axis=2)
    ok = n > 1e-9 * max(1.0, float(np.abs(p).max()))
    for b in np.flatnonzero(~ok.all(axis=0)):
        if not ok[:, b].any():
            raise ValueError(f"positions: bone {sk.joints[parent[b]]} -> {sk.joints[child[b]]} has zero length in every frame")
        good = np.flatnonzero(ok[:, b])  # borrow the direction of the nearest frame where it is defined
        near = good[np.abs(np.arange(len(n))[:, None] - good[None, :]).argmin(axis=1)]
        d[:, b], n[:, b] = d[near, b], n[near, b]
    step = d * (np.asarray(sk.template)[child] / n)[:, :, None]
    out = np.zeros_like(p)
    for b, (j, par) in enumerate(zip(child, parent)):
        out[:, j] = out[:, par] + step[:, b]
    yaw2 = _facing(out, sk)
    out = out @ yaw2.T
    out[:, sk.root] = 0.0
    rot = yaw2 @ yaw1
    toes = out[:, [sk.left_toe, sk.right_toe], 2] - out[:, [sk.left_ankle, sk.right_ankle], 2]
    if np.median(toes) <= 0.0:
        raise ValueError(
            "positions: after facing normalisation the toes point backward (median "
            f"{np.median(toes):.1f} mm along +z): left and right are swapped, the frame is left-handed, "
            f"or {up!r} is not the vertical"
        )
    if return_transform:
        return out, Transform(root=root @ r_up, rotation=rot @ r_up)
    return out
