"""Benchmark: the tuner with exact gradients against the former finite differences, same run.

    python bench/tune.py [--axis inner] [--max-iterations 60]

Both tune one axis of the default design from the same starts with the same program:

- exact: the plant linearized once per sweep rate, each candidate's closed loop assembled by
  matrix algebra, every function with its exact gradient (reverse mode, envelope theorem);
- finite differences (the method before): each candidate's servo and estimator put into the
  closed-loop Diagram, the Diagram linearized again at every rate, the gradient by forward
  differences in log space.

Prints each one's optimum (worst 1-deg ppm, margins), candidates evaluated and seconds, the
CPU count, and as the last line ``speed ratio: N`` (finite-difference time over exact time).
"""

from __future__ import annotations

import argparse
import time

from ttdesign.analysis.parallel import available_cpus
from ttdesign.design import load_design
from ttdesign.optimization.tuning import tune_axis

AXES = ("outer", "middle", "inner")


def run(design, axis: int, gradient: str, iterations: int):
    start = time.perf_counter()
    result = tune_axis(design, axis, max_iterations=iterations, gradient=gradient)
    return result, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--axis", choices=AXES, default="inner")
    parser.add_argument("--max-iterations", type=int, default=60)
    args = parser.parse_args()
    design = load_design()
    axis = AXES.index(args.axis)
    print(f"CPUs: {available_cpus()}; {args.axis} axis of the default design, two-state estimator")
    times = {}
    for gradient in ("exact", "finite_difference"):
        result, seconds = run(design, axis, gradient, args.max_iterations)
        times[gradient] = seconds
        d = result.as_dict()
        print(
            f"{gradient:>17}: worst {d['worst_interval_ppm_after']:.6g} ppm, GM {d['gain_margin_db']:.3g} dB,"
            f" PM {d['phase_margin_deg']:.3g} deg, {d['evaluations']} evaluations, {seconds:.1f} s"
            f" ({d['solver_status']})"
        )
    print(f"speed ratio: {times['finite_difference'] / times['exact']:.1f}")


if __name__ == "__main__":
    main()
