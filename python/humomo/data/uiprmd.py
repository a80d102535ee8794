"""UI-PRMD (Vakanski et al., Data 3(1):2, 2018): loader, a strict text parser, Kinect FK.

10 movements (m01-m10, :data:`MOVEMENTS`) x 10 subjects (s01-s10) x 10 repetitions (episodes
e01-e10), each done correctly and in one instructed incorrect way, recorded by a Kinect (22
joints, 30 Hz) and a Vicon (39 Plug-in Gait markers, 100 Hz). Labels are binary: there is one
incorrect variant per movement and no mistake types, scores or frame-level annotations.

Sources :func:`load_uiprmd` reads:

- the npz files of ``shared/data/uiprmd``: ``uiprmd_kinect_joints.npz`` (all 2000 Kinect
  repetitions, joint positions in cm) and ``uiprmd_vicon_markers_m01m03m04_25hz.npz`` (Vicon for
  m01, m03, m04 only, every 4th frame = 25 Hz, mm, NaN where a marker was occluded);
- or the release's text files, ``m01_s01_e01_positions[_inc].txt`` (and ``.txt.gz``), anywhere
  under ``root`` (the release's ``Segmented Movements/Kinect/Positions`` layout or flat). Kinect
  positions files hold the waist position and then each joint's offset from its parent *in the
  parent's local frame*, so they need the matching ``_angles`` file (same folder or a sibling
  ``Angles`` folder) and :func:`kinect_fk`.

Everything is returned as float64 joint (or marker) positions in **mm**, in the device's frame:
Kinect right-handed, y up, +x the subject's left, +z toward the Kinect, floor at y ~ 0; Vicon z
up, subject facing about +x, left = +y. Kinect angles, when read from text, are degrees
(rx, ry, rz per joint, local to the parent). The npz copies hold no angles.
"""

from __future__ import annotations

import gzip
import json
import re
import warnings
import zipfile
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .. import _core
from ._text import regular_file
from .h36m import DataIntegrityWarning
from .skeletons import KINECT_JOINTS, KINECT_PARENTS

MOVEMENTS: tuple[str, ...] = (
    "Deep squat", "Hurdle step", "Inline lunge", "Side lunge", "Sit to stand",
    "Standing active straight leg raise", "Standing shoulder abduction", "Standing shoulder extension",
    "Standing shoulder internal-external rotation", "Standing shoulder scaption",
)  # fmt: skip
#: Vicon Plug-in Gait marker order of the 117 columns (inferred and checked geometrically by the
#: data's curator; the release does not document it).
VICON_MARKERS: tuple[str, ...] = (
    "LFHD", "RFHD", "LBHD", "RBHD", "C7", "T10", "CLAV", "STRN", "RBAK",
    "LSHO", "LUPA", "LELB", "LFRM", "LWRA", "LWRB", "LFIN",
    "RSHO", "RUPA", "RELB", "RFRM", "RWRA", "RWRB", "RFIN",
    "LASI", "RASI", "LPSI", "RPSI",
    "LTHI", "LKNE", "LTIB", "LANK", "LHEE", "LTOE",
    "RTHI", "RKNE", "RTIB", "RANK", "RHEE", "RTOE",
)  # fmt: skip
MODALITIES: tuple[str, ...] = ("kinect", "vicon")
SUBJECTS: tuple[int, ...] = tuple(range(1, 11))
EPISODES: tuple[int, ...] = tuple(range(1, 11))
KINECT_FPS = 30.0
VICON_FPS = 100.0
VICON_NPZ_FPS = 25.0
KINECT_NPZ = "uiprmd_kinect_joints.npz"
VICON_NPZ = "uiprmd_vicon_markers_m01m03m04_25hz.npz"
INDEX_NAME = "uiprmd_index.json"
#: Largest text file the parser reads (bytes). A UI-PRMD repetition file is under 1 MB; the
#: limit only keeps a wrong path (a disk image, /dev/zero) from exhausting memory.
MAX_FILE_BYTES = 1 << 30
#: (modality, movement, subject) cells that the release itself lacks (both classes).
RELEASE_LACKS: frozenset[tuple[str, int, int]] = frozenset({("vicon", 3, 3)})

_COLUMNS = {"kinect": 66, "vicon": 117}
_NAME = re.compile(r"^m(\d\d)_s(\d\d)_e(\d\d)_(positions|angles)(_inc)?\.txt(\.gz)?$")
_NUM = r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?"


class RepKey(NamedTuple):
    """Key of one repetition: movement 1-10, subject 1-10, episode 1-10, correct or not."""

    movement: int
    subject: int
    episode: int
    correct: bool

    def __str__(self) -> str:
        return f"{'cor' if self.correct else 'inc'}/m{self.movement:02d}_s{self.subject:02d}_e{self.episode:02d}"


@dataclass(frozen=True, eq=False)
class Repetition:
    """One repetition: ``positions`` (T, J, 3) float64 mm in the device frame (see the module
    docstring); ``angles`` (T, J, 3) degrees when read from the release's text, else None;
    ``missing`` (T, J) bool for Vicon markers that were occluded (their positions are NaN)."""

    movement: int
    subject: int
    episode: int
    correct: bool
    positions: np.ndarray
    fps: float
    source: str
    angles: np.ndarray | None = None
    missing: np.ndarray | None = None

    @property
    def key(self) -> RepKey:
        return RepKey(self.movement, self.subject, self.episode, self.correct)

    @property
    def label(self) -> str:
        return "correct" if self.correct else "incorrect"

    @property
    def movement_name(self) -> str:
        return MOVEMENTS[self.movement - 1]

    @property
    def frames(self) -> int:
        return int(self.positions.shape[0])


@dataclass
class UiprmdSet(Mapping[RepKey, Repetition]):
    """Mapping :class:`RepKey` -> :class:`Repetition`, with what is missing and why.

    ``missing``: requested repetitions not found here; ``release_lacks``: those of them that the
    release itself never had (Vicon m03_s03). ``joint_names``/``parents`` describe the columns
    (Vicon: marker names, ``parents`` None)."""

    modality: str
    repetitions: dict[RepKey, Repetition]
    joint_names: tuple[str, ...]
    parents: tuple[int, ...] | None
    fps: float
    source: str
    units: str = "mm"
    missing: list[RepKey] = field(default_factory=list)
    release_lacks: list[RepKey] = field(default_factory=list)

    def __getitem__(self, key: RepKey) -> Repetition:
        return self.repetitions[RepKey(*key)]

    def __iter__(self) -> Iterator[RepKey]:
        return iter(self.repetitions)

    def __len__(self) -> int:
        return len(self.repetitions)

    def select(self, *, movement: int | None = None, subject: int | None = None, correct: bool | None = None) -> list[Repetition]:
        """Repetitions matching every given field, in key order."""
        return [
            r for k, r in sorted(self.repetitions.items())
            if (movement is None or k.movement == movement)
            and (subject is None or k.subject == subject)
            and (correct is None or k.correct == bool(correct))
        ]  # fmt: skip

    def counts(self) -> dict[tuple[int, bool], int]:
        """Number of repetitions per (movement, correct)."""
        out: dict[tuple[int, bool], int] = {}
        for k in self.repetitions:
            out[(k.movement, k.correct)] = out.get((k.movement, k.correct), 0) + 1
        return out

    def report(self) -> str:
        """Counts per movement and class, frames, and what is missing."""
        frames = sum(r.frames for r in self.repetitions.values())
        lines = [f"UI-PRMD {self.modality} ({self.source}): {len(self)} repetitions, {frames} frames at {self.fps:g} Hz, {self.units}"]
        c = self.counts()
        for m in sorted({k[0] for k in c}):
            lines.append(f"  m{m:02d} {MOVEMENTS[m - 1]}: {c.get((m, True), 0)} correct, {c.get((m, False), 0)} incorrect")
        lacks = set(self.release_lacks)
        if lacks:
            lines.append(f"ABSENT FROM THE RELEASE ({len(lacks)}): " + _cells(sorted(lacks)))
        other = [k for k in self.missing if k not in lacks]
        if other:
            lines.append(f"MISSING HERE ({len(other)}): " + _cells(other))
        return "\n".join(lines)


def _cells(keys: list[RepKey]) -> str:
    """Missing keys, short: a movement with none of its 200 repetitions is one entry, otherwise
    one entry per (class, movement, subject) cell with its episode count."""
    by_m: dict[int, list[RepKey]] = {}
    for k in keys:
        by_m.setdefault(k.movement, []).append(k)
    out = []
    for m, ks in sorted(by_m.items()):
        if len(ks) == 2 * len(SUBJECTS) * len(EPISODES):
            out.append(f"m{m:02d} (all {len(ks)})")
            continue
        cells: dict[tuple[bool, int], int] = {}
        for k in ks:
            cells[(k.correct, k.subject)] = cells.get((k.correct, k.subject), 0) + 1
        out += [f"{'cor' if c else 'inc'}/m{m:02d}_s{s:02d} ({n} ep.)" for (c, s), n in sorted(cells.items(), key=lambda x: (not x[0][0], x[0][1]))]
    return ", ".join(out)


# --- the text parser ------------------------------------------------------------------------


#: Peak memory of parsing, in multiples of the file size (bytes, the decoded text, the array).
_PARSE_FACTOR = 4


def _memory_budget() -> int | None:
    """humomo's memory budget (``humomo.set_memory_limit`` / ``HUMOMO_MAX_MEMORY`` / available)."""
    fn = getattr(_core, "memory_limit", None)
    return fn() if fn is not None else None


def _read_bounded(path: Path, max_bytes: int) -> bytes:
    """The bytes of a regular file (gunzipped for ``.gz``), refusing more than ``max_bytes``
    (``ValueError``) or more than the memory budget allows for parsing (``MemoryError``)."""
    st = regular_file(path)
    limit = f"the limit of {max_bytes} bytes (humomo.data.uiprmd.MAX_FILE_BYTES = 1 GiB by default)"
    if st.st_size > max_bytes:
        raise ValueError(f"{path}: {st.st_size} bytes, over {limit}; a UI-PRMD repetition file is under 1 MB")
    budget = _memory_budget()
    cap = max_bytes if budget is None else min(max_bytes, budget // _PARSE_FACTOR)

    def over_budget(n: int) -> MemoryError:
        return MemoryError(
            f"{path}: parsing {n} bytes needs about {_PARSE_FACTOR * n} bytes, over the memory budget of {budget} "
            "bytes (humomo.set_memory_limit or HUMOMO_MAX_MEMORY change it)"
        )

    if st.st_size > cap:
        raise over_budget(st.st_size)
    opener = gzip.open if path.name.endswith(".gz") else open
    try:
        with opener(path, "rb") as f:
            data = f.read(cap + 1)
    except (OSError, EOFError, gzip.BadGzipFile) as e:  # truncated or corrupt gzip
        raise ValueError(f"{path}: unreadable ({e})") from None
    if len(data) > cap:
        if cap < max_bytes:
            raise over_budget(len(data))
        raise ValueError(f"{path}: more than {limit} once decompressed")
    return data


def read_uiprmd_text(path: str | Path, columns: int, *, max_bytes: int = MAX_FILE_BYTES) -> np.ndarray:
    """Parse a UI-PRMD text file (comma-separated decimals, one frame a line, no header) into a
    ``(frames, columns)`` float64 array. Sizes are never trusted: the file size is checked against
    ``max_bytes`` (``ValueError``) and humomo's memory budget (``MemoryError``) before reading;
    every line must hold exactly ``columns`` plain decimal numbers (``nan``, ``inf``, hex or ``_``
    are refused, as are values overflowing to inf). Blank lines are skipped. ``ValueError`` names
    the file and the 1-based line; ``FileNotFoundError`` if absent."""
    path = Path(path)
    if not isinstance(columns, int) or isinstance(columns, bool) or columns < 1:
        raise ValueError(f"columns: expected a positive integer, got {columns!r}")
    data = _read_bounded(path, max_bytes)
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        raise ValueError(f"{path}:{line}: not a text file (byte 0x{data[e.start]:02x} is not ASCII)") from None
    del data
    line_re = re.compile(rf"[ \t]*{_NUM}[ \t]*(?:,[ \t]*{_NUM}[ \t]*){{{columns - 1}}}")
    num_re = re.compile(rf"[ \t]*{_NUM}[ \t]*")
    lines = text.split("\n")
    rows = sum(1 for ln in lines if ln.strip())
    if rows == 0:
        raise ValueError(f"{path}:1: no data rows (empty file)")
    out = np.empty((rows, columns), dtype=np.float64)
    r = 0
    for lineno, line in enumerate(lines, start=1):
        line = line.rstrip("\r")  # CRLF files
        if not line.strip():
            continue
        if line_re.fullmatch(line) is None:
            parts = line.split(",")
            if len(parts) != columns:
                raise ValueError(f"{path}:{lineno}: expected {columns} comma-separated values, got {len(parts)}")
            k = next((i for i, s in enumerate(parts) if num_re.fullmatch(s) is None), 0)
            raise ValueError(f"{path}:{lineno}: value {k + 1} is not a decimal number: {parts[k][:40]!r}")
        out[r] = [float(v) for v in line.split(",")]
        if not np.isfinite(out[r]).all():
            raise ValueError(f"{path}:{lineno}: value out of range (overflows to infinity)")
        r += 1
    return out


def _rot(axis: int, deg: np.ndarray) -> np.ndarray:
    """Elementary right-handed rotations (..., 3, 3) about ``axis`` by ``deg`` degrees."""
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    z, o = np.zeros_like(a), np.ones_like(a)
    if axis == 0:
        m = [[o, z, z], [z, c, -s], [z, s, c]]
    elif axis == 1:
        m = [[c, z, s], [z, o, z], [-s, z, c]]
    else:
        m = [[c, -s, z], [s, c, z], [z, z, o]]
    return np.stack([np.stack(r, axis=-1) for r in m], axis=-2)


def kinect_fk(positions_rows, angles_rows) -> np.ndarray:
    """Absolute Kinect joint positions ``(T, 22, 3)`` from the release's two files (same units
    as the positions file, cm). ``positions_rows`` (T, 66): row 0..2 the absolute waist, then each
    joint's offset from its parent in the parent's frame; ``angles_rows`` (T, 66): (rx, ry, rz)
    degrees per joint, local to the parent. Convention (FORMAT.md, chosen empirically by the
    curator): ``R_j = Rz(rz) Rx(rx) Ry(ry)``, ``G_0 = R_0``, ``G_j = G_parent R_j``,
    ``p_j = p_parent + G_parent offset_j``."""
    pos = np.asarray(positions_rows, dtype=np.float64)
    ang = np.asarray(angles_rows, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] != 66 or ang.shape != pos.shape:
        raise ValueError(f"positions_rows, angles_rows: expected two (T, 66) arrays, got {pos.shape} and {ang.shape}")
    off = pos.reshape(-1, 22, 3)
    a = ang.reshape(-1, 22, 3)
    local = _rot(2, a[..., 2]) @ _rot(0, a[..., 0]) @ _rot(1, a[..., 1])  # (T, 22, 3, 3)
    g = np.empty_like(local)
    p = np.empty_like(off)
    for j, par in enumerate(KINECT_PARENTS):
        if par < 0:
            g[:, j] = local[:, j]
            p[:, j] = off[:, j]
        else:
            g[:, j] = g[:, par] @ local[:, j]
            p[:, j] = p[:, par] + np.einsum("tab,tb->ta", g[:, par], off[:, j])
    return p


def _index_frames(root: Path) -> dict[tuple[str, str], int]:
    """(modality, key) -> original frame count, from the release index beside the data (if any)."""
    for d in (root, *root.parents[:3]):
        f = d / INDEX_NAME
        if f.is_file():
            idx = json.loads(f.read_text())
            out = {("kinect", e["key"]): int(e["frames_30hz"]) for e in idx.get("kinect", [])}
            out.update({("vicon", e["key"]): int(e["frames_100hz"]) for e in idx.get("vicon_m01m03m04_25hz", [])})
            return out
    return {}


def read_kinect_repetition(positions_path: str | Path, angles_path: str | Path | None = None, *, max_bytes: int = MAX_FILE_BYTES) -> tuple[np.ndarray, np.ndarray]:
    """One Kinect repetition from the release's text: ``(positions (T, 22, 3) mm, angles (T, 22, 3)
    degrees)``. ``angles_path`` defaults to the matching ``_angles`` file beside ``positions_path``
    or in a sibling ``Angles`` folder. Both files must have the same number of rows."""
    positions_path = Path(positions_path)
    if angles_path is None:
        angles_path = _angles_for(positions_path)
        if angles_path is None:
            raise FileNotFoundError(f"{positions_path}: no matching _angles file beside it or in a sibling Angles folder; Kinect positions are parent-local offsets and need the angles")
    angles_path = Path(angles_path)
    pos = read_uiprmd_text(positions_path, 66, max_bytes=max_bytes)
    ang = read_uiprmd_text(angles_path, 66, max_bytes=max_bytes)
    if pos.shape[0] != ang.shape[0]:
        raise ValueError(f"{positions_path}: {pos.shape[0]} rows but {angles_path} has {ang.shape[0]} (truncated?)")
    return kinect_fk(pos, ang) * 10.0, ang.reshape(-1, 22, 3)


def _angles_for(positions_path: Path) -> Path | None:
    name = positions_path.name.replace("_positions", "_angles", 1)
    cands = [positions_path.with_name(name)]
    if positions_path.parent.name.lower() == "positions":
        for d in positions_path.parent.parent.iterdir():
            if d.name.lower() == "angles":
                cands.append(d / name)
    return next((c for c in cands if c.is_file()), None)


# --- the loader --------------------------------------------------------------------------


def load_uiprmd(
    root: str | Path,
    modality: str = "kinect",
    *,
    movements: Iterable[int] | None = None,
    subjects: Iterable[int] | None = None,
    warn: bool = True,
    max_bytes: int = MAX_FILE_BYTES,
) -> UiprmdSet:
    """Load UI-PRMD repetitions of one ``modality`` ("kinect" or "vicon") as positions in mm.

    ``root``: an npz of ``shared/data/uiprmd``, the folder holding it, or a folder with the
    release's text files anywhere below it (a path with a ``kinect``/``vicon`` folder in it is
    read only for that modality). ``movements``/``subjects`` (1-10) restrict what is loaded and
    what counts as missing. Kinect: (T, 22, 3) joints at 30 Hz. Vicon: (T, 39, 3) markers, NaN
    where occluded, 100 Hz from text or 25 Hz from the npz. Text files are checked against the
    release index (``uiprmd_index.json``) when it lies in ``root`` or up to 3 folders above.
    A :class:`DataIntegrityWarning` lists what is missing (unless ``warn=False``)."""
    if modality not in MODALITIES:
        raise ValueError(f"modality: expected one of {MODALITIES}, got {modality!r}")
    mvs = _ids(movements, "movements", 10)
    sbs = _ids(subjects, "subjects", 10)
    root = Path(root)
    if not root.exists():
        raise FileNotFoundError(f"root: {root} does not exist")
    npz_name = KINECT_NPZ if modality == "kinect" else VICON_NPZ
    npz = root if root.is_file() else root / npz_name
    if root.is_file() and root.suffix != ".npz":
        raise ValueError(f"root: {root} is a file but not an npz; give a folder for text files")
    if npz.is_file():
        reps, names, parents, fps = _load_npz(npz, modality, mvs, sbs)
        source = str(npz)
    else:
        reps = _load_text(root, modality, mvs, sbs, max_bytes)
        if not reps:
            raise FileNotFoundError(f"root: no {npz_name} and no {modality} m??_s??_e??_positions[_inc].txt files under {root}")
        names = KINECT_JOINTS if modality == "kinect" else VICON_MARKERS
        parents = KINECT_PARENTS if modality == "kinect" else None
        fps = KINECT_FPS if modality == "kinect" else VICON_FPS
        source = f"text under {root}"
    wanted = [RepKey(m, s, e, c) for c in (True, False) for m in mvs for s in sbs for e in EPISODES]
    missing = [k for k in wanted if k not in reps]
    lacks = [k for k in missing if (modality, k.movement, k.subject) in RELEASE_LACKS]
    out = UiprmdSet(modality, {k: reps[k] for k in wanted if k in reps}, names, parents, fps, source, missing=missing, release_lacks=lacks)
    if warn and missing:
        warnings.warn(out.report(), DataIntegrityWarning, stacklevel=2)
    return out


def _ids(values: Iterable[int] | None, what: str, n: int) -> tuple[int, ...]:
    if values is None:
        return tuple(range(1, n + 1))
    out = tuple(int(v) for v in values)
    bad = [v for v in out if not 1 <= v <= n]
    if bad:
        raise ValueError(f"{what}: expected integers 1..{n}, got {bad}")
    return tuple(sorted(set(out)))


def _load_npz(npz: Path, modality: str, mvs, sbs):
    try:
        z = np.load(npz, allow_pickle=False)
    except (OSError, ValueError, zipfile.BadZipFile) as e:
        raise ValueError(f"{npz}: not a readable npz ({e})") from None
    if not isinstance(z, np.lib.npyio.NpzFile):
        raise ValueError(f"{npz}: a single array, not an npz of UI-PRMD repetitions")
    with z:
        data_key = "joints" if modality == "kinect" else "markers"
        if data_key not in z.files:
            other = "vicon" if modality == "kinect" else "kinect"
            raise ValueError(f"{npz}: no {data_key!r} array; is this the {other} file?")
        need = {"seq_start", "seq_len", "movement", "subject", "episode", "correct"}
        need |= {"joint_names", "parents"} if modality == "kinect" else {"marker_names", "missing"}
        if need - set(z.files):
            raise ValueError(f"{npz}: lacks {sorted(need - set(z.files))}")
        arr = z[data_key]
        start, length = z["seq_start"].astype(np.int64), z["seq_len"].astype(np.int64)
        meta = {k: z[k].astype(np.int64) for k in ("movement", "subject", "episode", "correct")}
        names = tuple(str(n) for n in z["joint_names" if modality == "kinect" else "marker_names"])
        missing = z["missing"] if modality == "vicon" else None
        parents = tuple(int(p) for p in z["parents"]) if modality == "kinect" else None
    expected = KINECT_JOINTS if modality == "kinect" else VICON_MARKERS
    if names != expected or arr.ndim != 3 or arr.shape[1:] != (len(expected), 3):
        raise ValueError(f"{npz}: expected {data_key} (N, {len(expected)}, 3) named as humomo.data.uiprmd documents, got {arr.shape}")
    if parents is not None and parents != KINECT_PARENTS:
        raise ValueError(f"{npz}: parents {parents} differ from KINECT_PARENTS")
    n = len(start)
    if not all(len(v) == n for v in (length, *meta.values())):
        raise ValueError(f"{npz}: per-sequence arrays differ in length")
    if (length < 1).any() or (start < 0).any() or (start + length > arr.shape[0]).any():
        raise ValueError(f"{npz}: seq_start/seq_len point outside {data_key} ({arr.shape[0]} frames)")
    scale = 10.0 if modality == "kinect" else 1.0  # Kinect npz is cm
    fps = KINECT_FPS if modality == "kinect" else VICON_NPZ_FPS
    reps: dict[RepKey, Repetition] = {}
    seen: set[RepKey] = set()
    for i in range(n):
        m, s, e, c = (int(meta[k][i]) for k in ("movement", "subject", "episode", "correct"))
        if not (1 <= m <= 10 and 1 <= s <= 10 and 1 <= e <= 10 and c in (0, 1)):
            raise ValueError(f"{npz}: sequence {i} has out-of-range labels m={m} s={s} e={e} correct={c}")
        key = RepKey(m, s, e, bool(c))
        if key in seen:
            raise ValueError(f"{npz}: sequence {i} repeats {key}")
        seen.add(key)
        if m not in mvs or s not in sbs:
            continue
        sl = slice(int(start[i]), int(start[i] + length[i]))
        pos = arr[sl].astype(np.float64) * scale
        miss = None
        if missing is not None:
            miss = np.asarray(missing[sl], dtype=bool)
            if not np.array_equal(miss, np.isnan(pos).any(axis=2)):
                raise ValueError(f"{npz}: sequence {i}: NaN markers differ from the 'missing' mask")
        elif not np.isfinite(pos).all():
            raise ValueError(f"{npz}: sequence {i} ({key}) holds NaN/inf joint positions")
        reps[key] = Repetition(m, s, e, bool(c), pos, fps, f"{npz}[{i}]", missing=miss)
    return reps, names, parents, fps


def _load_text(root: Path, modality: str, mvs, sbs, max_bytes: int) -> dict[RepKey, Repetition]:
    index = _index_frames(root)
    cols = _COLUMNS[modality]
    reps: dict[RepKey, Repetition] = {}
    for f in sorted(root.rglob("m*_s*_e*_positions*.txt*")):
        mt = _NAME.match(f.name)
        if mt is None or not f.is_file():
            continue
        parts = {p.lower() for p in f.relative_to(root).parts[:-1]} | {p.lower() for p in root.parts}
        if (set(MODALITIES) - {modality}) & parts and modality not in parts:
            continue  # a file of the other device
        m, s, e = int(mt[1]), int(mt[2]), int(mt[3])
        key = RepKey(m, s, e, mt[5] is None)
        if m not in mvs or s not in sbs:
            continue
        if not (1 <= m <= 10 and 1 <= s <= 10 and 1 <= e <= 10):
            raise ValueError(f"{f}: movement, subject and episode must be 01-10")
        if key in reps:
            raise ValueError(f"{f}: {key} also read from {reps[key].source}")
        if modality == "kinect":
            pos, ang = read_kinect_repetition(f, max_bytes=max_bytes)
            miss = None
            fps = KINECT_FPS
        else:
            rows = read_uiprmd_text(f, cols, max_bytes=max_bytes)
            pos = rows.reshape(-1, 39, 3)
            miss = (pos == 0.0).all(axis=2)  # occluded markers are stored as (0, 0, 0)
            pos[miss] = np.nan
            ang = None
            a = _angles_for(f)
            if a is not None:
                ang = read_uiprmd_text(a, cols, max_bytes=max_bytes).reshape(-1, 39, 3)
                if ang.shape[0] != pos.shape[0]:
                    raise ValueError(f"{f}: {pos.shape[0]} rows but {a} has {ang.shape[0]} (truncated?)")
            fps = VICON_FPS
        want = index.get((modality, str(key)))
        if want is not None and want != pos.shape[0]:
            raise ValueError(f"{f}: {pos.shape[0]} frames, but the release index says {want} (truncated or altered file?)")
        reps[key] = Repetition(m, s, e, key.correct, pos, fps, str(f), angles=ang, missing=miss)
    return reps
