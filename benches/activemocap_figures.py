"""Pictures of the active-capture simulation from real runs (thesis Figs. 3.3, 3.5, 3.8/3.9).

    .venv/bin/python benches/activemocap_figures.py [--data ../shared/data] [--out docs/pictures]

Runs :func:`humomo.activemocap.simulate` on the CMU motions (seed 0, 120 steps at 5 Hz unless
told otherwise; CMU-Walk teleport also with seeds 1 and 2) and writes, into ``--out``:

- ``activemocap_trajectories_<motion>.png`` (CMU-Walk and CMU-Dance): drone positions of each
  policy seen from above, teleport (with the oracle) and flight, with the subject's root path;
  legend: each policy's mean middle-frame error.
- ``activemocap_uncertainty_ring.png``: one decision of an active teleport run on CMU-Walk,
  rebuilt as a :func:`humomo.activemocap.decide` problem (see :func:`decision_at`): the 18
  ring candidates coloured by score, and the x-y 2-sigma ellipses of the future-frame joint
  covariances of four of them.
- ``activemocap_score_vs_error.png``: oracle teleport run on CMU-Walk with ``record_scores``:
  the uncertainty score against the error each candidate gives, per-step ranks, and one step's
  curves over the ring angles; title: the mean per-step Spearman correlation.
- ``activemocap_step_errors_cmu-walk_teleport.png``: error per step of each policy (mean and
  min-max over 3 seeds).

Takes about a minute on two cores (the oracle runs dominate). Prints the numbers it draws.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from humomo import activemocap as am
from humomo import data, viz

ROOT = 14  # spine1, the root of the 15-joint set
#: Teleport ring height above the forecast root (m) and the teleport weights (proj, smooth,
#: lift, bone) of the reconstruction and decision energies: SimConfig::new and
#: SimConfig::tuned_weights in crates/humomo-capture/src/simulate.rs.
RING_HEIGHT = 0.5
TELEPORT_WEIGHTS = (1e-4, 0.01, 0.4, 10.0)
TELEPORT_DECISION_WEIGHTS = (1e-3, 0.01, 0.4, 10.0)
PIXEL_NOISE, LIFT_NOISE = 2.5, 0.055  # the simulation's default measurement noise (px, m)

POLICY_COLORS = {
    "active": "#d62728",
    "random": "#1f77b4",
    "constant_rotation": "#2ca02c",
    "oracle": "#9467bd",
}
MOTION_TITLES = {"cmu-walk": "CMU-Walk", "cmu-dance": "CMU-Dance", "cmu-run": "CMU-Run", "cmu-basketball": "CMU-Basketball"}


#: Noise options of every run (``--pixel-noise`` etc.); empty: the simulation defaults.
NOISE: dict = {}


def run(motion, mode: str, policy: str, seed: int, frames: int, record_scores: bool = False) -> am.Run:
    return am.simulate(motion.positions, fps=motion.fps, mode=mode, policy=policy, seed=seed, frames=frames,
                       record_scores=record_scores, **NOISE)


# --------------------------------------------------------------------------------------
# the decide() problem of one step of a teleport run


def _project(R: np.ndarray, C: np.ndarray, X: np.ndarray) -> np.ndarray:
    f, cx, cy, _, _ = am.INTRINSICS
    c = (X - C) @ R.T
    return np.c_[f * c[:, 0] / c[:, 2] + cx, f * c[:, 1] / c[:, 2] + cy]


def _scale_lift(lift: np.ndarray, bones: np.ndarray) -> np.ndarray:
    b = np.array(am.BONES)
    total = np.linalg.norm(lift[b[:, 0]] - lift[b[:, 1]], axis=1).sum()
    return (lift - lift[ROOT]) * bones.sum() / total


def decision_at(r: am.Run, s: int, seed: int = 0) -> dict:
    """Rebuild step ``s`` (>= 2) of a teleport run as a :func:`humomo.activemocap.decide`
    problem and solve it. The window is the run's: the frames of steps s-1 and s, seen from
    the drone positions of those steps, each camera aimed at the previous step's forecast
    root (the centre of that step's candidate ring, ``RING_HEIGHT`` below it); the
    measurements are the true poses with fresh noise of the simulation's model, so the
    scores are close to, not equal to, the run's. The candidates are the run's ring at step s,
    aimed at its centre. Returns decide()'s dict plus ``target`` (the ring centre)."""
    if s < 2:
        raise ValueError("s: need a step >= 2 (two measured frames and a known aim)")
    rng = np.random.default_rng(seed)
    rot, cen, kp, lifts = [], [], [], []
    for k in (s - 1, s):
        aim = r.candidates[k - 1].mean(axis=0) - [0.0, 0.0, RING_HEIGHT]
        R = am.look_at(r.drone[k], aim)
        rot.append(R)
        cen.append(r.drone[k])
        kp.append(_project(R, r.drone[k], r.truths[k]) + rng.normal(0.0, PIXEL_NOISE, (15, 2)))
        noise = rng.normal(0.0, LIFT_NOISE, (15, 3))
        noise[ROOT] = 0.0
        lifts.append(_scale_lift(r.truths[k] - r.truths[k][ROOT] + noise, r.bones))
    target = r.candidates[s].mean(axis=0) - [0.0, 0.0, RING_HEIGHT]
    cand = r.candidates[s]
    out = am.decide(
        np.stack([r.estimates[s - 1], r.estimates[s]]), rotations=np.stack(rot), centres=np.stack(cen),
        keypoints=np.stack(kp), lifts=np.stack(lifts), bones=r.bones,
        candidate_rotations=np.stack([am.look_at(c, target) for c in cand])[:, None], candidate_centres=cand[:, None],
        weights=TELEPORT_WEIGHTS, decision_weights=TELEPORT_DECISION_WEIGHTS,
    )
    out["target"] = target
    return out


def pick_step(r: am.Run) -> tuple[int, dict]:
    """The step (>= 2) whose rebuilt decision picks the run's own choice and has the widest
    spread of scores (max / min)."""
    best = None
    for s in range(2, len(r.errors)):
        d = decision_at(r, s)
        sc = d["scores"]
        if not np.isfinite(sc).all() or int(np.argmin(sc)) != int(r.chosen[s]):
            continue
        spread = sc.max() / sc.min()
        if best is None or spread > best[0]:
            best = (spread, s, d)
    if best is None:
        s = 2
        return s, decision_at(r, s)
    return best[1], best[2]


# --------------------------------------------------------------------------------------


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="../shared/data", help="shared data folder (default ../shared/data)")
    ap.add_argument("--out", default="docs/pictures", help="output folder (default docs/pictures)")
    ap.add_argument("--frames", type=int, default=120, help="steps per run (default 120 = 24 s at 5 Hz)")
    ap.add_argument("--seeds", type=int, default=3, help="seeds of the CMU-Walk teleport error curves (default 3)")
    for flag, unit in (("pixel-noise", "px"), ("lift-noise", "m"), ("pixel-bias", "px"), ("lift-bias", "m")):
        ap.add_argument(f"--{flag}", type=float, default=None, help=f"noise option of every run ({unit}; see humomo.activemocap.simulate)")
    args = ap.parse_args()
    for k in ("pixel_noise", "lift_noise", "pixel_bias", "lift_bias"):
        if getattr(args, k) is not None:
            NOISE[k] = getattr(args, k)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    motions = {name: data.activemocap_motion(name, args.data) for name in ("cmu-walk", "cmu-dance")}
    policies = {"teleport": ("active", "random", "constant_rotation", "oracle"),
                "flight": ("active", "random", "constant_rotation")}
    runs: dict[tuple[str, str, str, int], am.Run] = {}
    for name, motion in motions.items():
        for mode, pols in policies.items():
            seeds = range(args.seeds) if (name == "cmu-walk" and mode == "teleport") else range(1)
            for pol in pols:
                for seed in seeds:
                    t = time.perf_counter()
                    runs[name, mode, pol, seed] = run(motion, mode, pol, seed, args.frames,
                                                      record_scores=(pol == "oracle"))
                    r = runs[name, mode, pol, seed]
                    print(f"{name:10s} {mode:8s} {pol:17s} seed {seed}: mean error {1000 * r.mean_error:6.1f} mm "
                          f"({time.perf_counter() - t:.1f} s)", flush=True)

    # 1. trajectories seen from above: one panel per policy (teleport jumps would tangle an
    # overlay), and the flight paths overlaid in the last panel
    for name in motions:
        fig = viz._figure((12.8, 7.0), 90)
        gs = fig.add_gridspec(2, 4, left=0.05, right=0.995, top=0.875, bottom=0.07, wspace=0.22, hspace=0.3)
        panels = [(0, q, "teleport", (pol,)) for q, pol in enumerate(policies["teleport"])]
        panels += [(1, q, "flight", (pol,)) for q, pol in enumerate(policies["flight"])]
        panels.append((1, 3, "flight", policies["flight"]))
        for row, col, mode, pols in panels:
            ax = fig.add_subplot(gs[row, col])
            rs = {pol: runs[name, mode, pol, 0] for pol in pols}
            label = {pol: pol.replace("_", " ") for pol in pols}
            viz.plot_trajectories(
                {label[pol]: r.drone for pol, r in rs.items()}, ax=ax,
                subject=rs[pols[0]].truths[:, ROOT],
                errors={label[pol]: 1000 * r.mean_error for pol, r in rs.items()},
                colors={label[pol]: POLICY_COLORS[pol] for pol in pols},
                style="dots" if mode == "teleport" else "line",
                title=f"{mode}: {label[pols[0]]}" if len(pols) == 1 else f"{mode}: all three",
            )
            ax.legend(fontsize=7, loc="lower left" if len(pols) == 1 else "best", framealpha=0.8, borderaxespad=0.2,
                      handlelength=1.5)
            ax.set_xlim(-11.5, 11.5)
            ax.set_ylim(-11.5, 11.5)
            ax.set_aspect("equal", adjustable="box")
            ax.tick_params(labelsize=8)
            ax.xaxis.label.set_size(8)
            ax.yaxis.label.set_size(8)
        fig.suptitle(f"{MOTION_TITLES[name]}: drone positions seen from above (seed 0, {args.frames} steps at 5 Hz; "
                     f"o start, ^ end; grey dotted: the subject's root path, o start, * end)\n"
                     f"legend: mean middle-frame error of the run; teleport: 18 viewpoints on a 7 m ring, "
                     f"flight: 9 directions at 7 m", fontsize=10)
        p = out / f"activemocap_trajectories_{name}.png"
        fig.savefig(p)
        print(f"wrote {p} ({p.stat().st_size // 1024} KB)")

    # 2. uncertainty ellipses over the candidate ring
    r = runs["cmu-walk", "teleport", "active", 0]
    s, d = pick_step(r)
    agree = np.corrcoef(d["scores"], r.scores[s])[0, 1]
    print(f"ring: step {s}; rebuilt scores vs the run's: correlation {agree:.3f}, chosen {int(np.argmin(d['scores']))} "
          f"(run {int(r.chosen[s])})")
    p = out / "activemocap_uncertainty_ring.png"
    fig = viz.plot_uncertainty_ring(r.candidates[s], d["scores"], d["covariances"], d["future"][0],
                                    int(np.argmin(d["scores"])), r.drone[s], p, dpi=100,
                                    title=f"CMU-Walk, active teleport, seed 0, step {s}: uncertainty of each candidate "
                                          f"viewpoint\n(decision rebuilt with decide(); ellipses on the forecast pose)")
    print(f"wrote {p} ({p.stat().st_size // 1024} KB)")

    # 3. uncertainty score vs the oracle's error
    ro = runs["cmu-walk", "teleport", "oracle", 0]
    rho = viz.per_step_spearman(ro.scores, ro.oracle_errors)
    rho_all = np.concatenate([viz.per_step_spearman(runs["cmu-walk", "teleport", "oracle", k].scores,
                                                    runs["cmu-walk", "teleport", "oracle", k].oracle_errors)
                              for k in range(args.seeds)])
    C = ro.scores.shape[1]
    agrees = np.mean(np.argmin(ro.scores, axis=1) == np.argmin(ro.oracle_errors, axis=1))
    print(f"score vs oracle error, seed 0: mean per-step Spearman {np.nanmean(rho):.3f} (median {np.nanmedian(rho):.3f}, "
          f"{np.mean(rho > 0):.0%} of steps > 0); {args.seeds} seeds: {np.nanmean(rho_all):.3f}; "
          f"min score = min error at {agrees:.0%} of steps (chance {1 / C:.0%})")
    rank_of_best = [int((ro.scores[k] < ro.scores[k, np.argmin(ro.oracle_errors[k])]).sum()) for k in range(len(ro.errors))]
    jumps = np.diff(ro.chosen) % C
    print(f"the oracle's best candidate has score rank (0 = lowest of {C}) {np.median(rank_of_best):.0f} at the median "
          f"step; the oracle jumps to the opposite side of the ring ({C // 2} candidates on) at "
          f"{np.mean(jumps == C // 2):.0%} of its steps")
    p = out / "activemocap_score_vs_error.png"
    fig = viz.plot_score_vs_error(ro.scores, 1000 * ro.oracle_errors, angles=np.arange(C) * 360.0 / C,
                                  score_label="uncertainty score", error_label="oracle error (mm)")
    fig.suptitle(f"CMU-Walk teleport, oracle policy (seed 0, {len(ro.errors)} steps): score vs true error, mean "
                 f"per-step Spearman ρ = {np.nanmean(rho):.2f}", fontsize=10)
    fig.savefig(p)
    print(f"wrote {p} ({p.stat().st_size // 1024} KB)")

    # 4. error per step
    p = out / "activemocap_step_errors_cmu-walk_teleport.png"
    viz.plot_step_errors(
        {pol.replace("_", " "): 1000 * np.stack([runs["cmu-walk", "teleport", pol, k].errors for k in range(args.seeds)])
         for pol in policies["teleport"]},
        p, rate=5.0, ylabel="middle-frame error (mm)", smooth=5, mean_format="{:.0f} mm",
        colors={pol.replace("_", " "): c for pol, c in POLICY_COLORS.items()},
        title=f"CMU-Walk teleport: error per step, mean and min-max over {args.seeds} seeds\n"
              f"(bold: 1 s moving average; faint: per step)",
        figsize=(7.2, 3.8), dpi=110,
    )
    print(f"wrote {p} ({p.stat().st_size // 1024} KB)")
    print(f"total {time.perf_counter() - t_start:.0f} s")


if __name__ == "__main__":
    main()
