"""The ``humomo`` command (console script) and ``python -m humomo``: one command line.

Every subcommand is parsed once, by the Rust command line of ``crates/humomo-cli``
(``humomo._core.cli_main``): ``dtw``, ``data summary``, ``predict`` and ``activemocap`` run
there; ``demo``, ``plot``, ``train`` and ``eval`` are handed back untouched and parsed here,
because they need torch or matplotlib. ``humomo --help`` lists them all. The standalone
binary (``cargo run -p humomo-cli``) parses the same way.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys

#: The subcommands this module runs (the Rust parser hands them back with their arguments).
PYTHON_COMMANDS = ("demo", "plot", "train", "eval", "feedback")


def main(argv: list[str] | None = None, prog: str = "humomo") -> int:
    """Run ``humomo <argv>``; returns the exit status (0 ok, 2 usage or input error)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    from . import _core

    if argv[:1] in (["predict"], ["longterm"]):
        # The Rust predictor / sampler loads ONNX Runtime from this interpreter's onnxruntime
        # wheel, and finds the committed models by name (--model tim-gcn-h36m-long, keypose-h36m).
        from ._predictor import MODELS_DIR, onnxruntime_library

        os.environ.setdefault("HUMOMO_MODELS_DIR", str(MODELS_DIR))
        try:
            onnxruntime_library()
        except ImportError:
            pass  # the Rust side then says where it searched
    out = _rust(_core.cli_main, argv, prog)
    if isinstance(out, int):
        return out
    command, args = out
    return run_python(command, list(args), prog=prog)


def _rust(cli_main, argv: list[str], prog: str):
    """Run the Rust command line with Ctrl-C ending the process at once, as it would the
    standalone binary (Python's own handler would wait for the Rust work to finish)."""
    try:
        old = signal.signal(signal.SIGINT, signal.SIG_DFL)
    except ValueError:  # not the main thread: leave signals alone
        return cli_main(argv, prog)
    try:
        return cli_main(argv, prog)
    finally:
        signal.signal(signal.SIGINT, old)


def run_python(command: str, args: list[str], prog: str = "humomo") -> int:
    """Run one of :data:`PYTHON_COMMANDS` with its (unparsed) arguments."""
    if command in _TRAIN_COMMANDS:
        return _delegate_training([command, *args], prog=prog)
    if command == "demo":
        p = argparse.ArgumentParser(prog=f"{prog} demo", description="The main job on built-in synthetic motions (no download): "
                                    "DTW kernels, a drone choosing its viewpoints, the committed prediction models.")
        p.add_argument("--frames", type=int, default=100, help="frames per example motion (25 fps)")
        a = p.parse_args(args)
        if a.frames < 2:
            p.error(f"--frames: expected at least 2, got {a.frames}")
        from .demo import run

        print(run(frames=a.frames))
        return 0
    if command == "plot":
        p = argparse.ArgumentParser(prog=prog)
        sub = p.add_subparsers(dest="cmd", required=True)
        _add_plot_parser(sub)
        return _plot(p.parse_args(["plot", *args]))
    if command == "feedback":
        return _feedback(_feedback_parser(prog).parse_args(args))
    raise ValueError(f"command: not a Python subcommand: {command!r} (expected one of {PYTHON_COMMANDS})")


# --- humomo feedback REP (exercise feedback, humomo.feedback; no torch) ---


def _feedback_parser(prog: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=f"{prog} feedback",
        description="Exercise feedback for one repetition: the movement, whether it was done right, what to "
                    "change, and the corrected repetition (thesis chapter 6; UI-PRMD Kinect layout, 22 joints, mm).")
    p.add_argument("rep", help="the repetition: a .npy array (frames, 22, 3) mm, or a UI-PRMD positions text file "
                               "(its _angles file beside it)")
    p.add_argument("--angles", default=None, help="the UI-PRMD angles text file, when not beside the positions file")
    p.add_argument("--model", default=None, help="a shipped feedback model by name, or an .onnx file (default: "
                                                  "uiprmd-kinect)")
    p.add_argument("--up", default="+y", help="the vertical axis of the input (default +y, as UI-PRMD)")
    p.add_argument("--json", default=None, help="write the report (JSON) here")
    p.add_argument("--positions", action="store_true", help="include both repetitions in the JSON report")
    p.add_argument("--corrected", default=None, help="write the corrected repetition (.npy, (frames, 22, 3) mm) here")
    p.add_argument("--gif", default=None, help="write an overlay animation (input vs corrected, .gif or .mp4; "
                                                "needs humomo[viz]) here")
    return p


def _feedback(a) -> int:
    try:
        from . import feedback
        from ._atomic import save_atomic

        model = feedback.load(a.model or feedback.DEFAULT_MODEL)
        res = model.assess(a.rep, angles=a.angles, up=a.up)
        print(res.summary())
        if a.json:
            res.save_json(a.json, positions=a.positions)
            print(f"report: {a.json}")
        if a.corrected:
            import numpy as np

            save_atomic(res.corrected, a.corrected, writer=lambda arr, f: np.save(f, arr))
            print(f"corrected repetition: {a.corrected} ({res.corrected.shape[0]} frames, 22 joints, mm)")
        if a.gif:
            res.animate(a.gif)
            print(f"animation: {a.gif}")
        return 0
    except (OSError, ValueError, TypeError, RuntimeError, ImportError) as e:
        print(f"humomo feedback: error: {e}", file=sys.stderr)
        return 2


#: Subcommands handed whole to :mod:`humomo.train` (torch): ``train <kind> ...``, ``eval <kind> ...``.
_TRAIN_COMMANDS = {"train": ("shortterm", "feedback", "feedback-judge", "feedback-ship", "kp-gru", "kp-gru-export",
                             "kp-refiner", "kp-refiner-export", "moac"),
                   "eval": ("shortterm", "feedback", "longterm")}
#: The ``python -m humomo.train`` subcommand behind ``humomo eval <kind>``.
_EVAL_SUBCOMMAND = {"shortterm": "eval", "feedback": "feedback-eval", "longterm": "longterm-eval"}


def _delegate_training(argv: list[str], prog: str = "humomo") -> int:
    """``humomo train shortterm|feedback ...`` = ``python -m humomo.train shortterm|feedback ...``;
    ``humomo eval shortterm ...`` = ``python -m humomo.train eval ...``;
    ``humomo eval feedback ...`` = ``python -m humomo.train feedback-eval ...``."""
    cmd, rest = argv[0], argv[1:]
    kinds = _TRAIN_COMMANDS[cmd]
    if not rest or rest[0] in ("-h", "--help"):
        print(f"usage: {prog} {cmd} {{{','.join(kinds)}}} ...\n\n"
              + "".join(f"  {cmd} {k} --help   for its options\n" for k in kinds))
        return 0 if rest else 2
    if rest[0] not in kinds:
        print(f"{prog} {cmd}: error: expected one of {list(kinds)}, got {rest[0]!r}", file=sys.stderr)
        return 2
    from .train.__main__ import main as train_main

    if cmd == "train":
        return train_main(rest, prog=f"{prog} train")
    return train_main([_EVAL_SUBCOMMAND[rest[0]], *rest[1:]], eval_prog=f"{prog} eval {rest[0]}")


def _is_cmu(p) -> bool:
    """Whether ``p`` (npz file or folder) holds the CMU release rather than Human3.6M."""
    if p.is_file():
        return "cmu" in p.name
    if (p / "cmu_expmap.npz").exists():
        return True
    if (p / "h36m_expmap_25fps.npz").exists() or any(p.glob("S*/*.txt")) or any(p.glob("raw/S*/*.txt")):
        return False
    return "cmu" in p.name or any(p.glob("*/*/*.txt"))


# --- humomo plot ... (pictures; needs matplotlib and pillow: pip install humomo[viz]) ---

_H36M_TRAIN = ["S1", "S6", "S7", "S8", "S9"]


def _add_plot_parser(sub) -> None:
    p = sub.add_parser("plot", help="pictures: skeleton animations, keyposes, cluster centres (needs humomo[viz])")
    psub = p.add_subparsers(dest="plot_cmd", required=True)

    def data_args(q, one: bool) -> None:
        q.add_argument("--data", required=True, help="Human3.6M or CMU release: npz file or directory (e.g. ../shared/data/h36m)")
        q.add_argument("--mode", default="as released", choices=["as released", "clean"], help="Human3.6M mode")
        if one:
            q.add_argument("--subject", required=True, help="Human3.6M subject (S1, S5, ...) or CMU split (train, test)")
            q.add_argument("--action", required=True, help="action, e.g. walking")
            q.add_argument("--subaction", type=int, default=1, help="subaction (Human3.6M 1 or 2; CMU trial number); default 1")
            q.add_argument("--frames", default=None, metavar="A:B", help="frame range, Python slice style (0:100, 50:, :200)")

    q = psub.add_parser("skeleton", help="animate one sequence to .gif/.mp4 (or draw its first frame to .png)")
    data_args(q, one=True)
    q.add_argument("--out", required=True, help="output file: .gif, .mp4 (needs ffmpeg), or .png/.pdf/.svg for one frame")
    q.add_argument("--stride", type=int, default=None, help="draw every N-th frame (default: 1, or what keeps a GIF <= 50 fps)")
    q.add_argument("--title", default=None, help="title (default: the sequence name)")
    q.add_argument("--size", type=float, default=4.0, help="picture size in inches (default 4)")
    q.add_argument("--dpi", type=float, default=80, help="dots per inch (default 80)")

    q = psub.add_parser("keyposes", help="one joint's coordinates over time with the keyposes marked")
    data_args(q, one=True)
    q.add_argument("--joint", type=int, required=True, help="joint index (Human3.6M: 0-31, CMU: 0-37)")
    q.add_argument("--threshold", type=float, required=True, help="keypose threshold (mm, norm of the whole pose vector)")
    q.add_argument("--out", required=True, help="output picture (.png, .pdf, .svg)")

    q = psub.add_parser("clusters", help="k-means of keyposes, drawn as a grid of cluster centres")
    data_args(q, one=False)
    q.add_argument("--subject", nargs="+", default=None, help="subjects (Human3.6M; default the training subjects S1 S6 S7 S8 S9) or CMU splits (default train)")
    q.add_argument("--action", nargs="+", default=None, help="actions (default all)")
    q.add_argument("--k", type=int, required=True, help="number of clusters")
    q.add_argument("--threshold", type=float, default=500.0, help="keypose threshold (mm; default 500)")
    q.add_argument("--seed", type=int, default=0, help="k-means seed (default 0)")
    q.add_argument("--ncols", type=int, default=8, help="grid columns (default 8)")
    q.add_argument("--out", required=True, help="output picture (.png, .pdf, .svg)")

    q = psub.add_parser("futures", help="sampled long-term futures of a real sequence (keypose model): fan of "
                                        "skeletons, label timeline or animation")
    data_args(q, one=True)
    q.add_argument("--frame", type=int, required=True, help="the last observed frame ('now'); the past is every frame up to it")
    q.add_argument("--model", default=None, help="keypose model name or .onnx (default keypose-<dataset>)")
    q.add_argument("--refiner", default=None, help="also refine the futures with this GCN refiner (name or .onnx)")
    q.add_argument("--kind", default="fan", choices=["fan", "timeline", "animation"], help="picture (default fan)")
    q.add_argument("--samples", type=int, default=5, help="futures drawn (default 5)")
    q.add_argument("--seconds", type=float, default=5.0, help="horizon (default 5 s)")
    q.add_argument("--temperature", type=float, default=0.3, help="sampling temperature (default 0.3)")
    q.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    q.add_argument("--out", required=True, help="output: .png/.pdf/.svg (fan, timeline) or .gif/.mp4 (animation)")

    q = psub.add_parser("bvh", help="animate a BVH file (positions in its own units, y up)")
    q.add_argument("path", help="BVH file")
    q.add_argument("--out", required=True, help="output file: .gif, .mp4 (needs ffmpeg), or .png/.pdf/.svg for one frame")
    q.add_argument("--frames", default=None, metavar="A:B", help="frame range, Python slice style (1:, 0:240)")
    q.add_argument("--stride", type=int, default=None, help="draw every N-th frame (default: what keeps a GIF <= 50 fps)")
    q.add_argument("--center", action="store_true", help="follow the subject (root kept in the middle of the ground plane)")
    q.add_argument("--up", default="y", choices=["y", "z"], help="vertical axis of the file (default y)")
    q.add_argument("--title", default=None, help="title (default: the file name)")
    q.add_argument("--size", type=float, default=4.0, help="picture size in inches (default 4)")
    q.add_argument("--dpi", type=float, default=80, help="dots per inch (default 80)")


class _CliError(Exception):
    pass


def _frames(spec: str | None, total: int) -> slice:
    if spec is None:
        return slice(None)
    parts = spec.split(":")
    try:
        if len(parts) == 1:
            a = int(parts[0])
            sl = slice(a, a + 1)
        elif len(parts) == 2:
            sl = slice(int(parts[0]) if parts[0] else None, int(parts[1]) if parts[1] else None)
        else:
            raise ValueError
    except ValueError:
        raise _CliError(f"--frames: expected A:B (e.g. 0:100), got {spec!r}") from None
    n = len(range(total)[sl])
    if n == 0:
        raise _CliError(f"--frames: {spec!r} selects no frames of a sequence with {total}")
    return sl


def _load_one(args):
    """(positions (T, J, 3), skeleton name, fps, name) of the sequence the arguments name."""
    from pathlib import Path

    from .data import load_cmu, load_h36m

    p = Path(args.data)
    if not p.exists():
        raise _CliError(f"--data: {p} does not exist")
    key = (args.subject, args.action, args.subaction)
    if _is_cmu(p):
        ms, skel = load_cmu(p, warn=False), "cmu"
    else:
        ms, skel = load_h36m(p, mode=args.mode, subjects=[args.subject], actions=[args.action], warn=False), "h36m"
    if key not in ms:
        have = sorted(f"{k[0]}/{k[1]}_{k[2]}" for k in ms if k[0] == args.subject and k[1] == args.action)
        why = " (missing from this release)" if key in ms.missing else ""
        hint = f"; present: {', '.join(have)}" if have else ""
        raise _CliError(f"no sequence {args.subject}/{args.action}_{args.subaction} in {p}{why}{hint}")
    pos = ms[key]
    pos = pos[_frames(args.frames, pos.shape[0])]
    return pos, skel, ms.info[key].fps, f"{ms.name} {args.subject} {args.action} {args.subaction}"


def _draw(pos, skeleton, out, *, fps, stride, title, size, dpi, up="z", center=False) -> None:
    """An animation for .gif/.mp4, else the first frame as a still picture."""
    from pathlib import Path

    from . import viz

    o = Path(out)
    if o.suffix.lower() in (".gif", ".mp4"):
        viz.animate(pos, skeleton, o, fps=fps, stride=stride, title=title, size=size, dpi=dpi, up=up, center=center)
    else:
        viz.plot_pose(pos, skeleton, o, title=title, size=size, dpi=dpi, up=up, center=center)


def _what_drawn(out, frames: int, fps: float, stride: int | None) -> str:
    from pathlib import Path

    from .viz import _auto_stride

    suffix = Path(out).suffix.lower()
    if suffix not in (".gif", ".mp4"):
        return f"frame 0 of {frames}"
    if stride is None:
        stride = _auto_stride(suffix, fps)
    return f"{len(range(0, frames, stride))} of {frames} frames at {fps / stride:.4g} fps"


def _plot(args) -> int:
    try:
        return _plot_cmd(args)
    except (_CliError, OSError, ValueError, KeyError, RuntimeError, ImportError) as e:
        msg = e.args[0] if isinstance(e, KeyError) and e.args else e
        print(f"humomo: error: {msg}", file=sys.stderr)
        return 2


def _plot_cmd(args) -> int:
    from pathlib import Path

    import numpy as np

    if not Path(args.out).parent.exists():
        raise _CliError(f"--out: folder {Path(args.out).parent} does not exist")
    if args.plot_cmd == "skeleton":
        pos, skel, fps, name = _load_one(args)
        _draw(pos, skel, args.out, fps=fps, stride=args.stride, title=args.title or name, size=args.size, dpi=args.dpi)
        print(f"wrote {args.out} ({_what_drawn(args.out, pos.shape[0], fps, args.stride)})")
        return 0
    if args.plot_cmd == "futures":
        from . import longterm
        from .viz import longterm as vlt

        pos, skel, fps, name = _load_one(args)
        try:
            model = longterm.load(args.model or f"keypose-{skel}", refiner=args.refiner)
        except (FileNotFoundError, ValueError) as e:
            raise _CliError(str(e).replace("refiner:", "--refiner:", 1).replace("name:", "--model:", 1)) from e
        if model.dataset != skel:
            raise _CliError(f"--model: {model.name} is a {model.dataset} model; the sequence is {skel}")
        step = fps / model.fps
        if abs(step - round(step)) > 1e-6 or round(step) < 1:
            raise _CliError(f"--model: {model.name} works at {model.fps:g} fps; the sequence is at {fps:g} fps")
        pos = pos[:: int(round(step))]  # frames are counted at the model's rate
        if not 1 <= args.frame < pos.shape[0]:
            raise _CliError(f"--frame: expected 1..{pos.shape[0] - 1} for {name} ({pos.shape[0]} frames at "
                            f"{model.fps:g} fps), got {args.frame}")
        fut = model.sample(pos[: args.frame + 1], n=args.samples, seconds=args.seconds, temperature=args.temperature,
                           seed=args.seed)
        gt = pos[args.frame + 1: args.frame + 1 + fut.frames]
        gt = gt if gt.shape[0] == fut.frames else None
        how = f"{model.name} + {model.refiner}" if model.refiner else model.name
        title = f"{name}: {args.samples} futures after frame {args.frame} ({how}, T = {args.temperature:g})"
        if args.kind == "fan":
            vlt.plot_fan(fut, args.out, past=pos[: args.frame + 1], ground_truth=gt, title=title)
        elif args.kind == "timeline":
            vlt.plot_timeline(fut, args.out, title=title)
        else:
            vlt.animate_futures(fut, args.out, samples=min(args.samples, 4), ground_truth=gt, title=title)
        print(f"wrote {args.out} ({args.samples} futures of {fut.frames} frames)")
        return 0
    if args.plot_cmd == "bvh":
        from .data import load_bvh

        b = load_bvh(args.path)
        pos = b.positions[_frames(args.frames, b.positions.shape[0])]
        _draw(pos, b, args.out, fps=b.fps, stride=args.stride, title=args.title or Path(args.path).name,
              size=args.size, dpi=args.dpi, up=args.up, center=args.center)
        print(f"wrote {args.out} ({_what_drawn(args.out, pos.shape[0], b.fps, args.stride)})")
        return 0
    from . import keyposes, kmeans, viz

    if args.plot_cmd == "keyposes":
        pos, skel, fps, name = _load_one(args)
        if not 0 <= args.joint < pos.shape[1]:
            raise _CliError(f"--joint: expected 0..{pos.shape[1] - 1} for the {skel} skeleton, got {args.joint}")
        idx = keyposes(pos.reshape(pos.shape[0], -1), threshold=args.threshold)
        jn = viz.skeleton_names(skel)[args.joint]
        viz.plot_keyposes(pos, idx, args.joint, args.out, fps=fps, skeleton=skel,
                          title=f"{name}, joint {args.joint} ({jn}): {idx.size} keyposes in {pos.shape[0]} frames, threshold {args.threshold:g} mm")
        print(f"wrote {args.out} ({idx.size} keyposes in {pos.shape[0]} frames)")
        return 0
    if args.plot_cmd == "clusters":
        from .data import load_cmu, load_h36m

        p = Path(args.data)
        if not p.exists():
            raise _CliError(f"--data: {p} does not exist")
        if args.k < 1:
            raise _CliError(f"--k: expected at least 1, got {args.k}")
        if _is_cmu(p):
            skel, ms = "cmu", load_cmu(p, warn=False)
            subjects = set(args.subject or ["train"])
            keys = [k for k in ms if k[0] in subjects and (args.action is None or k[1] in args.action)]
        else:
            skel = "h36m"
            ms = load_h36m(p, mode=args.mode, subjects=args.subject or _H36M_TRAIN, actions=args.action, warn=False)
            keys = list(ms)
        if not keys:
            raise _CliError(f"no sequences for subjects {args.subject} and actions {args.action} in {p}")
        poses = []
        for k in keys:
            s = ms[k].reshape(ms[k].shape[0], -1)
            poses.append(s[keyposes(s, threshold=args.threshold)])
        X = np.concatenate(poses)
        if X.shape[0] < args.k:
            raise _CliError(f"--k: {args.k} clusters but only {X.shape[0]} keyposes; lower --k or --threshold")
        centers, labels, _ = kmeans(X, args.k, seed=args.seed)
        counts = np.bincount(labels, minlength=args.k)
        viz.plot_cluster_grid(centers, skel, args.out, ncols=args.ncols, counts=counts,
                              title=f"{args.k} clusters of {X.shape[0]} keyposes ({len(keys)} sequences, threshold {args.threshold:g} mm)")
        print(f"wrote {args.out} ({args.k} centres of {X.shape[0]} keyposes from {len(keys)} sequences)")
        return 0
    raise _CliError(f"unknown plot command {args.plot_cmd!r}")  # pragma: no cover


