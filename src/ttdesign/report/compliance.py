"""The Table 10 compliance table (the lines come from :mod:`ttdesign.optimization.compliance`)."""

from __future__ import annotations

from ttdesign.design import Design
from ttdesign.models.kinematics import AXIS_NAMES
from ttdesign.optimization.compliance import ComplianceLine
from ttdesign.report.tables import Table

__all__ = ["compliance_table"]


def compliance_table(lines: list[ComplianceLine], design: Design) -> Table:
    """The compliance lines as a table (Table 10)."""
    rows = [
        [
            ln.line,
            f"{ln.sense} {ln.required:g}",
            ln.predicted,
            ln.unit,
            ln.margin,
            "pass" if ln.passed else "FAIL",
            ln.model,
        ]
        for ln in lines
    ]
    failed = [ln.line for ln in lines if not ln.passed]
    notes = [
        f"{design.name}: {len(lines) - len(failed)} of {len(lines)} lines pass"
        + (f"; fails: {', '.join(failed)}." if failed else "."),
        "Continuous rotation is met by the rings (no cable wrap); the axes are " + ", ".join(AXIS_NAMES) + ".",
    ]
    return Table(
        "compliance",
        "Table 10 compliance: required, predicted, margin",
        ["requirement", "required", "predicted", "unit", "margin", "verdict", "model"],
        rows,
        notes,
        formats={"required": "requirement", "predicted": "against:required", "margin": "margin:required"},
    )
