"""Trade studies (Tables 1, 2, 5-8): bearings, transducers, actuators, signal transmission,
structure and today's tables, through the pointing and rate models.

    python studies/trade_studies.py [--design FILE] [--set KEY=VALUE ...] [--out DIR]

Deterministic: the component phases come from simulation.seed (design file); the
slip-ring simulation is 12 s of the inner axis at the lowest rate with that seed.
"""

from __future__ import annotations

import argparse
import sys

from ttdesign.design import load_design
from ttdesign.report.pipeline import write_trades


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--design")
    parser.add_argument("--set", action="append", default=[], dest="overrides")
    parser.add_argument("--out", default="out/trades")
    args = parser.parse_args(argv)
    print(f"wrote {write_trades(load_design(args.design, args.overrides), args.out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
