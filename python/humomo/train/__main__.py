"""``python -m humomo.train``: train, evaluate and export the motion-prediction models.

    python -m humomo.train shortterm --model tim-gcn --data ../shared/data/h36m --output-n 10 --out runs/NAME \\
        [--epochs N --batch-size B --steps-per-epoch S --seed 0 --threads T --resume]
    python -m humomo.train eval --checkpoint runs/NAME/best.pt --data ../shared/data/h36m --protocol srnn
    python -m humomo.train eval --model tim-gcn-cmu --data ../shared/data/cmu --protocol cmu
    python -m humomo.train export --checkpoint runs/NAME/best.pt --out model.onnx --name NAME
    python -m humomo.train card --model model.onnx --run runs/NAME --data ../shared/data/h36m
    python -m humomo.train feedback --data ../shared/data/uiprmd --out runs/NAME [--variant full --dct time
        --protocol cross-subject --fold 0 --epochs N --batch-size B --seed 0 --threads T --resume]
    python -m humomo.train feedback-eval --checkpoint runs/NAME/best.pt --data ../shared/data/uiprmd [--out T.md]
    python -m humomo.train feedback-judge --data ../shared/data/uiprmd --fold 0 --out runs/judge-f0 [--protocol
        cross-subject --epochs N --seed 0 --threads T --no-progress --resume]
    python -m humomo.train feedback-ship --run runs/NAME --data ../shared/data/uiprmd --out DIR/NAME.onnx
        [--tables runs/NAME/tables.json --note TEXT]
    python -m humomo.train kp-gru --dataset h36m --data ../shared/data/h36m --out ../runs/kp-gru-h36m
        [--epochs N --batch-size 64 --lr 1e-4 --seed 0 --threads T --max-minutes M --no-progress --resume]
    python -m humomo.train kp-refiner --dataset h36m --data ../shared/data/h36m --out ../runs/kp-refiner-h36m
        [--epochs 20 --hidden 256 --stages 4 --lr 1e-3 --threads T --bf16 --max-minutes M --no-progress --resume]
    python -m humomo.train kp-refiner-export --checkpoint ../runs/kp-refiner-h36m/best.pt --out R.onnx

Errors in the arguments or the data print one ``error:`` line and exit with status 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _parser(prog: str = "python -m humomo.train", eval_prog: str | None = None) -> argparse.ArgumentParser:
    from .feedback import add_feedback_arguments, add_feedback_eval_arguments
    from .feedback_ship import add_ship_arguments
    from .judge import add_judge_arguments
    from .kp_gru import add_kp_gru_arguments
    from .kp_refiner import add_kp_refiner_arguments
    from .moac import add_moac_arguments
    from .shortterm import add_shortterm_arguments

    p = argparse.ArgumentParser(prog=prog, description="train / evaluate / export motion-prediction models")
    sub = p.add_subparsers(dest="cmd", required=True)
    add_shortterm_arguments(sub.add_parser("shortterm", help="train a short-term Human3.6M predictor (S1,S6,S7,S8,S9; "
                                                             "validation S11)"))
    add_feedback_arguments(sub.add_parser("feedback", help="train an exercise-feedback model on UI-PRMD Kinect "
                                                           "(thesis chapter 6; cross-subject folds)"))
    add_feedback_eval_arguments(sub.add_parser("feedback-eval", help="evaluate a feedback run on its fold's test "
                                                                     "subjects (Tables 6.2 / 6.3 layouts)"))
    add_judge_arguments(sub.add_parser("feedback-judge", help="train the independent judge of correction success "
                                                              "(a temporal CNN, real training-subject repetitions "
                                                              "only)"))
    add_ship_arguments(sub.add_parser("feedback-ship", help="export a feedback run to ONNX and write its model card "
                                                            "(scored through the Rust runtime)"))
    add_kp_gru_arguments(sub.add_parser("kp-gru", help="train the KP-GRU keypose model of the long-term predictor "
                                                       "(thesis chapter 5; Human3.6M or CMU)"))
    add_kp_refiner_arguments(sub.add_parser("kp-refiner", help="train the GCN refiner of the keypose futures "
                                                               "(thesis chapter 5; Human3.6M or CMU)"))
    add_moac_arguments(sub.add_parser("moac", help="train the motion-only action classifier (MOAC) that scores "
                                                   "long-term futures (thesis chapter 5)"))
    from ..eval.longterm import add_longterm_eval_arguments

    add_longterm_eval_arguments(sub.add_parser("longterm-eval", prog=eval_prog or f"{prog} longterm-eval",
                                               help="long-term keypose protocol: MOAC, PSKL, diversity, MPJPE at 1 s "
                                                    "and 5 s (Tables 5.1-5.5 layouts)"))
    x = sub.add_parser("kp-gru-export", help="export a KP-GRU checkpoint to ONNX for the Rust sampler")
    x.add_argument("--checkpoint", required=True, help="best.pt of a kp-gru run")
    x.add_argument("--out", required=True, help="the .onnx to write")
    x.add_argument("--name", default=None)
    x.add_argument("--quantize", action="store_true", help="int8 weights (ONNX Runtime dynamic quantization)")
    r = sub.add_parser("kp-refiner-export", help="export a refiner checkpoint to ONNX for the Rust sampler")
    r.add_argument("--checkpoint", required=True, help="best.pt of a kp-refiner run")
    r.add_argument("--out", required=True, help="the .onnx to write")
    r.add_argument("--name", default=None)
    q = sub.add_parser("eval", prog=eval_prog or f"{prog} eval", help="evaluate a checkpoint (Human3.6M S5: SRNN 8-window, 256-window; CMU-Mocap: LTD protocol)")
    g = q.add_mutually_exclusive_group(required=True)
    g.add_argument("--checkpoint", help="best.pt or last.pt of a run (torch)")
    g.add_argument("--model", help="an exported model: a committed name (tim-gcn-h36m-short, ...) or an .onnx path; "
                                   "runs through the Rust runtime, no torch needed")
    q.add_argument("--data", required=True, help="the release: npz file or folder (Human3.6M, or CMU for --protocol cmu)")
    q.add_argument("--protocol", default="srnn", choices=["srnn", "256", "all", "cmu"],
                   help="test windows: Human3.6M S5 (srnn, 256, all) or the CMU-Mocap test split (cmu)")
    q.add_argument("--format", default="markdown", choices=["markdown", "text"], help="table format")
    q.add_argument("--layout", default="groups", choices=["groups", "rows"],
                   help="groups: the papers' layout (actions as column groups); rows: one row per action")
    q.add_argument("--out", default=None, help="also write the table to this file")
    e = sub.add_parser("export", help="export a checkpoint to ONNX (input 'past', output 'future')")
    e.add_argument("--checkpoint", required=True, help="best.pt or last.pt of a run")
    e.add_argument("--out", required=True, help="the .onnx file to write")
    e.add_argument("--name", default=None, help="humomo.name metadata (default: the file's stem)")
    e.add_argument("--max-mb", type=float, default=None, help="refuse to keep a file larger than this")
    c = sub.add_parser("card", help="write the model card of an exported model (scores measured through the Rust runtime)")
    c.add_argument("--model", required=True, help="the exported .onnx")
    c.add_argument("--run", required=True, help="its run folder (best.pt, log.csv)")
    c.add_argument("--data", required=True, help="the release it is scored on (Human3.6M or CMU)")
    c.add_argument("--note", default=None, help="a paragraph to add under the title")
    c.add_argument("--out", default=None, help="the .md to write (default: next to the model)")
    return p


def main(argv: list[str] | None = None, prog: str = "python -m humomo.train", eval_prog: str | None = None) -> int:
    parser = _parser(prog, eval_prog)
    args = parser.parse_args(argv)
    try:
        if args.cmd == "shortterm":
            from .shortterm import run_shortterm

            run_shortterm(args)
        elif args.cmd == "feedback":
            from .feedback import run_feedback

            run_feedback(args)
        elif args.cmd == "feedback-eval":
            from .feedback import run_feedback_eval

            run_feedback_eval(args)
        elif args.cmd == "feedback-judge":
            from .judge import run_judge

            run_judge(args)
        elif args.cmd == "feedback-ship":
            from .feedback_ship import run_ship

            run_ship(args)
        elif args.cmd == "kp-gru":
            from .kp_gru import run_kp_gru

            run_kp_gru(args)
        elif args.cmd == "kp-refiner":
            from .kp_refiner import run_kp_refiner

            run_kp_refiner(args)
        elif args.cmd == "kp-refiner-export":
            from .kp_refiner import export_kp_refiner

            print(f"wrote {export_kp_refiner(args.checkpoint, args.out, name=args.name)}")
        elif args.cmd == "moac":
            from .moac import run_moac

            run_moac(args)
        elif args.cmd == "longterm-eval":
            from ..eval.longterm import run_longterm_eval

            print(run_longterm_eval(args))
        elif args.cmd == "kp-gru-export":
            from .kp_gru import export_kp_gru

            print(f"wrote {export_kp_gru(args.checkpoint, args.out, name=args.name, quantize=args.quantize)}")
        elif args.cmd == "eval":
            from ..eval.shortterm import evaluate_checkpoint

            data = Path(args.data)
            if not data.exists():
                raise FileNotFoundError(f"--data: {data} does not exist")
            if args.checkpoint is not None:
                res = evaluate_checkpoint(args.checkpoint, data, protocol=args.protocol)
            else:
                from ..eval.shortterm import evaluate_onnx

                res = evaluate_onnx(args.model, data, protocol=args.protocol)
            text = res.table(fmt=args.format, layout=args.layout)
            print(text)
            if args.out:
                Path(args.out).write_text(text + "\n")
        elif args.cmd == "card":
            from .card import model_card

            text = model_card(args.model, args.run, args.data, note=args.note)
            out = Path(args.out) if args.out else Path(args.model).with_suffix(".md")
            out.write_text(text + "\n")
            print(f"wrote {out}")
        elif args.cmd == "export":
            from ..export import export_onnx
            from .loop import load_checkpoint

            JOINT_SETS = {"h36m": "humomo.kinematics.H36M_USED_22", "cmu": "humomo.kinematics.CMU_USED_25"}

            model, meta = load_checkpoint(args.checkpoint)
            dataset = (meta.get("config") or {}).get("dataset", "h36m")
            out = Path(args.out)
            name = args.name or out.stem
            path = export_onnx(model, out, input_n=model.input_n, output_n=model.output_n, joints=model.nodes // 3,
                               name=name, metadata={"humomo.model": meta["model_name"],
                                                    "humomo.epoch": str(meta.get("epoch")),
                                                    "humomo.dataset": dataset,
                                                    "humomo.joint_set": JOINT_SETS[dataset]})
            size = path.stat().st_size / 1e6
            if args.max_mb is not None and size > args.max_mb:
                path.unlink()
                raise ValueError(f"--max-mb: the export is {size:.1f} MB > {args.max_mb:g} MB; not kept")
            print(f"wrote {path} ({size:.1f} MB): past (batch, {model.input_n}, {model.nodes}) -> future "
                  f"(batch, {model.output_n}, {model.nodes})")
    except (ValueError, TypeError, FileNotFoundError, FloatingPointError) as e:
        print(f"{_name(prog, eval_prog, args.cmd)}: error: {e}", file=sys.stderr)
        return 2
    except ImportError as e:  # onnxruntime or torch missing
        print(f"{_name(prog, eval_prog, args.cmd)}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{_name(prog, eval_prog, args.cmd)}: interrupted (resume with --resume)", file=sys.stderr)
        return 130
    return 0


def _name(prog: str, eval_prog: str | None, cmd: str) -> str:
    return eval_prog if cmd in ("eval", "longterm-eval") and eval_prog else f"{prog} {cmd}"


if __name__ == "__main__":
    sys.exit(main())
