"""The terminal's renderings of results: the lines the commands print when ``--json`` is not
given (the JSON is the same data, :mod:`ttdesign.report.strict_json`). Nothing here computes
or writes files; each function returns the lines to print, in edge units (arcsec, deg/s, ppm).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from typing import Any

from ttdesign.design import units
from ttdesign.report.formatting import number

__all__ = [
    "budget_lines",
    "limit_lines",
    "plain",
    "pointing_lines",
    "rate_lines",
    "synthesis_lines",
    "tune_lines",
    "tune_missed",
    "with_simulation",
    "worst_points",
    "youla_lines",
]


def plain(value: Any) -> str:
    """A value for human-readable output: plain floats to 6 digits, lists and tables inline.

    Parameters
    ----------
    value : Any
        A number, text, list or dict.

    Returns
    -------
    str
        The text.
    """

    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {plain(v)}" for k, v in value.items()) + "}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(plain(v) for v in value) + "]"
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return str(value)
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        return f"{float(value):.6g}"
    return str(value)


def worst_points(tuning: Mapping[str, Any], when: str = "after") -> str:
    """The worst points of a tuned axis (its ``as_dict``) in words, every one that is tied:
    ``phi3 at 15.73 deg/s, unbalance at 200 deg/s``; ``when``: ``before`` or ``after``.

    Parameters
    ----------
    tuning : Mapping[str, Any]
        A tuned axis's ``as_dict``.
    when : str
        ``"before"`` or ``"after"``.

    Returns
    -------
    str
        The words.
    """
    rates, sources = tuning[f"worst_rates_dps_{when}"], tuning[f"dominant_sources_{when}"]
    return ", ".join(f"{s} at {number(r)} deg/s" for r, s in zip(rates, sources, strict=True))


def pointing_lines(result: Mapping[str, Any], design_name: str, convention: str, goal_arcsec: float) -> list[str]:
    """``ttdesign pointing``: the inputs, the worst case (Eq. 4, and as printed), its
    certificate, where it is and what dominates, against the goal.

    Parameters
    ----------
    result : Mapping[str, Any]
        The worst case as data (arcsec).
    design_name : str
        The design's name.
    convention : str
        The gimbal convention's name.
    goal_arcsec : float
        Goal (arcsec).

    Returns
    -------
    list[str]
        The output lines.
    """
    a = result
    lines = [f"design: {design_name}   convention: {convention}"]
    for kind in ("encoder", "orthogonality", "wobble"):
        vals = ", ".join(f"{v:g}" for v in a["inputs_arcsec"][kind])
        lines.append(f"  {kind:<14} [{vals}] arcsec (outer, middle, inner)")
    lines += [
        f"max average pointing error (worst over directions): {a['max_average_pointing_error_arcsec']:.6f} arcsec",
        f"Eq. 4 as printed (sqrt(tr/3)):                      {a['eq4_literal_arcsec']:.6f} arcsec",
        f"certified upper bound:                              {a['certified_upper_bound_arcsec']:.6f} arcsec",
    ]
    ang = a["worst_case_angles_deg"]
    lines.append(f"worst case at outer {ang['outer']:.3f}, middle {ang['middle']:.3f}, inner {ang['inner']:.3f} deg")
    lines.append(f"dominant error: {a['dominant_error']}")
    shares = ", ".join(f"{k} {v:.0%}" for k, v in a["contribution_fraction_by_kind"].items())
    lines.append(f"share of the worst case: {shares}")
    verdict = "meets" if a["meets_goal"] else "does not meet"
    lines.append(f"{verdict} the {goal_arcsec:g} arcsec goal")
    return lines


def with_simulation(summary: dict, sim: Any, duration: float, analytic_ppm: float) -> dict:
    """``ttdesign rate --method simulate``: the closed form's ``summary`` with the simulated
    metrics (:class:`~ttdesign.analysis.rate_simulation.SimulatedPoint`) and their 95% half-widths
    in its place, the closed form's interval figure kept beside.

    Parameters
    ----------
    summary : dict
        The closed form's ``result_summary``.
    sim : Any
        The simulated point.
    duration : float
        Simulated time (s).
    analytic_ppm : float
        The closed form's interval figure (ppm).

    Returns
    -------
    dict
        The merged summary (edge units).
    """
    out = dict(summary)
    out.update(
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
        analytic_interval_rate_stability_ppm=analytic_ppm,
    )
    out["meets_goal"] = bool(sim.interval_ppm <= out["goal_ppm"]) if sim.interval_ppm == sim.interval_ppm else None
    return out


def _ppm(value: float) -> str:
    """A ppm figure, or why there is none (a record shorter than one interval has no estimate)."""
    return f"{value:.4g} ppm" if math.isfinite(value) else "no estimate (the record is shorter than one interval)"


def rate_lines(summary: Mapping[str, Any], axis: str) -> list[str]:
    """``ttdesign rate``: the metrics of Eq. 5-6 and the interval statistic, every source's share.

    Parameters
    ----------
    summary : Mapping[str, Any]
        The result's ``result_summary`` (edge units).
    axis : str
        The axis's name.

    Returns
    -------
    list[str]
        The output lines.
    """
    return [
        f"{axis} axis at {summary['rate_dps']:g} deg/s ({summary['method']}), interval {summary['interval_deg']:g} deg",
        f"  instantaneous rate stability (Eq. 5): {_ppm(summary['instantaneous_rate_stability_ppm'])}",
        f"  position jitter:                      {summary['position_jitter_arcsec']:.4g} arcsec",
        f"  average rate stability (Eq. 6):       {_ppm(summary['average_rate_stability_ppm'])}",
        f"  rate stability over the interval:     {_ppm(summary['interval_rate_stability_ppm'])}",
        f"  dominant source: {summary['dominant_source']}",
        "  per source (interval ppm): "
        + ", ".join(f"{k} {v['interval_ppm']:.3g}" for k, v in summary["contributions"].items()),
    ]


def limit_lines(study: Sequence[Any], loop: str) -> list[str]:
    """``ttdesign limit``: per axis and rate the design state's loop beside the limit of any LTI
    loop and, where the study has it, the limit with margins and its basis size, then each
    axis's verdict.

    Parameters
    ----------
    study : Sequence[Any]
        One limit per axis.
    loop : str
        Which loop, in words.

    Returns
    -------
    list[str]
        The output lines.
    """
    margins = bool(study) and all(ax.margins is not None for ax in study)
    limits = (
        ", the limit of any LTI loop and the best loop that keeps the margins (limit_margins_ppm, its basis size)"
        if margins
        else " and the limit of any LTI loop"
    )
    extra = f" {'limit_margins_ppm':>17} {'basis':>5}" if margins else ""
    lines = [
        f"1-deg interval rate stability, ppm: {loop} (tuned_ppm){limits}, with the component models' disturbances",
        f"{'axis':>6} {'rate_dps':>10} {'tuned_ppm':>10} {'limit_ppm':>10}{extra}  limit",
    ]
    for ax in study:
        for i, (point, tuned) in enumerate(zip(ax.points, ax.tuned_ppm, strict=True)):
            shown = "unstable" if tuned is None else f"{tuned:10.4g}"
            kind = "exact" if point.exact else "lower bound"
            best = f" {ax.margins[i].ppm:17.4g} {ax.margins[i].basis_size:5d}" if margins else ""
            lines.append(
                f"{ax.axis_name:>6} {point.rate / units.DEG:10.4g} {shown:>10} {point.ppm:10.4g}{best}  {kind}"
            )
    lines += [ax.summary() for ax in study]
    return lines


def budget_lines(kind: str, result: Mapping[str, Any]) -> list[str]:
    """``ttdesign budget``: the allocation, what it achieves, its notes.

    Parameters
    ----------
    kind : str
        ``"pointing"`` or ``"rate"``.
    result : Mapping[str, Any]
        The allocation's ``as_dict``.

    Returns
    -------
    list[str]
        The output lines.
    """
    lines = [f"{kind} budget ({result['objective']}, solver {result['solver']}):"]
    lines += [f"  {key}: {plain(value)}" for key, value in result["allocation"].items()]
    for key in ("achieved_worst_case_arcsec", "certified_upper_bound_arcsec", "cost", "worst_interval_ppm"):
        if key in result:
            lines.append(f"  {key}: {plain(result[key])}")
    lines += [f"  note: {note}" for note in result.get("notes", [])]
    return lines


def tune_lines(axes: Sequence[Mapping[str, Any]]) -> list[str]:
    """``ttdesign tune``: per tuned axis (its ``as_dict``) the objective before and after, where
    it is worst, the margins and the solver.

    Parameters
    ----------
    axes : Sequence[Mapping[str, Any]]
        Each tuned axis's ``as_dict``.

    Returns
    -------
    list[str]
        The output lines.
    """
    return [
        f"{d['axis']}: worst {d['worst_interval_ppm_before']:.4g} -> {d['worst_interval_ppm_after']:.4g} ppm"
        f" ({worst_points(d)});"
        f" GM {d['gain_margin_db']:.3g} dB, PM {d['phase_margin_deg']:.3g} deg,"
        f" crossover {d['crossover_hz']:.3g} Hz ({d['solver']})"
        for d in axes
    ]


def youla_lines(youla: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """``ttdesign tune --structure youla``: per axis given Youla filters, how many rate bands and
    the worst 1-deg figure with them.

    Parameters
    ----------
    youla : Mapping[str, Mapping[str, Any]]
        Per axis name, what ``tune --structure youla`` designed.

    Returns
    -------
    list[str]
        The output lines.
    """
    return [
        f"{axis}: with the Youla filters ({d['bands']} rate bands): worst"
        f" {d['worst_interval_ppm']:.4g} ppm at {d['worst_rate_dps']:.4g} deg/s"
        for axis, d in youla.items()
        if d["filter"]
    ]


def _rate_span(rates_dps: Sequence[float]) -> str:
    """``a-b`` for a span of rates (deg/s), one number when they are all the same."""
    lo, hi = min(rates_dps), max(rates_dps)
    return f"{lo:.3g}" if f"{lo:.3g}" == f"{hi:.3g}" else f"{lo:.3g}-{hi:.3g}"


def tune_missed(missed: Sequence[Mapping[str, Any]], goal_ppm: float) -> str:
    """One line: the axes that missed ``goal_ppm``, each with its best figure, what binds the
    tuner and which Table 4 item would have to shrink, by how much and where.

    Parameters
    ----------
    missed : Sequence[Mapping[str, Any]]
        The ``as_dict`` of each axis that missed the goal.
    goal_ppm : float
        Goal (ppm).

    Returns
    -------
    str
        The line.
    """
    parts = []
    for d in missed:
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
    return f"goal {goal_ppm:g} ppm not reached: " + " | ".join(parts)


def synthesis_lines(output: Mapping[str, Any], syn: Any) -> list[str]:
    """``ttdesign synthesize``: the cheapest candidate, its cost against the input's, the lines.

    Parameters
    ----------
    output : Mapping[str, Any]
        The synthesis as data.
    syn : Any
        The synthesis.

    Returns
    -------
    list[str]
        The output lines.
    """
    best = syn.best
    return [
        f"{best.candidate.label}: cost {best.cost:.4g} (input {syn.input_cost:.4g}),"
        f" {output['lines_passed']} of {output['lines']} Table 10 lines pass; {len(syn.changes)} changes;"
        f" {len(syn.results)} candidates tuned, {syn.screened} of {syn.total} dropped without tuning",
        f"wrote {output['written']}/design.toml, synthesis.md and the tables",
    ]
