"""``ttdesign tune``: each axis's servo and estimator tuned for the worst 1-deg rate stability."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from typing import Any

from ttdesign.analysis.parallel import available_cpus
from ttdesign.analysis.rate_stability import sweep_rates
from ttdesign.cli.common import (
    AXIS_CHOICES,
    EXIT_GOAL_NOT_MET,
    UsageError,
    design_of,
    fail,
    option,
    print_json,
    print_lines,
)
from ttdesign.design import Design, design_to_dict, to_toml, units
from ttdesign.design.config import TuningSection
from ttdesign.design.schema import spec_of
from ttdesign.optimization.tuning import AxisTuning, TuningError, tune, with_youla_filters
from ttdesign.report.console import tune_lines, tune_missed, youla_lines
from ttdesign.report.outputs import atomic_write, check_output_file

__all__ = ["TUNED_MARK", "cmd_tune"]

#: The first line of a design file that ``ttdesign tune --write`` wrote (and may replace).
TUNED_MARK = "# Written by ttdesign tune"


def cmd_tune(args: argparse.Namespace) -> int:
    """Run ``ttdesign tune`` on the parsed command line (what it does: the module docstring).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit status.
    """
    design = design_of(args)
    goal = option("--goal", args.goal, spec_of(TuningSection, "goal_ppm"))
    goal = design.tuning.goal_ppm if goal is None else goal
    iterations = option("--max-iterations", args.max_iterations, spec_of(TuningSection, "max_iterations"))
    write = check_output_file(args.write, "--write", TUNED_MARK.encode()) if args.write is not None else None
    axes = [AXIS_CHOICES.index(a) for a in (args.axis or AXIS_CHOICES)]

    def progress(message: str) -> None:
        if not args.quiet:
            print(f"ttdesign tune: {message}", file=sys.stderr)

    try:
        results, tuned = tune(design, axes, args.estimator, goal, iterations, progress)
    except TuningError as exc:
        raise UsageError(str(exc)) from None
    axes_out = {r.as_dict()["axis"]: r.as_dict() for r in results}
    output: dict[str, Any] = {
        "design": design.name,
        "estimator": tuned.estimator.kind,
        "goal_ppm": goal,
        "solver": results[0].solver,
        "goal_met": all(r.goal_met for r in results),
        "axes": axes_out,
    }
    if args.structure == "youla":
        tuned, output["youla"] = _youla_structure(tuned, results, goal, progress)
        output["goal_met"] = all(v["goal_met"] for v in output["youla"].values())
    if write is not None:
        header = f"{TUNED_MARK} from {design.name!r} (goal {goal:g} ppm)\n"
        atomic_write(write, header + to_toml(design_to_dict(tuned)))
        output["written"] = args.write
    if args.json:
        print_json(output)
    else:
        print_lines(tune_lines(list(axes_out.values())))
        print_lines(youla_lines(output.get("youla", {})))
        if args.write:
            print(f"wrote {output['written']}")
    youla = output.get("youla", {})
    missed = [
        axes_out[r.as_dict()["axis"]]
        for r in results
        if not r.goal_met and not youla.get(AXIS_CHOICES[r.axis], {}).get("goal_met")
    ]
    if missed:
        return fail(EXIT_GOAL_NOT_MET, tune_missed(missed, goal))
    return 0


def _youla_structure(
    tuned: Design, results: Sequence[AxisTuning], goal: float, progress: Callable[[str], None]
) -> tuple[Design, dict[str, Any]]:
    """The Youla filters on the tuned loop of each axis whose cascade misses ``goal``
    (:func:`ttdesign.optimization.tuning.with_youla_filters`): the design with them, and per
    axis the worst 1-deg figure over the sweep (JSON-ready)."""
    rates = [float(r) for r in sweep_rates(tuned)]
    tuned, ppms = with_youla_filters(tuned, results, goal, workers=available_cpus(), progress=progress)
    out: dict[str, Any] = {}
    for r in results:
        name = AXIS_CHOICES[r.axis]
        if r.axis not in ppms:
            out[name] = {"filter": False, "goal_met": True, "worst_interval_ppm": r.after.worst_ppm}
            continue
        ppm = ppms[r.axis]
        worst = max(ppm)
        out[name] = {
            "filter": True,
            "bands": len(rates),
            "worst_interval_ppm": worst,
            "worst_rate_dps": float(rates[ppm.index(worst)] / units.DEG),
            "goal_met": worst <= goal * (1 + 1e-9),
        }
    return tuned, out
