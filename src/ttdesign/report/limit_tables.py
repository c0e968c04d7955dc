"""The limit of any linear time-invariant loop (``ttdesign limit``): its table beside the
design's loop and the JSON summary (the study folder is written by
:func:`ttdesign.report.pipeline.write_limit`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from ttdesign.analysis.limit import AxisLimit
from ttdesign.analysis.youla import MarginLimit
from ttdesign.design import units
from ttdesign.report.tables import Table

__all__ = ["FIGURE_NAME", "limit_summary", "limit_table"]

#: The study's files: the table (CSV and Markdown) and the figure (PNG and SVG).
TABLE_NAME = "limit"
FIGURE_NAME = "fig6_limit"


def limit_table(study: Sequence[AxisLimit]) -> Table:
    """Per axis and rate (deg/s): the design's loop and the limit over the 1-deg interval
    (ppm, Eq. 6 over theta0, Table 10), whether the limit is the exact infimum, the interval in
    servo periods, and the limit with the same-frequency harmonics of a loop without a phase
    reference (ppm); where the study has it, the limit with margins (ppm) and its basis size;
    one note per axis with its verdict.

    Parameters
    ----------
    study : Sequence[AxisLimit]
        One limit per axis.

    Returns
    -------
    Table
        The table.
    """
    with_margins = all(ax.margins is not None for ax in study) and bool(study)
    rows = []
    for ax in study:
        for i, (point, tuned) in enumerate(zip(ax.points, ax.tuned_ppm, strict=True)):
            row = [
                ax.axis_name,
                point.rate / units.DEG,
                math.nan if tuned is None else tuned,
                point.ppm,
                point.exact,
                point.steps,
                point.with_floor_ppm,
            ]
            if ax.margins is not None and with_margins:
                row[4:4] = [ax.margins[i].ppm, ax.margins[i].basis_size]
            rows.append(row)
    notes = [ax.summary() for ax in study]
    notes.append(
        "limit: the infimum over every causal LTI controller from the measured angle (the servo's one-period"
        " delay) of the broadband part; exact: the infimum itself, else a lower bound (interpolated between whole"
        " numbers of periods). The harmonics add nothing to it (an internal model removes each); tuned: the"
        " loop of the design state, harmonics and command noise included (empty: unstable there); both with the"
        " component models' disturbances."
    )
    columns = ["axis", "rate_dps", "tuned_ppm", "limit_ppm", "exact", "interval_periods", "no_phase_reference_ppm"]
    if with_margins:
        columns[4:4] = ["limit_margins_ppm", "basis_size"]
        notes.append(
            "limit_margins: the best loop that keeps the gain and phase margins of [tuning] at the drive's command"
            " and at the gimbal torque, with every harmonic and the command noise counted (a convex program over"
            " every stabilizing controller, the Youla filter in a finite basis of basis_size functions; it decides"
            " the verdict)."
        )
    else:
        notes.append(
            "limit_margins (the best loop that keeps the margins, which decides the verdict): not computed here,"
            " tens of CPU-seconds per sweep point; ttdesign limit computes it. The verdicts here rest on the limit of"
            " any LTI loop: a hardware problem is one, a loop problem is what a loop with margins may or may not fix."
        )
    return Table(TABLE_NAME, "Limit of any LTI loop against the design's loop (1-deg interval)", columns, rows, notes)


def _margin_fields(m: MarginLimit) -> dict[str, Any]:
    return {
        "limit_margins_ppm": m.ppm,
        "limit_margins_basis_size": m.basis_size,
        "limit_margins_basis_level": m.level,
        "limit_margins_converged": m.converged,
        "limit_margins_met": m.margins_met,
        "limit_margins_gain_margin_db": m.gain_margin_db,
        "limit_margins_phase_margin_deg": m.phase_margin_deg,
        "limit_margins_peak_torque_ftlb": m.peak_torque / units.FT_LB,
        "limit_margins_status": m.status,
        "limit_margins_plant_gains": [
            {"gain": g, "spectral_radius": r, "ppm": p if math.isfinite(p) else None} for g, r, p in m.plant_gains
        ],
    }


def limit_summary(design_name: str, study: Sequence[AxisLimit], loop: str) -> dict[str, Any]:
    """JSON-ready: which loop the study judges (``loop``: the tuned one unless ``--no-tune``), per
    axis the verdict, its one-line summary, the worst points and every point's ``limit_ppm``
    beside that loop's ``tuned_ppm`` (``None`` where it is unstable) and, where the study has it,
    ``limit_margins_ppm`` with its basis.

    Parameters
    ----------
    design_name : str
        The design's name.
    study : Sequence[AxisLimit]
        One limit per axis.
    loop : str
        Which loop, in words.

    Returns
    -------
    dict[str, Any]
        The summary.
    """
    axes = {}
    for ax in study:
        points = [
            {
                "rate_dps": p.rate / units.DEG,
                "tuned_ppm": t,
                "tuned_stable": t is not None,
                "limit_ppm": p.ppm,
                "limit_exact": p.exact,
                "method": p.method,
                "interval_periods": p.steps,
                "no_phase_reference_ppm": p.with_floor_ppm,
            }
            for p, t in zip(ax.points, ax.tuned_ppm, strict=True)
        ]
        if ax.margins is not None:
            for point, m in zip(points, ax.margins, strict=True):
                point.update(_margin_fields(m))
        worst = ax.worst_limit
        axes[ax.axis_name] = {
            "verdict": ax.verdict,
            "summary": ax.summary(),
            "worst_tuned": points[ax.worst_tuned],
            "worst_limit": points[ax.points.index(worst)],
            "points": points,
        }
        if ax.margins is not None:
            axes[ax.axis_name]["worst_limit_margins"] = points[ax.margins.index(ax.worst_margins)]
    goal = study[0].goal_ppm if study else math.nan
    return {"design": design_name, "loop": loop, "goal_ppm": goal, "axes": axes}
