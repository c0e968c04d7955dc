"""``ttdesign synthesize``: the least costly table meeting every Table 10 line."""

from __future__ import annotations

import argparse
import math
import sys

from tqdm import tqdm

from ttdesign.cli.common import (
    EXIT_GOAL_NOT_MET,
    MAX_WORKERS,
    count,
    design_of,
    fail,
    option,
    print_json,
    print_lines,
)
from ttdesign.cli.scheduler import scheduler_arg
from ttdesign.design.schema import spec
from ttdesign.optimization.synthesis import SynthesisInfeasible, synthesize
from ttdesign.report.console import synthesis_lines
from ttdesign.report.outputs import check_output_folder
from ttdesign.report.pipeline import write_synthesis

__all__ = ["cmd_synthesize"]


def cmd_synthesize(args: argparse.Namespace) -> int:
    """Run ``ttdesign synthesize`` on the parsed command line (what it does: the module docstring).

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
    margin = option("--margin", args.margin, spec("quantity", "--margin", "1", 0.0, 0.5))
    max_cost = option("--max-cost", args.max_cost, spec("quantity", "--max-cost", "1", 1e-9, 1e9))
    workers = count("--workers", args.workers, 1, MAX_WORKERS)
    out = check_output_folder(args.out, "--out")
    scheduler = scheduler_arg(args.scheduler)
    with tqdm(total=None, unit="candidate", disable=args.quiet, file=sys.stderr, desc="ttdesign synthesize") as bar:

        def progress(what: str, done: int, total: int) -> None:
            bar.total = total
            bar.n = done
            bar.set_postfix_str(what[:60])
            bar.refresh()

        try:
            syn = synthesize(
                design,
                margin or 0.0,
                math.inf if max_cost is None else max_cost,
                scheduler=scheduler,
                workers=workers,
                progress=progress,
                structure=args.structure,
            )
        except SynthesisInfeasible as exc:
            bar.close()
            return fail(EXIT_GOAL_NOT_MET, str(exc))
    write_synthesis(syn, out)
    best = syn.best
    assert best is not None  # synthesize raises SynthesisInfeasible when there is none
    output = {
        "written": str(out),
        "candidate": best.candidate.label,
        "cost": best.cost,
        "input_cost": syn.input_cost,
        "changes": {c.key: {"before": c.before, "after": c.after, "cost": c.cost} for c in syn.changes},
        "lines_passed": sum(ln.passed for ln in best.lines),
        "lines": len(best.lines),
    }
    if args.json:
        print_json(output)
    else:
        print_lines(synthesis_lines(output, syn))
    return 0
