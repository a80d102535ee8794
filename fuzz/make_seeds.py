#!/usr/bin/env python3
"""Write the seed corpus of the fuzz targets into seeds/<target>/ (small synthetic
files made here, standard library only; no real data). Run from anywhere:
    python3 fuzz/make_seeds.py
"""
from __future__ import annotations

import io
import struct
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def write(target: str, name: str, data: bytes) -> None:
    d = HERE / "seeds" / target
    d.mkdir(parents=True, exist_ok=True)
    (d / name).write_bytes(data)


# ---------------------------------------------------------------- BVH
TINY = (
    "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n"
    " JOINT Leg\n {\n  OFFSET 0 -10 0\n  CHANNELS 3 Zrotation Yrotation Xrotation\n  End Site\n  {\n   OFFSET 0 -5 0\n  }\n }\n}\n"
    "MOTION\nFrames: 2\nFrame Time: 0.5\n1 2 3 0 0 0 0 0 0\n0 0 0 90 0 0 0 0 0\n"
)


def bvh_chain(joints: int, frames: int, crlf: bool = False) -> str:
    lines = ["HIERARCHY", "ROOT j0", "{", "\tOFFSET 0 0 0", "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"]
    for k in range(1, joints):
        ind = "\t" * k
        lines += [f"{ind}JOINT j{k}", f"{ind}{{", f"{ind}\tOFFSET {k} {-k}.5 0.25", f"{ind}\tCHANNELS 3 Zrotation Xrotation Yrotation"]
    lines += ["\t" * joints + "End Site", "\t" * joints + "{", "\t" * joints + "\tOFFSET 0 1 0", "\t" * joints + "}"]
    for k in reversed(range(joints)):
        lines.append("\t" * k + "}")
    nchan = 6 + 3 * (joints - 1)
    lines += ["MOTION", f"Frames: {frames}", "Frame Time: .0083333"]
    for f in range(frames):
        lines.append(" ".join(f"{(f * 7 + c) % 90 - 45:.4f}" for c in range(nchan)))
    return ("\r\n" if crlf else "\n").join(lines) + "\n"


def bvh_seeds() -> None:
    write("bvh", "tiny.bvh", TINY.encode())
    write("bvh", "tiny_crlf.bvh", TINY.replace("\n", "\r\n").encode())
    write("bvh", "chain4.bvh", bvh_chain(4, 3).encode())
    write("bvh", "chain2_crlf.bvh", bvh_chain(2, 5, crlf=True).encode())
    write("bvh", "zero_frames.bvh", TINY.split("Frames:")[0].encode() + b"Frames: 0\nFrame Time: 0.1\n")
    two_roots = TINY.replace("MOTION", "ROOT Other\n{\n OFFSET 1 1 1\n CHANNELS 1 Yrotation\n}\nMOTION").replace(
        "0 0 0 0 0 0\n", "0 0 0 0 0 0 5\n"
    )
    write("bvh", "two_roots.bvh", two_roots.encode())
    write("bvh", "huge_frames.bvh", TINY.replace("Frames: 2", "Frames: 1000000000").encode())
    write("bvh", "short_line.bvh", TINY.replace("1 2 3 0 0 0 0 0 0", "1 2 3 0 0").encode())


# ---------------------------------------------------------------- .npy
def npy(descr: str, shape: tuple, payload: bytes, fortran: bool = False, version: int = 1) -> bytes:
    dims = "".join(f"{d}, " for d in shape).rstrip(" ") if len(shape) != 1 else f"{shape[0]},"
    h = f"{{'descr': '{descr}', 'fortran_order': {fortran}, 'shape': ({dims}), }}"
    pre = 10 if version == 1 else 12
    h += " " * ((-(pre + len(h) + 1)) % 64) + "\n"
    head = b"\x93NUMPY" + bytes([version, 0])
    head += struct.pack("<H", len(h)) if version == 1 else struct.pack("<I", len(h))
    return head + h.encode() + payload


def npy_seeds() -> None:
    write("npy", "f4_2x3.npy", npy("<f4", (2, 3), struct.pack("<6f", 1, 2, 3, 4, 5, 6)))
    write("npy", "f8_4.npy", npy("<f8", (4,), struct.pack("<4d", 0.5, -1, 1e300, 2)))
    write("npy", "f8_be_2.npy", npy(">f8", (2,), struct.pack(">2d", 1, 2)))
    write("npy", "i1_3.npy", npy("|i1", (3,), bytes([1, 255, 7])))
    write("npy", "u2_2x2.npy", npy("<u2", (2, 2), struct.pack("<4H", 1, 2, 3, 65535)))
    write("npy", "i8_scalar.npy", npy("<i8", (), struct.pack("<q", -5)))
    write("npy", "b1_2.npy", npy("|b1", (2,), b"\x00\x01"))
    write("npy", "f4_fortran_2x3x2.npy", npy("<f4", (2, 3, 2), struct.pack("<12f", *range(12)), fortran=True))
    write("npy", "empty_0x5.npy", npy("<f4", (0, 5), b""))
    write("npy", "empty_fortran_0x3x2.npy", npy("<f8", (0, 3, 2), b"", fortran=True))
    write("npy", "v2_f4.npy", npy("<f4", (1,), struct.pack("<f", 3.5), version=2))
    write("npy", "v3_i4.npy", npy("<i4", (1, 1), struct.pack("<i", 9), version=3))
    write("npy", "shape_beyond_payload.npy", npy("<f8", (1000000000000, 3), b"\x00" * 8))


# ---------------------------------------------------------------- npz
def npz(members: dict[str, bytes], deflate: bool) -> bytes:
    buf = io.BytesIO()
    method = zipfile.ZIP_DEFLATED if deflate else zipfile.ZIP_STORED
    with zipfile.ZipFile(buf, "w", method) as z:
        for name, data in members.items():
            # A fixed date, so the seeds are the same bytes on every run.
            z.writestr(zipfile.ZipInfo(name + ".npy", date_time=(1980, 1, 1, 0, 0, 0)), data, compress_type=method)
    return buf.getvalue()


def rows(n: int, cols: int, seed: int) -> bytes:
    return npy("<f4", (n, cols), struct.pack(f"<{n * cols}f", *((seed + i) % 17 * 0.125 for i in range(n * cols))))


def npz_seeds() -> None:
    # First byte: 0 = Human3.6M layout, 1 = CMU layout.
    h36m = {"S1/walking_1": rows(2, 99, 0), "S5/walking_1": rows(2, 99, 0), "S5/eating_2": rows(1, 99, 3), "S9/x": rows(1, 4, 1)}
    write("npz", "h36m_deflate.bin", b"\x00" + npz(h36m, True))
    write("npz", "h36m_stored.bin", b"\x00" + npz({"S11/posing_2": rows(1, 99, 5)}, False))
    cmu = {"train/walking/walking_1": rows(2, 117, 1), "test/walking/walking_1": rows(2, 117, 1)}
    write("npz", "cmu_deflate.bin", b"\x01" + npz(cmu, True))
    write("npz", "cmu_bad_cols.bin", b"\x01" + npz({"test/running/running_1": rows(1, 3, 0)}, False))
    write("npz", "not_npy_member.bin", b"\x00" + npz({"S1/walking_1": b"hello"}, True))


# ---------------------------------------------------------------- exp-map text (Python target)
def expmap_seeds() -> None:
    # First byte: the column count asked for (byte % 8 + 1, or 99 for 0xff); the rest is the file.
    def rows(n: int, cols: int, eol: str = "\n") -> bytes:
        return eol.join(",".join(f"{((r * cols + c) % 13 - 6) * 0.1234567:.7f}" for c in range(cols)) for r in range(n)).encode() + eol.encode()

    write("expmap_text", "3cols.bin", bytes([2]) + rows(4, 3))
    write("expmap_text", "8cols_crlf.bin", bytes([7]) + rows(3, 8, "\r\n"))
    write("expmap_text", "99cols.bin", b"\xff" + rows(2, 99))
    write("expmap_text", "blank_lines.bin", bytes([1]) + b"\n1,2\n\n  3,4  \n\n")
    write("expmap_text", "bad_number.bin", bytes([2]) + b"1,2,3\n4,5,x\n")
    write("expmap_text", "nan.bin", bytes([2]) + b"1,2,3\n4,nan,6\n")
    write("expmap_text", "exp_notation.bin", bytes([1]) + b"1e-3,-2.5E+2\n+0,.5\n")


if __name__ == "__main__":
    bvh_seeds()
    npy_seeds()
    npz_seeds()
    expmap_seeds()
    for t in ("bvh", "npy", "npz", "expmap_text"):
        files = sorted((HERE / "seeds" / t).iterdir())
        print(f"{t}: {len(files)} seeds, {sum(f.stat().st_size for f in files)} bytes")
