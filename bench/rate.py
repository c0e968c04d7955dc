"""Benchmark: the Fig. 6 sweep by the closed form against simulation, in the same run.

    python bench/rate.py [--sim-seconds 5]

1. The closed-form sweep (rate_test.sweep_points rates x 3 axes), timed, including building
   the analysis Diagram.
2. A simulation segment of the inner axis at 10 deg/s, timed: servo steps per second.
3. The simulated time each sweep point needs for 5% statistical precision of its rate
   stability over 1 deg: about 1/(2 * 0.05^2) = 200 independent intervals (the standard error
   of an rms from n independent samples is 1/sqrt(2 n)), so 200 x (1 deg / rate), and at least
   one revolution so every harmonic is averaged. At the measured steps per second this gives
   the simulation time of the sweep, and the ratio to the closed form.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ttdesign.analysis.rate_stability import RateAnalyzer, simulate_point, sweep_rates
from ttdesign.design import load_design, units


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--sim-seconds", type=float, default=5.0)
    args = parser.parse_args()
    design = load_design()
    rates = sweep_rates(design)
    start = time.perf_counter()
    analyzer = RateAnalyzer(design)
    results = analyzer.sweep(rates)
    closed_time = time.perf_counter() - start
    print(
        f"closed form: {len(results)} operating points ({len(rates)} rates x 3 axes) in {closed_time:.2f} s"
        f" ({closed_time / len(results) * 1e3:.1f} ms per point, Diagram build included)"
    )

    start = time.perf_counter()
    point = simulate_point(design, 2, 10 * units.DEG, args.sim_seconds, warmup=0.5, batches=2)
    sim_time = time.perf_counter() - start
    steps_per_s = point.steps / sim_time
    period = design.simulation.servo_period
    print(
        f"simulation: {point.steps} servo steps in {sim_time:.2f} s: {steps_per_s:.0f} servo steps per second"
        f" ({steps_per_s * period:.1f} x real time)"
    )

    theta0 = design.rate_test.interval
    needed = np.array([max(200.0 * theta0 / r, 2 * np.pi / r) for r in rates]) * 3  # three axes
    total_sim = needed.sum()
    wall = total_sim / period / steps_per_s
    print(
        f"simulated time for 5% precision at every point: {total_sim:.3g} s"
        f" ({total_sim / 86400 / 365:.3g} years); at the measured speed {wall:.3g} s of computing"
    )
    print(f"closed form {closed_time:.2f} s against simulation {wall:.3g} s")
    print(f"speed ratio: {wall / closed_time:.3g}")


if __name__ == "__main__":
    main()
