"""Fig. 6: rate stability and position jitter against operating point, closed form.

    python studies/fig6_sweep.py [--design FILE] [--set KEY=VALUE ...] [--out DIR]

25 log-spaced rates from 0.001 to 200 deg/s (rate_test.*), all three axes, Table 4 budgets;
also the aliasing of the speed harmonics and the Table 2 relation. Deterministic (the random
phases of Eq. 8-9 are averaged out analytically).
"""

from __future__ import annotations

import argparse
import sys

from ttdesign.design import load_design
from ttdesign.report.pipeline import write_sweep


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--design")
    parser.add_argument("--set", action="append", default=[], dest="overrides")
    parser.add_argument("--out", default="out/fig6")
    args = parser.parse_args(argv)
    out = write_sweep(load_design(args.design, args.overrides), args.out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
