"""Tuning results as tables: the tuned loops, and Fig. 6 for the baseline and the tuned loops
(two-state against three-state estimator) with the dominant source at each rate.

Everything is computed by :mod:`ttdesign.optimization.tuning` and :mod:`ttdesign.analysis.rate_stability`; this
module arranges it in the paper's units. Nothing here writes files.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from ttdesign.analysis.performance import active_points
from ttdesign.analysis.rate_stability import RateAnalyzer, sweep_rates
from ttdesign.design import Design, units
from ttdesign.models.kinematics import AXIS_NAMES
from ttdesign.optimization.tuning import AxisTuning, tune
from ttdesign.report.formatting import number
from ttdesign.report.tables import Table

__all__ = ["comparison_table", "label_words", "tune_both_estimators", "tuning_table", "verdict"]


def tune_both_estimators(
    design: Design, max_iterations: int | None = None, progress=None
) -> dict[str, tuple[list[AxisTuning], Design]]:
    """``tune`` every axis with the two-state and with the three-state estimator."""
    return {
        kind: tune(design, (0, 1, 2), kind, None, max_iterations, progress) for kind in ("two_state", "three_state")
    }


def tuning_table(results: Sequence[AxisTuning]) -> Table:
    """One row per tuned axis: the objective before and after, the gains, the margins."""
    rows = []
    for r in results:
        d = r.as_dict()
        g0, g = d["gains_before"], d["gains"]
        rows.append(
            [
                d["axis"],
                d["estimator"],
                d["worst_interval_ppm_before"],
                d["worst_interval_ppm_after"],
                "; ".join(number(r) for r in d["worst_rates_dps_after"]),
                "; ".join(d["dominant_sources_after"]),
                f"{g0['position_bandwidth_hz']:.3g}/{g0['rate_bandwidth_hz']:.3g}/{g0['integral_hz']:.3g}",
                f"{g['position_bandwidth_hz']:.3g}/{g['rate_bandwidth_hz']:.3g}/{g['integral_hz']:.3g}",
                g["process_noise_scale"],
                g.get("disturbance_noise_ftlb_per_s", math.nan),
                d["gain_margin_db_before"],
                d["gain_margin_db"],
                d["phase_margin_deg"],
                d["crossover_hz"],
                d["peak_torque_ftlb"],
                d["solver"],
                "; ".join(d["binding_constraints"]) or "none",
                "; ".join(
                    f"{k}: x{v['must_shrink_by']:.3g}" if v["must_shrink_by"] is not None else f"{k}: alone not enough"
                    for k, v in d["limiting_items"].items()
                )
                or "none (goal met)",
            ]
        )
    return Table(
        "tuning",
        "Tuned servo and estimator per axis (objective: worst 1-deg rate stability over the sweep)",
        [
            "axis",
            "estimator",
            "worst_ppm_before",
            "worst_ppm_after",
            "worst_rates_dps",
            "dominant_sources",
            "fp/fr/fi_hz_before",
            "fp/fr/fi_hz_after",
            "process_noise_scale",
            "disturbance_noise_ftlb_per_s",
            "gain_margin_db_before",
            "gain_margin_db",
            "phase_margin_deg",
            "crossover_hz",
            "peak_torque_ftlb",
            "solver",
            "binding_constraints",
            "limiting_items_must_shrink_by",
        ],
        rows,
    )


def comparison_table(designs: Mapping[str, Design], goal_ppm: float = 1.0) -> Table:
    """Fig. 6 for several loops: the 1-deg rate stability and the dominant source at every
    sweep rate and axis, one column pair per labelled design."""
    labels = list(designs)
    first = designs[labels[0]]
    analyzers = {label: RateAnalyzer(d) for label, d in designs.items()}
    rows = []
    for axis in range(3):
        for rate in sweep_rates(first):
            row: list = [AXIS_NAMES[axis], rate / units.DEG]
            for label in labels:
                result = analyzers[label].analyze(axis, rate)
                row += [result.interval_ppm, result.dominant(), bool(result.interval_ppm <= goal_ppm)]
            rows.append(row)
    columns = ["axis", "rate_dps"]
    for label in labels:
        columns += [f"{label}_interval_ppm", f"{label}_dominant", f"{label}_meets"]
    return Table(
        "tuning_fig6",
        "Fig. 6, baseline and tuned loops: 1-deg rate stability and dominant source",
        columns,
        rows,
    )


def label_words(label: str) -> str:
    """A loop's column label in words: ``baseline`` the design file's loop, ``tuned_<kind>``."""
    if label == "baseline":
        return "the design file's loop"
    return f"the tuned loop ({label.removeprefix('tuned_').replace('_', '-')} estimator)"


def verdict(table: Table, goal_ppm: float = 1.0) -> list[str]:
    """Per design label and axis: met everywhere, or the worst rates (every one tied with the
    worst) and what dominates there."""
    labels = [c[: -len("_interval_ppm")] for c in table.columns if c.endswith("_interval_ppm")]
    rows = table.as_dicts()
    out = []
    for label in labels:
        parts = []
        for axis in AXIS_NAMES:
            data = [r for r in rows if r["axis"] == axis]
            values = [r[f"{label}_interval_ppm"] for r in data]
            worst = [data[i] for i in active_points(values)]
            value = max(values)
            if value <= goal_ppm:
                parts.append(f"{axis} meets {goal_ppm:g} ppm everywhere (worst {value:.3g})")
            else:
                where = ", ".join(f"{r['rate_dps']:.3g} deg/s ({r[f'{label}_dominant']})" for r in worst)
                parts.append(f"{axis} worst {value:.3g} ppm at {where}")
        out.append(f"{label_words(label)}: " + "; ".join(parts))
    return out
