"""``ttdesign rate``: rate stability of one axis at one rate (Eq. 5-9), closed form or simulated."""

from __future__ import annotations

import argparse

from ttdesign.analysis.rate_simulation import simulate_point
from ttdesign.analysis.rate_stability import RateAnalyzer, result_summary
from ttdesign.cli.common import AXIS_CHOICES, design_of, duration, print_json, print_lines, rate_arg, seed
from ttdesign.report.console import rate_lines, with_simulation

__all__ = ["cmd_rate"]


def cmd_rate(args: argparse.Namespace) -> int:
    design = design_of(args)
    rate = rate_arg(design, args.rate)
    axis = AXIS_CHOICES.index(args.axis)
    seconds = duration(design, args.duration, 36000.0) if args.method == "simulate" else None
    noise_seed = seed(args.seed)
    result = RateAnalyzer(design).analyze(axis, rate)
    summary = result_summary(result)
    if seconds is not None:
        sim = simulate_point(design, axis, rate, seconds, seed=noise_seed)
        summary = with_simulation(summary, sim, seconds, result.interval_ppm)
    if args.json:
        print_json(summary)
    else:
        print_lines(rate_lines(summary, args.axis))
    return 0
