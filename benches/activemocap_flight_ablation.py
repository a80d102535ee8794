"""Issue 13, Table 3.3: why the flight-model ablation changes so little here (docs/ACTIVEMOCAP.md, H6).

    python benches/activemocap_flight_ablation.py --data ../shared/data [--seeds 5,41,3,10,12] [--motion cmu-walk]
        [--pixel-bias 1.5 --pixel-noise 2.0 --lift-bias 0.035 --lift-noise 0.040]
    python benches/activemocap_flight_ablation.py --data ../shared/data --motion cmu-basketball --smoothness-scan 0.003,0.01,0.03,0.1,0.3
        [--smoothness position|motion|relative] [--solver lm|original] [--thesis-weights] [--no-lift-debias]

For each seed, one active flight run (120 decisions, the simulation defaults) with the flight
model and one without it (the candidates' positions extrapolated at the commanded velocity, the
thesis' "uniform sampling"), and per run:

- ``error``: mean middle-frame joint error (m), as Table 3.3;
- ``forecast``: distance between the chosen candidate's forecast first position and where the
  drone actually was one decision later (m): how wrong the planner's picture of its own views is;
- ``spread``: the candidates' mean distance from the drone (m), and ``score range``: per step,
  (max - min) / mean of the 9 candidates' scores, averaged: how different the views on offer are;
- ``apart``: mean distance between the drones of the two runs of the seed (m): whether the
  ablation changes the trajectory at all;
- ``constant angle``: the same seed with the drone hovering at its start (m): what the error
  is when the viewpoint never changes.

``--smoothness-scan W,...`` instead runs active, constant rotation, constant angle, random and
active without the flight model in flight mode at each reconstruction smoothness ``w_s`` (projection, lift and bone weights at their
flight defaults 1e-4, 1, 10): does a stronger coupling of the window's frames, which would let
the views of a rotating drone combine, make the trajectory matter? ``--smoothness`` picks the
reconstruction's smoothness term for every run (default ``position``; ``relative``: the
root-relative pose only, H7 of ``docs/ACTIVEMOCAP.md``); ``--solver original`` reconstructs with
the emulation of the original's scipy solver (H8); ``--thesis-weights`` scans w_s with the
thesis' other reconstruction weights (projection 1e-4, lift 0.1, bone 1); ``--no-lift-debias``
uses the original's lift rescale; ``--mode teleport`` runs the scan in teleport mode (Table 3.1,
the oracle in the last column).

One thread of the Rust engine (``RAYON_NUM_THREADS=1`` is set here); about 3 s a run.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("RAYON_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import humomo.activemocap as am  # noqa: E402
from humomo.data import activemocap_motion  # noqa: E402


def measure(run) -> dict[str, float]:
    c = np.asarray(run.candidates)  # (steps, 9, 3): each candidate's first forecast position
    chosen = np.asarray(run.chosen)
    drone = np.asarray(run.drone)  # (steps, 3): the drone at each decision
    scores = np.asarray(run.scores)  # (steps, 9)
    steps = len(chosen)
    first = c[np.arange(steps), chosen]
    return {
        "error": float(run.mean_error),
        "forecast": float(np.linalg.norm(first[:-1] - drone[1:], axis=1).mean()),
        "spread": float(np.linalg.norm(c - drone[:, None], axis=2).mean()),
        "score range": float(((scores.max(1) - scores.min(1)) / np.abs(scores.mean(1))).mean()),
    }


def smoothness_scan(m, seeds, weights, noise, name, smoothness="position", others=(1e-4, 1.0, 10.0),
                    mode="flight", **options) -> None:
    """Flight-mode errors of four policies, and of active without the flight model (Table 3.3),
    at each reconstruction w_s; in teleport mode (Table 3.1) the oracle instead of the last. A
    run that loses the subject (the camera no longer sees it) is counted, not averaged: "lost
    k" in its cell."""
    columns = (("active", True), ("constant_rotation", True), ("constant_angle", True), ("random", True),
               ("active", False) if mode == "flight" else ("oracle", True))
    print(f"{name}, {mode} mode, 120 decisions, seeds {seeds}; noise {noise}; smoothness {smoothness}; "
          f"projection / lift / bone {others}; {options}; mean ± std (m)")
    print("| w_s | " + " | ".join(p.replace("_", " ") + ("" if fm else ", no flight model") for p, fm in columns) + " |")
    print("|" + "---|" * (len(columns) + 1))
    for ws in weights:
        cells = []
        for pol, fm in columns:
            errs, lost = [], 0
            for s in seeds:
                try:
                    errs.append(am.simulate(m.positions, fps=m.fps, mode=mode, policy=pol, seed=s, flight_model=fm,
                                            weights=(others[0], ws, others[1], others[2]), smoothness=smoothness,
                                            **options, **noise).mean_error)
                except ValueError as e:
                    if "tracking lost" not in str(e):
                        raise
                    lost += 1
            cell = f"{np.mean(errs):.3f} ± {np.std(errs):.3f}" if errs else "-"
            cells.append(cell + (f" (lost {lost})" if lost else ""))
        print(f"| {ws:g} | " + " | ".join(cells) + " |", flush=True)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="../shared/data")
    ap.add_argument("--motion", default="cmu-walk")
    ap.add_argument("--seeds", default="5,41,3,10,12")
    ap.add_argument("--pixel-noise", type=float, default=None)
    ap.add_argument("--lift-noise", type=float, default=None)
    ap.add_argument("--pixel-bias", type=float, default=0.0)
    ap.add_argument("--lift-bias", type=float, default=0.0)
    ap.add_argument("--smoothness-scan", default=None, metavar="W,...")
    ap.add_argument("--smoothness", default="position", choices=("position", "motion", "relative"))
    ap.add_argument("--solver", default="lm", choices=("lm", "original"))
    ap.add_argument("--thesis-weights", action="store_true")
    ap.add_argument("--no-lift-debias", action="store_true")
    ap.add_argument("--mode", default="flight", choices=("flight", "teleport"), help="of --smoothness-scan")
    a = ap.parse_args(argv)
    m = activemocap_motion(a.motion, a.data)
    seeds = [int(s) for s in a.seeds.split(",")]
    noise = dict(pixel_noise=a.pixel_noise, lift_noise=a.lift_noise, pixel_bias=a.pixel_bias, lift_bias=a.lift_bias)
    if a.smoothness_scan:
        others = (1e-4, 0.1, 1.0) if a.thesis_weights else (1e-4, 1.0, 10.0)
        smoothness_scan(m, seeds, [float(w) for w in a.smoothness_scan.split(",")], noise, a.motion, a.smoothness,
                        others, a.mode, solver=a.solver, lift_debias=not a.no_lift_debias)
        return
    rows, sums = [], {True: [], False: [], "still": []}
    for seed in seeds:
        runs = {fm: am.simulate(m.positions, fps=m.fps, mode="flight", policy="active", seed=seed,
                                flight_model=fm, record_scores=True, smoothness=a.smoothness, **noise)
                for fm in (True, False)}
        d1, d0 = np.asarray(runs[True].drone), np.asarray(runs[False].drone)
        n = min(len(d1), len(d0))
        apart = float(np.linalg.norm(d1[:n] - d0[:n], axis=1).mean())
        still = am.simulate(m.positions, fps=m.fps, mode="flight", policy="constant_angle", seed=seed,
                            smoothness=a.smoothness, **noise).mean_error
        sums["still"].append(still)
        for fm in (True, False):
            r = measure(runs[fm])
            sums[fm].append(r)
            rows.append((seed, "with" if fm else "without", r, apart, still))
    head = "| seed | flight model | error (m) | forecast (m) | spread (m) | score range | apart (m) | constant angle (m) |"
    print(f"{a.motion}, flight mode, active, 120 decisions; noise {noise}; smoothness {a.smoothness}")
    print(head)
    print("|" + "---|" * 8)
    for seed, fm, r, apart, still in rows:
        print(f"| {seed} | {fm} | {r['error']:.3f} | {r['forecast']:.3f} | {r['spread']:.2f} | {r['score range']:.3f} | {apart:.1f} | {still:.3f} |")
    for fm in (True, False):
        mean = {k: float(np.mean([r[k] for r in sums[fm]])) for k in sums[fm][0]}
        print(f"| mean | {'with' if fm else 'without'} | {mean['error']:.3f} | {mean['forecast']:.3f} | "
              f"{mean['spread']:.2f} | {mean['score range']:.3f} | | {np.mean(sums['still']):.3f} |")
    e1 = np.mean([r["error"] for r in sums[True]])
    e0 = np.mean([r["error"] for r in sums[False]])
    print(f"\nwithout / with the flight model: {e0 / e1:.2f}x (thesis: 2.5x; target >= 1.5x)")


if __name__ == "__main__":
    main()
