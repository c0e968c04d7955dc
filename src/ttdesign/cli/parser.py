"""The command line's arguments: one subcommand per job, each with the options it takes.

Standard library only (with the light :mod:`ttdesign.cli.common`): building the parser,
``--help`` and argument errors import no model. Each subcommand names the function that runs
it as ``"<module>:<function>"`` of :mod:`ttdesign.cli`, imported only when it is chosen.
"""

from __future__ import annotations

import argparse
import re

from ttdesign import __version__
from ttdesign.cli.common import AXIS_CHOICES, STRUCTURES, UsageError

__all__ = ["build_parser"]


#: A command-line value that starts with a minus but is a number, not an option: ``-1``,
#: ``-0.5``, ``-1e3``, ``-inf``, ``-nan``, ``-0.1,0.2`` (argparse's own pattern knows only the
#: first two, and reads the others as an unknown option instead of giving the value's range).
_NEGATIVE_VALUE = re.compile(r"^-(?:\d|\.\d|(?:inf|infinity|nan)(?:$|[,\s]))", re.IGNORECASE)


class _Parser(argparse.ArgumentParser):
    """argparse with its errors as one line (raised, so that :func:`main` prints them), and
    every negative number read as a value (checked, with its range, by the option's reader)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_VALUE

    def error(self, message: str):
        raise UsageError(f"{message} (see: {self.prog} --help)")


def _common() -> argparse.ArgumentParser:
    common = _Parser(add_help=False)
    common.add_argument("--design", metavar="FILE", help="design file (TOML) laid over the built-in default")
    common.add_argument(
        "--set",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        dest="overrides",
        help="override one design value, e.g. --set pointing.wobble_arcsec=0.01 (repeatable)",
    )
    return common


def build_parser() -> argparse.ArgumentParser:
    """The ``ttdesign`` argument parser with every subcommand and its options.

    Returns
    -------
    argparse.ArgumentParser
        The parser.
    """
    common = _common()
    parser = _Parser(prog="ttdesign", description="Design and analysis of high-accuracy three-axis test tables.")
    parser.add_argument("--version", action="version", version=f"ttdesign {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    _add_analysis_commands(sub, common)
    _add_design_commands(sub, common)
    _add_output_commands(sub, common)
    return parser


def _add_analysis_commands(sub, common: argparse.ArgumentParser) -> None:
    """pointing, diagram, simulate, rate, limit, sweep: the models of one design."""
    p_point = sub.add_parser("pointing", parents=[common], help="certified worst-case pointing error (Eq. 1-4)")
    for flag in ("encoder", "orthogonality", "wobble"):
        p_point.add_argument(
            f"--{flag}",
            metavar="ARCSEC",
            help=f"peak {flag} error in arcsec: one value (all axes) or three, outer,middle,inner",
        )
    p_point.add_argument("--json", action="store_true", help="print the result as JSON")
    p_point.set_defaults(func="pointing:cmd_pointing")

    p_diag = sub.add_parser("diagram", parents=[common], help="the whole Diagram as SVG")
    p_diag.add_argument("--svg", required=True, metavar="PATH", help="output SVG file")
    p_diag.add_argument("--depth", default="2", metavar="N", help="nesting depth shown (default 2: inside each axis)")
    p_diag.set_defaults(func="diagram:cmd_diagram")

    p_sim = sub.add_parser("simulate", parents=[common], help="simulate all three axes in rate mode")
    p_sim.add_argument("--rate", required=True, metavar="DEG_PER_S", help="commanded rate, deg/s")
    p_sim.add_argument("--duration", required=True, metavar="S", help="simulated time, s")
    p_sim.add_argument("--seed", default=None, metavar="N", help="noise seed (default: simulation.seed)")
    p_sim.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p_sim.add_argument("--quiet", action="store_true", help="no progress bar")
    p_sim.set_defaults(func="simulate:cmd_simulate")

    p_rate = sub.add_parser("rate", parents=[common], help="rate stability of one axis at one rate (Eq. 5-9)")
    p_rate.add_argument("--axis", choices=AXIS_CHOICES, default="inner")
    p_rate.add_argument("--rate", required=True, metavar="DEG_PER_S")
    p_rate.add_argument("--method", choices=("analytic", "simulate"), default="analytic")
    p_rate.add_argument("--duration", default="20", metavar="S", help="simulated time (simulate)")
    p_rate.add_argument("--seed", default=None, metavar="N", help="noise seed (default: simulation.seed)")
    p_rate.add_argument("--json", action="store_true")
    p_rate.set_defaults(func="rate:cmd_rate")

    p_limit = sub.add_parser(
        "limit",
        parents=[common],
        help="the best any LTI loop and the best loop with margins can do over 1 deg, beside the design's loop",
    )
    p_limit.add_argument("--axis", choices=AXIS_CHOICES, action="append", help="axis (repeatable; default all)")
    p_limit.add_argument("--rates", metavar="LIST", help="rates in deg/s, comma-separated (default Fig. 6's)")
    p_limit.add_argument("--out", metavar="DIR", help="also write the table (CSV, Markdown) and the figure here")
    p_limit.add_argument(
        "--no-tune", dest="tune", action="store_false", help="beside the design file's loop as it is (no tuning)"
    )
    p_limit.add_argument(
        "--no-margins",
        dest="margins",
        action="store_false",
        help="the limit of any LTI loop only (seconds, not minutes)",
    )
    p_limit.add_argument(
        "--basis-level",
        metavar="N",
        help="the largest basis level of the limit with margins (0 fastest, an upper bound; default 2, each level"
        " tried until the optimum stops moving)",
    )
    p_limit.add_argument("--json", action="store_true")
    p_limit.set_defaults(func="limit:cmd_limit")

    p_sweep = sub.add_parser("sweep", parents=[common], help="the Fig. 6 sweep over the rate range, all axes")
    p_sweep.add_argument("--out", default="out/sweep", metavar="DIR")
    p_sweep.add_argument(
        "--method",
        choices=("analytic", "simulate"),
        default="analytic",
        help="closed form, or simulation (checkpointed)",
    )
    p_sweep.add_argument("--axis", nargs="+", choices=AXIS_CHOICES, help="simulate: the axes (default all)")
    p_sweep.add_argument("--rates", metavar="LIST", help="simulate: rates in deg/s, comma-separated (default Fig. 6's)")
    p_sweep.add_argument("--precision", metavar="P", help="simulate: relative standard error per point (default 0.05)")
    p_sweep.add_argument("--seed", metavar="N", help="simulate: seed of every noise stream (default simulation.seed)")
    p_sweep.add_argument("--workers", metavar="N", help="simulate: local worker processes (default: the CPUs)")
    p_sweep.add_argument("--scheduler", metavar="ADDRESS", help="simulate: run the segments on this Dask scheduler")
    p_sweep.add_argument("--resume", action="store_true", help="simulate: continue the sweep in --out")
    p_sweep.add_argument("--runs", metavar="N", help="simulate: independent runs per point (default 1)")
    p_sweep.add_argument("--segment-s", metavar="S", help="simulate: simulated seconds per segment (default 1024)")
    p_sweep.add_argument("--quiet", action="store_true", help="simulate: no progress bar")
    p_sweep.set_defaults(func="sweep:cmd_sweep")


def _add_design_commands(sub, common: argparse.ArgumentParser) -> None:
    """design show, budget, calibrate, tune: what to set a design to."""
    p_design = sub.add_parser("design", help="show the effective design")
    design_sub = p_design.add_subparsers(dest="design_command", required=True)
    p_show = design_sub.add_parser("show", parents=[common], help="print the effective design as TOML")
    p_show.set_defaults(func="design:cmd_design_show")

    p_budget = sub.add_parser("budget", help="error-budget allocation (MathematicalProgram)")
    budget_sub = p_budget.add_subparsers(dest="budget_kind", required=True)
    p_bp = budget_sub.add_parser("pointing", parents=[common], help="allocate the nine pointing tolerances")
    p_bp.add_argument("--goal", default=None, metavar="ARCSEC")
    p_bp.add_argument("--objective", choices=("equal", "cost"), default="equal")
    p_bp.add_argument("--json", action="store_true")
    p_bp.set_defaults(func="budget:cmd_budget")
    p_br = budget_sub.add_parser("rate", parents=[common], help="allocate the Table 4 items")
    p_br.add_argument("--goal", default=None, metavar="PPM")
    p_br.add_argument("--json", action="store_true")
    p_br.set_defaults(func="budget:cmd_budget", objective="equal")

    p_cal = sub.add_parser("calibrate", parents=[common], help="sensor calibration studies")
    p_cal.add_argument("sensor", choices=("inductosyn", "encoder"))
    p_cal.add_argument("--seed", default="0", metavar="N")
    p_cal.set_defaults(func="calibrate:cmd_calibrate")

    p_check = sub.add_parser(
        "check", parents=[common], help="Table 10 for the design (its loop tuned), by how much, and the fixes"
    )
    p_check.add_argument(
        "--no-tune", dest="tune", action="store_false", help="judge the design file's loop as it is (no tuning)"
    )
    p_check.add_argument("--json", action="store_true")
    p_check.set_defaults(func="check:cmd_check")

    p_tune = sub.add_parser(
        "tune", parents=[common], help="tune the servo and estimator for the worst 1-deg rate stability"
    )
    p_tune.add_argument("--axis", choices=AXIS_CHOICES, action="append", help="axis to tune (repeatable; default all)")
    p_tune.add_argument("--estimator", choices=("two_state", "three_state"), default=None)
    p_tune.add_argument("--goal", default=None, metavar="PPM", help="default: tuning.goal_ppm")
    p_tune.add_argument("--max-iterations", default=None, metavar="N", help="solver major iterations")
    p_tune.add_argument("--write", metavar="FILE", help="write the design with the tuned loop (TOML)")
    p_tune.add_argument(
        "--structure",
        choices=STRUCTURES,
        default="cascade",
        help="cascade: the PI/P servo and estimator (Fig. 4); youla: the cascade and, where it misses the goal,"
        " the best loop with margins as Youla filters per rate band (minutes)",
    )
    p_tune.add_argument("--json", action="store_true")
    p_tune.add_argument("--quiet", action="store_true", help="no progress messages")
    p_tune.set_defaults(func="tune:cmd_tune")


def _add_output_commands(sub, common: argparse.ArgumentParser) -> None:
    """synthesize, report: the whole-table jobs that write a folder."""
    p_syn = sub.add_parser(
        "synthesize",
        parents=[common],
        help="the cheapest table (the [cost] model) that meets every Table 10 line",
    )
    p_syn.add_argument("--out", required=True, metavar="DIR", help="output folder (design.toml, tables, front)")
    p_syn.add_argument("--margin", default=None, metavar="FRACTION", help="margin on the modelled lines (default 0)")
    p_syn.add_argument("--max-cost", default=None, metavar="C", help="largest total cost to consider (cost units)")
    p_syn.add_argument("--workers", metavar="N", help="local worker processes (default: the CPUs)")
    p_syn.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler (tcp://HOST:PORT) instead")
    p_syn.add_argument(
        "--structure",
        choices=STRUCTURES,
        default="cascade",
        help="the loops a candidate may fly: cascade, or youla: also Youla filters on each axis whose cascade"
        " misses the rate goal, where they let the continuous values cost less (minutes per such candidate)",
    )
    p_syn.add_argument("--json", action="store_true")
    p_syn.add_argument("--quiet", action="store_true", help="no progress bar")
    p_syn.set_defaults(func="synthesize:cmd_synthesize")

    p_report = sub.add_parser(
        "report", parents=[common], help="the design report: Table 10 compliance, every table, figure and trade"
    )
    p_report.add_argument("--out", default="report", metavar="DIR", help="output folder (default: report)")
    p_report.add_argument(
        "--scheduler", metavar="ADDRESS", help="run the sections on this Dask scheduler (pip install ttdesign[dask])"
    )
    p_report.add_argument("--workers", metavar="N", help="local worker processes (default: the CPUs)")
    p_report.add_argument(
        "--no-tune", dest="tune", action="store_false", help="skip the servo tuning (the tuned Fig. 6 and rate line)"
    )
    p_report.add_argument("--cache", metavar="DIR", help="result cache (default: .ttdesign-cache beside --out)")
    p_report.add_argument("--no-cache", action="store_true", help="compute everything, store nothing")
    p_report.add_argument("--samples", metavar="N", help="Monte Carlo pointing samples (default 200000)")
    p_report.add_argument("--seed", default=None, metavar="N", help="Monte Carlo seed (default 0)")
    p_report.add_argument("--quiet", action="store_true", help="no progress bar")
    p_report.add_argument(
        "--pdf", action="store_true", help="also report.pdf, printed by headless Chromium (skipped, one line, without)"
    )
    p_report.add_argument(
        "--no-3d", dest="scene3d", action="store_false", help="skip the 3D page (Meshcat) and its simulated rate run"
    )
    p_report.add_argument(
        "--synthesis",
        metavar="PATH",
        help="summary.json (or folder) of ttdesign synthesize: the summary shows each failing line's cheapest fix",
    )
    p_report.set_defaults(func="report:cmd_report")
