"""The design report's sections: what each computes, from which parts of the design.

A section is a pure function of the design (and a few stated options) returning tables; the
report (:mod:`ttdesign.report.writer`) runs the sections on a process pool or a Dask cluster, caches
their results keyed by the values of exactly the design keys they read (recorded while they
run, :mod:`ttdesign.report.recording`), draws the figures and writes the files. Nothing here
writes files or draws.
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

from ttdesign.analysis.limit import LimitError, limit_study
from ttdesign.analysis.linearize import MarginalModeError
from ttdesign.analysis.montecarlo import histogram, pointing_monte_carlo
from ttdesign.analysis.rate_stability import RateAnalyzer
from ttdesign.analysis.simulate import simulate
from ttdesign.analysis.table10 import compliance, pointing_worst_case
from ttdesign.design import (
    Design,
    EstimatorSection,
    ServoSection,
    builtin_design_path,
    design_from_dict,
    load_design,
    units,
)
from ttdesign.design.schema import section_from_dict
from ttdesign.models.kinematics import from_section
from ttdesign.optimization.tuning import TuningError, tune_axis, with_gains
from ttdesign.report import trades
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
from ttdesign.report.tables import Table
from ttdesign.report.tuning_tables import comparison_table, verdict

__all__ = [
    "MONTE_CARLO_SAMPLES",
    "MONTE_CARLO_SEED",
    "SCENE_FPS",
    "SCENE_RATES_DPS",
    "SCENE_SECONDS",
    "SECTIONS",
    "TRADE_SECTIONS",
    "TUNING_SECTIONS",
    "Section",
    "SectionResult",
    "cache_base",
    "code_fingerprint",
    "design_value",
    "histogram_table",
    "reads_digest",
    "run_section",
    "run_task",
    "todays_tables",
    "tuned_design",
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


@dataclasses.dataclass
class SectionResult:
    """Tables of one section, and data the report needs besides (e.g. a tuned design)."""

    tables: list[Table]
    extra: dict[str, Any] = dataclasses.field(default_factory=dict)

    def table(self, name: str) -> Table:
        return next(t for t in self.tables if t.name == name)


@dataclasses.dataclass(frozen=True)
class Section:
    """A report section: its title and its computation (design, options -> SectionResult).
    Which design keys it reads is recorded while it runs, not declared."""

    name: str
    title: str
    compute: Callable[..., SectionResult]


def todays_tables() -> list[tuple[str, Design]]:
    """The present-day tables of Table 1 (air and mechanical bearings) as designs."""
    return [(label, load_design(builtin_design_path(name))) for label, name in TODAYS_TABLES]


# -- the sections' computations (top-level functions: they run in worker processes) ----------


def _pointing(design: Design, **_: Any) -> SectionResult:

    return SectionResult(list(pointing_tables(design).values()))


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
    return SectionResult([montecarlo_table(result), hist], {"worst_case_arcsec": result.worst_case_arcsec})


def histogram_table(counts, edges) -> Table:
    """The Monte Carlo histogram (counts per bin, bin edges in arcsec) as a table."""
    return Table(
        "pointing_montecarlo_histogram",
        "Monte Carlo pointing error: histogram",
        ["lower_arcsec", "upper_arcsec", "count"],
        [[float(edges[i]), float(edges[i + 1]), int(c)] for i, c in enumerate(counts)],
    )


def _rate(design: Design, **_: Any) -> SectionResult:

    results, unstable = stable_sweep(design, RateAnalyzer(design))
    table = sweep_table(results)
    table.notes = sweep_verdict(results) + ([unstable_note(unstable)] if unstable else [])
    return SectionResult([table, aliasing_table(design), table2_check(results, design)])


def _fig5(design: Design, duration: float = FIG5_SECONDS, **_: Any) -> SectionResult:

    analyzer = RateAnalyzer(design)
    try:
        table, summary = fig5_table(design, duration=duration, analyzer=analyzer)
        adev = allan_table(analyzer.analyze(2, 1.0))
    except MarginalModeError as exc:
        return SectionResult([Table("fig5_summary", "Fig. 5: not computed", ["reason"], [[str(exc)]])])
    return SectionResult([table, summary, adev])


def _budget(design: Design, **_: Any) -> SectionResult:

    tables = [pointing_budget_table(design)]
    try:
        tables.append(rate_budget_table(design))
    except MarginalModeError as exc:
        tables.append(Table("rate_budget", "Rate budget: no allocation", ["reason"], [[str(exc)]]))
    return SectionResult(tables)


def _calibration(design: Design, **_: Any) -> SectionResult:

    return SectionResult([inductosyn_table(design, seed=0), encoder_table(design)])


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
        try:
            result = tune_axis(design, axis, kind)
            # The report takes the tuned gains, not the tuned design the result carries: kept,
            # it would key this section's cache by every value of the design.
            return SectionResult([], {"tuning": dataclasses.replace(result, design=None)})
        except (TuningError, MarginalModeError) as exc:
            return SectionResult([], {"tuning": None, "reason": str(exc)})

    compute.__name__ = compute.__qualname__ = f"_tuning_{axis}"
    return compute


def tuned_design(design: Design, axis_results: Sequence[Any]) -> Design:
    """``design`` with every axis's tuned loop (the design's estimator; axes not tuned keep the
    design's loop)."""
    tuned = design
    for r in axis_results:
        if r is not None:
            tuned = with_gains(tuned, r.axis, r.after.gains, r.kind)
    return tuned


def _tuning(design: Design, tuned_loops: Mapping[str, Any] | None = None, **_: Any) -> SectionResult:
    """Fig. 6 of the baseline and the tuned loops (the axes are tuned by the ``tuning_<axis>``
    sections, each with the other axes at the design's loops). ``tuned_loops``: the tuned
    design's ``servo`` and ``estimator`` sections (file units)."""

    tuned = design
    if tuned_loops:  # section by section, so that only what the comparison reads is read
        tuned = dataclasses.replace(
            design,
            servo=section_from_dict(ServoSection, tuned_loops["servo"], "servo"),
            estimator=section_from_dict(EstimatorSection, tuned_loops["estimator"], "estimator"),
        )
    comparison = comparison_table({"baseline": design, f"tuned_{design.estimator.kind}": tuned})
    comparison.notes = verdict(comparison)
    return SectionResult([comparison])


def _compliance(design: Design, tuned_design: Mapping[str, Any] | None = None, **_: Any) -> SectionResult:
    """Table 10; besides the lines, the pointing line's worst case (angles, shares) for the
    summary and the 3D view."""
    state = design_from_dict(tuned_design) if tuned_design is not None else design
    worst, errors = pointing_worst_case(design)
    lines = compliance(state)
    conv = from_section(design.pointing)[1]
    pointing = pointing_summary(worst, errors, conv, design.pointing.goal, design.pointing.certificate_gap)
    extra = {"lines": [dataclasses.asdict(ln) for ln in lines], "pointing": pointing}
    return SectionResult([compliance_table(lines, design)], extra)


def _limit(design: Design, tuned_design: Mapping[str, Any] | None = None, **_: Any) -> SectionResult:
    """The limit of any LTI loop at every sweep point beside the loop the compliance judges
    (the tuned one when the report tunes), with a verdict per axis: a loop or a hardware
    problem (:func:`ttdesign.analysis.limit.limit_study`)."""
    rate_design = design_from_dict(tuned_design) if tuned_design is not None else design
    try:
        study = limit_study(rate_design)
    except (LimitError, MarginalModeError) as exc:
        return SectionResult([], {"reason": str(exc)})
    # The summary reads each axis's verdict and worst limit (ppm) from here, not from the notes.
    verdicts = {v.axis_name: (v.verdict, v.worst_limit.ppm) for v in study}
    return SectionResult([limit_table(study)], {"verdicts": verdicts})


def _scene(design: Design, seconds: float = SCENE_SECONDS, **_: Any) -> SectionResult:
    """The joint angles of the 3D page: the compliance's worst-case pointing attitude, and a
    simulated rate run of all three axes from that attitude (the Diagram of ``ttdesign
    simulate``), sampled at :data:`SCENE_FPS`. Where the design's loop cannot run (a
    marginal mode), the commanded angles stand in, and the page says so."""
    worst, _ = pointing_worst_case(design)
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
    extra = {
        "worst_angles": tuple(float(a) for a in worst.angles),
        "worst_arcsec": worst.value / units.ARCSEC,
        "rates_dps": rates,
        "time": tuple(float(t) for t in time),
        "angles": tuple(tuple(float(a) for a in q) for q in angles),
        "how": how,
    }
    return SectionResult([], extra)


#: The per-axis tuning sections.
TUNING_SECTIONS = ("tuning_outer", "tuning_middle", "tuning_inner")
SECTIONS: dict[str, Section] = {
    s.name: s
    for s in (
        Section("compliance", "Table 10 compliance", _compliance),
        Section("pointing", "Static pointing error (Eq. 1-4, Table 3, Fig. 3, Table 1)", _pointing),
        Section("montecarlo", "Pointing error with random errors (Monte Carlo)", _montecarlo),
        Section("rate", "Rate stability (Eq. 5-9, Fig. 6, Table 2)", _rate),
        Section("fig5", "Rate autocorrelation at 1 rad/s (Fig. 5)", _fig5),
        Section("tuning", "Servo and estimator tuning (Fig. 6, tuned)", _tuning),
        *(
            Section(f"tuning_{name}", f"Tuning, {name} axis", _tuning_axis(i))
            for i, name in enumerate(("outer", "middle", "inner"))
        ),
        Section("limit", "The limit of any LTI loop (Fig. 6 with the limit)", _limit),
        Section("budget", "Error budgets (MathematicalProgram)", _budget),
        Section("calibration", "Sensor calibration (Eq. 10, multi-head encoder)", _calibration),
        Section("trade_bearings", "Trade: air against magnetic bearings (Table 6)", _trade("bearing")),
        Section("trade_transducers", "Trade: Inductosyn against optical encoder (Table 7)", _trade("transducer")),
        Section("trade_actuators", "Trade: the ac motors (Table 8)", _trade("actuator")),
        Section("trade_transmission", "Trade: slip rings against roll rings", _trade("transmission")),
        Section("trade_structure", "Trade: aluminum against CFRP (Table 5)", _trade("structure")),
        Section(
            "trade_todays_tables", "Trade: today's tables against the recommended (Tables 1-2)", _trade("todays_tables")
        ),
        Section("scene", "The table in 3D (Drake's Meshcat)", _scene),
    )
}
#: The trade sections, in report order.
TRADE_SECTIONS = tuple(n for n in SECTIONS if n.startswith("trade_"))


def code_fingerprint() -> str:
    """A hash of ttdesign's own source and data files: a cached result is reused only by the
    code that made it."""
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
    """The part of section ``name``'s cache key that is not the design: its options, the code."""
    payload = {"section": name, "options": options, "code": fingerprint}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=repr).encode()).hexdigest()[:32]


_MISSING = "<no such key>"


def design_value(data: Mapping[str, Any], dotted: str, missing: Any = _MISSING) -> Any:
    """The value of dotted key ``dotted`` in the design table ``data`` (file units), or
    ``missing`` when there is no such key."""
    value: Any = data
    for part in dotted.split("."):
        if not isinstance(value, Mapping) or part not in value:
            return missing
        value = value[part]
    return value


def reads_digest(reads: Sequence[str], data: Mapping[str, Any]) -> str:
    """The design part of a cache key: the keys a section read and their values in ``data``."""
    payload = {key: design_value(data, key) for key in sorted(reads)}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=repr).encode()).hexdigest()[:32]


def run_section(name: str, data: Mapping[str, Any], options: Mapping[str, Any]) -> SectionResult:
    """Compute section ``name`` for the design table ``data`` (file units)."""
    return SECTIONS[name].compute(design_from_dict(data), **options)


def run_task(task: tuple[str, Mapping[str, Any], Mapping[str, Any]]) -> tuple[tuple[str, ...], bytes]:
    """Run section ``task = (name, data, options)`` on a recording view of the design: the
    sorted keys it read and its pickled result (pickled here, so that what the result keeps of
    the design is recorded too). The picklable entry point for the process pool and Dask."""

    name, data, options = task
    reads = Reads()
    result = SECTIONS[name].compute(recording(design_from_dict(data), reads), **options)
    payload = pickle.dumps(result, protocol=pickle.HIGHEST_PROTOCOL)
    return tuple(sorted(reads)), payload
