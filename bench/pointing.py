"""Benchmark: one certified worst case against a brute-force grid, in the same run.

    python bench/pointing.py [--step-deg 2] [--repeat 20]

The brute force evaluates the same small-angle model on a full grid over the gimbal angles the
errors depend on (middle and inner for the default convention), with every sign pattern of the
nine errors. The last line is ``speed ratio: N`` (brute-force time over certified time).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

from ttdesign.analysis.pointing import brute_force_worst_case, worst_case
from ttdesign.design import units
from ttdesign.models.kinematics import ErrorSet, convention


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--step-deg", type=float, default=2.0)
    parser.add_argument("--repeat", type=int, default=20)
    args = parser.parse_args()
    a = units.ARCSEC
    errors = ErrorSet.uniform(a, a, a)  # Table 3, row 4
    conv = convention()
    worst_case(errors, conv)  # warm-up (imports, caches)
    times = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        wc = worst_case(errors, conv)
        times.append(time.perf_counter() - t0)
    certified = statistics.median(times)
    t0 = time.perf_counter()
    brute, where = brute_force_worst_case(errors, conv, step=math.radians(args.step_deg))
    brute_time = time.perf_counter() - t0
    print("case: Table 3 row 4 (1 arcsec of every error on every axis)")
    print(
        f"certified: max {wc.value_linear / a:.6f} arcsec, bound {wc.upper_bound_linear / a:.6f} arcsec, "
        f"{wc.cells} cells, {certified * 1e3:.2f} ms (median of {args.repeat})"
    )
    print(
        f"brute force {args.step_deg:g} deg grid: max {brute / a:.6f} arcsec at middle "
        f"{math.degrees(where[1]):.1f} inner {math.degrees(where[2]):.1f} deg, {brute_time * 1e3:.1f} ms"
    )
    print(f"certified >= brute force: {wc.value_linear >= brute}")
    print(f"speed ratio: {brute_time / certified:.0f}")


if __name__ == "__main__":
    main()
