"""The design report's sections: what each computes, from which design state, and the figures
it draws; the registry's order is the page's.

A section is a pure function of the design (and a few stated options) returning tables and a
typed result (:mod:`ttdesign.report.results`). Each declares its **stage**: ``loop`` (the
tuning of one axis, from the design file), ``design`` (what needs no loop: pointing, Monte
Carlo, calibration) or ``state`` (everything else, computed on the design state: the design
with the loop the report tuned, or the file's with ``--no-tune``; a trade varies one choice of
that state and keeps the rest). The report (:mod:`ttdesign.report.pipeline`) runs the sections on
a process pool or a Dask cluster, the ``loop`` and ``design`` stages side by side and the
``state`` stage once the loop is tuned, caches their results keyed by the values of exactly the
design keys they read (recorded while they run, :mod:`ttdesign.report.recording`), draws each
section's figures (:attr:`Section.figures`) and writes the files. Nothing here writes files.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import pickle
from collections.abc import Callable, Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from ttdesign.analysis.limit import LimitError, limit_study
from ttdesign.analysis.linearize import MarginalModeError
from ttdesign.analysis.montecarlo import histogram, pointing_monte_carlo
from ttdesign.analysis.rate_stability import RateAnalyzer
from ttdesign.analysis.simulate import simulate
from ttdesign.analysis.table10 import BUDGET_VIEW, PREDICTION_VIEW, Evaluator, compliance, pointing_worst_case
from ttdesign.design import (
    Design,
    EstimatorSection,
    ServoSection,
    builtin_design_path,
    design_from_dict,
    load_design,
    units,
)
from ttdesign.design.files import value_at
from ttdesign.design.paper import reference
from ttdesign.design.schema import section_from_dict
from ttdesign.models.kinematics import AXIS_NAMES, convention
from ttdesign.optimization.fixes import fixes
from ttdesign.optimization.tuning import TuningError, tune_axis
from ttdesign.report import plots, trades
from ttdesign.report.budget_tables import pointing_budget_table, rate_budget_table
from ttdesign.report.calibration_tables import encoder_table, inductosyn_table
from ttdesign.report.compliance import compliance_table
from ttdesign.report.limit_tables import limit_table
from ttdesign.report.pointing_tables import montecarlo_table, pointing_tables
from ttdesign.report.pointing_tables import summary as pointing_summary
from ttdesign.report.rate_tables import (
    aliasing_table,
    allan_table,
    fig5_table,
    stable_sweep,
    sweep_table,
    sweep_verdict,
    table2_check,
    unstable_note,
)
from ttdesign.report.recording import Reads, recording
from ttdesign.report.results import (
    ComplianceData,
    LimitData,
    MonteCarloData,
    SceneData,
    SectionResult,
    TuningData,
)
from ttdesign.report.tables import Table
from ttdesign.report.tuning_tables import comparison_table, verdict

__all__ = [
    "MONTE_CARLO_SAMPLES",
    "MONTE_CARLO_SEED",
    "SCENE_FPS",
    "SCENE_RATES_DPS",
    "SCENE_SECONDS",
    "SECTIONS",
    "STAGES",
    "TRADE_SECTIONS",
    "TUNING_SECTIONS",
    "YOULA_KEPT",
    "Section",
    "cache_base",
    "code_fingerprint",
    "histogram_table",
    "reads_digest",
    "run_section",
    "run_task",
    "todays_tables",
]

#: Monte Carlo pointing study of the report: sample count and seed.
MONTE_CARLO_SAMPLES = 200_000
MONTE_CARLO_SEED = 0
#: Simulated seconds behind the report's Fig. 5.
FIG5_SECONDS = 10.0
#: The 3D page's rate run (``scene``): rates (deg/s; outer, middle, inner, at most the sweep's
#: upper end), simulated seconds, and frames per second of the animation.
SCENE_RATES_DPS = (15.0, 30.0, 60.0)
SCENE_SECONDS = 12.0
SCENE_FPS = 32.0
#: The present-day tables of Table 1 shipped as design files (package data).
TODAYS_TABLES = (
    ("air-bearing table", "air_bearing_table"),
    ("mechanical-bearing table", "mechanical_bearing_table"),
)
#: The stages, in the order the report runs them (see the module docstring).
STAGES = ("loop", "design", "state")

#: A section's figures: file stem -> (figure, caption), drawn from its result and the design.
Figures = Callable[[SectionResult, Design], dict[str, tuple[Figure, str]]]


def _no_figures(result: SectionResult, design: Design) -> dict[str, tuple[Figure, str]]:
    return {}


@dataclasses.dataclass(frozen=True)
class Section:
    """A report section: its title, its computation (design, options -> SectionResult), its
    stage and its figures. Which design keys it reads is recorded while it runs, not declared."""

    name: str
    title: str
    compute: Callable[..., SectionResult]
    stage: str = "state"
    figures: Figures = _no_figures

    @property
    def draws(self) -> bool:
        """Whether the section has figures of its own."""
        return self.figures is not _no_figures


def todays_tables() -> list[tuple[str, Design]]:
    """The present-day tables of Table 1 (air and mechanical bearings) as designs.

    Returns
    -------
    list[tuple[str, Design]]
        Label and design of each.
    """
    return [(label, load_design(builtin_design_path(name))) for label, name in TODAYS_TABLES]


# -- the sections' computations (top-level functions: they run in worker processes) ----------


def _pointing(design: Design, **_: Any) -> SectionResult:
    return SectionResult(list(pointing_tables(design).values()))


def _pointing_figures(result: SectionResult, design: Design) -> dict[str, tuple[Figure, str]]:
    slope = reference()["fig3"]["slope_arcsec_per_arcsec"]
    figure = plots.fig3(result.table("fig3_series"), result.table("fig3_slopes"), slope)
    return {"fig3": (figure, "Fig. 3: worst pointing error against the orthogonality error")}


def _montecarlo(
    design: Design,
    samples: int = MONTE_CARLO_SAMPLES,
    seed: int = MONTE_CARLO_SEED,
    scheduler: str | None = None,
    workers: int | None = 1,
    **_: Any,
) -> SectionResult:
    """``workers=1`` by default: in the report this already runs in a worker process."""

    result = pointing_monte_carlo(design, samples=samples, seed=seed, scheduler=scheduler, workers=workers)
    hist = histogram_table(*histogram(result))
    return SectionResult([montecarlo_table(result), hist], MonteCarloData(result.worst_case_arcsec))


def _montecarlo_figures(result: SectionResult, design: Design) -> dict[str, tuple[Figure, str]]:
    figure = plots.montecarlo(result.tables[1], result.data.worst_case_arcsec, design.pointing.goal / units.ARCSEC)
    return {"montecarlo": (figure, "Pointing error with random errors and angles, against the certified worst case")}


def histogram_table(counts, edges) -> Table:
    """The Monte Carlo histogram (counts per bin, bin edges in arcsec) as a table.

    Parameters
    ----------
    counts : numpy.ndarray
        Counts per bin.
    edges : numpy.ndarray
        Bin edges (arcsec).

    Returns
    -------
    Table
        The table.
    """
    return Table(
        "pointing_montecarlo_histogram",
        "Monte Carlo pointing error: histogram",
        ["lower_arcsec", "upper_arcsec", "count"],
        [[float(edges[i]), float(edges[i + 1]), int(c)] for i, c in enumerate(counts)],
    )


def _rate(design: Design, **_: Any) -> SectionResult:
    """Fig. 6 as the paper draws it: the Table 4 budgets through the state's loop."""
    budget = _in_view(design, BUDGET_VIEW)
    results, unstable = stable_sweep(budget, RateAnalyzer(budget))
    table = sweep_table(results)
    table.notes = sweep_verdict(results) + ([unstable_note(unstable)] if unstable else [])
    return SectionResult([table, aliasing_table(budget), table2_check(results, budget)])


def _rate_figures(result: SectionResult, design: Design) -> dict[str, tuple[Figure, str]]:
    if not result.tables[0].rows:
        return {}
    caption = "Fig. 6: rate stability and position jitter against rate (this design's loop, Table 4 budgets)"
    return {"fig6": (plots.fig6(result.tables[0]), caption)}


def _in_view(design: Design, view: str) -> Design:
    if design.simulation.disturbances == view:
        return design
    return dataclasses.replace(design, simulation=dataclasses.replace(design.simulation, disturbances=view))


def _fig5(design: Design, duration: float = FIG5_SECONDS, **_: Any) -> SectionResult:
    """Fig. 5 as the paper draws it (Table 4 budgets), with the state's loop."""
    budget = _in_view(design, BUDGET_VIEW)
    analyzer = RateAnalyzer(budget)
    try:
        table, summary = fig5_table(budget, duration=duration, analyzer=analyzer)
        adev = allan_table(analyzer.analyze(2, 1.0))
    except MarginalModeError as exc:
        return SectionResult([Table("fig5_summary", "Fig. 5: not computed", ["reason"], [[str(exc)]])])
    return SectionResult([table, summary, adev])


def _fig5_figures(result: SectionResult, design: Design) -> dict[str, tuple[Figure, str]]:
    if len(result.tables) != 3:
        return {}
    return {
        "fig5": (
            plots.fig5(result.tables[0]),
            "Fig. 5: autocorrelation of the rate process at 1 rad/s, simulated and closed form",
        ),
        "allan": (plots.allan(result.tables[2]), "Allan deviation of the rate at 1 rad/s (closed form)"),
    }


def _budget(design: Design, **_: Any) -> SectionResult:
    tables = [pointing_budget_table(design)]
    try:
        tables.append(rate_budget_table(_in_view(design, BUDGET_VIEW)))
    except MarginalModeError as exc:
        tables.append(Table("rate_budget", "Rate budget: no allocation", ["reason"], [[str(exc)]]))
    return SectionResult(tables)


def _calibration(design: Design, **_: Any) -> SectionResult:
    return SectionResult([inductosyn_table(design, seed=0), encoder_table(design)])


def _calibration_figures(result: SectionResult, design: Design) -> dict[str, tuple[Figure, str]]:
    figure = plots.calibration(result.tables[0], result.tables[1])
    return {"calibration": (figure, "Inductosyn calibration against a divided circle; optical encoder heads")}


def _trade(which: str) -> Callable[..., SectionResult]:
    def compute(design: Design, **_: Any) -> SectionResult:
        if which == "todays_tables":
            return SectionResult([trades.todays_tables_trade(design, todays_tables())])
        return SectionResult([getattr(trades, f"{which}_trade")(design)])

    compute.__name__ = compute.__qualname__ = f"_trade_{which}"
    return compute


def _tuning_axis(axis: int) -> Callable[..., SectionResult]:
    def compute(design: Design, **_: Any) -> SectionResult:
        kind = design.estimator.kind
        if design.youla.axis(axis).model_states:  # as ttdesign limit and check (design_state)
            return SectionResult([], TuningData(None, YOULA_KEPT))
        try:
            result = tune_axis(design, axis, kind)
            # The report takes the tuned gains, not the tuned design the result carries: kept,
            # it would key this section's cache by every value of the design.
            return SectionResult([], TuningData(dataclasses.replace(result, design=None)))
        except (TuningError, MarginalModeError) as exc:
            return SectionResult([], TuningData(None, str(exc)))

    compute.__name__ = compute.__qualname__ = f"_tuning_{axis}"
    return compute


def _tuning(design: Design, file_loops: Mapping[str, Any] | None = None, **_: Any) -> SectionResult:
    """Fig. 6 of the design file's loop and the tuned loop (the state), both with the disturbances
    the loop was tuned against. ``file_loops``: the design file's ``servo`` and ``estimator``
    sections (file units)."""

    baseline = design
    if file_loops:  # section by section, so that only what the comparison reads is read
        baseline = dataclasses.replace(
            design,
            servo=section_from_dict(ServoSection, file_loops["servo"], "servo"),
            estimator=section_from_dict(EstimatorSection, file_loops["estimator"], "estimator"),
        )
    comparison = comparison_table({"baseline": baseline, f"tuned_{design.estimator.kind}": design})
    comparison.notes = verdict(comparison)
    return SectionResult([comparison])


def _tuning_figures(result: SectionResult, design: Design) -> dict[str, tuple[Figure, str]]:
    return {
        "tuning_fig6": (plots.tuning_fig6(result.tables[-1]), "Fig. 6 of the design file's loop and the tuned loop")
    }


def _compliance(design: Design, loop: str = "the design file's loop", **_: Any) -> SectionResult:
    """Table 10 of the design state, with the fixes of its failing lines; besides, the pointing
    worst case (angles, shares) and the rate stability over the sweep, predicted and budgeted."""
    ev = Evaluator(design)
    worst, errors = ev.pointing
    lines = compliance(design, ev)
    p = design.pointing
    conv = convention(p.orthogonality_convention, p.wobble_convention)  # the conventions alone, not the tolerances
    pointing = pointing_summary(worst, errors, conv, p.goal, p.certificate_gap)
    data = ComplianceData(
        tuple(lines), fixes(design, lines, ev), pointing, ev.rates(PREDICTION_VIEW), ev.rates(BUDGET_VIEW), loop
    )
    return SectionResult([compliance_table(lines, design)], data)


def _limit(design: Design, **_: Any) -> SectionResult:
    """The limit of any LTI loop at every sweep point beside the state's loop (both with the
    component models' disturbances, as the rate line's prediction), with a verdict per axis: a
    loop or a hardware problem (:func:`ttdesign.analysis.limit.limit_study`)."""
    try:
        study = limit_study(_in_view(design, PREDICTION_VIEW))  # beside the prediction the verdict judges
    except (LimitError, MarginalModeError) as exc:
        return SectionResult([], LimitData({}, str(exc)))
    verdicts = {v.axis_name: (v.verdict, v.worst_limit.ppm) for v in study}
    return SectionResult([limit_table(study)], LimitData(verdicts))


def _limit_figures(result: SectionResult, design: Design) -> dict[str, tuple[Figure, str]]:
    if not result.tables:
        return {}
    caption = "Fig. 6 with the limit of any LTI loop beside this design's loop, and the 1 ppm line"
    return {"fig6_limit": (plots.fig6_limit(result.tables[0]), caption)}


def _scene(design: Design, seconds: float = SCENE_SECONDS, **_: Any) -> SectionResult:
    """The joint angles of the 3D page: the compliance's worst-case pointing attitude, and a
    simulated rate run of all three axes from that attitude (the Diagram of ``ttdesign
    simulate``), sampled at :data:`SCENE_FPS`. Where the design's loop cannot run (a
    marginal mode), the commanded angles stand in, and the page says so."""
    worst = pointing_worst_case(design)[0]
    rate_max = design.rate_test.rate_max / units.DEG
    rates = tuple(min(r, rate_max) for r in SCENE_RATES_DPS)
    frames = np.arange(0.0, seconds, 1.0 / SCENE_FPS)
    try:
        run = simulate(design, [r * units.DEG for r in rates], seconds, start=worst.angles)
        index = np.minimum(np.searchsorted(run.time, frames), run.time.size - 1)
        time, angles, how = run.time[index] - run.time[0], run.angle[index], "simulated"
    except MarginalModeError:
        time = frames
        angles = np.asarray(worst.angles) + np.outer(frames, np.asarray(rates) * units.DEG)
        how = "commanded (the design's loop has a marginal mode: no simulation)"
    return SectionResult(
        [],
        SceneData(
            tuple(float(a) for a in worst.angles),
            worst.value / units.ARCSEC,
            rates,
            tuple(float(t) for t in time),
            tuple(tuple(float(a) for a in q) for q in angles),
            how,
        ),
    )


#: Why an axis with Youla filters is not tuned (its filters belong to the file's gains).
YOULA_KEPT = "its Youla filters (ttdesign tune --structure youla) were designed around the design file's loop: kept"
#: The per-axis tuning sections.
TUNING_SECTIONS = ("tuning_outer", "tuning_middle", "tuning_inner")
#: Every section, in the page's reading order (the Diagram closes the page); the tuning of
#: each axis has no page of its own (the ``tuning`` section shows them).
SECTIONS: dict[str, Section] = {
    s.name: s
    for s in (
        Section("compliance", "Table 10 compliance", _compliance),
        Section(
            "pointing",
            "Static pointing error (Eq. 1-4, Table 3, Fig. 3, Table 1)",
            _pointing,
            "design",
            _pointing_figures,
        ),
        Section(
            "montecarlo",
            "Pointing error with random errors (Monte Carlo)",
            _montecarlo,
            "design",
            _montecarlo_figures,
        ),
        Section("rate", "Rate stability (Eq. 5-9, Fig. 6, Table 2)", _rate, figures=_rate_figures),
        Section("tuning", "Servo and estimator tuning (Fig. 6, tuned)", _tuning, figures=_tuning_figures),
        Section("limit", "The limit of any LTI loop (Fig. 6 with the limit)", _limit, figures=_limit_figures),
        Section("fig5", "Rate autocorrelation at 1 rad/s (Fig. 5)", _fig5, figures=_fig5_figures),
        Section("budget", "Error budgets (MathematicalProgram)", _budget),
        Section(
            "calibration",
            "Sensor calibration (Eq. 10, multi-head encoder)",
            _calibration,
            "design",
            _calibration_figures,
        ),
        Section("trade_bearings", "Trade: air against magnetic bearings (Table 6)", _trade("bearing")),
        Section("trade_transducers", "Trade: Inductosyn against optical encoder (Table 7)", _trade("transducer")),
        Section("trade_actuators", "Trade: the ac motors (Table 8)", _trade("actuator")),
        Section("trade_transmission", "Trade: slip rings against roll rings", _trade("transmission")),
        Section("trade_structure", "Trade: aluminum against CFRP (Table 5)", _trade("structure")),
        Section(
            "trade_todays_tables", "Trade: today's tables against the recommended (Tables 1-2)", _trade("todays_tables")
        ),
        Section("scene", "The table in 3D (Drake's Meshcat)", _scene),
        *(
            Section(f"tuning_{name}", f"Tuning, {name} axis", _tuning_axis(i), "loop")
            for i, name in enumerate(AXIS_NAMES)
        ),
    )
}
#: The trade sections, in report order.
TRADE_SECTIONS = tuple(n for n in SECTIONS if n.startswith("trade_"))


def code_fingerprint() -> str:
    """A hash of ttdesign's own source and data files: a cached result is reused only by the
    code that made it.

    Returns
    -------
    str
        Hex digest.
    """
    root = Path(str(resources.files("ttdesign")))
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*")):
        if path.suffix in (".py", ".toml", ".sdf") and "__pycache__" not in path.parts:
            digest.update(str(path.relative_to(root)).encode())
            digest.update(path.read_bytes())
    sdf = root.parent.parent / "sdf"
    if sdf.is_dir():
        for path in sorted(sdf.glob("*.sdf")):
            digest.update(path.read_bytes())
    return digest.hexdigest()


def cache_base(name: str, options: Mapping[str, Any], fingerprint: str) -> str:
    """The part of section ``name``'s cache key that is not the design: its options, the code.

    Parameters
    ----------
    name : str
        The section's name.
    options : Mapping[str, Any]
        Its options.
    fingerprint : str
        :func:`code_fingerprint`'s hash.

    Returns
    -------
    str
        Hex digest.
    """
    payload = {"section": name, "options": options, "code": fingerprint}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=repr).encode()).hexdigest()[:32]


def reads_digest(reads: Sequence[str], data: Mapping[str, Any]) -> str:
    """The design part of a cache key: the keys a section read and their values in ``data``.

    Parameters
    ----------
    reads : Sequence[str]
        Dotted keys the section read.
    data : Mapping[str, Any]
        The design table (file units).

    Returns
    -------
    str
        Hex digest.
    """
    payload = {key: value_at(data, key) for key in sorted(reads)}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=repr).encode()).hexdigest()[:32]


def run_section(name: str, data: Mapping[str, Any], options: Mapping[str, Any]) -> SectionResult:
    """Compute section ``name`` for the design table ``data`` (file units).

    Parameters
    ----------
    name : str
        The section's name.
    data : Mapping[str, Any]
        The design table (file units).
    options : Mapping[str, Any]
        The section's options.

    Returns
    -------
    SectionResult
        The section's result.
    """
    return SECTIONS[name].compute(design_from_dict(data), **options)


def run_task(task: tuple[str, Mapping[str, Any], Mapping[str, Any]]) -> tuple[tuple[str, ...], bytes]:
    """Run section ``task = (name, data, options)`` on a recording view of the design: the
    sorted keys it read and its pickled result (pickled here, so that what the result keeps of
    the design is recorded too). The picklable entry point for the process pool and Dask.

    Parameters
    ----------
    task : tuple[str, Mapping[str, Any], Mapping[str, Any]]
        Section name, design table (file units) and options.

    Returns
    -------
    tuple[tuple[str, ...], bytes]
        The sorted keys read and the pickled result.
    """

    name, data, options = task
    reads = Reads()
    result = SECTIONS[name].compute(recording(design_from_dict(data), reads), **options)
    payload = pickle.dumps(result, protocol=pickle.HIGHEST_PROTOCOL)
    return tuple(sorted(reads)), payload
