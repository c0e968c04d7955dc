"""Budget allocations as tables next to the paper's numbers (Table 3 text, Tables 4 and 10)."""

from __future__ import annotations

import dataclasses

import numpy as np

from ttdesign.analysis.pointing import worst_case
from ttdesign.design import Design, units
from ttdesign.models.kinematics import AXIS_NAMES, ERROR_KINDS, ErrorSet, from_section
from ttdesign.optimization.budget import BudgetInfeasible, allocate_pointing, allocate_rate, pointing_cost
from ttdesign.report.tables import Table

__all__ = ["pointing_budget_table", "rate_budget_table", "budget_tables"]

A = units.ARCSEC


def pointing_budget_table(design: Design) -> Table:
    """Equal-difficulty and cost-optimal allocations, the equal split and Table 10's budgets."""
    _, conv = from_section(design.pointing)
    equal = allocate_pointing(design, objective="equal")
    cost = allocate_pointing(design, objective="cost")
    table10 = ErrorSet.uniform(0.02 * A, 0.02 * A, 0.02 * A)
    t10 = worst_case(table10, conv)
    split = equal.equal_split
    rows = []
    for j in range(9):
        kind, axis = ERROR_KINDS[j // 3], AXIS_NAMES[j % 3]
        rows.append(
            [
                f"{kind} ({axis})",
                0.016,
                split / A,
                equal.tolerances.vector()[j] / A,
                cost.tolerances.vector()[j] / A,
                0.02,
                getattr(design.budget, kind).floor / A,
            ]
        )
    rows.append(
        [
            "worst case (certified bound)",
            worst_case(ErrorSet.uniform(0.016 * A, 0.016 * A, 0.016 * A), conv).upper_bound / A,
            worst_case(ErrorSet.from_vector(np.full(9, split)), conv).upper_bound / A,
            equal.worst.upper_bound / A,
            cost.worst.upper_bound / A,
            t10.upper_bound / A,
            float("nan"),
        ]
    )
    floors = np.repeat([getattr(design.budget, k).floor / A for k in ERROR_KINDS], 3)

    def cost_of(x):
        return pointing_cost(design, x)

    rows.append(
        [
            "cost (model)",
            cost_of(np.full(9, 0.016)),
            cost_of(np.full(9, split / A)),
            equal.cost,
            cost.cost,
            cost_of(np.full(9, 0.02)),
            cost_of(floors),
        ]
    )
    notes = [
        f"Goal {design.pointing.goal / A:g} arcsec, solver {equal.solver}; cutting planes: {equal.iterations}"
        f" (equal) and {cost.iterations} (cost) solves, each checked by the certified worst-case search.",
        f"The equal split that meets the goal is {split / A:.4f} arcsec on all nine errors; the paper rounds it"
        " to 0.016, which gives 0.1031 arcsec (3% over). Maximising the sum of log tolerances does not keep them"
        " equal: it loosens the errors the worst case is least sensitive to and tightens the middle-axis"
        " orthogonality most.",
        "The cost model (weight x 0.02 arcsec / tolerance, Table 6-7 floors: wobble 0.02, orthogonality 0.01,"
        " encoder 0.005 arcsec) keeps every wobble at its floor and pays with encoder and orthogonality.",
        f"Table 10's 0.02 arcsec on every error is over the goal ({t10.upper_bound / A:.4f} arcsec).",
    ]
    return Table(
        "pointing_budget",
        "Pointing error budget (arcsec): paper, equal split, allocations, Table 10",
        [
            "error",
            "paper_table3_text",
            "equal_split",
            "equal_difficulty",
            "cost_optimal",
            "table10",
            "technology_floor",
        ],
        rows,
        notes,
    )


def rate_budget_table(design: Design) -> Table:
    """The Table 4 allocation for the design, or (if its unbalance residual makes any allocation
    impossible) for the same design with the package perfectly balanced, with the reason."""
    notes = []
    try:
        alloc = allocate_rate(design)
        used = design
    except BudgetInfeasible as exc:
        notes.append(f"For the design as given: {exc}.")
        used = dataclasses.replace(design, structure=dataclasses.replace(design.structure, test_package_unbalance=0.0))
        alloc = allocate_rate(used)
        notes.append(
            "The allocation below is for the same table with the test package perfectly balanced: what the"
            " Table 4 items can be when the unbalance is not the limit."
        )
    rows = []
    for name, value in alloc.items.items():
        unit = "ft-lb" if name in ("B", "phi2") else "arcsec"
        rows.append([name, unit, alloc.table4[name], value, value / alloc.table4[name]])
    notes.append(
        f"Goal {alloc.goal_ppm:g} ppm over 1 deg at {alloc.points} operating points (25 rates x 3 axes),"
        f" solver {alloc.solver}; worst point {alloc.worst_point[0]} axis at {alloc.worst_point[1]:.3g}"
        f" deg/s ({alloc.worst_ppm:.4f} ppm). The loop keeps its Kalman gains."
    )
    notes.append("C1-C3 cancel exactly over 1 deg and sit at their Table 10 cap (0.02 arcsec encoder accuracy).")
    return Table(
        "rate_budget",
        "Rate error budget (Table 4 items): paper against the equal-difficulty allocation",
        ["item", "unit", "table4", "allocated", "ratio"],
        rows,
        notes,
    )


def budget_tables(design: Design) -> list[Table]:
    return [pointing_budget_table(design), rate_budget_table(design)]
