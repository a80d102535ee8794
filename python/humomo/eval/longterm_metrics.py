"""Long-term prediction metrics of the keypose chapter (thesis chapter 5, "Table 5.1-5.6 metrics").

PSKL (power-spectrum KL divergence of bone angles) and diversity, as the original code
``senakicir/keypose-prediction`` @ 844886e computes them (``shared/research/LONGTERM.md``
sections 1.3-1.5, ``ORIGINALS.md`` section 3 "Metrics"). MPJPE, the third metric of those
tables, is :func:`humomo.eval.metrics.mpjpe_32` / ``mpjpe_38``.

Sources in the original:

- ``utils/data_utils.py``: ``get_body_members`` (the 6 body chains), ``quaternion_between``,
  ``quat2expmap_tensor``, ``expmap2rotmat_tensor``, ``rotmat2euler_tensor``.
- ``utils/forward_kinematics.py``: ``get_body_graph`` and ``seq_to_angles_transformer``
  (per-bone angles) -> :func:`bone_angles`.
- ``utils/loss_funcs.py``: ``Loss_Function_Manager.compute_ent_metrics`` (the second conversion,
  the spectra, the KL) -> :func:`spectral_features`, :func:`power_spectrum`,
  :func:`pskl_features`, :func:`pskl`; ``save_best_ave_loss`` ("min" / "ave" over samples) ->
  :func:`pskl_samples`.
- ``utils/action_recognition/loss_funcs_ar.py``: ``compute_diversity`` (scipy ``pdist`` mean)
  -> :func:`diversity`.

Positions are full-skeleton FK positions in mm: ``(T, 32, 3)`` Human3.6M, ``(T, 38, 3)`` CMU
(dropped joints filled in, see :func:`humomo.eval.metrics.complete_pose`). humomo's FK orders
the axes ``(x, z, y)``; the original feeds its raw FK output ``(x, y, z)`` (``fkl_torch``, no
reorder). The swap is a reflection, which changes the signs in the cross products and so the
Euler angles: ``axes="xzy"`` (default) swaps the columns back before anything else (on S5
walking the PSKL moves by ~5 % without it).

Kept from the original, to reproduce its numbers: the double conversion (the transformer's
Euler angles read as exp-maps and converted again, :func:`reconvert_euler`), the ``+1e-8``
regularisers, ``quaternion_between``'s special cases, the mean (not sum) over frequency bins.
Changed: float64 instead of float32 bone vectors (PSKL agrees with the original to ~1e-7
relative on real sequences), errors instead of NaN, any T >= 2 (the original asserts T = 125),
and diversity refuses N < 2 (the original returns 0.0).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = [
    "BODY_MEMBERS",
    "DLOW_H36M_16",
    "angle_bones",
    "bone_expmaps",
    "bone_angles",
    "reconvert_euler",
    "spectral_features",
    "power_spectrum",
    "pskl_features",
    "pskl",
    "pskl_samples",
    "diversity",
    "apd",
]

#: ``get_body_members(dataset)`` of ``utils/data_utils.py``: name -> joint chain (full skeleton).
BODY_MEMBERS: dict[str, dict[str, tuple[int, ...]]] = {
    "h36m": {
        "left_arm": (13, 17, 18, 19), "right_arm": (13, 25, 26, 27), "head": (13, 14, 15),
        "torso": (0, 12, 13), "left_leg": (0, 6, 7, 8), "right_leg": (0, 1, 2, 3),
    },
    "cmu": {
        "left_arm": (20, 30, 31, 32), "right_arm": (20, 21, 22, 23), "head": (20, 17, 18),
        "torso": (0, 14, 20), "left_leg": (0, 8, 9, 10), "right_leg": (0, 2, 3, 4),
    },
}
_N_JOINTS = {"h36m": 32, "cmu": 38}
#: DLow's Human3.6M joints (``dataset_h36m.py`` kept_joints without the root 0), 32-joint indices.
DLOW_H36M_16: tuple[int, ...] = (1, 2, 3, 6, 7, 8, 12, 13, 14, 15, 17, 18, 19, 25, 26, 27)
_AXES = {"xzy": [0, 2, 1], "xyz": [0, 1, 2]}


# --- argument checks ---------------------------------------------------------------------------


def _dataset(dataset: Any) -> str:
    if not isinstance(dataset, str):
        raise TypeError(f"dataset: expected 'h36m' or 'cmu', got {type(dataset).__name__}")
    if dataset not in _N_JOINTS:
        raise ValueError(f"dataset: expected 'h36m' or 'cmu', got {dataset!r}")
    return dataset


def _numeric(name: str, x: npt.ArrayLike, ndim: int, what: str) -> np.ndarray:
    try:
        a = np.asarray(x)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name}: expected a numeric array {what}, got {type(x).__name__} ({e})") from None
    if a.dtype.kind not in "biuf":
        raise TypeError(f"{name}: expected a real numeric array {what}, got dtype {a.dtype}")
    if a.ndim != ndim:
        raise ValueError(f"{name}: expected {what}, got shape {a.shape}")
    if a.size == 0:
        raise ValueError(f"{name}: is empty (shape {a.shape})")
    a = a.astype(np.float64, copy=False)
    bad = ~np.isfinite(a)
    if bad.any():
        first = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(f"{name}: {int(bad.sum())} NaN or infinite values (first at index {first})")
    return a


def _frames(name: str, a: np.ndarray, axis: int) -> None:
    if a.shape[axis] < 2:
        raise ValueError(f"{name}: needs at least 2 frames, got {a.shape[axis]} (shape {a.shape})")


def _positions(name: str, x: npt.ArrayLike, dataset: str | None, *, batched: bool = False) -> np.ndarray:
    lead = "(N, T, J, 3)" if batched else "(T, J, 3)"
    if dataset is not None:
        lead = lead.replace("J", str(_N_JOINTS[dataset]))
    a = _numeric(name, x, 4 if batched else 3, f"positions of shape {lead}")
    if a.shape[-1] != 3:
        raise ValueError(f"{name}: expected positions of shape {lead}, got {a.shape}")
    if dataset is not None and a.shape[-2] != _N_JOINTS[dataset]:
        raise ValueError(
            f"{name}: {dataset} needs the full {_N_JOINTS[dataset]}-joint skeleton, got {a.shape[-2]} joints "
            f"(shape {a.shape}); fill in dropped joints with humomo.eval.complete_pose"
        )
    _frames(name, a, -3)
    return a


def _axes(axes: Any) -> list[int]:
    if not isinstance(axes, str) or axes not in _AXES:
        raise ValueError(f"axes: expected 'xzy' (humomo's FK) or 'xyz' (the original's FK), got {axes!r}")
    return _AXES[axes]


# --- bone angles (seq_to_angles_transformer) -----------------------------------------------------


def angle_bones(dataset: str = "h36m") -> tuple[tuple[int, int, int], ...]:
    """The ``(joint, parent, child)`` triplets of the original's angle features, in its order.

    Port of ``get_body_graph`` + ``seq_to_angles_transformer._get_angle_for_joint``: the chain
    edges of :data:`BODY_MEMBERS` form a tree rooted at joint 0 (children sorted); a depth-first
    walk emits, at each joint, one angle per child (all children first, then recursion into
    each). The root's children, measured against a fixed ``(1, 0, 0)``, come first and are
    dropped (``angles[fixed_angles:]``). Both datasets: 16 edges - 3 root edges = 13 triplets."""
    members = BODY_MEMBERS[_dataset(dataset)]
    graph: dict[int, set[int]] = {}
    for chain in members.values():
        for a, b in zip(chain[:-1], chain[1:]):
            graph.setdefault(a, set()).add(b)
            graph.setdefault(b, set())
    out: list[tuple[int, int, int]] = []

    def walk(joint: int, parent: int) -> None:
        kids = sorted(graph[joint])
        out.extend((joint, parent, c) for c in kids)
        for c in kids:
            walk(c, joint)

    walk(0, -1)
    return tuple(out[len(graph[0]):])


def _quaternion_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    # data_utils.quaternion_between, vectorised; (..., 3) x2 -> (..., 4) unit quaternions (w, x, y, z).
    w = np.sqrt(np.sum(u * u, -1, keepdims=True) * np.sum(v * v, -1, keepdims=True)) + np.sum(u * v, -1, keepdims=True)
    one, zero = np.ones_like(w), np.zeros_like(w)
    anti = np.concatenate([zero, -u[..., 2:3], u[..., 1:2], u[..., 0:1]], -1)
    q = np.where(w < 1e-4, anti, np.concatenate([w, np.cross(u, v)], -1))
    q = np.where(np.sum(v, -1, keepdims=True) == 0, np.concatenate([one, v], -1), q)
    q = np.where(np.sum(u, -1, keepdims=True) == 0, np.concatenate([one, u], -1), q)
    return q / np.sqrt(np.sum(q * q, -1, keepdims=True))


def _quat2expmap(q: np.ndarray) -> np.ndarray:
    # data_utils.quat2expmap_tensor (note the +1e-8 under the square root).
    sinhalf = np.sqrt(np.sum(q[..., 1:] ** 2, -1, keepdims=True) + 1e-8)
    r0 = q[..., 1:] / sinhalf
    theta = np.mod(2 * np.arctan2(sinhalf, q[..., :1]) + 2 * np.pi, 2 * np.pi)
    big = theta > np.pi
    return np.where(big, -r0, r0) * np.where(big, 2 * np.pi - theta, theta)


def _expmap2rotmat(r: np.ndarray) -> np.ndarray:
    # data_utils.expmap2rotmat_tensor: Rodrigues with theta = sqrt(|r|^2 + 1e-8).
    theta = np.sqrt(np.sum(r * r, -1, keepdims=True) + 1e-8)
    x, y, z = np.moveaxis(r / theta, -1, 0)
    o = np.zeros_like(x)
    k = np.stack([o, -z, y, z, o, -x, -y, x, o], -1).reshape(r.shape[:-1] + (3, 3))
    th = theta[..., None]
    return np.eye(3) + np.sin(th) * k + (1.0 - np.cos(th)) * (k @ k)


def _rotmat2euler(R: np.ndarray) -> np.ndarray:
    # data_utils.rotmat2euler_tensor (both np.where branches are evaluated, as in the original).
    r02 = R[..., 0, 2]
    c0, c1 = r02 == 1.0, r02 == -1.0
    cond = c0 | c1
    with np.errstate(divide="ignore", invalid="ignore"):
        e2 = np.where(cond, np.where(c1, np.pi / 2, -np.pi / 2), -np.arcsin(r02))
        c = np.cos(e2)
        e1 = np.where(cond, np.arctan2(R[..., 1, 2], r02), np.arctan2(R[..., 1, 2] / c, R[..., 2, 2] / c))
        e3 = np.where(cond, 0.0, np.arctan2(R[..., 0, 1] / c, R[..., 0, 0] / c))
    return np.stack([e1, e2, e3], -1)


def _bone_expmaps(p: np.ndarray, dataset: str) -> np.ndarray:
    # p: (..., J, 3) in the original's axis order -> (..., 13, 3)
    tri = np.array(angle_bones(dataset))
    joint = p[..., tri[:, 0], :]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
        return _quat2expmap(_quaternion_between(p[..., tri[:, 1], :] - joint, p[..., tri[:, 2], :] - joint))


def _finite(name: str, x: np.ndarray) -> np.ndarray:
    # The original silently yields NaN here; only float64 under/overflow of the bone products
    # (bones under ~1e-150 or over ~1e75 mm) can cause it.
    bad = ~np.isfinite(x)
    if bad.any():
        where = tuple(int(i) for i in np.argwhere(bad)[0][:-2])
        raise ValueError(f"{name}: degenerate bones make the bone angles non-finite (first at frame {where}); "
                         "bone lengths under- or overflow float64")
    return x


def _angles(name: str, p: np.ndarray, dataset: str, axes: str, *, second: bool) -> np.ndarray:
    # validated positions (..., J, 3) -> (..., 39): bone_angles (second=False) or spectral_features
    e = _rotmat2euler(_expmap2rotmat(_finite(name, _bone_expmaps(p[..., _axes(axes)], dataset))))
    if second:
        e = _rotmat2euler(_expmap2rotmat(e))
    return _finite(name, e).reshape(e.shape[:-2] + (-1,))


def bone_expmaps(positions: npt.ArrayLike, dataset: str = "h36m", *, axes: str = "xzy") -> np.ndarray:
    """First stage of :func:`bone_angles`: the exp-map ``(T, 13, 3)`` (radians) of the rotation
    taking each parent bone to its child bone (``quaternion_between`` -> ``quat2expmap_tensor``).

    Bones are measured from the joint: parent bone = ``p[parent] - p[joint]``, child bone =
    ``p[child] - p[joint]`` (``_get_angle_for_joint``), so a straight limb is an angle near pi.
    The norm is the angle between the two bones (invariant to a global rotation; the vector
    turns with it). ``axes``: see the module docstring."""
    ds = _dataset(dataset)
    p = _positions("positions", positions, ds)
    return _finite("positions", _bone_expmaps(p[..., _axes(axes)], ds))


def bone_angles(positions: npt.ArrayLike, dataset: str = "h36m", *, axes: str = "xzy") -> np.ndarray:
    """Per-frame angle features ``(T, F)`` of the original's ``seq_to_angles_transformer``.

    ``positions``: ``(T, 32, 3)`` (``"h36m"``) or ``(T, 38, 3)`` (``"cmu"``), mm, axis order
    ``axes``. F = 39 for both datasets: 16 chain edges (:data:`BODY_MEMBERS`), minus the 3 at the
    root, = 13 bones (:func:`angle_bones`) x 3 Euler angles, bone-major (``np.stack(angles,
    axis=1)`` then ``reshape``). Per bone: ``quaternion_between`` -> ``quat2expmap_tensor`` ->
    ``expmap2rotmat_tensor`` -> ``rotmat2euler_tensor`` (radians; e1, e3 in (-pi, pi], e2 in
    [-pi/2, pi/2]); the ``+1e-8`` regularisers and the special cases are kept, including
    ``quaternion_between``'s zero test on the *sum* of a bone's components and its
    ``(0, -u_z, u_y, u_x)`` "perpendicular" for antiparallel bones (``w < 1e-4``, in mm^2).

    The features are invariant to per-frame translation and to uniform positive scaling of a
    pose, not to a global rotation (the Euler angles of a rotated relative rotation change; only
    the angle between bones, :func:`bone_expmaps` norm, is invariant). The original computes the
    bone vectors in float32 (torch output) and the rest in float64; this is float64 throughout.
    Where the original would return NaN (bone products under/overflowing), this raises."""
    ds = _dataset(dataset)
    return _angles("positions", _positions("positions", positions, ds), ds, axes, second=False)


def reconvert_euler(angles: npt.ArrayLike) -> np.ndarray:
    """The second conversion of ``compute_ent_metrics``: ``rotmat2euler_tensor(expmap2rotmat_tensor(x))``.

    ``compute_ent_metrics`` names the transformer's output ``angle_expmaps`` and converts it
    "again": each Euler triplet is read as an exp-map (axis x angle), turned into a rotation
    matrix and back into Euler angles. To first order ``x -> -x`` (for a small exp-map ``r``,
    ``rotmat2euler(expmap2rotmat(r)) ~ -r``); for the large bone angles here it is a nonlinear,
    wrapping map. The same double conversion is in ``v0lta/Spectral-RNN mocap_experiments/util.py``.
    ``angles``: ``(..., 3k)`` (consecutive triplets); returns the same shape."""
    a = np.asarray(angles)
    if a.ndim < 1 or a.shape[-1] % 3 or a.shape[-1] == 0:
        raise ValueError(f"angles: expected (..., 3k) Euler triplets, got shape {a.shape}")
    a = _numeric("angles", a, a.ndim, "(..., 3k) Euler triplets")
    e = _rotmat2euler(_expmap2rotmat(a.reshape(a.shape[:-1] + (-1, 3))))
    return e.reshape(a.shape)


def spectral_features(positions: npt.ArrayLike, dataset: str = "h36m", *, axes: str = "xzy") -> np.ndarray:
    """What ``compute_ent_metrics`` Fourier-transforms: ``reconvert_euler(bone_angles(...))``, ``(T, 39)``."""
    ds = _dataset(dataset)
    return _angles("positions", _positions("positions", positions, ds), ds, axes, second=True)


# --- spectra and KL -------------------------------------------------------------------------------


def _spectrum(f: np.ndarray) -> np.ndarray:
    # f (..., T, F) -> (..., F, T), as compute_ent_metrics: full FFT, |.|^2 + 1e-8, / sum over T.
    ps = np.abs(np.fft.fft(f, axis=-2)) ** 2 + 1e-8
    ps /= ps.sum(axis=-2, keepdims=True)
    return np.swapaxes(ps, -1, -2)


def _kl(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    # mean over features and bins of p log(p / q): (..., F, T) -> (...)
    return np.mean(p * np.log(p / q), axis=(-2, -1))


def power_spectrum(features: npt.ArrayLike) -> np.ndarray:
    """Normalised power spectrum ``(F, T)`` of features ``(T, F)`` (``compute_ent_metrics``).

    Full ``np.fft.fft`` over the T frames (both symmetric halves, T bins), power ``|X_k|^2 +
    1e-8``, divided by its sum over the T bins, per feature: each row sums to 1."""
    f = _numeric("features", features, 2, "features of shape (T, F)")
    _frames("features", f, 0)
    return _spectrum(f)


def pskl_features(f_pred: npt.ArrayLike, f_gt: npt.ArrayLike) -> tuple[float, float]:
    """``(KL(pred||gt), KL(gt||pred))`` of two feature sequences ``(T, F)``: the spectral part of PSKL.

    KL = mean over the F features and the T frequency bins of ``p log(p / q)`` of the
    :func:`power_spectrum` rows (``np.mean(np.mean(..., axis=2), axis=1)`` in the original), so
    it is the per-feature KL divided by T. MotionGAN / Aksan et al. sum over frequency and use a
    batch-aggregated spectrum instead; these values are not comparable to theirs."""
    p = _numeric("f_pred", f_pred, 2, "features of shape (T, F)")
    g = _numeric("f_gt", f_gt, 2, "features of shape (T, F)")
    if p.shape != g.shape:
        raise ValueError(f"f_pred: shape {p.shape} does not match f_gt shape {g.shape}")
    _frames("f_pred", p, 0)
    sp, sg = _spectrum(p), _spectrum(g)
    return float(_kl(sp, sg)), float(_kl(sg, sp))


def pskl(pred: npt.ArrayLike, gt: npt.ArrayLike, dataset: str = "h36m", *, axes: str = "xzy") -> tuple[float, float]:
    """PSKL of one predicted sequence against its ground truth: ``(kl_pred_gt, kl_gt_pred)``.

    ``pred``, ``gt``: full-skeleton positions ``(T, J, 3)`` (J = 32 / 38), mm, the same T (the
    original asserts T = 125, 5 s at 25 fps). Features: :func:`spectral_features` (bone angles
    with the double conversion), then :func:`pskl_features`."""
    ds = _dataset(dataset)
    p = _positions("pred", pred, ds)
    g = _positions("gt", gt, ds)
    if p.shape != g.shape:
        raise ValueError(f"pred: shape {p.shape} does not match gt shape {g.shape}")
    sp, sg = _spectrum(_angles("pred", p, ds, axes, second=True)), _spectrum(_angles("gt", g, ds, axes, second=True))
    return float(_kl(sp, sg)), float(_kl(sg, sp))


def pskl_samples(
    samples: npt.ArrayLike, gt: npt.ArrayLike, dataset: str = "h36m", *, axes: str = "xzy"
) -> dict[str, Any]:
    """PSKL of N sampled futures ``(N, T, J, 3)`` against one ground truth ``(T, J, 3)``.

    As ``save_best_ave_loss``: ``"ave"`` = mean over the samples of each direction; ``"min"`` =
    both directions of the sample minimising ``0.5 * (KL1 + KL2)`` (first on ties, like
    ``torch.argmin``; the original compares float32 copies). The original then averages these
    per-window numbers over all test windows. Returns ``{"kl_pred_gt_ave", "kl_gt_pred_ave",
    "kl_pred_gt_min", "kl_gt_pred_min"}`` (floats), ``"min_index"`` (int) and the per-sample
    ``"kl_pred_gt"``, ``"kl_gt_pred"`` ``(N,)``."""
    ds = _dataset(dataset)
    s = _positions("samples", samples, ds, batched=True)
    g = _positions("gt", gt, ds)
    if s.shape[1:] != g.shape:
        raise ValueError(f"samples: per-sample shape {s.shape[1:]} does not match gt shape {g.shape}")
    sp = _spectrum(_angles("samples", s, ds, axes, second=True))
    sg = _spectrum(_angles("gt", g, ds, axes, second=True))[None]
    kl1, kl2 = _kl(sp, sg), _kl(sg, sp)
    best = int(np.argmin(0.5 * (kl1 + kl2)))
    return {
        "kl_pred_gt_ave": float(kl1.mean()), "kl_gt_pred_ave": float(kl2.mean()),
        "kl_pred_gt_min": float(kl1[best]), "kl_gt_pred_min": float(kl2[best]),
        "min_index": best, "kl_pred_gt": kl1, "kl_gt_pred": kl2,
    }


# --- diversity ------------------------------------------------------------------------------------


def _mean_pdist(x: np.ndarray) -> float:
    # exact mean Euclidean distance over the N(N-1)/2 pairs of rows; memory O(N * D)
    n = x.shape[0]
    total = 0.0
    for i in range(n - 1):
        d = x[i + 1:] - x[i]
        total += float(np.sqrt(np.einsum("ij,ij->i", d, d)).sum())
    return total / (n * (n - 1) / 2)


def diversity(samples: npt.ArrayLike, dataset: str | None = None) -> float:
    """Mean pairwise Euclidean distance between N sampled futures ``(N, T, J, 3)``.

    ``compute_diversity``: ``pdist(pred.reshape(N, -1)).mean()``; each sample is flattened to
    ``T * J * 3`` numbers (125 x 32 x 3 = 12 000 in mm for Human3.6M), so the value is in mm
    and grows with sqrt(T * J); the original averages it over test windows. ``dataset``, when
    given, checks the full-skeleton joint count (32 / 38). The original returns 0.0 for N = 1;
    here N < 2 is an error. Computed pair by pair (exact, memory N x T x J x 3)."""
    ds = None if dataset is None else _dataset(dataset)
    s = _positions("samples", samples, ds, batched=True)
    if s.shape[0] < 2:
        raise ValueError(f"samples: diversity needs at least 2 samples, got {s.shape[0]} (shape {s.shape})")
    return _mean_pdist(s.reshape(s.shape[0], -1))


def apd(samples: npt.ArrayLike, *, joints: tuple[int, ...] = DLOW_H36M_16, scale: float = 1e-3) -> float:
    """DLow-style APD: :func:`diversity` of root-relative ``joints`` in metres.

    ``samples``: Human3.6M ``(N, T, 32, 3)`` in mm. DLow (``motion_pred/utils/dataset_h36m.py``,
    ``compute_diversity``) subtracts joint 0, keeps the 16 joints :data:`DLOW_H36M_16` and takes
    the pdist mean of ``N x (T * 48)`` vectors in metres (its data are the VideoPose3D positions
    at 50 Hz with T = 100, not exp-map FK; only the formula is the same)."""
    s = _positions("samples", samples, "h36m", batched=True)
    if s.shape[0] < 2:
        raise ValueError(f"samples: APD needs at least 2 samples, got {s.shape[0]} (shape {s.shape})")
    idx = list(joints)
    if not idx or min(idx) < 0 or max(idx) > 31:
        raise ValueError(f"joints: expected indices into the 32 Human3.6M joints, got {joints!r}")
    if not np.isfinite(scale) or scale <= 0:
        raise ValueError(f"scale: expected a positive factor, got {scale!r}")
    rel = (s[:, :, idx, :] - s[:, :, :1, :]) * scale
    return _mean_pdist(rel.reshape(rel.shape[0], -1))
