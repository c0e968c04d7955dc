"""``ttdesign budget``: the pointing and the rate error budgets (MathematicalProgram)."""

from __future__ import annotations

import argparse
import sys

from ttdesign.cli.common import EXIT_GOAL_NOT_MET, design_of, option, print_json, print_lines
from ttdesign.design import Design, units
from ttdesign.design.config import TuningSection
from ttdesign.design.schema import spec, spec_of
from ttdesign.optimization.budget import BudgetInfeasible, allocate_pointing, allocate_rate
from ttdesign.report.console import budget_lines

__all__ = ["cmd_budget"]


def _goal_arcsec(design: Design, text: str | None) -> float:
    """The pointing budget's goal (rad): at least ten certificate gaps, at most 1e6 arcsec."""

    if text is None:
        return design.pointing.goal
    gap = design.pointing.certificate_gap / units.ARCSEC
    note = "at least 10 pointing.certificate_gap_arcsec"
    return option("--goal", text, spec("quantity", "--goal", "arcsec", 10 * gap, 1e6, note=note))


def cmd_budget(args: argparse.Namespace) -> int:
    design = design_of(args)
    try:
        if args.budget_kind == "pointing":
            goal = _goal_arcsec(design, args.goal)
            result = allocate_pointing(design, goal, args.objective).as_dict()
        else:
            goal = 1.0 if args.goal is None else option("--goal", args.goal, spec_of(TuningSection, "goal_ppm"))
            result = allocate_rate(design, goal).as_dict()
    except BudgetInfeasible as exc:
        print(f"ttdesign: goal not reached: {exc}", file=sys.stderr)
        return EXIT_GOAL_NOT_MET
    if args.json:
        print_json(result)
    else:
        print_lines(budget_lines(args.budget_kind, result))
    return 0
