"""Benchmark: how much faster than real time the three-axis Diagram simulates.

    python bench/diagram.py [--seconds 2] [--repeat 5]

All three axes in rate mode at 10 deg/s, the default design, at the servo period (1/1024 s),
with the loggers ``ttdesign simulate`` uses. Two Diagrams of the same table in one process:
the reference (Python component systems, what the linearization differentiates) as the
baseline, and the fast forms that simulation runs (C++ Drake systems only,
:mod:`ttdesign.models.fast_diagram`). The repeats alternate between the two and each keeps
its best (other load on the machine only slows a run down). Prints the CPU count, both wall
times per simulated second, their ratio and, as the last line, ``N x faster than real time``
for the fast Diagram.
"""

from __future__ import annotations

import argparse
import os
import time

from ttdesign.analysis.simulate import prepare, rate_commands
from ttdesign.design import load_design, units


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    design = load_design()
    period = design.simulation.servo_period
    commands = rate_commands(design, [10 * units.DEG] * 3)
    runs = {}
    for name, fast in (("reference", False), ("fast", True)):
        table, simulator = prepare(design, commands, fast=fast)
        simulator.AdvanceTo(0.25)  # warm-up
        runs[name] = (table, simulator)
    best = dict.fromkeys(runs, float("inf"))
    for _ in range(args.repeat):
        for name, (table, simulator) in runs.items():
            context = simulator.get_mutable_context()
            start = time.perf_counter()
            simulator.AdvanceTo(context.get_time() + args.seconds)
            best[name] = min(best[name], (time.perf_counter() - start) / args.seconds)
            for logger in table.loggers.values():
                logger.FindMutableLog(context).Clear()
    steps = 1.0 / period
    print(f"CPUs: {os.cpu_count()}; servo period {period * 1e3:.4f} ms, {steps:.0f} servo steps per simulated second")
    for name, wall in best.items():
        print(f"{name}: wall time per simulated second {wall:.3f} s ({wall / steps * 1e6:.1f} us per servo step)")
    print(f"fast forms against the reference: {best['reference'] / best['fast']:.2f} x")
    print(f"{1.0 / best['fast']:.1f} x faster than real time")


if __name__ == "__main__":
    main()
