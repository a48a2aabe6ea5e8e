"""Run the regression benchmarks of ``frictobs bench`` against the committed baseline.

    python benchmarks/run.py            # = frictobs bench --quick --compare benchmarks/baseline.json
    python benchmarks/run.py --update   # = frictobs bench --quick --out benchmarks/baseline.json
    python benchmarks/run.py ARGS...    # = frictobs bench ARGS... (e.g. --full --compare ...)

Exit code as ``frictobs bench``: 0 passed, 1 a regression, 2 bad input.
"""

from __future__ import annotations

import sys
from pathlib import Path

from frictobs.cli import main

BASELINE = Path(__file__).resolve().parent / "baseline.json"


def _argv(args: list[str]) -> list[str]:
    if not args:
        return ["bench", "--quick", "--compare", str(BASELINE)]
    if args == ["--update"]:
        return ["bench", "--quick", "--out", str(BASELINE)]
    return ["bench", *args]


if __name__ == "__main__":
    sys.exit(main(_argv(sys.argv[1:])))
