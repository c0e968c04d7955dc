"""Error budgets (pointing and rate, MathematicalProgram) and sensor calibration studies.

    python studies/budget_calibration.py [--design FILE] [--set KEY=VALUE ...] [--out DIR] [--seed 0]

The calibration run's random reference errors are seeded (``--seed``, default 0; the table says
the seed); the allocations are deterministic convex programs (Clarabel).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ttdesign.design import load_design
from ttdesign.report.pipeline import write_budget, write_calibration


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--design")
    parser.add_argument("--set", action="append", default=[], dest="overrides")
    parser.add_argument("--out", default="out")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    design = load_design(args.design, args.overrides)
    print(f"wrote {write_budget(design, Path(args.out) / 'budget')}")
    print(f"wrote {write_calibration(design, Path(args.out) / 'calibration', args.seed)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
