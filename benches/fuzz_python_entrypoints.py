"""Long fuzzing run of the Python entry points and parsers (hypothesis, random seeds).

    python benches/fuzz_python_entrypoints.py --examples 20000 [--seed 1] [-- more pytest args]

Runs the property tests of tests/test_fuzz_entrypoints.py (every extension entry point and the
command line; add tests/test_fuzz_parsers.py for the Python-side parsers) with
``--examples`` generated inputs per test instead of the suite's 40, and prints hypothesis'
statistics (examples run, time per test). Any abort, panic across the FFI or silent NaN fails.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--examples", type=int, default=10_000, help="examples per property test (default 10000)")
    p.add_argument("--seed", type=int, default=None, help="hypothesis seed (default: random)")
    p.add_argument("files", nargs="*", default=["tests/test_fuzz_entrypoints.py"], help="test files")
    a, rest = p.parse_known_args(argv)
    os.environ["HYPOTHESIS_PROFILE"] = "humomo-fuzz"
    os.environ["HUMOMO_FUZZ_EXAMPLES"] = str(a.examples)
    args = [str(ROOT / f) for f in a.files] + ["-q", "-p", "no:cacheprovider", "--hypothesis-show-statistics", "-W", "ignore::RuntimeWarning"]
    if a.seed is not None:
        args.append(f"--hypothesis-seed={a.seed}")
    return pytest.main(args + rest)


if __name__ == "__main__":
    sys.exit(main())
