"""Benchmark: the three axes' tuning on this machine's CPUs against this process alone, same run.

    python bench/tune_axes.py [--rounds 2]

``tune_axes`` on the default design (each axis's multistart and SNOPT) twice per round: with
``workers=1`` (every axis in this process, one after another: the baseline) and with its
default (on 2 CPUs the last axis on one spawned worker while this process tunes the others; on
more, a pool of one worker per axis). Each worker pays the interpreter's start and the imports,
so the figure includes them. Prints the CPU count, each time (best of the rounds), whether the
two gave the same worst 1-deg figures, and as the last line ``speed ratio: N`` (the baseline's
time over the default's).
"""

from __future__ import annotations

import argparse
import os
import time

from ttdesign.analysis.parallel import available_cpus
from ttdesign.design import load_design
from ttdesign.optimization.tuning import tune_axes


def _timed(design, workers: int | None):
    start = time.perf_counter()
    found = tune_axes(design, workers=workers)
    return time.perf_counter() - start, [r.after.worst_ppm if r else None for r, _ in found]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    design = load_design()
    print(f"CPUs: {available_cpus()}; load average {os.getloadavg()[0]:.2f}")
    alone, default = float("inf"), float("inf")
    for _ in range(args.rounds):
        t_alone, ppm_alone = _timed(design, 1)
        t_default, ppm_default = _timed(design, None)
        alone, default = min(alone, t_alone), min(default, t_default)
    print(f"{'baseline: three axes in this process':44s} {alone:7.2f} s")
    print(f"{'three axes, the default':44s} {default:7.2f} s")
    print(f"same worst 1-deg figures: {ppm_alone == ppm_default} {ppm_default}")
    print(f"speed ratio: {alone / default:.2f}")


if __name__ == "__main__":
    main()
