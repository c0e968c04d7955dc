"""Pointing error with the nine errors and the gimbal angles drawn at random (uniform within
the design's peak tolerances), next to the certified worst case of Eq. 1-4.

    python studies/pointing_montecarlo.py [--samples 1000000] [--seed 0] [--scheduler ADDRESS]

Seed 0 and 1,000,000 samples by default, drawn in chunks of 20,000 with one spawned seed per
chunk, so the result is the same on the local process pool or a Dask cluster (--scheduler).
"""

from __future__ import annotations

import argparse
import sys

from ttdesign.design import load_design
from ttdesign.report.pipeline import write_montecarlo


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--design")
    parser.add_argument("--set", action="append", default=[], dest="overrides")
    parser.add_argument("--samples", type=int, default=1_000_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--scheduler", help="Dask scheduler address (pip install ttdesign[dask])")
    parser.add_argument("--out", default="out/montecarlo")
    args = parser.parse_args(argv)
    design = load_design(args.design, args.overrides)
    out = write_montecarlo(design, args.out, args.samples, args.seed, args.scheduler)
    print(f"wrote {out} (seed {args.seed}, {args.samples} samples)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
