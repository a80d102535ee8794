"""``python -m humomo ...``: the same command line as the ``humomo`` program (:mod:`humomo.cli`)."""

from __future__ import annotations

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main(prog="python -m humomo"))
