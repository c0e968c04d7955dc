"""Benchmark: how much faster than real time the three-axis Diagram simulates.

    python bench/diagram.py [--seconds 4] [--repeat 3]

All three axes in rate mode at 10 deg/s, the default design, at the servo period (1/1024 s),
with the loggers ``ttdesign simulate`` uses. Prints the wall time per simulated second (best
of the repeats) and, as the last line, ``N x faster than real time``.
"""

from __future__ import annotations

import argparse
import time

from ttdesign.analysis.simulate import prepare, rate_commands
from ttdesign.design import load_design, units


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, default=4.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    design = load_design()
    period = design.simulation.servo_period
    table, simulator = prepare(design, rate_commands(design, [10 * units.DEG] * 3))
    context = simulator.get_mutable_context()
    simulator.AdvanceTo(0.25)  # warm-up
    best = float("inf")
    for _ in range(args.repeat):
        start = time.perf_counter()
        simulator.AdvanceTo(context.get_time() + args.seconds)
        best = min(best, (time.perf_counter() - start) / args.seconds)
        for logger in table.loggers.values():
            logger.FindMutableLog(context).Clear()
    steps = 1.0 / period
    print(f"servo period {period * 1e3:.4f} ms, {steps:.0f} servo steps per simulated second")
    print(f"wall time per simulated second: {best:.3f} s ({best / steps * 1e6:.1f} us per servo step)")
    print(f"{1.0 / best:.1f} x faster than real time")


if __name__ == "__main__":
    main()
