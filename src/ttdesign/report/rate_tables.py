"""Rate-stability results as tables: Fig. 6 sweep, Fig. 5 autocorrelation, aliasing, Table 2.

Everything here is computed by :mod:`ttdesign.analysis.rate_stability`; this module only arranges it
in the paper's units (deg/s, arcsec, ppm) with notes in words. Nothing here writes files.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from ttdesign.analysis.linearize import MarginalModeError
from ttdesign.analysis.rate_simulation import simulate_point
from ttdesign.analysis.rate_stability import RateAnalyzer, RateResult, eq6_average_ppm, sweep_rates
from ttdesign.analysis.youla import filtered_axes, with_schedule
from ttdesign.design import Design, units
from ttdesign.design.paper import reference
from ttdesign.models.kinematics import AXIS_NAMES
from ttdesign.report.tables import Table

__all__ = [
    "SOURCE_ORDER",
    "sweep_results",
    "sweep_table",
    "sweep_verdict",
    "aliasing_table",
    "table2_check",
    "fig5_table",
    "allan_table",
]

SOURCE_ORDER = ("phi1", "phi2", "phi3", "B", "A0", "A1", "A2", "C1", "C2", "C3", "unbalance")


def sweep_results(design: Design, analyzer: RateAnalyzer | None = None) -> list[RateResult]:
    """Closed-form results at every sweep rate for the three axes (outer, middle, inner).

    Parameters
    ----------
    design : Design
        The design.
    analyzer : RateAnalyzer | None
        One built for ``design``, or None to build one.

    Returns
    -------
    list[RateResult]
        The results, axis by axis.
    """
    analyzer = analyzer or RateAnalyzer(design)
    return analyzer.sweep(sweep_rates(design))


def stable_sweep(
    design: Design, analyzer: RateAnalyzer | None = None
) -> tuple[list[RateResult], list[tuple[int, float]]]:
    """Like :func:`sweep_results`, but an operating point where the linearized loop is unstable
    (e.g. slip rings' falling friction at low rates: stick-slip) is skipped and returned as
    ``(axis, rate)`` in the second list."""

    analyzer = analyzer or RateAnalyzer(design)
    results, unstable = [], []
    for axis in range(3):
        for rate in sweep_rates(design):
            try:
                results.append(analyzer.analyze(axis, float(rate)))
            except MarginalModeError:
                unstable.append((axis, float(rate)))
    return results, unstable


def unstable_note(unstable: list[tuple[int, float]]) -> str:
    """One sentence naming where the linearized loop is unstable."""

    parts = []
    for axis, name in enumerate(AXIS_NAMES):
        rates = [r for a, r in unstable if a == axis]
        if rates:
            parts.append(f"{name} axis at {len(rates)} rates up to {max(rates) / units.DEG:.3g} deg/s")
    return (
        "The linearized loop is unstable (no steady rate: stick-slip) on the " + "; ".join(parts) + ":"
        " those points have no closed-form value and fail the requirement."
    )


def sweep_table(results: list[RateResult], goal_ppm: float = 1.0) -> Table:
    """Fig. 6 as a table: one row per rate and axis, every metric and each source's share.

    Parameters
    ----------
    results : list[RateResult]
        Closed-form results.
    goal_ppm : float
        Goal (ppm).

    Returns
    -------
    Table
        The table.
    """
    names = [n for n in SOURCE_ORDER if any(c.source.name == n for r in results for c in r.contributions)]
    extra = sorted({c.source.name for r in results for c in r.contributions} - set(names))
    names += extra
    rows: list[list[Any]] = []
    for r in results:
        by = r.ppm_by_source("interval")
        rows.append(
            [
                r.axis_name,
                r.rate / units.DEG,
                r.instantaneous_ppm,
                r.position_jitter / units.ARCSEC,
                r.average_ppm,
                r.interval_ppm,
                r.dominant(),
                bool(r.interval_ppm <= goal_ppm),
                *[by.get(n, 0.0) for n in names],
            ]
        )
    return Table(
        "fig6_sweep",
        "Fig. 6: rate stability and position jitter against operating point (Table 4 budgets)",
        [
            "axis",
            "rate_dps",
            "instantaneous_ppm",
            "position_jitter_arcsec",
            "eq6_average_ppm",
            "interval_1deg_ppm",
            "dominant_source",
            "meets_1ppm",
            *[f"{n}_interval_ppm" for n in names],
        ],
        rows,
    )


def sweep_verdict(results: list[RateResult], goal_ppm: float = 1.0) -> list[str]:
    """Plain words: does each axis meet the goal over the whole range, and if not where and why.

    Parameters
    ----------
    results : list[RateResult]
        Closed-form results.
    goal_ppm : float
        Goal (ppm).

    Returns
    -------
    list[str]
        One sentence per axis.
    """
    out = []
    for axis in range(3):
        rows = [r for r in results if r.axis == axis]
        if not rows:
            continue
        bad = [r for r in rows if r.interval_ppm > goal_ppm]
        worst = max(rows, key=lambda r: r.interval_ppm)
        name = AXIS_NAMES[axis]
        if not bad:
            out.append(
                f"{name} axis: meets {goal_ppm:g} ppm over 1 deg at every rate (worst"
                f" {worst.interval_ppm:.3g} ppm at {worst.rate / units.DEG:.3g} deg/s)."
            )
            continue
        lo, hi = min(r.rate for r in bad) / units.DEG, max(r.rate for r in bad) / units.DEG
        causes: dict[str, int] = {}
        for r in bad:
            causes[r.dominant()] = causes.get(r.dominant(), 0) + 1
        cause = ", ".join(
            f"{k} ({v} rate{'s' if v != 1 else ''})" for k, v in sorted(causes.items(), key=lambda kv: -kv[1])
        )
        out.append(
            f"{name} axis: misses {goal_ppm:g} ppm at {len(bad)} of {len(rows)} rates, between {lo:.3g} and"
            f" {hi:.3g} deg/s; worst {worst.interval_ppm:.3g} ppm at {worst.rate / units.DEG:.3g} deg/s"
            f" ({worst.dominant()} dominates there); dominant where it misses: {cause}."
        )
    return out


def aliasing_table(
    design: Design, axis: int = 2, rates_dps=(100.0, 125.0, 150.0, 200.0), fast_period: float = 1.0 / 4096.0
) -> Table:
    """The 360-, 720- and 1440-speed sensor harmonics at high rate: physical and aliased
    frequency at the design's servo period, and their contribution there and at a shorter
    servo period (what sampling does to them).

    Parameters
    ----------
    design : Design
        The design.
    axis : int
        Axis index (0 outer, 1 middle, 2 inner).
    rates_dps : Sequence[float]
        Rates (deg/s).
    fast_period : float
        The shorter servo period (s).

    Returns
    -------
    Table
        The table.
    """
    base = RateAnalyzer(design)
    fast_design = dataclasses.replace(
        design, simulation=dataclasses.replace(design.simulation, servo_period=fast_period)
    )
    # Youla filters are discrete systems of the design's own servo period (their poles and
    # weights are per step): at another period the servo computer runs the cascade alone.
    filtered = filtered_axes(design)
    for i in filtered:
        fast_design = with_schedule(fast_design, i, None)
    fast = RateAnalyzer(fast_design)
    rows: list[list[Any]] = []
    for rate_dps in rates_dps:
        rate = rate_dps * units.DEG
        a = {c.source.name: c for c in base.analyze(axis, rate).contributions}
        b = {c.source.name: c for c in fast.analyze(axis, rate).contributions}
        for name in ("C1", "C2", "C3"):
            if name not in a:
                continue
            ca, cb = a[name], b[name]
            rows.append(
                [
                    rate_dps,
                    name,
                    ca.source.order,
                    ca.frequency,
                    ca.aliased_frequency,
                    math.sqrt(ca.position_variance) / units.ARCSEC,
                    units.ppm(math.sqrt(ca.rate_variance) / rate),
                    cb.aliased_frequency,
                    math.sqrt(cb.position_variance) / units.ARCSEC,
                    units.ppm(math.sqrt(cb.rate_variance) / rate),
                ]
            )
    period_ms = design.simulation.servo_period * 1e3
    nyquist = 0.5 / design.simulation.servo_period
    folded = [r for r in rows if r[4] < r[3] - 1e-9]
    notes = [
        f"At the {period_ms:.4g} ms servo period the Nyquist frequency is {nyquist:g} Hz: a speed harmonic"
        " above it is sampled by the sensor as its alias and the servo answers at that frequency.",
    ]
    if folded:
        w = max(folded, key=lambda r: r[5] / max(r[8], 1e-300))
        ratio = w[5] / max(w[8], 1e-300)
        notes.append(
            f"At {w[0]:g} deg/s the {w[1]} harmonic ({w[3]:.0f} Hz) appears at {w[4]:.0f} Hz: its jitter is"
            f" {w[5]:.3g} arcsec against {w[8]:.3g} arcsec with a {fast_period * 1e3:.4g} ms period"
            f" ({ratio:.0f}x); with the Table 4 amplitudes it stays negligible against the other sources."
        )
    notes.append(
        "Over exactly 1 deg these harmonics cancel in the interval statistic whatever their (aliased)"
        " frequency, because the cancellation is in angle, not time."
    )
    if filtered:
        notes.append(
            f"At {fast_period * 1e3:.4g} ms the cascade alone: the Youla filters of the "
            + " and ".join(AXIS_NAMES[i] for i in filtered)
            + f" axis are designed for the {period_ms:.4g} ms period."
        )
    return Table(
        "aliasing",
        f"Sensor speed harmonics at high rate: sampling at {period_ms:.4g} ms vs {fast_period * 1e3:.4g} ms"
        f" ({AXIS_NAMES[axis]} axis)",
        [
            "rate_dps",
            "harmonic",
            "cycles_per_rev",
            "frequency_hz",
            "aliased_hz",
            "jitter_arcsec",
            "instantaneous_ppm",
            "aliased_hz_fast",
            "jitter_arcsec_fast",
            "instantaneous_ppm_fast",
        ],
        rows,
        notes,
    )


def table2_check(results: list[RateResult], design: Design) -> Table:
    """Table 2's jitter -> average rate stability relation, and the tool's own rows.

    Parameters
    ----------
    results : list[RateResult]
        Closed-form results.
    design : Design
        The design.

    Returns
    -------
    Table
        The table.
    """
    ref = reference()["table2"]
    theta0 = design.rate_test.interval
    rows: list[list[Any]] = []
    for system, jitter_deg, paper_ppm in zip(
        ("air bearing", "mechanical bearing"),
        ref["position_jitter_0_001dps_deg"],
        ref["average_rate_stability_0_001dps_1deg_ppm"],
        strict=True,
    ):
        rows.append([system, jitter_deg, paper_ppm, eq6_average_ppm(jitter_deg * units.DEG, theta0)])
    low = [r for r in results if abs(r.rate - design.rate_test.rate_min) < 1e-12]
    for r in low:
        rows.append([f"ttdesign {r.axis_name} axis", r.position_jitter / units.DEG, math.nan, r.average_ppm])
    notes = [
        "Eq. 6 is jitter over the interval: 3e-5 deg over 1 deg is 30 ppm, 1e-4 deg is 100 ppm; the tool's"
        " own rows at 0.001 deg/s follow the same relation by construction.",
    ]
    return Table(
        "table2",
        "Table 2: position jitter and average rate stability (Eq. 6) at 0.001 deg/s",
        ["system", "jitter_deg", "paper_average_ppm", "eq6_average_ppm"],
        rows,
        notes,
    )


def fig5_table(
    design: Design,
    axis: int = 2,
    duration: float = 20.0,
    seed: int | None = None,
    analyzer: RateAnalyzer | None = None,
) -> tuple[Table, Table]:
    """Fig. 5: autocorrelation of the rate process at a steady 1 rad/s, 1 s correlation
    interval, computed every servo period (1/1024 s ~ the paper's 1 ms): simulated on line
    and in closed form. Returns the autocorrelation table and a summary table.

    Parameters
    ----------
    design : Design
        The design.
    axis : int
        Axis index (0 outer, 1 middle, 2 inner).
    duration : float
        Simulated time (s).
    seed : int | None
        Noise seed; None for ``simulation.seed``.
    analyzer : RateAnalyzer | None
        One built for ``design``, or None to build one.

    Returns
    -------
    tuple[Table, Table]
        The autocorrelation table and the summary table.
    """
    analyzer = analyzer or RateAnalyzer(design)
    rate = 1.0  # rad/s
    result = analyzer.analyze(axis, rate)
    sim = simulate_point(
        design, axis, rate, duration, seed=seed, batches=4, correlation_window=1.0, model=analyzer.model
    )
    lags = sim.autocorrelation_lags
    assert lags is not None and sim.rate_autocorrelation is not None, "asked with a correlation window"
    analytic = result.autocorrelation(lags, "rate")
    rows = [
        [float(t), float(s / rate**2 * 1e12), float(a / rate**2 * 1e12)]
        for t, s, a in zip(lags, sim.rate_autocorrelation, analytic, strict=True)
    ]
    table = Table(
        "fig5_autocorrelation",
        f"Fig. 5: autocorrelation of the rate error at 1 rad/s ({AXIS_NAMES[axis]} axis), ppm^2",
        ["lag_s", "simulated_ppm2", "closed_form_ppm2"],
        rows,
    )
    summary = Table(
        "fig5_summary",
        "Fig. 5 operating point: simulated against closed form",
        ["quantity", "simulated", "ci95", "closed_form"],
        [
            [
                "instantaneous rate stability (Eq. 5), ppm",
                sim.instantaneous_ppm,
                sim.instantaneous_ppm_ci,
                result.instantaneous_ppm,
            ],
            [
                "position jitter, arcsec",
                sim.position_jitter / units.ARCSEC,
                sim.position_jitter_ci / units.ARCSEC,
                result.position_jitter / units.ARCSEC,
            ],
            ["rate stability over 1 deg, ppm", sim.interval_ppm, sim.interval_ppm_ci, result.interval_ppm],
        ],
        [
            f"Simulated {duration:g} s after a 2 s warm-up, seed {sim.seed}, {sim.steps} servo steps; the"
            " correlation is accumulated on line with memory bounded by the 1 s window."
        ],
    )
    return table, summary


def _rate_words(rate: float) -> str:
    """A rate (rad/s) as the paper writes it: ``1 rad/s (57.3 deg/s)`` where it is a whole
    number of rad/s, else in deg/s."""
    if float(rate).is_integer():
        return f"{rate:g} rad/s ({rate / units.DEG:.3g} deg/s)"
    return f"{rate / units.DEG:.4g} deg/s"


def allan_table(result: RateResult, taus: np.ndarray | None = None) -> Table:
    """Allan deviation of the fractional rate from the angle error's autocorrelation:
    ``sigma_y^2(tau) = (3 R(0) - 4 R(tau) + R(2 tau)) / (tau rate)^2`` (IEEE 952 definition,
    the rate averaged over tau).

    Parameters
    ----------
    result : RateResult
        A closed-form result.
    taus : np.ndarray | None
        Averaging times (s); None for 40 log-spaced to 100 s.

    Returns
    -------
    Table
        The table.
    """
    taus = np.geomspace(result.period * 4, 100.0, 40) if taus is None else np.asarray(taus)
    r0 = result.autocorrelation(np.array([0.0]), "angle")[0]
    r1 = result.autocorrelation(taus, "angle")
    r2 = result.autocorrelation(2 * taus, "angle")
    adev = units.ppm(np.sqrt(np.maximum(3 * r0 - 4 * r1 + r2, 0.0)) / (taus * abs(result.rate)))
    rows = [[float(t), float(a)] for t, a in zip(taus, adev, strict=True)]
    return Table(
        "allan",
        f"Allan deviation of the rate, {result.axis_name} axis at {_rate_words(result.rate)} (closed form)",
        ["tau_s", "allan_deviation_ppm"],
        rows,
    )
