"""Benchmark: how much faster than real time the three-axis Diagram simulates.

    python bench/diagram.py [--seconds 2] [--repeat 5]

All three axes in rate mode at 10 deg/s, the default design, at the servo period (1/1024 s),
with the loggers ``ttdesign simulate`` uses. Three runs of the same table in one process: the
reference Diagram (Python component systems, what the linearization differentiates) under
Drake's ``Simulator`` as the baseline; the fast forms that simulation runs
(:mod:`ttdesign.models.fast_diagram`, C++ Drake systems only) under Drake's ``Simulator``; and
the fast forms as simulation runs them, under the
:class:`~ttdesign.analysis.stepping.TickSimulator` (the same states and logs, one change of
state per tick instead of one per leaf). The repeats alternate between the runs and each
keeps its best (other load on the machine only slows a run down). Prints the CPU count and
the load average, the wall time per simulated second of each, their ratios, the same in the
thread's CPU time (what other load on a shared machine changes least: on an idle machine the
two agree) and, as the last line, ``N x faster than real time`` for the fast Diagram as
simulation runs it (wall time).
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
    # (name, fast forms, tick simulator): the reference always runs on Drake's Simulator.
    for name, fast, tick in (
        ("reference", False, False),
        ("fast, Drake's Simulator", True, False),
        ("fast", True, True),
    ):
        table, simulator = prepare(design, commands, fast=fast, tick=tick)
        simulator.AdvanceTo(0.25)  # warm-up
        runs[name] = (table, simulator)
    best = dict.fromkeys(runs, float("inf"))
    best_cpu = dict.fromkeys(runs, float("inf"))
    for _ in range(args.repeat):
        for name, (table, simulator) in runs.items():
            context = simulator.get_mutable_context()
            start, start_cpu = time.perf_counter(), time.thread_time()
            simulator.AdvanceTo(context.get_time() + args.seconds)
            best_cpu[name] = min(best_cpu[name], (time.thread_time() - start_cpu) / args.seconds)
            best[name] = min(best[name], (time.perf_counter() - start) / args.seconds)
            for logger in table.loggers.values():
                logger.FindMutableLog(context).Clear()
    steps = 1.0 / period
    load = " ".join(f"{x:.1f}" for x in os.getloadavg())
    print(
        f"CPUs: {os.cpu_count()}, load average {load}; servo period {period * 1e3:.4f} ms, {steps:.0f} steps per second"
    )
    for name, wall in best.items():
        cpu = best_cpu[name]
        print(
            f"{name}: wall time per simulated second {wall:.3f} s ({wall / steps * 1e6:.1f} us per servo step);"
            f" CPU time {cpu:.3f} s ({cpu / steps * 1e6:.1f} us, {1.0 / cpu:.1f} x real time)"
        )
    for name in ("fast, Drake's Simulator", "fast"):
        ratio, ratio_cpu = best["reference"] / best[name], best_cpu["reference"] / best_cpu[name]
        print(f"{name} against the reference: {ratio:.2f} x (CPU time {ratio_cpu:.2f} x)")
    drake = "fast, Drake's Simulator"
    ratio, ratio_cpu = best[drake] / best["fast"], best_cpu[drake] / best_cpu["fast"]
    print(f"tick simulator against Drake's Simulator (fast forms): {ratio:.2f} x (CPU time {ratio_cpu:.2f} x)")
    print(f"{1.0 / best['fast']:.1f} x faster than real time")


if __name__ == "__main__":
    main()
