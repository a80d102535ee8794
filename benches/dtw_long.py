"""DTW of two 200,000-frame sequences (3-D; two hours of 30 Hz capture): time and peak memory.

    python benches/dtw_long.py [--frames 200000] [--no-full]

Banded (radius 100) and unbanded values run in O(m) memory; the warping path needs the whole
matrix and is refused up front with the bytes it needs (MemoryError). Peak memory is the
process' maximum resident set size (getrusage), so each case runs in a fresh subprocess.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

CASE = r"""
import json, resource, sys, time
import numpy as np, humomo
n, band, what = int(sys.argv[1]), (None if sys.argv[2] == "none" else int(sys.argv[2])), sys.argv[3]
rng = np.random.default_rng(0)
x, y = rng.standard_normal((n, 3)), rng.standard_normal((n, 3))
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t = time.perf_counter()
out = {"frames": n, "band": band, "what": what}
try:
    if what == "value":
        out["dtw"] = humomo.dtw(x, y, band=band)
    else:
        humomo.dtw_path(x, y, band=band)
except MemoryError as e:
    out["MemoryError"] = str(e)
out["seconds"] = time.perf_counter() - t
out["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
out["rss_before_mib"] = base / 1024
print(json.dumps(out))
"""


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=200_000)
    p.add_argument("--no-full", action="store_true", help="skip the unbanded value (about a minute)")
    a = p.parse_args()
    cases = [("100", "value"), ("100", "path"), ("none", "path")] + ([] if a.no_full else [("none", "value")])
    print("| case | seconds | peak RSS [MiB] (before) | result |\n|:---|---:|---:|:---|")
    for band, what in cases:
        r = json.loads(subprocess.run([sys.executable, "-c", CASE, str(a.frames), band, what],
                                      check=True, capture_output=True, text=True).stdout)
        res = r.get("MemoryError", f"{r.get('dtw', 'path ok'):.6g}" if "dtw" in r else "path ok")
        print(f"| {what}, band {band} | {r['seconds']:.2f} | {r['peak_rss_mib']:.0f} ({r['rss_before_mib']:.0f}) | {res[:160]} |")


if __name__ == "__main__":
    main()
