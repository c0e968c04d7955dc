"""Pointing study: Table 3, Fig. 3, Table 1 and the Table 10 budget against the paper.

    python studies/pointing_study.py [--design FILE] [--set KEY=VALUE ...] [--out DIR]

Deterministic (no random numbers): the worst cases are certified global maxima.
"""

from __future__ import annotations

import argparse
import sys

from ttdesign.design import load_design
from ttdesign.report.pipeline import write_pointing_study


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--design")
    parser.add_argument("--set", action="append", default=[], dest="overrides")
    parser.add_argument("--out", default="out/pointing")
    args = parser.parse_args(argv)
    out = write_pointing_study(load_design(args.design, args.overrides), args.out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
