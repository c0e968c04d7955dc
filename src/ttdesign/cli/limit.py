"""``ttdesign limit``: the best any LTI loop and the best loop with margins can do over 1 deg,
beside the design's loop."""

from __future__ import annotations

import argparse

from ttdesign.analysis.limit import LimitError, limit_study
from ttdesign.analysis.parallel import available_cpus
from ttdesign.analysis.rate_stability import sweep_rates
from ttdesign.analysis.table10 import PREDICTION_VIEW, in_view
from ttdesign.analysis.youla_program import BASIS_LEVELS
from ttdesign.cli.common import (
    AXIS_CHOICES,
    UsageError,
    count,
    design_of,
    print_json,
    print_lines,
    sweep_rates_arg,
)
from ttdesign.optimization.tuning import design_state
from ttdesign.report.console import limit_lines
from ttdesign.report.limit_tables import limit_summary
from ttdesign.report.outputs import check_output_folder
from ttdesign.report.pipeline import write_limit

__all__ = ["cmd_limit"]


def cmd_limit(args: argparse.Namespace) -> int:
    """The limit of any LTI loop and the limit with margins (unless ``--no-margins``) beside the
    loop of the design state (tuned, unless ``--no-tune``): a diagnosis, so exit 0 whatever the
    verdict (2 for bad input, or a plant the limit does not cover).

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
    rates = sweep_rates_arg(design, args.rates) or tuple(float(r) for r in sweep_rates(design))
    axes = [AXIS_CHOICES.index(a) for a in dict.fromkeys(args.axis or AXIS_CHOICES)]
    out = check_output_folder(args.out, "--out") if args.out is not None else None
    top = count("--basis-level", args.basis_level, 0, max(BASIS_LEVELS))
    levels = BASIS_LEVELS if top is None else tuple(k for k in BASIS_LEVELS if k <= top)
    state, loop = design_state(design, args.tune)
    try:  # beside the prediction Table 10 judges (the component models' disturbances), as the report
        study = limit_study(
            in_view(state, PREDICTION_VIEW), axes, rates, margins=args.margins, workers=available_cpus(), levels=levels
        )
    except LimitError as exc:
        raise UsageError(f"limit: {exc}") from None
    if out is not None:
        write_limit(study, out)
    if args.json:
        print_json(limit_summary(design.name, study, loop))
        return 0
    print_lines(limit_lines(study, loop))
    if out is not None:
        print(f"wrote {args.out}/limit.csv, limit.md, fig6_limit.png, fig6_limit.svg")
    return 0
