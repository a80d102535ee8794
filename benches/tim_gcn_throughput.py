"""TIM-GCN training throughput on this CPU (issue 12, step 1): windows a second per setting.

    python benches/tim_gcn_throughput.py [--seconds 4] [--markdown] [--skip-compile]
    python benches/tim_gcn_throughput.py --model simlpe --batches 256 --skip-compile --skip-validation

One training step as :func:`humomo.train.loop.train` takes it: the Human3.6M 10 -> 10 model
(2.04 M parameters), the loss over all 20 frames, backward, gradient clipping (1.0), Adam.
Synthetic windows (the timing does not depend on the values). For each setting: 3 warm-up steps,
then steps until ``--seconds`` have passed; the median step time gives windows a second.

Settings: fp32 against bf16 autocast (``torch.autocast("cpu", torch.bfloat16)``, the loss in fp32),
1 against 2 threads, batch 16 / 64 / 256, torch.compile of the model (``--skip-compile`` to leave
it out: it takes a minute or two to compile), Adam's ``foreach`` against ``fused`` update.
``--model simlpe`` times siMLPe instead (50 -> 10, its loss over the 10 future frames plus the
velocity term, no clipping, as its recipe trains).
TIM-GCN has no convolutions, so channels-last does not apply. Then the validation cost: one
validation pass over 512 and over 128 windows, against the steps of one 250-step epoch.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from torch import nn

from humomo._machine import cpu_description
from humomo.models import build_model, training_output
from humomo.train.loop import Windows, joint_l2, validate


MODEL = "tim-gcn"
#: model -> (observed frames, window frames)
_FRAMES = {"tim-gcn": (10, 20), "simlpe": (50, 60)}


def _model() -> nn.Module:
    torch.manual_seed(0)
    if MODEL == "simlpe":
        return build_model("simlpe", dim=66, input_n=50, output_n=10)
    return build_model("tim-gcn", nodes=66, input_n=10, output_n=10)


def _windows(n: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(1)
    return torch.randn(n, _FRAMES[MODEL][1], 66, generator=g) * 300.0


def time_steps(*, batch: int, threads: int, bf16: bool, compile_: bool = False, fused: bool = False,
               seconds: float = 4.0) -> tuple[float, int]:
    """Median seconds a step and the number of timed steps."""
    torch.set_num_threads(threads)
    model = _model()
    model.train()
    fwd = torch.compile(model) if compile_ else model
    opt = torch.optim.Adam(model.parameters(), lr=5e-4, fused=True) if fused else torch.optim.Adam(model.parameters(), lr=5e-4)
    data = _windows(max(batch * 4, 64))

    def step(i: int) -> None:
        w = data[(i * batch) % (data.shape[0] - batch + 1):][:batch]
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            pred, a, b = training_output(fwd, w[:, :_FRAMES[MODEL][0]])
        pred = pred.float()
        loss = joint_l2(pred, w[:, a:b])
        if MODEL == "simlpe":
            loss = loss + joint_l2(pred.diff(dim=1), w[:, a:b].diff(dim=1))
        opt.zero_grad(set_to_none=True)
        loss.backward()
        if MODEL != "simlpe":
            nn.utils.clip_grad_norm_(model.parameters(), max_norm=1.0)
        opt.step()

    for i in range(3):
        step(i)
    ts: list[float] = []
    t_end = time.perf_counter() + seconds
    i = 3
    while time.perf_counter() < t_end or len(ts) < 3:
        t0 = time.perf_counter()
        step(i)
        ts.append(time.perf_counter() - t0)
        i += 1
    return float(np.median(ts)), len(ts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=4.0, help="timed seconds per setting")
    ap.add_argument("--skip-compile", action="store_true", help="leave out the torch.compile settings")
    ap.add_argument("--markdown", action="store_true", help="(tables are markdown either way)")
    ap.add_argument("--model", default="tim-gcn", choices=sorted(_FRAMES))
    ap.add_argument("--batches", default="16,64,256", help="comma-separated batch sizes")
    ap.add_argument("--skip-validation", action="store_true", help="leave out the validation cost")
    a = ap.parse_args()
    global MODEL
    MODEL = a.model
    batches = [int(b) for b in a.batches.split(",")]
    print(f"{cpu_description()}; torch {torch.__version__}\n")
    n_par = sum(p.numel() for p in _model().parameters())
    print(f"{MODEL} (Human3.6M {_FRAMES[MODEL][0]} -> 10, {n_par / 1e6:.2f} M parameters), one training step "
          "(forward, loss, backward, clip, Adam)\n")
    print(f"| precision | threads | batch | variant | s / step | windows / s | vs fp32 1 thread batch {batches[0]} |")
    print("|---|---:|---:|---|---:|---:|---:|")
    base = None
    rows: list[tuple[str, int, int, str, dict]] = []
    for bf16 in (False, True):
        for threads in (1, 2):
            for batch in batches:
                rows.append(("bf16 autocast" if bf16 else "fp32", threads, batch, "eager", dict(bf16=bf16)))
    for bf16 in (False, True):
        rows.append(("bf16 autocast" if bf16 else "fp32", 2, batches[0], "Adam fused", dict(bf16=bf16, fused=True)))
    if not a.skip_compile:
        for bf16 in (False, True):
            rows.append(("bf16 autocast" if bf16 else "fp32", 2, batches[0], "torch.compile", dict(bf16=bf16, compile_=True)))
    for prec, threads, batch, variant, kw in rows:
        try:
            t, n = time_steps(batch=batch, threads=threads, seconds=a.seconds, **kw)
        except Exception as e:  # noqa: BLE001 - a setting that does not work here is a result too
            print(f"| {prec} | {threads} | {batch} | {variant} | failed: {type(e).__name__}: {str(e)[:80]} | | |")
            continue
        wps = batch / t
        if base is None:
            base = wps
        print(f"| {prec} | {threads} | {batch} | {variant} | {t:.4f} | {wps:.0f} | {wps / base:.2f}x |", flush=True)
    if a.skip_validation:
        return

    print("\nValidation cost (fp32, 2 threads, batch 256, as the loop validates), against one epoch of 250 steps "
          "of batch 16 at 2 threads:\n")
    torch.set_num_threads(2)
    model = _model()
    ep_fp32 = 250 * time_steps(batch=16, threads=2, bf16=False, seconds=a.seconds)[0]
    ep_bf16 = 250 * time_steps(batch=16, threads=2, bf16=True, seconds=a.seconds)[0]
    print("| validation windows | s | share of an fp32 epoch | share of a bf16 epoch |\n|---:|---:|---:|---:|")
    for n in (512, 128):
        frames = _windows(n).reshape(-1, 66)
        T_in, L = _FRAMES[MODEL]
        val = Windows(frames, torch.arange(n, dtype=torch.int64) * L, L)
        validate(model, val, T_in, 10)
        ts = []
        for _ in range(3):
            t0 = time.perf_counter()
            validate(model, val, T_in, 10)
            ts.append(time.perf_counter() - t0)
        t = float(np.median(ts))
        print(f"| {n} | {t:.3f} | {t / (ep_fp32 + t):.1%} | {t / (ep_bf16 + t):.1%} |")


if __name__ == "__main__":
    main()
