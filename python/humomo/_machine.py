"""What machine a number was measured on (standard library only): CPU model, logical CPUs and
the vector extensions that matter for the kernels and for torch (AVX2, AVX-512, AMX)."""

from __future__ import annotations

import os
import platform
from pathlib import Path

__all__ = ["cpu_description"]


def cpu_description() -> str:
    """E.g. ``"AMD EPYC, 2 logical CPUs, avx2"``; from /proc/cpuinfo on Linux, else ``platform``."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return f"{platform.processor() or platform.machine()}, {os.cpu_count()} logical CPUs"
    lines = text.splitlines()
    model = next((ln.split(":", 1)[1].strip() for ln in lines if ln.startswith("model name")), "unknown CPU")
    flags = set(next((ln.split(":", 1)[1].split() for ln in lines if ln.startswith("flags")), []))
    ext = [f for f in ("avx2", "avx512f", "amx_tile") if f in flags]
    return f"{model}, {os.cpu_count()} logical CPUs, {'/'.join(ext) or 'no AVX2'}"
