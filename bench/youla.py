"""Benchmark: the limit with margins (the convex program over every stabilizing controller),
one axis and rate, and the whole ``ttdesign limit``, against the limit of any LTI loop in the
same run.

    python bench/youla.py [--design FILE] [--axis inner] [--rate 5.687] [--no-sweep]

Prints, for one axis and rate, each basis level's program (its size, the optimum, seconds,
what the time went to: the Gram matrix's Lyapunov equation, the frequency responses, the
solver's rounds), then the whole study (three axes, the Fig. 6 sweep) with and without the
margins, seconds each and their ratio, the CPU count and the load average, and as the last
line ``margins / limit: N``.
"""

from __future__ import annotations

import argparse
import math
import os
import time

from ttdesign.analysis.limit import limit_study
from ttdesign.analysis.parallel import available_cpus
from ttdesign.analysis.rate_stability import RateAnalyzer
from ttdesign.analysis.youla import margin_limit
from ttdesign.analysis.youla_program import YoulaProgram
from ttdesign.design import load_design, units

AXES = ("outer", "middle", "inner")


def one_point(design, axis: int, rate: float) -> None:
    analyzer = RateAnalyzer(design)
    analyzer.open_loop(axis).plant_at(rate)  # the linearization, once, outside the timing
    for level in (0, 1, 2):
        start = time.perf_counter()
        program = YoulaProgram.build(analyzer, axis, rate, level)
        built = time.perf_counter() - start
        start = time.perf_counter()
        point = margin_limit(analyzer, axis, rate, (level,))
        seconds = time.perf_counter() - start
        print(
            f"level {level}: {program.size} coefficients, {point.ppm:.4f} ppm (design's loop {point.design_ppm:.4f}),"
            f" {seconds:.1f} s ({built:.1f} s of it one program's Gram matrices), {point.status}"
        )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--design", default=None)
    parser.add_argument("--axis", choices=AXES, default="inner")
    parser.add_argument("--rate", type=float, default=5.687, help="deg/s")
    parser.add_argument("--no-sweep", action="store_true", help="one point only")
    args = parser.parse_args()
    design = load_design(args.design)
    print(f"CPUs: {available_cpus()}; load average {os.getloadavg()[0]:.2f}")
    one_point(design, AXES.index(args.axis), args.rate * units.DEG)
    if args.no_sweep:
        return
    start = time.perf_counter()
    limit_study(design)
    plain = time.perf_counter() - start
    start = time.perf_counter()
    study = limit_study(design, margins=True, workers=available_cpus())
    margins = time.perf_counter() - start
    for ax in study:
        worst = ax.worst_margins
        print(f"{ax.axis_name}: worst limit with margins {worst.ppm:.4f} ppm at {math.degrees(worst.rate):.4g} deg/s")
    print(f"limit of any LTI loop: {plain:.1f} s; with margins: {margins:.1f} s; load average {os.getloadavg()[0]:.2f}")
    print(f"margins / limit: {margins / plain:.1f}")


if __name__ == "__main__":
    main()
