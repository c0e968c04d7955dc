"""The report's first page, the datasheet: the configuration of this design beside the paper's
Table 9, then Table 10 with its requirement, budget, prediction, margin and verdict (the two
headline goals first, as Table 10 lists them). The same strings as the compliance section:
both tables go through :mod:`ttdesign.report.formatting`."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from ttdesign.analysis.table10 import ComplianceLine
from ttdesign.design import Design
from ttdesign.design.paper import reference
from ttdesign.models.variants import bearing_kind, motor_kind, ring_kind, sensor_kind
from ttdesign.report.summary import fix_text
from ttdesign.report.tables import Table

__all__ = ["check_lines", "configuration_table", "datasheet_table10", "state_sentence"]

#: How a design names its gimbal material, in words (the design file's values are keys).
_MATERIALS = {"cfrp": "CFRP", "aluminum": "Aluminum"}


def configuration_table(design: Design) -> Table:
    """Table 9 of this design: each component's choice beside the paper's recommendation."""
    paper = reference()["table9"]
    rings = f"{ring_kind(design).describe(design)}, {design.signal_transmission.lines} lines"
    estimator = design.estimator.kind.replace("_", "-") + " Kalman filter"
    bearings = "Two radial and two thrust bearings per axis"
    rows = [
        ["Structure", "base material", "Granite (the SDF's base)", paper["base_material"]],
        ["Structure", "gimbal material", _MATERIALS[design.structure.gimbal_material], paper["gimbal_material"]],
        ["Structure", "configuration", "Spherical shell, double walled (the SDF)", paper["gimbal_configuration"]],
        ["Support bearing", "type", bearing_kind(design).describe(design), paper["bearing_type"]],
        ["Support bearing", "configuration", bearings, paper["bearing_configuration"]],
        ["Position encoding", "angle transducer", sensor_kind(design).describe(design), paper["angle_transducer"]],
        ["Actuator", "motor", motor_kind(design).describe(design), paper["actuator"]],
        ["Signal transmission", "rings", rings, paper["signal_transmission"]],
        ["Control", "estimator", estimator, "two-stage estimator (Fig. 4)"],
    ]
    return Table(
        "configuration",
        "Configuration of this design against the paper's recommendation (Table 9)",
        ["component", "item", "this_design", "paper_table9"],
        rows,
    )


def datasheet_table10(lines: Sequence[ComplianceLine]) -> Table:
    """Table 10 on the first page: requirement, budget, prediction, margin, verdict."""
    rows = [
        [ln.line, f"{ln.sense} {ln.required:g}", _budget(ln), ln.predicted, ln.unit, ln.margin, ln.verdict]
        for ln in lines
    ]
    return Table(
        "datasheet",
        "Table 10 for this design: requirement, budget, prediction, margin",
        ["requirement", "required", "budget", "predicted", "unit", "margin", "verdict"],
        rows,
        formats={"required": "requirement", "predicted": "against:required", "margin": "margin:required"},
    )


def _budget(line: ComplianceLine) -> float:
    """The budget cell: NaN (an empty cell) where the line's own tolerance is its allocation."""
    return float("nan") if line.budget is None else line.budget


def state_sentence(loop: str) -> str:
    """What every number of the report is of, in one paragraph."""
    how = (
        " (each axis tuned by this report against the disturbances the design file names, within the margins of"
        " its [tuning] section)"
        if loop.startswith("the tuned loop")
        else ""
    )
    return (
        f"Every section evaluates one design state: this design with {loop}{how}. A requirement is Table 10's; a"
        " budget is what the error budget allocates (Table 4's items, Table 10's subsystem tolerances); a"
        " prediction is what the component models give for this design, and the margin and verdict judge it."
        " Table 10's rate line is the rate stability over a 1-deg interval (the error of the mean rate over"
        " 1 deg), not Eq. 6's average (the position jitter over 1 deg), which the rate section shows beside it."
    )


def check_lines(design_name: str, loop: str, lines: Sequence[ComplianceLine], fixes: Mapping[str, Any]) -> list[str]:
    """``ttdesign check``: the verdict, Table 10 (requirement, budget, prediction, margin, verdict)
    as the report's first page writes it, and each failing line's fix."""
    from_table = datasheet_table10(lines).to_markdown().splitlines()
    failed = [ln for ln in lines if not ln.passed]
    out = [
        f"{design_name}: {len(lines) - len(failed)} of {len(lines)} Table 10 lines pass"
        + (f"; {len(failed)} fail" if failed else ": the design meets Table 10"),
        f"loop: {loop}; predictions from the component models, budgets from Table 4 and Table 10",
        "",
        *from_table[2:],
    ]
    for ln in failed:
        found = fixes.get(ln.line)
        if found is not None:
            out.append(f"fix {ln.line}: {fix_text(found, ln.unit)}")
        else:
            out.append(f"fix {ln.line}: none (the linear loop is unstable)")
    return out
