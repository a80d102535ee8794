"""What machine a number was measured on (standard library only): CPU model, logical CPUs and
the vector extensions that matter for the kernels and for torch (AVX2, AVX-512, AMX)."""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path

__all__ = ["bf16_is_native", "cpu_description", "warn_if_bf16_is_slow"]


def _cpuinfo() -> tuple[str, set[str]] | None:
    """(model name, flags) from /proc/cpuinfo, or None where there is none."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return None
    lines = text.splitlines()
    model = next((ln.split(":", 1)[1].strip() for ln in lines if ln.startswith("model name")), "unknown CPU")
    flags = set(next((ln.split(":", 1)[1].split() for ln in lines if ln.startswith("flags")), []))
    return model, flags


def cpu_description() -> str:
    """E.g. ``"AMD EPYC, 2 logical CPUs, avx2"``; from /proc/cpuinfo on Linux, else ``platform``."""
    info = _cpuinfo()
    if info is None:
        return f"{platform.processor() or platform.machine()}, {os.cpu_count()} logical CPUs"
    model, flags = info
    ext = [f for f in ("avx2", "avx512f", "avx512_bf16", "amx_tile") if f in flags]
    return f"{model}, {os.cpu_count()} logical CPUs, {'/'.join(ext) or 'no AVX2'}"


def bf16_is_native() -> bool | None:
    """Whether the CPU has bf16 matrix instructions (AVX512-BF16 or AMX-BF16); None if unknown.

    Without them torch's bf16 matmuls run through slow fallback kernels: a KP-GRU training step
    took about 14x longer in bf16 than in fp32 on an AVX2-only AMD EPYC (docs/RESULTS.md,
    issue 11), while on an AVX512-BF16 EPYC bf16 was 2.3x faster.
    """
    info = _cpuinfo()
    if info is None:
        return None
    return bool({"avx512_bf16", "amx_bf16"} & info[1])


def warn_if_bf16_is_slow(flag: str = "--bf16") -> None:
    """Print a warning to stderr when bf16 autocast was asked for on a CPU without bf16 instructions."""
    if bf16_is_native() is False:
        print(f"warning: {flag}: this CPU has neither AVX512-BF16 nor AMX, so bf16 autocast runs through "
              "torch's slow fallback kernels (about 14x slower than fp32 on an AVX2 CPU); drop the flag to "
              "train in fp32", file=sys.stderr)
