"""Issue 13: the root-cause runs of docs/ACTIVEMOCAP.md ("Second pass"), one table per hypothesis.

    python benches/activemocap_diagnose.py --data ../shared/data [--humomo humomo] [--seeds 5] [--only H1,H3]

Each row is one ``humomo activemocap run`` (CMU 02_01 walk, 120 decisions) and reports:

- ``error``: mean middle-frame joint error (m), as the tables;
- ``along ray`` / ``along motion``: the mean of the root's error projected on the camera ray
  (drone -> true root; negative = toward the camera) and on the subject's direction of travel
  (negative = lagging);
- ``E(truth) < E(est)``: steps on which the reconstruction energy of the measured window is
  lower at the ground truth than at the estimate (the solver stopped short) - 0 means the
  estimate is a lower minimum than the truth (the energy itself is biased);
- ``turn`` / ``path``: the drone's net and total azimuth change around the subject (degrees);
  ``turn per seed`` and ``distance``, the drone's mean distance to the true root (m).

Hypotheses (see docs/ACTIVEMOCAP.md): H1 position smoothness at the thesis' weights pulls the
converged estimate toward the camera even without noise; H2 a smoothness against the previous
motion removes the pull but leaves depth to the prior; H3 the lift noise biases depth through
the lift rescale; H4 the decision's smoothness decides whether the planner can see viewpoint
diversity.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import tempfile
from pathlib import Path

import numpy as np

ROWS: dict[str, list[tuple[str, str, list[str]]]] = {
    "H1": [
        ("thesis weights, no noise", "constant_angle", ["--thesis-weights", "--pixel-noise", "0", "--lift-noise", "0"]),
        ("thesis weights, no noise", "active", ["--thesis-weights", "--pixel-noise", "0", "--lift-noise", "0"]),
        ("tuned weights, no noise", "constant_angle", ["--pixel-noise", "0", "--lift-noise", "0"]),
        ("thesis weights, noise", "constant_angle", ["--thesis-weights"]),
    ],
    "H2": [
        ("thesis weights, motion smoothness, no noise", "constant_angle",
         ["--thesis-weights", "--smoothness", "motion", "--pixel-noise", "0", "--lift-noise", "0"]),
        ("thesis weights, motion smoothness, noise", "constant_angle", ["--thesis-weights", "--smoothness", "motion"]),
        ("tuned, motion smoothness w_s 0.03", "constant_angle", ["--smoothness", "motion", "--smooth", "0.03",
                                                                 "--no-lift-debias"]),
    ],
    "H3": [
        ("plain lift rescale (the original's), both noises", "constant_angle", ["--no-lift-debias"]),
        ("plain rescale, lift noise only", "constant_angle", ["--no-lift-debias", "--pixel-noise", "0"]),
        ("plain rescale, pixel noise only", "constant_angle", ["--no-lift-debias", "--lift-noise", "0"]),
        ("debiased lift rescale (default), both noises", "constant_angle", []),
        ("plain rescale, active", "active", ["--no-lift-debias"]),
        ("debiased rescale, active", "active", []),
    ],
    "H4": [
        ("decision w_s = reconstruction's 0.003", "active", ["--decision-smooth", "0.003"]),
        ("decision w_s = 0.3", "active", ["--decision-smooth", "0.3"]),
        ("decision w_s = 1 (thesis; default)", "active", []),
        ("constant rotation", "constant_rotation", []),
        ("constant angle", "constant_angle", []),
        ("random", "random", []),
    ],
}


def summarise(path: Path) -> dict[str, float]:
    d = json.loads(path.read_text())
    steps = d["per_step"]
    drone = np.array([s["drone"] for s in steps])
    truth = np.array([s["truth"] for s in steps])
    est = np.array([s["estimate"] for s in steps])
    root_t, root_e = truth[:, 14], est[:, 14]
    err = root_e - root_t
    vel = np.gradient(root_t, axis=0)
    vel /= np.maximum(np.linalg.norm(vel, axis=1, keepdims=True), 1e-9)
    ray = root_t - drone
    ray /= np.linalg.norm(ray, axis=1, keepdims=True)
    rel = drone - root_t
    az = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
    e_est = np.array([s["energy_estimate"] for s in steps])
    e_true = np.array([s["energy_truth"] for s in steps])
    return dict(error=float(d["mean_error"]), ray=float((err * ray).sum(1).mean()), motion=float((err * vel).sum(1).mean()),
                truth_lower=int((e_true < e_est).sum()), steps=len(steps),
                turn=float(np.degrees(az[-1] - az[0])), path=float(np.degrees(np.abs(np.diff(az)).sum())),
                distance=float(np.linalg.norm(rel, axis=1).mean()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default="../shared/data")
    ap.add_argument("--humomo", default="humomo", help="the humomo command (or target/release/humomo)")
    ap.add_argument("--seeds", default="5", help="comma-separated seeds; rows show the mean over them")
    ap.add_argument("--only", default=None, help="comma-separated hypotheses (default: all)")
    a = ap.parse_args()
    seeds = [int(s) for s in a.seeds.split(",")]
    which = a.only.split(",") if a.only else list(ROWS)
    with tempfile.TemporaryDirectory() as tmp:
        for h in which:
            print(f"\n### {h} (CMU 02_01 walk, flight mode, 120 steps, seeds {a.seeds})\n")
            print("| run | policy | error (m) | along ray (m) | along motion (m) | E(truth) < E(est) | turn (deg) | path (deg) "
                  "| turn per seed (deg) | distance (m) |")
            print("|---|---|---:|---:|---:|---:|---:|---:|---|---:|")
            for label, policy, extra in ROWS[h]:
                rs = []
                for seed in seeds:
                    out = Path(tmp) / f"{h}-{len(rs)}-{seed}.json"
                    subprocess.run([a.humomo, "activemocap", "run", "--motion", "cmu-walk", "--data", a.data, "--mode",
                                    "flight", "--policy", policy, "--seed", str(seed), "--out", str(out), *extra],
                                   check=True, capture_output=True)
                    rs.append(summarise(out))
                m = {k: float(np.mean([r[k] for r in rs])) for k in rs[0]}
                print(f"| {label} | {policy} | {m['error']:.3f} | {m['ray']:+.3f} | {m['motion']:+.3f} | "
                      f"{m['truth_lower']:.0f} / {m['steps']:.0f} | {m['turn']:+.0f} | {m['path']:.0f} | "
                      + ", ".join(f"{r['turn']:+.0f}" for r in rs) + f" | {m['distance']:.2f} |", flush=True)


if __name__ == "__main__":
    main()
