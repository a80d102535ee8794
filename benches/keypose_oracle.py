"""How much of the keypose futures' MPJPE is the representation, and how much the prediction
(issue 11, the 5 s best-of-100 target): oracle futures built from the *ground-truth* future's
own keyposes on the keypose protocol's test windows, scored like ``humomo eval longterm``.

    python benches/keypose_oracle.py --data ../shared/data [--dataset h36m|cmu] [--every 1]

Rows (each future starts at the last observed pose, frame ``p``, as the sampler's do; the
keyposes of frames ``p .. p + 124`` are extracted at the shipped threshold and pruned with the
shipped centres, ``humomo.data.keypose_tokens.tokenize``):

- ``GT keyposes, true poses, true durations``: the keypose representation's own
  reconstruction (bounded by the extraction threshold);
- ``GT labels -> centres, true durations``: each keypose replaced by its cluster centre;
- ``GT labels -> centres, sampler durations``: and each duration quantised the way the
  sampler's are synthesised (classes of ``DURATION_EDGES`` -> ``SYNTH_FRAMES`` 3/6/12/16/16);
- ``GT labels -> centres, decoded durations``: the same with class 4 synthesised over its decoded
  25 frames (``DURATION_FRAMES``) instead of the original evaluation's 16 (the quirk the sampler
  keeps, ``SYNTH_FRAMES``);
- ``zero-velocity``: for scale.

The third row is the best a sampler of this representation can do when every label and every
duration class it draws is the true one: a floor under "best of 100".
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from humomo.data.keypose_tokens import DURATION_FRAMES, SYNTH_FRAMES, duration_class, load_shipped_centres, pose_vectors, tokenize
from humomo.data.keypose_refiner import synthesise
from humomo.eval.longterm import LONGTERM_FRAMES, REPORT_FRAMES, protocol_windows
from humomo.eval.metrics import complete_pose


def future(first: np.ndarray, poses: np.ndarray, durations: np.ndarray, frames: int) -> np.ndarray:
    """``frames`` frames of the sampler's synthesis (:func:`humomo.data.keypose_refiner.synthesise`,
    ``first`` at index 0), the last keypose held where the keyposes end early."""
    seq = synthesise(first, poses, np.maximum(np.asarray(durations, dtype=np.int64), 1))[:frames]
    if seq.shape[0] < frames:
        seq = np.concatenate([seq, np.repeat(seq[-1:], frames - seq.shape[0], axis=0)])
    return seq


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path("../shared/data"))
    ap.add_argument("--dataset", choices=("h36m", "cmu"), default="h36m")
    ap.add_argument("--every", type=int, default=1, help="score every k-th window only")
    a = ap.parse_args()
    t0 = time.perf_counter()
    ds = a.dataset
    centres, _ = load_shipped_centres(ds)
    wins = protocol_windows(a.data / ds, ds)[:: a.every]
    skeleton = "h36m" if ds == "h36m" else "cmu"
    rows = ("GT keyposes, true poses, true durations", "GT labels -> centres, true durations",
            "GT labels -> centres, sampler durations", "GT labels -> centres, decoded durations", "zero-velocity")
    per_action: dict[str, dict[str, list[np.ndarray]]] = {}
    n_kp = []
    for w in wins:
        vec = pose_vectors(w.target, ds)  # (125, D)
        tok = tokenize(w.target, centres)
        n_kp.append(len(tok))
        # The first kept keypose is frame 0 (= the last observed pose): the future starts there.
        true_d = tok.durations[1:]
        sampler_d = np.asarray(SYNTH_FRAMES)[duration_class(true_d)]
        decoded_d = np.asarray(DURATION_FRAMES)[duration_class(true_d)]
        cands = [future(vec[0], tok.poses[1:], true_d, LONGTERM_FRAMES),
                 future(vec[0], centres[tok.labels[1:]], true_d, LONGTERM_FRAMES),
                 future(vec[0], centres[tok.labels[1:]], sampler_d, LONGTERM_FRAMES),
                 future(vec[0], centres[tok.labels[1:]], decoded_d, LONGTERM_FRAMES),
                 np.repeat(vec[:1], LONGTERM_FRAMES, axis=0)]
        acc = per_action.setdefault(w.action, {r: [] for r in rows})
        for r, c in zip(rows, cands):
            fut = c.reshape(1, LONGTERM_FRAMES, -1, 3)
            tgt = w.target[None]
            full = complete_pose(fut, tgt, skeleton)
            acc[r].append(np.linalg.norm(full - tgt, axis=-1).mean(-1)[0])
    cols = [f - 1 for f in REPORT_FRAMES]
    print(f"{ds} keypose protocol, {len(wins)} windows over {len(per_action)} actions; future keyposes per "
          f"window: mean {np.mean(n_kp):.1f}; MPJPE mm (32 / 38-joint convention) at frames "
          f"{', '.join(map(str, REPORT_FRAMES))} and the mean over the 125 frames ({time.perf_counter() - t0:.0f} s)\n")
    print("| future | " + " | ".join(f"frame {f}" for f in REPORT_FRAMES) + " | mean 1-125 |")
    print("|---|" + "---:|" * (len(REPORT_FRAMES) + 1))
    for r in rows:
        curve = np.mean([np.mean(v[r], axis=0) for v in per_action.values()], axis=0)
        print(f"| {r} | " + " | ".join(f"{curve[c]:.1f}" for c in cols) + f" | {curve.mean():.1f} |")


if __name__ == "__main__":
    main()
