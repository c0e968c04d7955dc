"""Benchmark: the limit with margins (the convex program over every stabilizing controller),
one axis and rate, and the whole ``ttdesign limit``, against the limit of any LTI loop in the
same run.

    python bench/youla.py [--design FILE] [--axis inner] [--rate 5.687] [--no-sweep]

On the design state ``ttdesign limit`` judges (the loop tuned, the component models'
disturbances), prints for one axis and rate each basis level's program (its size, the optimum,
seconds, what the time went to: the Gram matrix's Lyapunov equation, the solver's rounds), then
the whole study (three axes, the Fig. 6 sweep) with and without the margins: wall seconds, the
CPU seconds of this process and its workers, the worst limit with margins per axis, the CPU
count and the load average, and as the last line ``margins / limit: N``.
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import time

from ttdesign.analysis.limit import limit_study
from ttdesign.analysis.parallel import available_cpus
from ttdesign.analysis.rate_stability import RateAnalyzer
from ttdesign.analysis.table10 import PREDICTION_VIEW, in_view
from ttdesign.analysis.youla import margin_limit
from ttdesign.analysis.youla_program import YoulaProgram
from ttdesign.design import load_design, units
from ttdesign.optimization.tuning import design_state

AXES = ("outer", "middle", "inner")


def cpu_seconds() -> float:
    """CPU seconds of this process and of its finished workers."""
    own, workers = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + workers.ru_utime + workers.ru_stime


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
    design = in_view(design_state(load_design(args.design))[0], PREDICTION_VIEW)
    print(f"CPUs: {available_cpus()}; load average {os.getloadavg()[0]:.2f}")
    one_point(design, AXES.index(args.axis), args.rate * units.DEG)
    if args.no_sweep:
        return
    start, cpu = time.perf_counter(), cpu_seconds()
    limit_study(design)
    plain, plain_cpu = time.perf_counter() - start, cpu_seconds() - cpu
    start, cpu = time.perf_counter(), cpu_seconds()
    study = limit_study(design, margins=True, workers=available_cpus())
    margins, margins_cpu = time.perf_counter() - start, cpu_seconds() - cpu
    for ax in study:
        worst = ax.worst_margins
        print(
            f"{ax.axis_name}: worst limit with margins {worst.ppm:.4f} ppm at {math.degrees(worst.rate):.4g} deg/s,"
            f" limit {ax.worst_limit.ppm:.4f} ppm, verdict {ax.verdict}"
        )
        for m, p, t in zip(ax.margins, ax.points, ax.tuned_ppm, strict=True):
            print(
                f"  {math.degrees(m.rate):8.4g} deg/s: tuned {t:.4f}, limit {p.ppm:.4f}, with margins {m.ppm:.4f}"
                f" (level {m.level}, basis {m.basis_size}, GM {m.gain_margin_db:.2f} dB, PM"
                f" {m.phase_margin_deg:.1f} deg, {m.seconds:.1f} s)"
            )
    print(
        f"limit of any LTI loop: {plain:.1f} s ({plain_cpu:.1f} CPU-s); with margins: {margins:.1f} s"
        f" ({margins_cpu:.1f} CPU-s); load average {os.getloadavg()[0]:.2f}"
    )
    print(f"margins / limit: {margins / plain:.1f}")


if __name__ == "__main__":
    main()
