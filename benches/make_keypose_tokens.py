"""Fit and write the shipped keypose cluster centres, with a model card each (issue 11, step 1).

    .venv/bin/python benches/make_keypose_tokens.py [--data ../shared/data] \
        [--out python/humomo/models_onnx/keypose] [--datasets h36m cmu] [--seed 0] [--n-init 10]

For each dataset: the training sequences (:func:`humomo.data.keypose_tokens.training_sequences`:
Human3.6M S1, S6, S7, S8, S9 at 25 fps; CMU ``train`` split, 6 keypose actions, files ``_5`` held
out, 60 fps), their keyposes (500 / 250 mm), k-means (1000 / 100 clusters, seeded), the tokens of
every training sequence with those centres, and their statistics. Writes
``centres-<dataset>.npz`` (float32 centres + JSON metadata, atomically) and ``centres-<dataset>.md``.
Runs on one thread (RAYON / OpenMP / BLAS set to 1 before anything is imported).
"""

from __future__ import annotations

import os

for _v in ("RAYON_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import shlex  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from humomo.data import keypose_tokens as kt  # noqa: E402
from humomo.data import load_h36m  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
DATA_FILES = {"h36m": ("h36m", "h36m_expmap_25fps.npz"), "cmu": ("cmu", "cmu_expmap.npz")}


from humomo.train.card import _sha256 as sha256  # noqa: E402 - one file-hash helper for all cards


def rel(p: Path) -> str:
    try:
        return os.path.relpath(p, REPO)
    except ValueError:
        return str(p)


def make(dataset: str, data: Path, out: Path, seed: int, n_init: int, command: str) -> dict:
    cfg = kt.DATASETS[dataset]
    folder, npz_name = DATA_FILES[dataset]
    root = data / folder
    t0 = time.perf_counter()
    seqs = kt.training_sequences(root, dataset)
    t_load = time.perf_counter() - t0
    keys = list(seqs)
    if dataset == "h36m":
        subjects = sorted({k[0] for k in keys}, key=lambda s: int(s[1:]))
        flipped = int(sum(int((v[:, 14, 2] < v[:, 3, 2]).sum()) for v in seqs.values()))
        extra = {"mode": "as released", "actions": sorted({k[1] for k in keys})}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ms = load_h36m(root, subjects=subjects)
        absent = [f"{s}/{a}_{k}" for s, a, k in ms.missing]
        copies = [f"{s}/{a}_{k} = {t[0]}/{t[1]}_{t[2]}" for (s, a, k), t in sorted(ms.duplicates.items())
                  if (s, a, k) in seqs]
        no_train = ""
    else:
        subjects = ["train"]
        flipped = 0
        absent, copies = [], []
        extra = {"val_files": list(kt.CMU_VAL_FILES), "actions": sorted({k[1] for k in keys})}
        lacking = [a for a in kt.CMU_KEYPOSE_ACTIONS if a not in {k[1] for k in keys}]
        no_train = f"; no training file of {', '.join(lacking)} in this release" if lacking else ""
    npz = root / npz_name
    extra.update({
        "data": f"{npz.name} sha256 {sha256(npz)}",
        "training_files": [f"{a}/{b}_{c}" for a, b, c in keys],
        "created_by": "benches/make_keypose_tokens.py",
    })

    t0, c0 = time.perf_counter(), time.process_time()
    centres, meta = kt.fit_clusters(list(seqs.values()), dataset, seed=seed, n_init=n_init, subjects=subjects,
                                    extra_meta=extra)
    t_fit, c_fit = time.perf_counter() - t0, time.process_time() - c0

    t0 = time.perf_counter()
    tokens = [kt.tokenize(v, centres) for v in seqs.values()]
    t_tok = time.perf_counter() - t0
    stats = kt.token_statistics(tokens, fps=cfg.fps, clusters=cfg.clusters)

    t0 = time.perf_counter()
    probs = kt.soft_distribution(np.concatenate([t.poses for t in tokens]), centres)
    t_soft = time.perf_counter() - t0
    own = probs[np.arange(len(probs)), np.concatenate([t.labels for t in tokens])]

    path = out / f"centres-{dataset}.npz"
    kt.save_centres(path, centres, meta)
    back, meta_back = kt.load_centres(path, dataset=dataset)
    assert np.array_equal(back, centres) and meta_back == meta
    again = kt.tokenize(next(iter(seqs.values())), back)
    assert np.array_equal(again.labels, tokens[0].labels) and np.array_equal(again.frames, tokens[0].frames)

    res = dict(
        dataset=dataset, cfg=cfg, root=root, npz=npz, keys=keys, subjects=subjects, flipped=flipped, meta=meta,
        stats=stats, path=path, size=path.stat().st_size, sha=sha256(path), t_load=t_load, t_fit=t_fit,
        c_fit=c_fit, t_tok=t_tok, absent=absent, copies=copies, no_train=no_train, t_soft=t_soft, own_prob=own,
        seed=seed, n_init=n_init, command=command,
        frames=sum(v.shape[0] for v in seqs.values()),
    )
    card = out / f"centres-{dataset}.md"
    card.write_text(render(res))
    return res


def render(r: dict) -> str:
    cfg, st, meta = r["cfg"], r["stats"], r["meta"]
    name = {"h36m": "Human3.6M", "cmu": "CMU-Mocap"}[r["dataset"]]
    counts = st["cluster_counts"]
    hist = st["duration_class_counts"]
    total = max(sum(hist), 1)
    edges = ["<= 5", "(5, 10]", "(10, 14]", "(14, 25]", "> 25"]
    lines = [
        f"# Keypose cluster centres: `centres-{r['dataset']}.npz` ({name})",
        "",
        f"The {cfg.clusters} k-means centres that turn a {name} keypose into a token (label) for the",
        "long-term predictor of thesis chapter 5 (issue 11, step 1). They are statistics of the",
        "training keyposes, not a conversion of any data file. Read them with",
        f"`humomo.data.keypose_tokens.load_shipped_centres({r['dataset']!r})`; tokenise with `tokenize(positions, centres)`.",
        "",
        "| | |",
        "|---|---|",
        f"| File | {r['size']:,} bytes ({r['size'] / 1024:.0f} KiB), sha256 `{r['sha']}` |",
        f"| Centres | `centres` ({cfg.clusters}, {cfg.dims}) float32, mm: the {len(cfg.joints)} joints of "
        f"`{cfg.joint_set}` x (x, z, y) of `humomo.kinematics`, root-centred |",
        f"| Metadata | `meta`: JSON; `format={meta['format']}`, `dataset={meta['dataset']}`, "
        f"`clusters={meta['clusters']}`, `threshold={meta['threshold']:g}`, `seed={meta['seed']}`, "
        f"`n_init={meta['n_init']}`, `units=mm`, `subjects`, `joints`, `training_files`, `data` (sha256 of the release file) |",
        f"| Keypose threshold | {cfg.threshold:g} mm: Euclidean norm of the whole {cfg.dims}-value pose difference to the "
        "linear interpolation (`pline.py::recSubdivide`) |",
        f"| Frame rate | {cfg.fps:g} fps (durations are counted in these frames) |",
        "",
        "## How they were made",
        "",
        "```",
        r["command"],
        "```",
        "",
    ]
    if r["dataset"] == "h36m":
        lines += [
            f"Data: `{rel(r['npz'])}` (sha256 `{meta['data'].split()[-1]}`), mode \"as released\", subjects "
            f"{', '.join(r['subjects'])} (the original's `[1,5,6,7,8,9]` minus the test subject S5; S11 is the validation "
            f"subject and is not used), all 15 actions: {len(r['keys'])} sequences, {r['frames']:,} frames at 25 fps. "
            f"Absent from the release here ({len(r['absent'])}, see MANIFEST.md): {', '.join(r['absent']) or 'none'}. "
            f"Byte-identical copies of S5 test sequences among them, kept as the original trains on them: "
            f"{', '.join(r['copies']) or 'none'}.",
            "",
            f"Pose vectors: FK with root translation and rotation zeroed, the 22 used joints (66 values), no mean "
            f"normalisation. The original flips the vertical axis of frames whose head (joint 14) is below the right foot "
            f"(joint 3); {r['flipped']} training frames meet that condition here (the rule is applied anyway).",
        ]
    else:
        lines += [
            f"Data: `{rel(r['npz'])}` (sha256 `{meta['data'].split()[-1]}`), the `train` split at 60 fps (every second "
            f"120 Hz row, as `load_cmu_full_data(sample_rate=2)`), the keypose actions present "
            f"({', '.join(meta['actions'])}{r['no_train']}), without the files "
            f"`_{', _'.join(str(k) for k in kt.CMU_VAL_FILES)}` (held out for validation: the original reads a `val/` "
            f"folder the public release does not have): {len(r['keys'])} sequences, {r['frames']:,} frames.",
            "",
            "Pose vectors: FK of the 38-joint skeleton (root translation unused, root rotation not applied, as the "
            "original's `fkl_torch`), the 25 used joints (75 values, ASF units x 70, about mm), no normalisation.",
        ]
    lines += [
        "",
        f"Keyposes of every training sequence (before pruning, as `main_keypose.py` clusters them): "
        f"{meta['keyposes']:,}. k-means: `humomo.kmeans` (greedy k-means++ seeding, Lloyd to tolerance 1e-4, best of "
        f"{r['n_init']} restarts by inertia, then Hartigan refinement), seed {r['seed']}, deterministic. The original used "
        f"scikit-learn `KMeans(n_clusters={cfg.clusters})` with its defaults (unseeded; n_init = 10 in the versions of "
        f"its time). Inertia {meta['inertia']:.6g} mm^2 (RMS distance to the own centre "
        f"{np.sqrt(meta['inertia'] / meta['keyposes']):.1f} mm). Centres are stored as float32; `fit_clusters` returns "
        "the same float32-rounded values, so fitted and loaded centres tokenise identically.",
        "",
        f"Time on a 2-core CPU shared with two training runs, one thread ({platform.processor() or platform.machine()}, "
        f"Python {platform.python_version()}, numpy {np.__version__}):",
        "",
        "| step | wall s |",
        "|---|---:|",
        f"| load + FK of the training sequences | {r['t_load']:.2f} |",
        f"| keyposes + k-means (`fit_clusters`) | {r['t_fit']:.2f} (CPU {r['c_fit']:.2f}) |",
        f"| tokens of all training sequences (`tokenize`) | {r['t_tok']:.3f} |",
        f"| soft distributions of all {st['keyposes']:,} kept keyposes (`soft_distribution`) | {r['t_soft']:.3f} |",
        "",
        "## Tokens of the training sequences with these centres",
        "",
        f"Pruning (`cluster_keyposes`): an interior keypose whose label equals both neighbours' labels is dropped.",
        "",
        "| | |",
        "|---|---|",
        f"| seconds of motion | {st['seconds']:.1f} |",
        f"| keyposes before pruning | {st['keyposes_unpruned']:,} ({st['keyposes_per_second_unpruned']:.2f} per second) |",
        f"| keyposes after pruning | {st['keyposes']:,} ({st['keyposes_per_second']:.2f} per second) |",
        f"| duration (frames between kept keyposes) | mean {st['duration_mean']:.1f}, median {st['duration_median']:g}, "
        f"max {st['duration_max']} |",
        f"| clusters used | {st['clusters_used']} of {cfg.clusters}; perplexity of the label frequencies "
        f"{st['cluster_perplexity']:.1f}; most used cluster {100 * st['cluster_top_share']:.2f} % of the labels |",
        f"| label counts per cluster | min {counts.min()}, median {np.median(counts):g}, max {counts.max()} |",
        f"| soft distribution (T = {kt.TEMPERATURE}) of a keypose at its own label | mean {r['own_prob'].mean():.3f}, "
        f"min {r['own_prob'].min():.3f} |",
        "",
        "Duration classes (first keypose of each sequence left out: its duration is the original's placeholder 10):",
        "",
        "| class | frames | decodes to | count | share |",
        "|---:|---|---:|---:|---:|",
    ]
    for k in range(5):
        lines.append(f"| {k} | {edges[k]} | {kt.DURATION_FRAMES[k]} | {hist[k]:,} | {100 * hist[k] / total:.1f} % |")
    if r["dataset"] == "cmu":
        lines += [
            "",
            "The class edges (5 / 10 / 14 / 25 frames) were made for 25 fps; the original applies them unchanged to "
            "CMU's 60 fps frames, and so does this code.",
        ]
    lines += [
        "",
        "## Caveats",
        "",
        "- Centres from another k-means run (the original's unseeded scikit-learn fit) differ; labels are "
        "only comparable with the same centres file.",
        "- Axis order (x, z, y) differs from the original's FK output (x, y, z); distances, labels and pruning do not "
        "depend on it, but the centre coordinates are permuted relative to the original's pickles.",
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data")
    ap.add_argument("--out", type=Path, default=REPO / "python" / "humomo" / "models_onnx" / "keypose")
    ap.add_argument("--datasets", nargs="+", default=["h36m", "cmu"], choices=sorted(kt.DATASETS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n-init", type=int, default=10)
    a = ap.parse_args(argv)
    command = ".venv/bin/python benches/make_keypose_tokens.py " + shlex.join(sys.argv[1:] if argv is None else argv)
    for ds in a.datasets:
        r = make(ds, a.data, a.out, a.seed, a.n_init, command.strip())
        st = r["stats"]
        print(f"{ds}: {len(r['keys'])} sequences, {r['frames']} frames, {r['meta']['keyposes']} keyposes -> "
              f"{r['cfg'].clusters} centres; load {r['t_load']:.2f} s, fit {r['t_fit']:.2f} s (cpu {r['c_fit']:.2f}), "
              f"tokens {r['t_tok']:.2f} s, soft {r['t_soft']:.2f} s; {r['size']} bytes -> {rel(r['path'])}")
        print(f"  keyposes/s {st['keyposes_per_second_unpruned']:.2f} -> {st['keyposes_per_second']:.2f} after pruning; "
              f"duration classes {st['duration_class_counts']}; clusters used {st['clusters_used']}, "
              f"perplexity {st['cluster_perplexity']:.1f}, top share {st['cluster_top_share']:.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
