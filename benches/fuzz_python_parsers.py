"""Coverage-guided fuzzing of the Python-facing parsers, a million executions and more
(issue 9: no input may crash the interpreter; a bad file raises ValueError or
MemoryError naming it).

Targets:
  text  humomo.data.read_expmap_text (pure Python, instrumented by atheris); the first
        input byte picks the column count (byte % 8 + 1, or 99 for 0xff), the rest is
        the file.
  uiprmd humomo.data.uiprmd.read_uiprmd_text (pure Python), the same byte layout as text
        (column count from the first byte; the exp-map text seeds are its seeds too).
  bvh   humomo.data.load_bvh (the Rust parser through the bindings: atheris sees the
        Python side only, so it mutates the seeds, and the corpus of the Rust run in
        fuzz/corpus/bvh when there is one, without coverage guidance; the
        coverage-guided run of the Rust parser itself is fuzz/, see fuzz/README.md).

Each target runs in a child process under atheris (libFuzzer), starting from the
synthetic seeds in fuzz/seeds/ (made by fuzz/make_seeds.py); the parent prints the
executions, wall time and crashes of each. Any exception other than ValueError /
MemoryError naming the file, or a result with the wrong shape or a NaN, is a crash:
atheris stops and writes the input to the artifact folder.

    pip install atheris            # binary wheels for CPython 3.11 on x86-64 Linux
    python benches/fuzz_python_parsers.py                  # both targets, 10^6 runs each
    python benches/fuzz_python_parsers.py --target text --runs 3000000
    python benches/fuzz_python_parsers.py --engine hypothesis --runs 20000   # no atheris

Without atheris, ``--engine hypothesis`` runs the strategies of
tests/test_fuzz_parsers.py instead (about 200 examples a second here, so 10^6 takes
hours; use atheris for the long run).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SEEDS = ROOT / "fuzz" / "seeds"
TARGETS = {"text": "expmap_text", "bvh": "bvh", "uiprmd": "expmap_text"}


def _scratch() -> Path:
    base = Path("/dev/shm") if Path("/dev/shm").is_dir() else Path(tempfile.gettempdir())
    return base / f"humomo-fuzz-{os.getpid()}"


# ------------------------------------------------------------------ the checks


def _check_table(path: Path, data: bytes, read) -> None:
    """One input of a comma-separated table reader ``read(path, columns)``: the first byte
    picks the column count, the rest is the file. A result must have that many columns, only
    finite values, and one row per non-blank line; an error must name the file."""
    import numpy as np

    if not data:
        return
    columns = 99 if data[0] == 0xFF else data[0] % 8 + 1
    body = data[1:]
    path.write_bytes(body)
    try:
        a = read(path, columns)
    except (ValueError, MemoryError) as e:
        if str(path) not in str(e):
            raise AssertionError(f"error does not name the file: {e!r}") from None
        return
    assert a.dtype == np.float64 and a.ndim == 2 and a.shape[1] == columns and a.shape[0] >= 1, a.shape
    assert np.isfinite(a).all(), "non-finite value"
    rows = sum(1 for ln in re.split(r"\r\n|\r|\n", body.decode("utf-8")) if ln.strip())
    assert a.shape[0] == rows, (a.shape, rows)


def check_text(path: Path, data: bytes) -> None:
    from humomo.data import read_expmap_text

    _check_table(path, data, read_expmap_text)


def check_uiprmd(path: Path, data: bytes) -> None:
    from humomo.data.uiprmd import read_uiprmd_text

    _check_table(path, data, read_uiprmd_text)


def check_bvh(path: Path, data: bytes) -> None:
    # The same check as the suite's short run (tests/test_fuzz_parsers.py).
    if str(ROOT / "tests") not in sys.path:
        sys.path.insert(0, str(ROOT / "tests"))
    from test_fuzz_parsers import check_bvh_result

    check_bvh_result(path, data)


# ------------------------------------------------------------------ engines


def child(target: str, libfuzzer_args: list[str]) -> None:
    import atheris

    with atheris.instrument_imports(include=["humomo"]):
        import humomo.data  # noqa: F401

    # The parent names (and removes) the scratch file: atheris.Fuzz() exits the process.
    path = Path(os.environ["HUMOMO_FUZZ_SCRATCH"])
    check = {"text": check_text, "uiprmd": check_uiprmd, "bvh": check_bvh}[target]

    def one(data: bytes) -> None:
        check(path, data)

    atheris.Setup([sys.argv[0], *libfuzzer_args], one)
    atheris.Fuzz()


def run_atheris(target: str, runs: int, max_len: int, out: Path) -> dict:
    corpus = out / f"corpus-{target}"
    artifacts = out / f"artifacts-{target}"
    corpus.mkdir(parents=True, exist_ok=True)
    artifacts.mkdir(parents=True, exist_ok=True)
    # Seeds: the committed ones, the fuzzer's past crash inputs, and (when present) the
    # corpus the coverage-guided Rust run of the same parser learnt (fuzz/corpus/<target>,
    # not committed). keep_seed: atheris sees only Python coverage, so without it
    # every BVH seed but one would be dropped as "adds no coverage".
    seeds = [ROOT / "fuzz" / d / TARGETS[target] for d in ("seeds", "regressions", "corpus")]
    cmd = [
        sys.executable, __file__, "--child", target,
        f"-runs={runs}", f"-max_len={max_len}", "-timeout=10", "-rss_limit_mb=4096",
        "-keep_seed=1", "-cross_over_uniform_dist=1",
        f"-artifact_prefix={artifacts}/", "-print_final_stats=1", str(corpus), *(str(d) for d in seeds if d.is_dir()),
    ]  # fmt: skip
    scratch = _scratch().with_suffix(".bvh" if target == "bvh" else ".txt")
    t0 = time.perf_counter()
    try:
        env = {**os.environ, "HUMOMO_FUZZ_SCRATCH": str(scratch)}
        p = subprocess.run(cmd, capture_output=True, text=True, errors="replace", env=env)
    finally:
        scratch.unlink(missing_ok=True)
    wall = time.perf_counter() - t0
    log = p.stdout + p.stderr
    (out / f"{target}.log").write_text(log)
    m = re.search(r"stat::number_of_executed_units:\s*(\d+)", log) or re.search(r"Done (\d+) runs", log)
    crashes = sorted(f.name for f in artifacts.iterdir())
    return {"target": target, "execs": int(m.group(1)) if m else 0, "wall_s": wall, "rc": p.returncode, "crashes": crashes}


def run_hypothesis(target: str, runs: int, out: Path) -> dict:
    from hypothesis import HealthCheck, given, settings

    sys.path.insert(0, str(ROOT / "tests"))
    import test_fuzz_parsers as T  # noqa: N812

    path = _scratch().with_suffix(".txt" if target == "text" else ".bvh")
    count = {"n": 0}
    cfg = settings(max_examples=runs, deadline=None, database=None, suppress_health_check=list(HealthCheck))

    if target == "text":

        @cfg
        @given(case=T.expmap_text())
        def prop(case):
            count["n"] += 1
            T.check_text_result(path, case[0], case[1])
    else:

        @cfg
        @given(case=T.bvh_text())
        def prop(case):
            count["n"] += 1
            T.check_bvh_result(path, case[0])

    t0 = time.perf_counter()
    crashes: list[str] = []
    try:
        prop()
    except Exception as e:  # a falsified property: report it
        crashes.append(repr(e)[:300])
    finally:
        path.unlink(missing_ok=True)
    return {"target": target, "execs": count["n"], "wall_s": time.perf_counter() - t0, "rc": 1 if crashes else 0, "crashes": crashes}


def main() -> int:
    if len(sys.argv) > 2 and sys.argv[1] == "--child":
        child(sys.argv[2], sys.argv[3:])
        return 0
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--target", choices=["text", "uiprmd", "bvh", "all"], default="all")
    ap.add_argument("--runs", type=int, default=1_000_000, help="executions per target (default 10^6)")
    ap.add_argument("--engine", choices=["atheris", "hypothesis"], default="atheris")
    ap.add_argument("--max-len", type=int, default=4096, help="largest input in bytes (atheris)")
    ap.add_argument("--out", type=Path, default=None, help="folder for logs, corpora and crash inputs")
    args = ap.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="humomo-pyfuzz-"))
    out.mkdir(parents=True, exist_ok=True)
    if args.engine == "atheris":
        try:
            import atheris  # noqa: F401
        except ImportError:
            print("atheris is not installed: pip install atheris (or use --engine hypothesis)", file=sys.stderr)
            return 2
    targets = ["text", "uiprmd", "bvh"] if args.target == "all" else [args.target]
    if args.engine == "hypothesis" and "uiprmd" in targets:
        # Its hypothesis strategies live in tests/test_uiprmd.py (pytest -k hypothesis).
        print("uiprmd: use --engine atheris (its hypothesis run is tests/test_uiprmd.py)", file=sys.stderr)
        targets.remove("uiprmd")
    print(f"engine {args.engine}, {args.runs} runs per target, logs in {out}")
    print(f"{'target':<8}{'executions':>12}{'wall s':>9}{'exec/s':>9}  crashes")
    bad = 0
    for t in targets:
        r = run_atheris(t, args.runs, args.max_len, out) if args.engine == "atheris" else run_hypothesis(t, args.runs, out)
        rate = r["execs"] / r["wall_s"] if r["wall_s"] > 0 else 0.0
        print(f"{t:<8}{r['execs']:>12}{r['wall_s']:>9.1f}{rate:>9.0f}  {len(r['crashes'])} {' '.join(r['crashes'])}")
        bad += r["rc"] != 0 or bool(r["crashes"])
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
