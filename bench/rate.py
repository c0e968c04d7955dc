"""Benchmark: the Fig. 6 sweep by the closed form against simulation, in the same run.

    python bench/rate.py [--sim-seconds 32] [--precision 0.05]

1. The closed-form sweep (rate_test.sweep_points rates x 3 axes), timed, including building
   the analysis Diagram.
2. One segment of the simulated sweep (inner axis at 10 deg/s, the fast Diagram of
   ``ttdesign sweep --method simulate``: build, checkpoint restore, statistics), timed: servo
   steps per second of computing.
3. The simulated sweep's plan at ``--precision`` (:func:`ttdesign.analysis.simulated_sweep.plan_sweep`:
   17 independent runs per point, each a warm-up, one interval to fill the delay line and its
   share of the ``1 / (2 P^2)`` independent samples): the simulated time of the whole sweep and of its longest run
   (the critical path, since a run's segments follow one another). At the measured speed this
   gives the computing time, and the wall time on N workers, ``max(total / N, longest run)``.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

from ttdesign.analysis.rate_stability import RateAnalyzer, sweep_rates
from ttdesign.analysis.simulated_sweep import SegmentTask, SweepSpec, plan_sweep, run_segment
from ttdesign.design import load_design, units


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--sim-seconds", type=float, default=32.0)
    parser.add_argument("--precision", type=float, default=0.05)
    args = parser.parse_args()
    design = load_design()
    rates = sweep_rates(design)
    start = time.perf_counter()
    analyzer = RateAnalyzer(design)
    results = analyzer.sweep(rates)
    closed_time = time.perf_counter() - start
    print(f"CPUs: {os.cpu_count()}")
    print(
        f"closed form: {len(results)} operating points ({len(rates)} rates x 3 axes) in {closed_time:.2f} s"
        f" ({closed_time / len(results) * 1e3:.1f} ms per point, Diagram build included)"
    )

    period = design.simulation.servo_period
    ticks = round(args.sim_seconds / period)
    (plan,) = plan_sweep(design, SweepSpec((2,), (10 * units.DEG,), 0.5, 1, runs=2, segment_ticks=ticks))
    plan = dataclasses.replace(plan, ticks=ticks)
    warm = run_segment(SegmentTask(design, plan, 2, 0, 0, 1, None))
    start = time.perf_counter()
    run_segment(SegmentTask(design, plan, 2, 0, 1, 1, warm))
    sim_time = time.perf_counter() - start
    steps = plan.segments()[1][1] - plan.segments()[1][0]
    steps_per_s = steps / sim_time
    print(
        f"simulation: a segment of {steps} servo steps in {sim_time:.2f} s: {steps_per_s:.0f} servo steps per second"
        f" ({steps_per_s * period:.1f} x real time, build and checkpoint included)"
    )

    plans = plan_sweep(design, SweepSpec((0, 1, 2), tuple(float(r) for r in rates), args.precision, 1))
    runs = 17
    total_sim = sum((p.warmup + p.ticks) * p.period for p in plans) * runs
    longest = max((p.warmup + p.ticks) * p.period for p in plans)
    wall = total_sim / period / steps_per_s
    critical = longest / period / steps_per_s
    print(
        f"simulated time for {args.precision:g} precision at every point: {total_sim:.3g} s"
        f" ({len(plans)} points x {runs} runs), longest run {longest:.3g} s;"
        f" at the measured speed {wall:.3g} s of computing ({wall / 3600:.3g} CPU-hours)"
    )
    for workers in (1, 2, 16, 64, 256):
        hours = max(wall / workers, critical) / 3600
        print(f"  on {workers:3d} workers: {hours:.3g} h")
    print(f"closed form {closed_time:.2f} s against simulation {wall:.3g} s")
    print(f"speed ratio: {wall / closed_time:.3g}")


if __name__ == "__main__":
    main()
