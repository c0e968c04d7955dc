"""Servo and estimator tuning: Fig. 6 for the baseline and the tuned loops, two-state against
three-state estimator, with the dominant source named at each rate.

    python studies/tuning_study.py [--design FILE] [--set KEY=VALUE ...] [--out DIR]

Each axis is tuned by SNOPT through MathematicalProgram (a few minutes for all six). Starting
points: the design's loop and 24 samples of the search box drawn with seed 0
(ttdesign.optimization.tuning.START_SEED, START_SAMPLES); the closed form is deterministic.
"""

from __future__ import annotations

import argparse
import sys

from ttdesign.design import load_design
from ttdesign.report.pipeline import write_tuning


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--design")
    parser.add_argument("--set", action="append", default=[], dest="overrides")
    parser.add_argument("--out", default="out/tuning")
    args = parser.parse_args(argv)
    out = write_tuning(load_design(args.design, args.overrides), args.out, progress=lambda m: print(m, flush=True))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
