"""Fig. 5: autocorrelation of the rate process at a steady 1 rad/s (inner axis).

    python studies/fig5_autocorrelation.py [--duration 20] [--seed 1] [--out DIR]

Simulated (on-line autocorrelator, 1 s correlation interval, one sample per servo period of
1/1024 s) against the closed form, plus the Allan deviation of the rate. Seeded: the seed and
the number of servo steps are written with the results.
"""

from __future__ import annotations

import argparse
import sys

from ttdesign.design import load_design
from ttdesign.report.pipeline import write_fig5


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--design")
    parser.add_argument("--set", action="append", default=[], dest="overrides")
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument("--out", default="out/fig5")
    args = parser.parse_args(argv)
    out = write_fig5(load_design(args.design, args.overrides), args.out, args.duration, args.seed)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
