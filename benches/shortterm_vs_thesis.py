"""Our short-term models per action beside the thesis' Tables 4.2-4.4 (issue 12, targets).

    python benches/shortterm_vs_thesis.py --data ../shared/data [--models tim-gcn-h36m-short ...]

Each model (a committed name or an ``.onnx`` path) is scored through the Rust runtime on its
dataset's 8-window test protocol (Human3.6M S5 "srnn", or LTD's CMU protocol), as the thesis
scores. Printed per action: ours, then the thesis' TIM-GCN (5-10), DCT+GCN (LTD) and convSeq2Seq
rows; then the averages over the actions the data here has (the published numbers averaged over
the *same* actions, :func:`humomo.eval.published.average_over`), ours' difference from the
thesis' TIM-GCN in %, and the peers that publish only 15-action averages (their own protocols).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from humomo.eval.published import PUBLISHED_AVERAGES, average_over, published_table
from humomo.eval.shortterm import evaluate_onnx, test_motionset
from humomo.predict import load

_NAMES = {"tim-gcn": "TIM-GCN (thesis)", "dct-gcn": "DCT+GCN (LTD)", "convseq2seq": "convSeq2Seq"}


def _fmt(v: dict[int, float], hz: list[int]) -> str:
    return " / ".join(f"{v[h]:.1f}" for h in hz)


def report(model: str, data_root: Path) -> str:
    p = load(model)
    cmu = p.joints == 25
    protocol = "cmu" if cmu else "srnn"
    res = evaluate_onnx(model, test_motionset(data_root / ("cmu" if cmu else "h36m"), protocol), protocol=protocol)
    acts = list(res.values)
    hz = [h for h in res.horizons]
    tables = ["4.4"] if cmu else (["4.2", "4.3"] if 1000 in hz else ["4.2"])
    L = [f"### {Path(model).stem}: {'CMU-Mocap' if cmu else 'Human3.6M S5'}, protocol '{protocol}', MPJPE mm", ""]
    for t in tables:
        pub = published_table(t)
        t_hz = [h for h in next(iter(next(iter(pub.values())).values())) if h in hz]
        t_acts = [a for a in acts if a in pub["tim-gcn"]]
        L += [f"Thesis Table {t} ({' / '.join(map(str, t_hz))} ms), {len(t_acts)} actions with test data here:", "",
              "| action | ours | " + " | ".join(_NAMES[m] for m in pub) + " |",
              "|---|---|" + "---|" * len(pub)]
        for a in t_acts:
            L.append(f"| {a} | {_fmt(res.values[a], t_hz)} | " + " | ".join(_fmt(pub[m][a], t_hz) for m in pub) + " |")
        ours = {h: sum(res.values[a][h] for a in t_acts) / len(t_acts) for h in t_hz}
        avg = {m: average_over(t, m, t_acts, t_hz) for m in pub}
        L.append(f"| **average ({len(t_acts)})** | **{_fmt(ours, t_hz)}** | " + " | ".join(_fmt(avg[m], t_hz) for m in pub) + " |")
        delta = " / ".join(f"{100 * (ours[h] / avg['tim-gcn'][h] - 1):+.1f}" for h in t_hz)
        L += ["", f"Ours against the thesis' TIM-GCN over the same {len(t_acts)} actions: {delta} % "
              f"(mean {sum(100 * (ours[h] / avg['tim-gcn'][h] - 1) for h in t_hz) / len(t_hz):+.1f} %).", ""]
    if not cmu:
        L += ["Peers with published 15-action averages only (their own protocols, not the same windows):", ""]
        for label, v in PUBLISHED_AVERAGES.items():
            L.append(f"- {label}: {_fmt(v, [h for h in hz if h in v])}")
        L.append("")
    return "\n".join(L)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default="../shared/data", help="folder holding h36m/ and cmu/")
    ap.add_argument("--models", nargs="+", default=["tim-gcn-h36m-short", "tim-gcn-h36m-long", "tim-gcn-cmu"])
    a = ap.parse_args()
    for m in a.models:
        print(report(m, Path(a.data)))


if __name__ == "__main__":
    main()
