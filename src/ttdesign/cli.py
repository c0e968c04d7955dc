"""The ``ttdesign`` command line.

Every command takes ``--design FILE`` and ``--set KEY=VALUE`` (dotted keys, repeatable).
Every value is checked before any work starts, command-line numbers against the same ranges
and with the same one-line message as the design keys, and every output path against the
output rules of :mod:`ttdesign.report.outputs`. Exit status: 0 done; 1 a goal or the loop's
stability not met; 2 bad input (one line ``ttdesign: error: ...`` naming the key or option
and the allowed range); 130 interrupted (Ctrl-C), with nothing half-written.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import numbers
import os
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tqdm import tqdm

from ttdesign.analysis.limit import LimitError, limit_study
from ttdesign.analysis.linearize import MarginalModeError
from ttdesign.analysis.parallel import SchedulerError, available_cpus
from ttdesign.analysis.pointing import design_worst_case
from ttdesign.analysis.rate_simulation import simulate_point
from ttdesign.analysis.rate_stability import RateAnalyzer, result_summary, sweep_rates
from ttdesign.analysis.simulate import rate_commands, simulate
from ttdesign.analysis.simulated_sweep import RUNS, SEGMENT_TICKS, SweepSpec, check_scheduler
from ttdesign.analysis.youla import design_schedule, with_schedule
from ttdesign.design import Design, DesignError, design_to_dict, load_design, parse_override, to_toml, units
from ttdesign.design.config import SimulationSection, TuningSection
from ttdesign.design.schema import read_value, spec, spec_of
from ttdesign.models.diagram import build_table_diagram
from ttdesign.models.params import table_model
from ttdesign.models.plant import PlantError
from ttdesign.optimization.budget import BudgetInfeasible, allocate_pointing, allocate_rate
from ttdesign.optimization.compliance import ComplianceLine
from ttdesign.optimization.synthesis import SynthesisInfeasible, synthesize
from ttdesign.optimization.tuning import TuningError, tune
from ttdesign.report import outputs
from ttdesign.report.calibration_tables import encoder_table, inductosyn_table
from ttdesign.report.limit_tables import limit_summary
from ttdesign.report.outputs import (
    OutputError,
    atomic_write,
    check_cache_folder,
    check_output_file,
    check_output_folder,
    note_interrupt,
)
from ttdesign.report.pointing_tables import summary
from ttdesign.report.simulated_sweep import SweepFolderError, write_simulated_sweep
from ttdesign.report.tuning_tables import worst_points
from ttdesign.report.writer import (
    DIAGRAM_MARK,
    json_text,
    write_diagram_svg,
    write_limit,
    write_report,
    write_simulation,
    write_sweep,
    write_synthesis,
)

__all__ = ["EXIT_BAD_INPUT", "EXIT_GOAL_NOT_MET", "EXIT_INTERRUPTED", "build_parser", "main"]

EXIT_GOAL_NOT_MET = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
#: The first line of a design file that ``ttdesign tune --write`` wrote (and may replace).
TUNED_MARK = "# Written by ttdesign tune"
#: Shortest simulated time, in servo periods (simulation.servo_period_s).
MIN_SERVO_PERIODS = 10


class UsageError(ValueError):
    """A command-line value outside its allowed range."""


class _Parser(argparse.ArgumentParser):
    """argparse with its errors as one line (raised, so that :func:`main` prints them)."""

    def error(self, message: str):  # type: ignore[override]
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


def _design(args: argparse.Namespace, extra: Sequence[str] = ()) -> Design:
    return load_design(args.design, [*args.overrides, *extra])


def _option(flag: str, text: str | None, field_spec) -> Any:
    """A command-line value read like a design value (TOML number, or a string with its own
    unit) and checked against ``field_spec``: SI value, or a DesignError naming ``flag``."""
    if text is None:
        return None
    _, raw = parse_override(f"value={text}")
    return read_value(raw, flag, field_spec)


def _seed(text: str | None) -> int | None:
    seed_spec = dataclasses.replace(spec_of(SimulationSection, "seed"), note="the range of simulation.seed")
    return _option("--seed", text, seed_spec)


def _count(flag: str, text: str | None, lo: int, hi: int) -> int | None:
    return _option(flag, text, spec("integer", flag, lo=lo, hi=hi))


def _duration(design: Design, text: str, hi: float) -> float:
    """A simulated time (s): at least MIN_SERVO_PERIODS servo periods, at most ``hi``."""
    lo = MIN_SERVO_PERIODS * design.simulation.servo_period
    note = f"at least {MIN_SERVO_PERIODS} servo periods of simulation.servo_period_s"
    return _option("--duration", text, spec("quantity", "--duration", "s", lo, hi, note=note))


def _nonempty(flag: str, text: str | None) -> str | None:
    if text is not None and not text.strip():
        raise UsageError(f"{flag}: empty; give a value")
    return text


def _print_json(data: Any) -> None:

    print(json_text(data), end="")


def _plain(value: Any) -> str:
    """A value for human-readable output: plain floats to 6 digits, lists and tables inline."""

    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {_plain(v)}" for k, v in value.items()) + "}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_plain(v) for v in value) + "]"
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return str(value)
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        return f"{float(value):.6g}"
    return str(value)


# -- design ---------------------------------------------------------------------------------


def cmd_design_show(args: argparse.Namespace) -> int:
    print(to_toml(design_to_dict(_design(args))), end="")
    return 0


# -- pointing -------------------------------------------------------------------------------


def cmd_pointing(args: argparse.Namespace) -> int:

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

    design = _design(args)
    workers = _count("--workers", args.workers, 1, 256)
    samples = _count("--samples", args.samples, 1, 10_000_000)
    seed = _seed(args.seed)
    scheduler = _nonempty("--scheduler", args.scheduler)
    synthesis = _synthesis(args.synthesis, design)
    out = check_output_folder(args.out, "--out")
    cache = None
    if not args.no_cache:
        cache = check_cache_folder(args.cache or out.parent / ".ttdesign-cache", "--cache")
        if cache == out or out in cache.parents or cache in out.parents:
            raise UsageError(f"--cache {cache}: inside --out {out} or around it; give a cache folder beside it")
    try:
        folder, summary = write_report(
            design,
            out,
            cache_dir=cache,
            scheduler=scheduler,
            workers=workers,
            tune=args.tune,
            progress=not args.quiet,
            montecarlo_samples=samples,
            montecarlo_seed=seed,
            scene3d=args.scene3d,
            pdf=args.pdf,
            synthesis=synthesis,
        )
    except SchedulerError as exc:
        raise UsageError(f"--scheduler: {exc}") from None
    # A PDF or 3D page that could not be made is one line; the report itself is complete, so
    # the exit status stays the report's (docs/report.md).
    if summary["pdf_note"]:
        print(f"ttdesign: warning: --pdf: {summary['pdf_note']}; report.pdf not written", file=sys.stderr)
    if summary["scene_note"]:
        print(f"ttdesign: warning: {summary['scene_note']}", file=sys.stderr)
    failed = [ln["line"] for ln in summary["compliance"] if ln["predicted"] is not None and not _passes(ln)]
    extras = "".join(f", {name}" for name in (summary["files"]["scene"], summary["files"]["pdf"]) if name)
    print(
        f"wrote {folder}/report.html{extras} ({summary['seconds']:.1f} s;"
        f" computed: {', '.join(summary['computed']) or 'none'}; from cache: {', '.join(summary['cached']) or 'none'})"
    )
    print(
        f"Table 10: {len(summary['compliance']) - len(failed)} of {len(summary['compliance'])} lines pass"
        + (f"; fails: {', '.join(failed)}" if failed else "")
    )
    return 0


#: What ``--synthesis`` accepts, for its error line.
_SYNTHESIS_ALLOWED = "the summary.json that ttdesign synthesize wrote for this design, or its folder"


def _synthesis(text: str | None, design: Design) -> dict | None:
    """The parsed ``summary.json`` of ``ttdesign synthesize`` named by ``--synthesis`` (a file
    or the synthesis folder), checked to be a synthesis of ``design``; a UsageError if not."""
    if text is None:
        return None
    path = Path(text)
    if path.is_dir():
        path = path / "summary.json"
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"--synthesis: got {text} ({exc.strerror or exc}); allowed: {_SYNTHESIS_ALLOWED}") from None
    except json.JSONDecodeError:
        raise UsageError(f"--synthesis: got {text} (not JSON); allowed: {_SYNTHESIS_ALLOWED}") from None
    needed = ("design", "candidate", "cost", "input_cost", "changes", "lines")
    if not isinstance(data, dict) or any(k not in data for k in needed):
        raise UsageError(f"--synthesis: got {text} (not a synthesis summary); allowed: {_SYNTHESIS_ALLOWED}")
    if data["design"] != design.name:
        raise UsageError(
            f"--synthesis: got a synthesis of {data['design']!r}; allowed: one of this design, {design.name!r}"
        )
    return data


def _passes(line: dict) -> bool:

    return ComplianceLine(**line).passed


def cmd_diagram(args: argparse.Namespace) -> int:

    design = _design(args)
    depth = _count("--depth", args.depth, 0, 100)
    path = check_output_file(args.svg, "--svg", DIAGRAM_MARK)
    table = build_table_diagram(table_model(design), rate_commands(design, [0.0, 0.0, 0.0]), "simulate")
    print(f"wrote {write_diagram_svg(table.diagram, path, max_depth=depth)}")
    return 0


def _rate_arg(design: Design, text: str) -> float:
    """A commanded rate from the command line (deg/s, or a string with its own unit), checked
    against the design's rate range; rad/s."""

    try:
        rate = _option("--rate", text, spec("quantity", "--rate", "deg/s", None, None))
    except DesignError:  # not a number (or a wrong unit): the message gives the range
        rate = float("nan")
    lo, hi = design.rate_test.rate_min, design.rate_test.rate_max
    if not (lo <= abs(rate) <= hi):
        raise UsageError(
            f"--rate: got {text}; allowed: +-{lo / units.DEG:g} to {hi / units.DEG:g} deg/s (rate_test.rate_min_dps,"
            " rate_test.rate_max_dps), not zero"
        )
    return rate


def cmd_simulate(args: argparse.Namespace) -> int:

    design = _design(args)
    rate = _rate_arg(design, args.rate)
    duration = _duration(design, args.duration, 3600.0)
    seed = _seed(args.seed)
    out = check_output_folder(args.out, "--out")
    with tqdm(total=duration, unit="s sim", disable=args.quiet, file=sys.stderr) as bar:
        result = simulate(design, [rate] * 3, duration, seed=seed, progress=bar.update)
    write_simulation(result, out)
    print(f"wrote {args.out}/signals.npz, signals.csv, simulation.png (seed {result.seed})")
    return 0


AXIS_CHOICES = ("outer", "middle", "inner")


def cmd_rate(args: argparse.Namespace) -> int:

    design = _design(args)
    rate = _rate_arg(design, args.rate)
    axis = AXIS_CHOICES.index(args.axis)
    duration = _duration(design, args.duration, 36000.0) if args.method == "simulate" else None
    seed = _seed(args.seed)
    analyzer = RateAnalyzer(design)
    result = analyzer.analyze(axis, rate)
    summary = result_summary(result)
    if duration is not None:
        sim = simulate_point(design, axis, rate, duration, seed=seed)
        summary.update(
            method="simulate",
            duration_s=duration,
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

    if args.method == "simulate":
        return _sweep_simulate(args)
    for name, default in SIMULATE_ONLY.items():
        if getattr(args, name) != default:
            raise UsageError(f"--{name.replace('_', '-')}: only with --method simulate")
    design = _design(args)
    out = check_output_folder(args.out, "--out")
    write_sweep(design, out)
    print(f"wrote {args.out}/fig6_sweep.csv, fig6.png")
    return 0


def cmd_limit(args: argparse.Namespace) -> int:
    """The limit of any LTI loop and the limit with margins beside the design's loop (as
    given): a diagnosis, so exit 0 whatever the verdict (2 for bad input, or a plant the limit
    does not cover)."""

    design = _design(args)
    rates = _sweep_rates(design, args.rates)
    axes = [AXIS_CHOICES.index(a) for a in dict.fromkeys(args.axis or AXIS_CHOICES)]
    out = check_output_folder(args.out, "--out") if args.out is not None else None
    margins = not args.no_margins
    try:
        study = limit_study(design, axes, rates, margins=margins, workers=available_cpus())
    except LimitError as exc:
        raise UsageError(f"limit: {exc}") from None
    if out is not None:
        write_limit(study, out)
    if args.json:
        _print_json(limit_summary(design.name, study))
        return 0
    print(
        "1-deg interval rate stability, ppm: the design's loop as given (tuned_ppm), the limit of any LTI loop"
        + (" and the best loop with 6 dB / 45 deg margins (limit_margins_ppm, its basis size)" if margins else "")
    )
    extra = f" {'limit_margins_ppm':>17} {'basis':>5}" if margins else ""
    print(f"{'axis':>6} {'rate_dps':>10} {'tuned_ppm':>10} {'limit_ppm':>10}{extra}  limit")
    for ax in study:
        for i, (point, tuned) in enumerate(zip(ax.points, ax.tuned_ppm, strict=True)):
            shown = "unstable" if tuned is None else f"{tuned:10.4g}"
            kind = "exact" if point.exact else "lower bound"
            best = f" {ax.margins[i].ppm:17.4g} {ax.margins[i].basis_size:5d}" if margins else ""
            print(f"{ax.axis_name:>6} {point.rate / units.DEG:10.4g} {shown:>10} {point.ppm:10.4g}{best}  {kind}")
    for ax in study:
        print(ax.summary())
    if out is not None:
        print(f"wrote {args.out}/limit.csv, limit.md, fig6_limit.png, fig6_limit.svg")
    return 0


def _goal_arcsec(design: Design, text: str | None) -> float:
    """The pointing budget's goal (rad): at least ten certificate gaps, at most 1e6 arcsec."""

    if text is None:
        return design.pointing.goal
    gap = design.pointing.certificate_gap / units.ARCSEC
    note = "at least 10 pointing.certificate_gap_arcsec"
    return _option("--goal", text, spec("quantity", "--goal", "arcsec", 10 * gap, 1e6, note=note))


def _sweep_rates(design: Design, text: str | None) -> tuple[float, ...]:
    """``--rates`` (deg/s, comma-separated) in rad/s, each within the rate range; default the
    Fig. 6 sweep's rates."""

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

    design = _design(args)
    try:
        if args.budget_kind == "pointing":
            goal = _goal_arcsec(design, args.goal)
            result = allocate_pointing(design, goal, args.objective).as_dict()
        else:
            goal = 1.0 if args.goal is None else _option("--goal", args.goal, spec_of(TuningSection, "goal_ppm"))
            result = allocate_rate(design, goal).as_dict()
    except BudgetInfeasible as exc:
        print(f"ttdesign: goal not reached: {exc}", file=sys.stderr)
        return EXIT_GOAL_NOT_MET
    if args.json:
        _print_json(result)
        return 0
    print(f"{args.budget_kind} budget ({result['objective']}, solver {result['solver']}):")
    for key, value in result["allocation"].items():
        print(f"  {key}: {_plain(value)}")
    for key in ("achieved_worst_case_arcsec", "certified_upper_bound_arcsec", "cost", "worst_interval_ppm"):
        if key in result:
            print(f"  {key}: {_plain(result[key])}")
    for note in result.get("notes", []):
        print(f"  note: {note}")
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:

    design = _design(args)
    seed = _seed(args.seed)
    table = inductosyn_table(design, seed=seed) if args.sensor == "inductosyn" else encoder_table(design)
    print(table.to_markdown(), end="")
    return 0


def _rate_span(rates_dps) -> str:
    """``a-b`` for a span of rates (deg/s), one number when they are all the same."""
    lo, hi = min(rates_dps), max(rates_dps)
    return f"{lo:.3g}" if f"{lo:.3g}" == f"{hi:.3g}" else f"{lo:.3g}-{hi:.3g}"


def cmd_tune(args: argparse.Namespace) -> int:

    design = _design(args)
    goal = _option("--goal", args.goal, spec_of(TuningSection, "goal_ppm"))
    goal = design.tuning.goal_ppm if goal is None else goal
    iterations = _option("--max-iterations", args.max_iterations, spec_of(TuningSection, "max_iterations"))
    write = check_output_file(args.write, "--write", TUNED_MARK.encode()) if args.write is not None else None
    axes = [AXIS_CHOICES.index(a) for a in (args.axis or AXIS_CHOICES)]

    def progress(message: str) -> None:
        if not args.quiet:
            print(f"ttdesign tune: {message}", file=sys.stderr)

    try:
        results, tuned = tune(design, axes, args.estimator, goal, iterations, progress)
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
    if args.structure == "youla":
        tuned, output["youla"] = _youla_structure(tuned, results, goal, progress)
        output["goal_met"] = all(v["goal_met"] for v in output["youla"].values())
    if write is not None:
        header = f"{TUNED_MARK} from {design.name!r} (goal {goal:g} ppm)\n"
        atomic_write(write, header + to_toml(design_to_dict(tuned)))
        output["written"] = args.write
    if args.json:
        _print_json(output)
    else:
        for r in results:
            d = r.as_dict()
            print(
                f"{d['axis']}: worst {d['worst_interval_ppm_before']:.4g} -> {d['worst_interval_ppm_after']:.4g} ppm"
                f" ({worst_points(d)});"
                f" GM {d['gain_margin_db']:.3g} dB, PM {d['phase_margin_deg']:.3g} deg,"
                f" crossover {d['crossover_hz']:.3g} Hz ({d['solver']})"
            )
            youla = output.get("youla", {}).get(d["axis"])
            if youla and youla["filter"]:
                print(
                    f"{d['axis']}: with the Youla filters ({youla['bands']} rate bands): worst"
                    f" {youla['worst_interval_ppm']:.4g} ppm at {youla['worst_rate_dps']:.4g} deg/s"
                )
        if args.write:
            print(f"wrote {output['written']}")
    youla = output.get("youla", {})
    missed = [r for r in results if not r.goal_met and not youla.get(AXIS_CHOICES[r.axis], {}).get("goal_met")]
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
                + f" at {_rate_span(v['rates_dps'])} deg/s"
                for item, v in d["limiting_items"].items()
            )
            parts.append(
                f"{d['axis']} axis best {d['worst_interval_ppm_after']:.4g} ppm (dominant {worst_points(d)});"
                f" binding: {binding}; {shrink}"
            )
        print(f"ttdesign: goal {goal:g} ppm not reached: " + " | ".join(parts), file=sys.stderr)
        return 1
    return 0


def _youla_structure(tuned: Design, results, goal: float, progress) -> tuple[Design, dict]:
    """The Youla filters on the tuned loop of each axis whose cascade misses ``goal``, one per
    band of the Fig. 6 sweep (``analysis.youla.design_schedule``): the design with them, and
    per axis the worst 1-deg figure over the sweep and the least margins (JSON-ready)."""
    rates = sweep_rates(tuned)
    out = {}
    for r in results:
        name = AXIS_CHOICES[r.axis]
        if r.goal_met:
            out[name] = {"filter": False, "goal_met": True, "worst_interval_ppm": r.after.worst_ppm}
            continue
        progress(f"{name}: the best loop with margins, {len(rates)} rate bands")
        tuned = with_schedule(tuned, r.axis, design_schedule(tuned, r.axis, rates, workers=available_cpus()))
        ppm = [float(v) for v in RateAnalyzer(tuned).interval_ppms(r.axis, rates)]
        worst = max(ppm)
        out[name] = {
            "filter": True,
            "bands": len(rates),
            "worst_interval_ppm": worst,
            "worst_rate_dps": float(rates[ppm.index(worst)] / units.DEG),
            "goal_met": worst <= goal * (1 + 1e-9),
        }
    return tuned, out


def cmd_synthesize(args: argparse.Namespace) -> int:

    design = _design(args)
    margin = _option("--margin", args.margin, spec("quantity", "--margin", "1", 0.0, 0.5))
    max_cost = _option("--max-cost", args.max_cost, spec("quantity", "--max-cost", "1", 1e-9, 1e9))
    workers = _count("--workers", args.workers, 1, 256)
    scheduler = _nonempty("--scheduler", args.scheduler)
    out = check_output_folder(args.out, "--out")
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
            )
        except SchedulerError as exc:
            raise UsageError(f"--scheduler: {exc}") from None
        except SynthesisInfeasible as exc:
            bar.close()
            return _fail(EXIT_GOAL_NOT_MET, str(exc))
    write_synthesis(syn, out)
    best = syn.best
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
        _print_json(output)
    else:
        print(
            f"{best.candidate.label}: cost {best.cost:.4g} (input {syn.input_cost:.4g}),"
            f" {output['lines_passed']} of {output['lines']} Table 10 lines pass; {len(syn.changes)} changes;"
            f" {len(syn.results)} candidates tuned, {syn.screened} of {syn.total} dropped without tuning"
        )
        print(f"wrote {out}/design.toml, synthesis.md and the tables")
    return 0


def build_parser() -> argparse.ArgumentParser:
    common = _common()
    parser = _Parser(prog="ttdesign", description="Design and analysis of high-accuracy three-axis test tables.")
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
    p_point.set_defaults(func=cmd_pointing)

    p_diag = sub.add_parser("diagram", parents=[common], help="the whole Diagram as SVG")
    p_diag.add_argument("--svg", required=True, metavar="PATH", help="output SVG file")
    p_diag.add_argument("--depth", default="2", metavar="N", help="nesting depth shown (default 2: inside each axis)")
    p_diag.set_defaults(func=cmd_diagram)

    p_sim = sub.add_parser("simulate", parents=[common], help="simulate all three axes in rate mode")
    p_sim.add_argument("--rate", required=True, metavar="DEG_PER_S", help="commanded rate, deg/s")
    p_sim.add_argument("--duration", required=True, metavar="S", help="simulated time, s")
    p_sim.add_argument("--seed", default=None, metavar="N", help="noise seed (default: simulation.seed)")
    p_sim.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p_sim.add_argument("--quiet", action="store_true", help="no progress bar")
    p_sim.set_defaults(func=cmd_simulate)

    p_rate = sub.add_parser("rate", parents=[common], help="rate stability of one axis at one rate (Eq. 5-9)")
    p_rate.add_argument("--axis", choices=AXIS_CHOICES, default="inner")
    p_rate.add_argument("--rate", required=True, metavar="DEG_PER_S")
    p_rate.add_argument("--method", choices=("analytic", "simulate"), default="analytic")
    p_rate.add_argument("--duration", default="20", metavar="S", help="simulated time (simulate)")
    p_rate.add_argument("--seed", default=None, metavar="N", help="noise seed (default: simulation.seed)")
    p_rate.add_argument("--json", action="store_true")
    p_rate.set_defaults(func=cmd_rate)

    p_limit = sub.add_parser(
        "limit",
        parents=[common],
        help="the best any LTI loop and the best loop with margins can do over 1 deg, beside the design's loop",
    )
    p_limit.add_argument("--axis", choices=AXIS_CHOICES, action="append", help="axis (repeatable; default all)")
    p_limit.add_argument("--rates", metavar="LIST", help="rates in deg/s, comma-separated (default Fig. 6's)")
    p_limit.add_argument("--out", metavar="DIR", help="also write the table (CSV, Markdown) and the figure here")
    p_limit.add_argument(
        "--no-margins", action="store_true", help="the limit of any LTI loop only (seconds, not minutes)"
    )
    p_limit.add_argument("--json", action="store_true")
    p_limit.set_defaults(func=cmd_limit)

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


def _add_design_commands(sub, common: argparse.ArgumentParser) -> None:
    """design show, budget, calibrate, tune: what to set a design to."""
    p_design = sub.add_parser("design", help="show the effective design")
    design_sub = p_design.add_subparsers(dest="design_command", required=True)
    p_show = design_sub.add_parser("show", parents=[common], help="print the effective design as TOML")
    p_show.set_defaults(func=cmd_design_show)

    p_budget = sub.add_parser("budget", help="error-budget allocation (MathematicalProgram)")
    budget_sub = p_budget.add_subparsers(dest="budget_kind", required=True)
    p_bp = budget_sub.add_parser("pointing", parents=[common], help="allocate the nine pointing tolerances")
    p_bp.add_argument("--goal", default=None, metavar="ARCSEC")
    p_bp.add_argument("--objective", choices=("equal", "cost"), default="equal")
    p_bp.add_argument("--json", action="store_true")
    p_bp.set_defaults(func=cmd_budget)
    p_br = budget_sub.add_parser("rate", parents=[common], help="allocate the Table 4 items")
    p_br.add_argument("--goal", default=None, metavar="PPM")
    p_br.add_argument("--json", action="store_true")
    p_br.set_defaults(func=cmd_budget, objective="equal")

    p_cal = sub.add_parser("calibrate", parents=[common], help="sensor calibration studies")
    p_cal.add_argument("sensor", choices=("inductosyn", "encoder"))
    p_cal.add_argument("--seed", default="0", metavar="N")
    p_cal.set_defaults(func=cmd_calibrate)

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
        choices=("cascade", "youla"),
        default="cascade",
        help="cascade: the PI/P servo and estimator (Fig. 4); youla: the cascade and, where it misses the goal,"
        " the best loop with margins as Youla filters per rate band (minutes)",
    )
    p_tune.add_argument("--json", action="store_true")
    p_tune.add_argument("--quiet", action="store_true", help="no progress messages")
    p_tune.set_defaults(func=cmd_tune)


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
    p_syn.add_argument("--json", action="store_true")
    p_syn.add_argument("--quiet", action="store_true", help="no progress bar")
    p_syn.set_defaults(func=cmd_synthesize)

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
    p_report.set_defaults(func=cmd_report)


def _on_sigint(signum: int, frame: Any) -> None:

    note_interrupt()
    raise KeyboardInterrupt


def _run(argv: Sequence[str] | None) -> int:
    """Parse and run one command; every failure the user can act on is one line."""

    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args))
    except (DesignError, UsageError, OutputError) as exc:
        return _fail(EXIT_BAD_INPUT, f"error: {exc}")
    except SystemExit as exc:  # --help (0), or a library that exits: never a bare exit
        if exc.code in (0, None):
            return 0
        return _fail(EXIT_BAD_INPUT, f"error: {exc.code}" if isinstance(exc.code, str) else "error: stopped")
    except OSError as exc:  # a write the checks could not foresee (disk full, a file removed)
        where = f" {exc.filename}" if exc.filename else ""
        return _fail(EXIT_BAD_INPUT, f"error: cannot write{where}: {exc.strerror or exc}")
    except Exception as exc:
        return _unexpected(exc)


def _unexpected(exc: Exception) -> int:
    """Errors of the models: one line, the status that says what kind."""

    if isinstance(exc, PlantError):
        return _fail(EXIT_BAD_INPUT, f"error: {exc}")
    if isinstance(exc, MarginalModeError):  # the design's loop, not the input, is the problem
        return _fail(EXIT_GOAL_NOT_MET, f"{exc} (`ttdesign report` reports such points as failures)")
    if os.environ.get("TTDESIGN_TRACEBACK"):
        raise exc
    message = " ".join(str(exc).split()) or type(exc).__name__
    if message.startswith("Failure at "):  # a Drake condition: its text, not its source line
        message = "Drake: " + message.split(": ", 1)[-1]
    return _fail(
        EXIT_GOAL_NOT_MET,
        f"error: the computation failed ({type(exc).__name__}: {message}); set TTDESIGN_TRACEBACK=1 to see where",
    )


def _one_line(message: str) -> str:
    """``message`` with every character that would break or hide the line (newlines, the
    other separators ``str.splitlines`` honours, controls) written as its escape."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in message)


def _fail(code: int, message: str) -> int:
    print(f"ttdesign: {_one_line(message)}", file=sys.stderr)
    return code


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``ttdesign`` with ``argv``; return the exit status (0, 1, 2, or 130 interrupted).

    Ctrl-C is one line and 130, also when a library swallowed its KeyboardInterrupt."""

    outputs.clear_interrupt()
    installed = False
    try:
        previous = signal.signal(signal.SIGINT, _on_sigint)
        installed = True
    except ValueError:  # not the main thread: no signals here
        previous = None
    try:
        code = _run(argv)
        if outputs.interrupt_requested():
            raise KeyboardInterrupt
        return code
    except KeyboardInterrupt:
        return _fail(EXIT_INTERRUPTED, "interrupted; nothing half-written")
    finally:
        outputs.clear_interrupt()  # consumed: the next command in this process starts afresh
        if installed:
            signal.signal(signal.SIGINT, previous)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
