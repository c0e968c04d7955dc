"""``ttdesign tune``: each axis's servo and estimator tuned for the worst 1-deg rate stability."""

from __future__ import annotations

import argparse
import sys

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
from ttdesign.design import design_to_dict, to_toml
from ttdesign.design.config import TuningSection
from ttdesign.design.schema import spec_of
from ttdesign.optimization.tuning import TuningError, tune
from ttdesign.report.console import tune_lines, tune_missed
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
    output = {
        "design": design.name,
        "estimator": tuned.estimator.kind,
        "goal_ppm": goal,
        "solver": results[0].solver,
        "goal_met": all(r.goal_met for r in results),
        "axes": axes_out,
    }
    if write is not None:
        header = f"{TUNED_MARK} from {design.name!r} (goal {goal:g} ppm)\n"
        atomic_write(write, header + to_toml(design_to_dict(tuned)))
        output["written"] = args.write
    if args.json:
        print_json(output)
    else:
        print_lines(tune_lines(list(axes_out.values())))
        if args.write:
            print(f"wrote {output['written']}")
    missed = [axes_out[r.as_dict()["axis"]] for r in results if not r.goal_met]
    if missed:
        return fail(EXIT_GOAL_NOT_MET, tune_missed(missed, goal))
    return 0
