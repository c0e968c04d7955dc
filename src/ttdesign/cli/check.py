"""``ttdesign check``: does this design meet Table 10, by how much, and what fixes each failing
line: the compliance table of the design state (its loop tuned, unless ``--no-tune``) with the
fixes, nothing else, for what-ifs. Exit 0 every line passes, 1 some fail, 2 bad input."""

from __future__ import annotations

import argparse
import dataclasses

from ttdesign.analysis.table10 import Evaluator, compliance
from ttdesign.cli.common import EXIT_GOAL_NOT_MET, design_of, print_json, print_lines
from ttdesign.optimization.fixes import fixes
from ttdesign.optimization.tuning import design_state
from ttdesign.report.datasheet import check_lines
from ttdesign.report.summary import fixes_record

__all__ = ["cmd_check"]


def cmd_check(args: argparse.Namespace) -> int:
    design = design_of(args)
    state, loop = design_state(design, args.tune)
    ev = Evaluator(state)
    lines = compliance(state, ev)
    found = fixes(state, lines, ev)
    failed = [ln for ln in lines if not ln.passed]
    if args.json:
        print_json(
            {
                "design": design.name,
                "loop": loop,
                "passed": len(lines) - len(failed),
                "lines": len(lines),
                "compliance": [dataclasses.asdict(ln) | {"verdict": ln.verdict} for ln in lines],
                "fixes": fixes_record(found),
            }
        )
    else:
        print_lines(check_lines(design.name, loop, lines, found))
    return EXIT_GOAL_NOT_MET if failed else 0
