"""Time one KP-GRU training step on this CPU, fp32 against bf16 autocast (issue 11, step 2).

    python benches/kp_gru_step.py [--repeats 5]

One step: batch 32 of 20 keyposes (7 observed + 13 future: 19 GRU steps), K = 1000 clusters,
width 512 (the Human3.6M model, 6.0 M parameters; random centres), teacher forcing p = 0.909, logit noise 0.1,
the KL + 0.1 duration loss, backward, Adam; synthetic tokens (the timing does not depend on the
data). One thread. Prints the median and minimum of ``--repeats`` steps after 2 warm-up steps.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from humomo._machine import cpu_description
from humomo.data.keypose_tokens import duration_targets
from humomo.models.kp_gru import KPGRU, kp_gru_loss


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    K, B, T_obs, T_fut = 1000, 32, 7, 13
    centres = torch.randn(K, 66, generator=torch.Generator().manual_seed(2), dtype=torch.float64) * 300.0
    model = KPGRU(K, centres=centres)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    g = torch.Generator().manual_seed(0)
    labels = torch.randint(0, K, (B, T_obs + T_fut), generator=g)
    frames = torch.randint(3, 30, (B, T_obs + T_fut), generator=g)
    dist = torch.softmax(torch.randn(B, T_obs + T_fut, K, generator=g) * 3, dim=-1)
    dur = torch.as_tensor(np.asarray(duration_targets(frames.numpy())), dtype=torch.float32)
    seq, tgt = (dist[:, :T_obs], dur[:, :T_obs]), (dist[:, T_obs:], dur[:, T_obs:])

    def step(bf16: bool) -> float:
        t0 = time.perf_counter()
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            out = model(seq, tgt, teacher_forcing_p=0.909, logit_noise=0.1, generator=torch.Generator().manual_seed(1))
            loss = kp_gru_loss(out.label_logits.float(), out.duration_logits.float(), dist[:, 1:], dur[:, 1:])
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        return time.perf_counter() - t0

    print(f"{cpu_description()}; torch {torch.__version__}, 1 thread; KP-GRU {sum(p.numel() for p in model.parameters()):,} "
          f"parameters, batch {B} x {T_obs + T_fut} keyposes\n")
    print("| precision | median s | min s |\n|---|---:|---:|")
    for name, bf16 in (("fp32", False), ("bf16 autocast", True)):
        for _ in range(2):
            step(bf16)
        ts = [step(bf16) for _ in range(a.repeats)]
        print(f"| {name} | {np.median(ts):.3f} | {min(ts):.3f} |")


if __name__ == "__main__":
    main()
