"""The pointing-error model against the paper: Table 3, Fig. 3, Table 1 and the Table 10 budget.

Each function returns a :class:`~ttdesign.report.tables.Table` in the paper's units (arcsec), with
notes in words where the model and the paper disagree. Nothing here writes files.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ttdesign.analysis.montecarlo import CHUNK_SAMPLES, MonteCarloResult
from ttdesign.analysis.pointing import WorstCase, design_worst_case, rss_figure_of_merit, worst_case, worst_case_with
from ttdesign.design import Design, units
from ttdesign.design.paper import reference
from ttdesign.models.kinematics import AXIS_NAMES, ERROR_KINDS, Convention, ErrorSet, from_section
from ttdesign.report.tables import Table

__all__ = [
    "montecarlo_table",
    "fig3_series",
    "fig3_slopes",
    "pointing_tables",
    "summary",
    "table1_comparison",
    "table3_comparison",
    "table10_budget",
]

A = units.ARCSEC


def _per_kind(values: tuple[float, ...], scale: float = 1.0) -> dict[str, list[float]]:
    return {kind: [float(v) * scale for v in values[3 * k : 3 * k + 3]] for k, kind in enumerate(ERROR_KINDS)}


def summary(wc: WorstCase, errors: ErrorSet, conv: Convention, goal: float, gap: float) -> dict[str, Any]:
    """The JSON-ready result of one certified worst case, in arcsec and deg.

    Parameters
    ----------
    wc : WorstCase
        The certified worst case.
    errors : ErrorSet
        The peak errors (rad).
    conv : Convention
        The gimbal convention.
    goal : float
        Goal (rad).
    gap : float
        Certificate's gap (rad).

    Returns
    -------
    dict[str, Any]
        The result (arcsec, deg).
    """
    m = errors.vector()
    shares = np.array(wc.contributions)
    j = int(np.argmax(shares)) if m.any() else 0
    kind_shares = {kind: float(shares[3 * k : 3 * k + 3].sum()) for k, kind in enumerate(ERROR_KINDS)}
    return {
        "max_average_pointing_error_arcsec": wc.value / A,
        "eq4_literal_arcsec": wc.eq4_literal / A,
        "certified_upper_bound_arcsec": wc.upper_bound / A,
        "certified_upper_bound_small_angle_arcsec": wc.upper_bound_linear / A,
        "small_angle_value_arcsec": wc.value_linear / A,
        "linearization_bound_arcsec": wc.linearization_bound / A,
        "worst_case_angles_deg": dict(zip(AXIS_NAMES, (math.degrees(a) for a in wc.angles), strict=True)),
        "worst_case_signs": _per_kind(tuple(float(s) for s in wc.signs)),
        "sensitivity_arcsec_per_arcsec": _per_kind(wc.sensitivity),
        "contribution_fraction": _per_kind(wc.contributions),
        "contribution_fraction_by_kind": kind_shares,
        "dominant_error": f"{ERROR_KINDS[j // 3]} ({AXIS_NAMES[j % 3]})" if m.any() else "none",
        "inputs_arcsec": _per_kind(tuple(m), 1.0 / A),
        "convention": conv.name,
        "goal_arcsec": goal / A,
        "meets_goal": bool(wc.upper_bound <= goal),
        "certificate": {
            "method": "branch and bound on the small-angle model; inner angle maximised analytically;"
            " second-order Taylor bound per cell; exact-model bound adds the linearization bound",
            "gap_arcsec": gap / A,
            "searched_angles": list(wc.searched_angles),
            "cells": wc.cells,
            "seconds": wc.seconds,
        },
    }


def _uniform(encoder: float, orthogonality: float, wobble: float) -> ErrorSet:
    return ErrorSet.uniform(encoder * A, orthogonality * A, wobble * A)


def table3_comparison(design: Design) -> Table:
    """Table 3: each row's paper value next to ttdesign's worst case (same errors on every axis).

    Parameters
    ----------
    design : Design
        The design.

    Returns
    -------
    Table
        The table.
    """
    ref = reference()["table3"]
    _, conv = from_section(design.pointing)
    gap = design.pointing.certificate_gap
    half = ref["printed_resolution_arcsec"] / 2
    rows = []
    for row in ref["rows"]:
        wc = worst_case(_uniform(row["encoder_arcsec"], row["orthogonality_arcsec"], row["wobble_arcsec"]), conv, gap)
        value = wc.value / A
        rows.append(
            [
                row["encoder_arcsec"],
                row["orthogonality_arcsec"],
                row["wobble_arcsec"],
                row["pointing_arcsec"],
                value,
                value - row["pointing_arcsec"],
                wc.eq4_literal / A,
                wc.upper_bound / A,
                bool(abs(value - row["pointing_arcsec"]) <= half + 1e-12),
            ]
        )
    notes = [
        "ttdesign_arcsec is the worst pointing error over all directions, sqrt(tr(dR^T dR)/2); it"
        " matches every printed row. Eq. 4 as printed, sqrt(tr(dR^T dR)/3), is smaller by sqrt(2/3)"
        f" ({rows[0][6]:.3f} for the encoder row, which the paper prints as 2.2): Table 3 was"
        " evidently computed with the first measure.",
        f"Convention {conv.name}; other reasonable conventions change the orthogonality row (see"
        " pointing.orthogonality_convention in the design file).",
        f"The 0.016 row only checks linear scaling: 0.016 x {rows[3][4]:.4f} = {0.016 * rows[3][4]:.4f}.",
    ]
    return Table(
        "table3",
        "Table 3: maximum average pointing error, paper vs ttdesign (arcsec)",
        [
            "encoder_arcsec",
            "orthogonality_arcsec",
            "wobble_arcsec",
            "paper_arcsec",
            "ttdesign_arcsec",
            "difference_arcsec",
            "eq4_literal_arcsec",
            "certified_upper_bound_arcsec",
            "agrees_to_printed_digit",
        ],
        rows,
        notes,
    )


def fig3_series(design: Design, points: int = 9) -> Table:
    """Fig. 3: worst pointing error against orthogonality for each encoder and wobble level.

    Parameters
    ----------
    design : Design
        The design.
    points : int
        Orthogonality values per series.

    Returns
    -------
    Table
        The table.
    """
    ref = reference()["fig3"]
    _, conv = from_section(design.pointing)
    lo, hi = ref["orthogonality_range_arcsec"]
    rows = []
    for enc in ref["encoder_arcsec"]:
        for wob in ref["wobble_arcsec"]:
            for k in np.linspace(lo, hi, points):
                wc = worst_case(_uniform(enc, float(k), wob), conv, design.pointing.certificate_gap)
                rows.append([enc, wob, float(k), wc.value / A])
    return Table(
        "fig3_series",
        "Fig. 3: pointing error against orthogonality error (arcsec)",
        ["encoder_arcsec", "wobble_arcsec", "orthogonality_arcsec", "pointing_arcsec"],
        rows,
    )


def fig3_slopes(series: Table, design: Design) -> Table:
    """Least-squares slope of each Fig. 3 series next to the paper's 3.5 arcsec/arcsec.

    Parameters
    ----------
    series : Table
        The Fig. 3 series.
    design : Design
        The design.

    Returns
    -------
    Table
        The table.
    """
    ref = reference()["fig3"]
    _, conv = from_section(design.pointing)
    bound = worst_case(_uniform(0.0, 1.0, 0.0), conv).value / A
    rows = []
    data = np.array([[float(v) for v in row] for row in series.rows])
    for enc in ref["encoder_arcsec"]:
        for wob in ref["wobble_arcsec"]:
            sel = (data[:, 0] == enc) & (data[:, 1] == wob)
            slope = float(np.polyfit(data[sel, 2], data[sel, 3], 1)[0])
            rows.append(
                [
                    enc,
                    wob,
                    slope,
                    ref["slope_arcsec_per_arcsec"],
                    slope - ref["slope_arcsec_per_arcsec"],
                    bound,
                ]
            )
    slopes = [r[2] for r in rows]
    notes = [
        f"Fitted slopes {min(slopes):.2f}-{max(slopes):.2f} arcsec/arcsec against the paper's"
        f" {ref['slope_arcsec_per_arcsec']}: the model does not reach 3.5. The worst case is convex and"
        f" scales with the errors, so no slope can exceed the orthogonality-only value {bound:.3f};"
        " with encoder and wobble errors present the slope is smaller still. The paper's 3.5 is"
        " the Table 3 orthogonality row, not a slope this model can produce in that range.",
        "The paper's text fixes the encoder error at 0.01 arcsec, the Fig. 3 caption at 0.02: both are shown.",
    ]
    return Table(
        "fig3_slopes",
        "Fig. 3: fitted sensitivity to orthogonality (arcsec/arcsec)",
        [
            "encoder_arcsec",
            "wobble_arcsec",
            "fitted_slope",
            "paper_slope",
            "difference",
            "upper_limit_orthogonality_only",
        ],
        rows,
        notes,
    )


def table1_comparison(design: Design) -> Table:
    """Table 1: the root-sum-square figure of merit next to Eq. 4 on the same values.

    Parameters
    ----------
    design : Design
        The design.

    Returns
    -------
    Table
        The table.
    """
    ref = reference()["table1"]
    rows = []
    for i, system in enumerate(ref["systems"]):
        wobble = ref["wobble_rms_arcsec"][i]
        k_im, k_mo = ref["orthogonality_inner_middle_arcsec"][i], ref["orthogonality_middle_outer_arcsec"][i]
        accuracy = ref["position_accuracy_rms_arcsec"][i]
        rss = rss_figure_of_merit([*wobble, k_im, k_mo, *accuracy])
        errors = ErrorSet(tuple(a * A for a in accuracy), (0.0, k_mo * A, k_im * A), tuple(w * A for w in wobble))
        wc = worst_case_with(design, errors)
        rows.append([system, ref["pointing_error_rss_arcsec"][i], rss, wc.value / A, wc.eq4_literal / A])
    notes = [
        "Table 1's figure of merit is the root sum square of its eight values; ttdesign reproduces it.",
        "Eq. 4 on the same values (taken as peak errors; the outer-against-base orthogonality, not"
        " listed, as zero) is a different measure: a worst case over angles and signs, about"
        f" {rows[0][3] / rows[0][2]:.1f}x and {rows[1][3] / rows[1][2]:.1f}x the root sum square.",
    ]
    return Table(
        "table1",
        "Table 1: root-sum-square figure of merit against Eq. 4 (arcsec)",
        ["system", "paper_rss_arcsec", "ttdesign_rss_arcsec", "eq4_worst_arcsec", "eq4_literal_arcsec"],
        rows,
        notes,
    )


def table10_budget(design: Design) -> Table:
    """The design's pointing budgets (Table 10: 0.02 arcsec each) through Eq. 4, against the goal.

    Parameters
    ----------
    design : Design
        The design.

    Returns
    -------
    Table
        The table.
    """
    wc, errors, _ = design_worst_case(design)
    goal = design.pointing.goal / A
    m = errors.vector() / A
    rows = [
        [
            design.name,
            float(m[0:3].max()),
            float(m[3:6].max()),
            float(m[6:9].max()),
            wc.value / A,
            wc.upper_bound / A,
            wc.eq4_literal / A,
            goal,
            goal - wc.upper_bound / A,
            bool(wc.upper_bound <= design.pointing.goal),
        ]
    ]
    # Scale at which the same error mix exactly meets the goal (the worst case is homogeneous).
    scale = design.pointing.goal / wc.upper_bound if wc.upper_bound > 0 else math.inf
    notes = [
        f"With these budgets the worst pointing error is {wc.value / A:.4f} arcsec against the"
        f" {goal:g} arcsec goal: {'met' if rows[0][-1] else 'not met'}."
        f" The same mix meets the goal when every error is scaled by {scale:.3f}"
        f" ({float(m.max()) * scale:.4f} arcsec for the largest).",
        "Table 10 lists 0.02 arcsec each for wobble, orthogonality and encoder, while the Table 3"
        " text says 0.016 each is the budget for 0.1 arcsec: the paper's two budgets disagree.",
    ]
    return Table(
        "table10_pointing",
        "Table 10 pointing budgets through Eq. 4 (arcsec)",
        [
            "design",
            "encoder_arcsec",
            "orthogonality_arcsec",
            "wobble_arcsec",
            "worst_case_arcsec",
            "certified_upper_bound_arcsec",
            "eq4_literal_arcsec",
            "goal_arcsec",
            "margin_arcsec",
            "meets_goal",
        ],
        rows,
        notes,
    )


def pointing_tables(design: Design) -> dict[str, Table]:
    """Every pointing table of the study, by name.

    Parameters
    ----------
    design : Design
        The design.

    Returns
    -------
    dict[str, Table]
        The tables by name.
    """
    series = fig3_series(design)
    return {
        "table3": table3_comparison(design),
        "fig3_series": series,
        "fig3_slopes": fig3_slopes(series, design),
        "table1": table1_comparison(design),
        "table10_pointing": table10_budget(design),
    }


def montecarlo_table(result: MonteCarloResult) -> Table:
    """The sample statistics next to the certified worst case and the goal (arcsec).

    Parameters
    ----------
    result : MonteCarloResult
        The Monte Carlo result.

    Returns
    -------
    Table
        The table.
    """
    wc = result.worst_case_arcsec
    stats = [
        ("mean", result.mean),
        ("rms", result.rms),
        ("50th percentile", result.percentile(50.0)),
        ("95th percentile", result.percentile(95.0)),
        ("99th percentile", result.percentile(99.0)),
        ("99.9th percentile", result.percentile(99.9)),
        ("max of samples", result.max),
        ("certified worst case", wc),
        ("certified upper bound", result.worst_case_bound_arcsec),
        ("goal", result.goal_arcsec),
    ]
    rows = [[name, value, value / wc if wc > 0 else math.nan, result.fraction_above(value)] for name, value in stats]
    peaks = np.array(result.tolerances_arcsec) if result.tolerances_arcsec else np.zeros(1)
    span = f"{peaks.min():g}" if peaks.min() == peaks.max() else f"{peaks.min():g}-{peaks.max():g}"
    notes = [
        f"{result.samples} samples in {result.chunks} chunks of up to {CHUNK_SAMPLES}, seed {result.seed}; chunk i"
        " is seeded by the i-th child of numpy SeedSequence(seed), so the samples are the same on any scheduler"
        " and any number of workers.",
        "Each sample: the nine errors (encoder, orthogonality, wobble per axis) independently uniform on"
        f" [-peak, +peak] (peaks {span} arcsec, the design's tolerances), the three"
        " gimbal angles independently uniform on [0, 360) deg; exact rotations, worst pointing error over"
        f" directions sqrt(tr(dR^T dR)/2) (Eq. 1-4), convention {result.convention}.",
        f"{100 * result.fraction_above(result.goal_arcsec):.3g}% of the samples exceed the"
        f" {result.goal_arcsec:g} arcsec goal and {100 * result.fraction_above(0.5 * wc):.3g}% exceed half the"
        " certified worst case; the worst case needs every error at its peak with the worst signs and angles.",
    ]
    return Table(
        "pointing_montecarlo",
        "Monte Carlo pointing error against the certified worst case (arcsec)",
        ["statistic", "pointing_error_arcsec", "fraction_of_worst_case", "fraction_of_samples_above"],
        rows,
        notes,
    )
