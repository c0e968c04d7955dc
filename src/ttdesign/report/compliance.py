"""The Table 10 compliance table (the lines come from :mod:`ttdesign.analysis.table10`):
requirement, budget, prediction, margin and verdict, with the model of each prediction and the
origin of its inputs."""

from __future__ import annotations

import math

from ttdesign.analysis.table10 import AT_LIMIT, ComplianceLine
from ttdesign.design import Design
from ttdesign.models.kinematics import AXIS_NAMES
from ttdesign.report.tables import Table

__all__ = ["compliance_table"]


def compliance_table(lines: list[ComplianceLine], design: Design) -> Table:
    """The compliance lines as a table (Table 10): the requirement (Table 10), the budget (the
    allocation behind the line), the prediction (the component models), margin and verdict."""
    rows = [
        [
            ln.line,
            f"{ln.sense} {ln.required:g}",
            math.nan if ln.budget is None else ln.budget,
            ln.predicted,
            ln.unit,
            ln.margin,
            ln.verdict,
            ln.model,
            ln.budget_model or "the line's own tolerance (Table 10)",
            "; ".join(ln.sources),
        ]
        for ln in lines
    ]
    failed = [ln.line for ln in lines if not ln.passed]
    at_limit = [ln.line for ln in lines if ln.at_limit]
    notes = [
        f"{design.name}: {len(lines) - len(failed)} of {len(lines)} lines pass"
        + (f"; fails: {', '.join(failed)}." if failed else "."),
        "requirement: Table 10; budget: what the error budget allocates (Table 4's item behind the line, or Table"
        " 10's tolerances through Eq. 4 for the pointing and Table 4's through the loop for the rate stability;"
        " empty: the line's own tolerance); prediction: what the component models give for this design, which"
        " the margin and the verdict judge.",
        f"pass (at limit): a margin under {AT_LIMIT:.0%} of the requirement ("
        + (", ".join(at_limit) if at_limit else "none")
        + ").",
        "Continuous rotation is met by the rings (no cable wrap); the axes are " + ", ".join(AXIS_NAMES) + ".",
    ]
    return Table(
        "compliance",
        "Table 10 compliance: requirement, budget, prediction, margin",
        ["requirement", "required", "budget", "predicted", "unit", "margin", "verdict", "model", "budget_model",
         "inputs"],
        rows,
        notes,
        formats={"required": "requirement", "predicted": "against:required", "margin": "margin:required"},
    )  # fmt: skip
