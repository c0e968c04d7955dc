"""The ``ttdesign`` command line.

Every command takes ``--design FILE`` and ``--set KEY=VALUE`` (dotted keys, repeatable).
Invalid input ends with one line ``ttdesign: error: ...`` naming the key and the allowed range,
exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import Any

from ttdesign.design import Design, DesignError, design_to_dict, load_design, to_toml

__all__ = ["build_parser", "main"]


class UsageError(ValueError):
    """A command-line value outside its allowed range."""


def _common() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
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


def _design(args: argparse.Namespace, extra: Sequence[str] = ()) -> Design:
    return load_design(args.design, [*args.overrides, *extra])


def _print_json(data: Any) -> None:
    print(json.dumps(data, indent=2))


# -- design ---------------------------------------------------------------------------------


def cmd_design_show(args: argparse.Namespace) -> int:
    print(to_toml(design_to_dict(_design(args))), end="")
    return 0


# -- pointing -------------------------------------------------------------------------------


def cmd_pointing(args: argparse.Namespace) -> int:
    from ttdesign.analysis.pointing import design_worst_case
    from ttdesign.design import units
    from ttdesign.report.pointing_tables import summary

    extra = []
    for flag, key in (
        ("encoder", "encoder_arcsec"),
        ("orthogonality", "orthogonality_arcsec"),
        ("wobble", "wobble_arcsec"),
    ):
        value = getattr(args, flag)
        if value is not None:
            extra.append(f"pointing.{key}={value}")
    design = _design(args, extra)
    wc, errors, conv = design_worst_case(design)
    result = summary(wc, errors, conv, design.pointing.goal, design.pointing.certificate_gap)
    if args.json:
        _print_json(result)
        return 0
    a = result
    print(f"design: {design.name}   convention: {conv.name}")
    for kind in ("encoder", "orthogonality", "wobble"):
        vals = ", ".join(f"{v:g}" for v in a["inputs_arcsec"][kind])
        print(f"  {kind:<14} [{vals}] arcsec (outer, middle, inner)")
    print(f"max average pointing error (worst over directions): {a['max_average_pointing_error_arcsec']:.6f} arcsec")
    print(f"Eq. 4 as printed (sqrt(tr/3)):                      {a['eq4_literal_arcsec']:.6f} arcsec")
    print(f"certified upper bound:                              {a['certified_upper_bound_arcsec']:.6f} arcsec")
    ang = a["worst_case_angles_deg"]
    print(f"worst case at outer {ang['outer']:.3f}, middle {ang['middle']:.3f}, inner {ang['inner']:.3f} deg")
    print(f"dominant error: {a['dominant_error']}")
    shares = ", ".join(f"{k} {v:.0%}" for k, v in a["contribution_fraction_by_kind"].items())
    print(f"share of the worst case: {shares}")
    verdict = "meets" if a["meets_goal"] else "does not meet"
    print(f"{verdict} the {design.pointing.goal / units.ARCSEC:g} arcsec goal")
    return 0


# -- report ---------------------------------------------------------------------------------


def cmd_report(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ttdesign.analysis.parallel import SchedulerError
    from ttdesign.report.writer import write_report

    design = _design(args)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a folder")
    if args.workers is not None and not (1 <= args.workers <= 256):
        raise UsageError(f"--workers: got {args.workers}; allowed: an integer from 1 to 256")
    if args.samples is not None and not (1 <= args.samples <= 10_000_000):
        raise UsageError(f"--samples: got {args.samples}; allowed: an integer from 1 to 10000000")
    cache = None if args.no_cache else Path(args.cache or out.parent / ".ttdesign-cache")
    try:
        folder, summary = write_report(
            design,
            out,
            cache_dir=cache,
            scheduler=args.scheduler,
            workers=args.workers,
            tune=args.tune,
            progress=not args.quiet,
            montecarlo_samples=args.samples,
            montecarlo_seed=args.seed,
        )
    except SchedulerError as exc:
        raise UsageError(f"--scheduler: {exc}") from None
    failed = [ln["line"] for ln in summary["compliance"] if ln["predicted"] is not None and not _passes(ln)]
    print(
        f"wrote {folder}/report.html ({summary['seconds']:.1f} s; computed: {', '.join(summary['computed']) or 'none'};"
        f" from cache: {', '.join(summary['cached']) or 'none'})"
    )
    print(
        f"Table 10: {len(summary['compliance']) - len(failed)} of {len(summary['compliance'])} lines pass"
        + (f"; fails: {', '.join(failed)}" if failed else "")
    )
    return 0


def _passes(line: dict) -> bool:
    from ttdesign.report.compliance import ComplianceLine

    return ComplianceLine(**line).passed


def cmd_diagram(args: argparse.Namespace) -> int:
    from ttdesign.analysis.simulate import rate_commands
    from ttdesign.models.diagram import build_table_diagram
    from ttdesign.models.params import table_model
    from ttdesign.report.writer import write_diagram_svg

    design = _design(args)
    table = build_table_diagram(table_model(design), rate_commands(design, [0.0, 0.0, 0.0]), "simulate")
    print(f"wrote {write_diagram_svg(table.diagram, args.svg, max_depth=args.depth)}")
    return 0


def _rate_arg(design: Design, value: float) -> float:
    """A commanded rate in deg/s from the command line, checked against the rate range."""
    from ttdesign.design import units

    lo, hi = design.rate_test.rate_min / units.DEG, design.rate_test.rate_max / units.DEG
    if not (lo <= abs(value) <= hi):
        raise UsageError(
            f"--rate: got {value:g} deg/s; allowed: +-{lo:g} to {hi:g} deg/s (rate_test.rate_min_dps,"
            " rate_test.rate_max_dps), not zero"
        )
    return value * units.DEG


def cmd_simulate(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from ttdesign.analysis.simulate import simulate
    from ttdesign.report.writer import write_simulation

    design = _design(args)
    rate = _rate_arg(design, args.rate)
    if not (0.0 < args.duration <= 3600.0):
        raise UsageError(f"--duration: got {args.duration:g} s; allowed: > 0 and <= 3600 s")
    with tqdm(total=args.duration, unit="s sim", disable=args.quiet, file=sys.stderr) as bar:
        result = simulate(design, [rate] * 3, args.duration, seed=args.seed, progress=bar.update)
    out = write_simulation(result, args.out)
    print(f"wrote {out}/signals.npz, signals.csv, simulation.png (seed {result.seed})")
    return 0


AXIS_CHOICES = ("outer", "middle", "inner")


def cmd_rate(args: argparse.Namespace) -> int:
    from ttdesign.analysis.rate_stability import RateAnalyzer, result_summary, simulate_point
    from ttdesign.design import units

    design = _design(args)
    rate = _rate_arg(design, args.rate)
    axis = AXIS_CHOICES.index(args.axis)
    analyzer = RateAnalyzer(design)
    result = analyzer.analyze(axis, rate)
    summary = result_summary(result)
    if args.method == "simulate":
        if not (0.0 < args.duration <= 36000.0):
            raise UsageError(f"--duration: got {args.duration:g} s; allowed: > 0 and <= 36000 s")
        sim = simulate_point(design, axis, rate, args.duration, seed=args.seed)
        summary.update(
            method="simulate",
            duration_s=args.duration,
            seed=sim.seed,
            instantaneous_rate_stability_ppm=sim.instantaneous_ppm,
            instantaneous_rate_stability_ppm_ci95=sim.instantaneous_ppm_ci,
            position_jitter_arcsec=sim.position_jitter / units.ARCSEC,
            position_jitter_arcsec_ci95=sim.position_jitter_ci / units.ARCSEC,
            average_rate_stability_ppm=sim.average_ppm,
            interval_rate_stability_ppm=sim.interval_ppm,
            interval_rate_stability_ppm_ci95=sim.interval_ppm_ci,
            analytic_interval_rate_stability_ppm=result.interval_ppm,
        )
        summary["meets_goal"] = (
            bool(sim.interval_ppm <= summary["goal_ppm"]) if sim.interval_ppm == sim.interval_ppm else None
        )
    if args.json:
        _print_json(summary)
        return 0
    print(
        f"{args.axis} axis at {summary['rate_dps']:g} deg/s ({summary['method']}),"
        f" interval {summary['interval_deg']:g} deg"
    )
    print(f"  instantaneous rate stability (Eq. 5): {summary['instantaneous_rate_stability_ppm']:.4g} ppm")
    print(f"  position jitter:                      {summary['position_jitter_arcsec']:.4g} arcsec")
    print(f"  average rate stability (Eq. 6):       {summary['average_rate_stability_ppm']:.4g} ppm")
    print(f"  rate stability over the interval:     {summary['interval_rate_stability_ppm']:.4g} ppm")
    print(f"  dominant source: {summary['dominant_source']}")
    print(
        "  per source (interval ppm): "
        + ", ".join(f"{k} {v['interval_ppm']:.3g}" for k, v in summary["contributions"].items())
    )
    return 0


#: ``sweep`` options that only the simulated sweep takes, and their defaults.
SIMULATE_ONLY = {"axis": None, "rates": None, "precision": None, "seed": None, "workers": None, "scheduler": None,
                 "resume": False, "runs": None, "segment_s": None}  # fmt: skip


def cmd_sweep(args: argparse.Namespace) -> int:
    from ttdesign.report.writer import write_sweep

    if args.method == "simulate":
        return _sweep_simulate(args)
    for name, default in SIMULATE_ONLY.items():
        if getattr(args, name) != default:
            raise UsageError(f"--{name.replace('_', '-')}: only with --method simulate")
    design = _design(args)
    out = write_sweep(design, args.out)
    print(f"wrote {out}/fig6_sweep.csv, fig6.png")
    return 0


def _sweep_rates(design: Design, text: str | None) -> tuple[float, ...]:
    """``--rates`` (deg/s, comma-separated) in rad/s, each within the rate range; default the
    Fig. 6 sweep's rates."""
    from ttdesign.analysis.rate_stability import sweep_rates
    from ttdesign.design import units

    t = design.rate_test
    allowed = f"allowed: numbers whose magnitude is {t.rate_min / units.DEG:g} to {t.rate_max / units.DEG:g} deg/s"
    if text is None:
        return tuple(float(r) for r in sweep_rates(design))
    rates = []
    for item in text.split(","):
        try:
            value = float(item)
        except ValueError:
            raise UsageError(f"--rates: got {item.strip()!r}; {allowed}, comma-separated") from None
        if not (t.rate_min <= abs(value) * units.DEG <= t.rate_max):  # also refuses nan and inf
            raise UsageError(f"--rates: got {value:g} deg/s; {allowed}")
        rates.append(value * units.DEG)
    return tuple(rates)


def _sweep_spec(args: argparse.Namespace, design: Design):
    from ttdesign.analysis.simulated_sweep import RUNS, SEGMENT_TICKS, SweepSpec

    precision = 0.05 if args.precision is None else args.precision
    if not 0.0 < precision <= 0.5:
        raise UsageError(f"--precision: got {precision:g}; allowed: > 0 and <= 0.5 (relative standard error)")
    seed = design.simulation.seed if args.seed is None else args.seed
    if seed < 0:
        raise UsageError(f"--seed: got {seed}; allowed: an integer >= 0")
    runs = RUNS if args.runs is None else args.runs
    if not 2 <= runs <= 1000:
        raise UsageError(f"--runs: got {runs}; allowed: 2 to 1000")
    period = design.simulation.servo_period
    ticks = SEGMENT_TICKS if args.segment_s is None else round(args.segment_s / period)
    if not (args.segment_s is None or (args.segment_s > 0 and 1 <= ticks <= 2**24)):
        raise UsageError(f"--segment-s: got {args.segment_s:g}; allowed: > 0 and <= {2**24 * period:g} s")
    axes = tuple(AXIS_CHOICES.index(a) for a in dict.fromkeys(args.axis or AXIS_CHOICES))
    return SweepSpec(axes, _sweep_rates(design, args.rates), precision, seed, runs, ticks)


def _sweep_simulate(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from ttdesign.analysis.parallel import SchedulerError
    from ttdesign.analysis.simulated_sweep import check_scheduler
    from ttdesign.report.simulated_sweep import SweepFolderError, write_simulated_sweep

    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers: got {args.workers}; allowed: an integer >= 1")
    if args.scheduler is not None:  # before any work
        try:
            check_scheduler(args.scheduler)
        except SchedulerError as exc:
            raise UsageError(f"--scheduler: {exc}") from None
    design = _design(args)
    spec = _sweep_spec(args, design)
    with tqdm(unit="segment", disable=args.quiet, file=sys.stderr) as bar:

        def progress(done: int, total: int) -> None:
            bar.total = total
            bar.n = done
            bar.refresh()

        try:
            out, results = write_simulated_sweep(
                design, spec, args.out, args.resume, args.scheduler, args.workers, progress
            )
        except SweepFolderError as exc:
            raise UsageError(str(exc)) from None
    disagree = [r for r in results if not r.agrees]
    print(
        f"wrote {out}/simulated_sweep.csv, simulated_sweep.png: {len(results)} points,"
        f" {len(disagree)} outside the 95% interval of the closed form"
    )
    return 0


def cmd_budget(args: argparse.Namespace) -> int:
    from ttdesign.design import units
    from ttdesign.optimization.budget import BudgetInfeasible, allocate_pointing, allocate_rate

    design = _design(args)
    try:
        if args.budget_kind == "pointing":
            goal = (
                design.pointing.goal if args.goal is None else _positive("--goal", args.goal, "arcsec") * units.ARCSEC
            )
            result = allocate_pointing(design, goal, args.objective).as_dict()
        else:
            goal = 1.0 if args.goal is None else _positive("--goal", args.goal, "ppm")
            result = allocate_rate(design, goal).as_dict()
    except BudgetInfeasible as exc:
        raise UsageError(str(exc)) from None
    if args.json:
        _print_json(result)
        return 0
    print(f"{args.budget_kind} budget ({result['objective']}, solver {result['solver']}):")
    for key, value in result["allocation"].items():
        print(f"  {key}: {value}")
    for key in ("achieved_worst_case_arcsec", "certified_upper_bound_arcsec", "cost", "worst_interval_ppm"):
        if key in result:
            print(f"  {key}: {result[key]:.6g}")
    return 0


def _positive(flag: str, value: float, unit: str) -> float:
    if not (value > 0 and value == value and value != float("inf")):
        raise UsageError(f"{flag}: got {value!r}; allowed: a finite number > 0 {unit}")
    return value


def cmd_calibrate(args: argparse.Namespace) -> int:
    from ttdesign.report.calibration_tables import encoder_table, inductosyn_table

    design = _design(args)
    table = inductosyn_table(design, seed=args.seed) if args.sensor == "inductosyn" else encoder_table(design)
    print(table.to_markdown(), end="")
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    from ttdesign.optimization.tuning import TuningError, tune
    from ttdesign.report.writer import atomic_write

    design = _design(args)
    goal = design.tuning.goal_ppm if args.goal is None else _positive("--goal", args.goal, "ppm")
    if args.max_iterations is not None and not (1 <= args.max_iterations <= 1000):
        raise UsageError(f"--max-iterations: got {args.max_iterations}; allowed: an integer from 1 to 1000")
    axes = [AXIS_CHOICES.index(a) for a in (args.axis or AXIS_CHOICES)]

    def progress(message: str) -> None:
        if not args.quiet:
            print(f"ttdesign tune: {message}", file=sys.stderr)

    try:
        results, tuned = tune(design, axes, args.estimator, goal, args.max_iterations, progress)
    except TuningError as exc:
        raise UsageError(str(exc)) from None
    output = {
        "design": design.name,
        "estimator": tuned.estimator.kind,
        "goal_ppm": goal,
        "solver": results[0].solver,
        "goal_met": all(r.goal_met for r in results),
        "axes": {r.as_dict()["axis"]: r.as_dict() for r in results},
    }
    if args.write:
        path = atomic_write(args.write, to_toml(design_to_dict(tuned)))
        output["written"] = str(path)
    if args.json:
        _print_json(output)
    else:
        for r in results:
            d = r.as_dict()
            print(
                f"{d['axis']}: worst {d['worst_interval_ppm_before']:.4g} -> {d['worst_interval_ppm_after']:.4g} ppm"
                f" ({d['dominant_source_after']} at {d['worst_rate_dps_after']:.4g} deg/s);"
                f" GM {d['gain_margin_db']:.3g} dB, PM {d['phase_margin_deg']:.3g} deg,"
                f" crossover {d['crossover_hz']:.3g} Hz ({d['solver']})"
            )
        if args.write:
            print(f"wrote {output['written']}")
    missed = [r for r in results if not r.goal_met]
    if missed:
        parts = []
        for r in missed:
            d = r.as_dict()
            binding = "; ".join(d["binding_constraints"]) or "no loop constraint (the sources trade against each other)"
            shrink = ", ".join(
                (
                    f"{item} must shrink {v['must_shrink_by']:.3g}x"
                    if v["must_shrink_by"] is not None
                    else f"{item} dominates (shrinking it alone is not enough)"
                )
                + f" at {min(v['rates_dps']):.3g}-{max(v['rates_dps']):.3g} deg/s"
                for item, v in d["limiting_items"].items()
            )
            parts.append(
                f"{d['axis']} axis best {d['worst_interval_ppm_after']:.4g} ppm at {d['worst_rate_dps_after']:.4g}"
                f" deg/s (dominant {d['dominant_source_after']}); binding: {binding}; {shrink}"
            )
        print(f"ttdesign: goal {goal:g} ppm not reached: " + " | ".join(parts), file=sys.stderr)
        return 1
    return 0


def build_parser() -> argparse.ArgumentParser:
    common = _common()
    parser = argparse.ArgumentParser(
        prog="ttdesign", description="Design and analysis of high-accuracy three-axis test tables."
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p_design = sub.add_parser("design", help="show the effective design")
    design_sub = p_design.add_subparsers(dest="design_command", required=True)
    p_show = design_sub.add_parser("show", parents=[common], help="print the effective design as TOML")
    p_show.set_defaults(func=cmd_design_show)

    p_point = sub.add_parser("pointing", parents=[common], help="certified worst-case pointing error (Eq. 1-4)")
    for flag in ("encoder", "orthogonality", "wobble"):
        p_point.add_argument(
            f"--{flag}",
            metavar="ARCSEC",
            help=f"peak {flag} error in arcsec: one value (all axes) or three, outer,middle,inner",
        )
    p_point.add_argument("--json", action="store_true", help="print the result as JSON")
    p_point.set_defaults(func=cmd_pointing)

    p_diag = sub.add_parser("diagram", parents=[common], help="the whole Diagram as SVG")
    p_diag.add_argument("--svg", required=True, metavar="PATH", help="output SVG file")
    p_diag.add_argument("--depth", type=int, default=2, help="nesting depth shown (default 2: inside each axis)")
    p_diag.set_defaults(func=cmd_diagram)

    p_sim = sub.add_parser("simulate", parents=[common], help="simulate all three axes in rate mode")
    p_sim.add_argument("--rate", type=float, required=True, metavar="DEG_PER_S", help="commanded rate, deg/s")
    p_sim.add_argument("--duration", type=float, required=True, metavar="S", help="simulated time, s")
    p_sim.add_argument("--seed", type=int, default=None, help="noise seed (default: simulation.seed)")
    p_sim.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p_sim.add_argument("--quiet", action="store_true", help="no progress bar")
    p_sim.set_defaults(func=cmd_simulate)

    p_rate = sub.add_parser("rate", parents=[common], help="rate stability of one axis at one rate (Eq. 5-9)")
    p_rate.add_argument("--axis", choices=AXIS_CHOICES, default="inner")
    p_rate.add_argument("--rate", type=float, required=True, metavar="DEG_PER_S")
    p_rate.add_argument("--method", choices=("analytic", "simulate"), default="analytic")
    p_rate.add_argument("--duration", type=float, default=20.0, metavar="S", help="simulated time (simulate)")
    p_rate.add_argument("--seed", type=int, default=None)
    p_rate.add_argument("--json", action="store_true")
    p_rate.set_defaults(func=cmd_rate)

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
    p_sweep.add_argument("--precision", type=float, help="simulate: relative standard error per point (default 0.05)")
    p_sweep.add_argument("--seed", type=int, help="simulate: seed of every noise stream (default simulation.seed)")
    p_sweep.add_argument("--workers", type=int, help="simulate: local worker processes (default: the CPUs)")
    p_sweep.add_argument("--scheduler", metavar="ADDRESS", help="simulate: run the segments on this Dask scheduler")
    p_sweep.add_argument("--resume", action="store_true", help="simulate: continue the sweep in --out")
    p_sweep.add_argument("--runs", type=int, help="simulate: independent runs per point (default 17)")
    p_sweep.add_argument("--segment-s", type=float, help="simulate: simulated seconds per segment (default 1024)")
    p_sweep.add_argument("--quiet", action="store_true", help="simulate: no progress bar")
    p_sweep.set_defaults(func=cmd_sweep)

    p_budget = sub.add_parser("budget", help="error-budget allocation (MathematicalProgram)")
    budget_sub = p_budget.add_subparsers(dest="budget_kind", required=True)
    p_bp = budget_sub.add_parser("pointing", parents=[common], help="allocate the nine pointing tolerances")
    p_bp.add_argument("--goal", type=float, default=None, metavar="ARCSEC")
    p_bp.add_argument("--objective", choices=("equal", "cost"), default="equal")
    p_bp.add_argument("--json", action="store_true")
    p_bp.set_defaults(func=cmd_budget)
    p_br = budget_sub.add_parser("rate", parents=[common], help="allocate the Table 4 items")
    p_br.add_argument("--goal", type=float, default=None, metavar="PPM")
    p_br.add_argument("--json", action="store_true")
    p_br.set_defaults(func=cmd_budget, objective="equal")

    p_cal = sub.add_parser("calibrate", parents=[common], help="sensor calibration studies")
    p_cal.add_argument("sensor", choices=("inductosyn", "encoder"))
    p_cal.add_argument("--seed", type=int, default=0)
    p_cal.set_defaults(func=cmd_calibrate)

    p_tune = sub.add_parser(
        "tune", parents=[common], help="tune the servo and estimator for the worst 1-deg rate stability"
    )
    p_tune.add_argument("--axis", choices=AXIS_CHOICES, action="append", help="axis to tune (repeatable; default all)")
    p_tune.add_argument("--estimator", choices=("two_state", "three_state"), default=None)
    p_tune.add_argument("--goal", type=float, default=None, metavar="PPM", help="default: tuning.goal_ppm")
    p_tune.add_argument("--max-iterations", type=int, default=None, metavar="N", help="solver major iterations")
    p_tune.add_argument("--write", metavar="FILE", help="write the design with the tuned loop (TOML)")
    p_tune.add_argument("--json", action="store_true")
    p_tune.add_argument("--quiet", action="store_true", help="no progress messages")
    p_tune.set_defaults(func=cmd_tune)

    p_report = sub.add_parser(
        "report", parents=[common], help="the design report: Table 10 compliance, every table, figure and trade"
    )
    p_report.add_argument("--out", default="report", metavar="DIR", help="output folder (default: report)")
    p_report.add_argument(
        "--scheduler", metavar="ADDRESS", help="run the sections on this Dask scheduler (pip install ttdesign[dask])"
    )
    p_report.add_argument("--workers", type=int, help="local worker processes (default: the CPUs)")
    p_report.add_argument(
        "--no-tune", dest="tune", action="store_false", help="skip the servo tuning (the tuned Fig. 6 and rate line)"
    )
    p_report.add_argument("--cache", metavar="DIR", help="result cache (default: .ttdesign-cache beside --out)")
    p_report.add_argument("--no-cache", action="store_true", help="compute everything, store nothing")
    p_report.add_argument("--samples", type=int, help="Monte Carlo pointing samples (default 200000)")
    p_report.add_argument("--seed", type=int, default=None, help="Monte Carlo seed (default 0)")
    p_report.add_argument("--quiet", action="store_true", help="no progress bar")
    p_report.set_defaults(func=cmd_report)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (DesignError, UsageError) as exc:
        print(f"ttdesign: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # a PlantError and the like: one line, no traceback
        from ttdesign.analysis.linearize import MarginalModeError
        from ttdesign.models.plant import PlantError

        if isinstance(exc, PlantError):
            print(f"ttdesign: error: {exc}", file=sys.stderr)
            return 2
        if isinstance(exc, MarginalModeError):  # the design's loop, not the input, is the problem
            print(f"ttdesign: {exc} (`ttdesign report` reports such points as failures)", file=sys.stderr)
            return 1
        raise


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
