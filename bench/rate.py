"""Benchmark: the Fig. 6 sweep by the closed form against simulation, in the same run.

    python bench/rate.py [--sim-seconds 32] [--precision 0.05]

1. The closed-form sweep (rate_test.sweep_points rates x 3 axes): the one build (the analysis
   Diagram, linearized at each operating point, what the tuner and the synthesis reuse) and
   then the sweep with every source's share (target: at most 0.2 s), and the totals alone.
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
    for axis in range(3):
        for rate in rates:  # the one build: the Diagram, linearized at each operating point
            analyzer.open_loop(axis).plant_at(float(rate))
    build_time = time.perf_counter() - start
    start = time.perf_counter()
    results = analyzer.sweep(rates)
    sweep_time = time.perf_counter() - start
    start = time.perf_counter()
    for axis in range(3):
        analyzer.interval_ppms(axis, rates)
    totals_time = time.perf_counter() - start
    closed_time = build_time + sweep_time
    print(f"CPUs: {os.cpu_count()}, load average {os.getloadavg()[0]:.2f}")
    print(
        f"closed form: build and linearize at every point {build_time:.2f} s, then {len(results)} operating points"
        f" ({len(rates)} rates x 3 axes, every source's share) in {sweep_time:.3f} s"
        f" ({sweep_time / len(results) * 1e3:.1f} ms per point); the totals alone (the tuner's) in {totals_time:.3f} s"
    )
    print(f"sweep after the build within 0.2 s: {'yes' if sweep_time <= 0.2 else 'NO'}")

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
