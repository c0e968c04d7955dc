"""Error-budget allocation with Drake's MathematicalProgram (Table 3 text, Tables 4 and 10).

**Pointing**: nine tolerances (encoder, orthogonality, wobble per axis, peak). The worst
case over gimbal angles and signs is a semi-infinite constraint; it is handled by cutting
planes: for one orientation and sign pattern the small-angle error ``|U diag(s) m|`` is a
second-order cone in the tolerances m, so the program holds one cone per cut, and after each
solve the certified worst-case search (:func:`ttdesign.models.kinematics.worst_case`) either proves the
allocation inside the goal or returns the orientation that violates it most, which becomes
the next cut. Objectives: equal difficulty (maximise the sum of log tolerances, exponential
cones) or the design's cost model (``weight * reference / tolerance`` with technology floors,
rotated Lorentz cones).

**Rate**: the ten Table 4 items. At every sweep rate and axis the closed form's interval
variance is a sum of the items squared times their unit responses (the sources are
independent), plus what the budget does not cover (the unbalance residual): one cone per
operating point. The loop is kept as designed (its Kalman gains are held fixed when the
allocation is put back).

The solver (Clarabel, an interior-point conic solver shipped with Drake) is chosen
explicitly and named in every result; every constraint carries a description, and an
infeasible goal is reported with what binds.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram

from ttdesign.analysis.pointing import WorstCase, worst_case
from ttdesign.analysis.rate_stability import RateAnalyzer, sweep_rates
from ttdesign.design import Design, RateBudget, units
from ttdesign.design.config import PointingSection
from ttdesign.design.paper import reference
from ttdesign.design.schema import spec_of
from ttdesign.models.kinematics import AXIS_NAMES, ERROR_KINDS, ErrorSet, error_vectors, from_section

__all__ = [
    "BudgetInfeasible",
    "PointingAllocation",
    "RateAllocation",
    "RATE_ITEMS",
    "allocate_pointing",
    "allocate_rate",
    "pointing_cost",
    "pointing_cost_weights",
    "rate_design",
    "SOLVER_NAME",
]

SOLVER_NAME = "Clarabel"
A = units.ARCSEC
#: Table 4 items, with their budget unit (SI per unit) and the source names of the closed form.
RATE_ITEMS = {
    "B": (units.FT_LB, ("B",)),
    "phi1": (A, ("phi1",)),
    "phi2": (units.FT_LB, ("phi2",)),
    "phi3": (A, ("phi3",)),
    "A0": (A, ("A0",)),
    "A1": (A, ("A1",)),
    "A2": (A, ("A2",)),
    "C1": (A, ("C1",)),
    "C2": (A, ("C2",)),
    "C3": (A, ("C3",)),
}


class BudgetInfeasible(ValueError):
    """No allocation meets the goal; the message names what binds."""


def _solve(prog: MathematicalProgram):
    result = ClarabelSolver().Solve(prog)
    return result


def _status(result) -> str:
    return f"{SOLVER_NAME} status {result.get_solution_result().name}"


#: The largest tolerance an allocation gives (arcsec): what pointing.*_arcsec allows, so that
#: an allocation can always be put back into a design.
TOLERANCE_CAP_ARCSEC = float(spec_of(PointingSection, "wobble_arcsec").hi or math.inf)


def _tolerance_unit(goal_arcsec: float) -> float:
    """The unit (arcsec) of the program's tolerances: 1 arcsec for goals of 0.01-100 arcsec, else
    the power of ten nearest the goal, so the solver sees numbers near 1 for any goal."""
    if 0.01 <= goal_arcsec <= 100.0:
        return 1.0
    return 10.0 ** round(math.log10(goal_arcsec))


@dataclasses.dataclass
class PointingAllocation:
    """An allocation of the nine pointing tolerances (rad) with its certified worst case."""

    objective: str
    tolerances: ErrorSet
    worst: WorstCase
    goal: float
    cost: float
    iterations: int
    solver: str
    equal_split: float  #: the one tolerance that, on all nine errors, exactly meets the goal
    notes: list[str] = dataclasses.field(default_factory=list)

    def as_dict(self) -> dict:
        m = self.tolerances.vector() / A
        return {
            "objective": self.objective,
            "solver": self.solver,
            "goal_arcsec": self.goal / A,
            "allocation": {
                "encoder_arcsec": m[0:3].tolist(),
                "orthogonality_arcsec": m[3:6].tolist(),
                "wobble_arcsec": m[6:9].tolist(),
            },
            "axes": list(AXIS_NAMES),
            "achieved_worst_case_arcsec": self.worst.value / A,
            "certified_upper_bound_arcsec": self.worst.upper_bound / A,
            "cost": self.cost,
            "cutting_plane_iterations": self.iterations,
            "equal_split_arcsec": self.equal_split / A,
            "notes": list(self.notes),
        }


def pointing_cost_weights(design: Design) -> np.ndarray:
    """The cost model's coefficient of each of the nine pointing tolerances (ordered as
    :meth:`~ttdesign.models.kinematics.ErrorSet.vector`): ``weight * reference`` of its kind
    (``budget.<kind>``, in cost units times arcsec), so that a tolerance of ``x`` arcsec costs
    the coefficient over ``x``.

    Parameters
    ----------
    design : Design
        The design whose ``budget`` section holds the cost model.

    Returns
    -------
    numpy.ndarray
        Nine coefficients (cost units x arcsec).
    """
    return np.repeat(
        [getattr(design.budget, kind).weight * (getattr(design.budget, kind).reference / A) for kind in ERROR_KINDS], 3
    )


def pointing_cost(design: Design, x_arcsec) -> float:
    """The cost of nine pointing tolerances under the design's cost model: ``sum weight *
    reference / tolerance`` (:func:`pointing_cost_weights`; halving a tolerance doubles its
    cost).

    Parameters
    ----------
    design : Design
        The design whose ``budget`` section holds the cost model.
    x_arcsec : array_like
        The nine tolerances (arcsec), ordered as :meth:`~ttdesign.models.kinematics.ErrorSet.vector`.

    Returns
    -------
    numpy.float64
        The cost (cost units).
    """
    weights, x = pointing_cost_weights(design), np.asarray(x_arcsec, dtype=float)
    total = np.float64(0.0)
    for k in range(len(ERROR_KINDS)):  # a subtotal per kind of error
        total += sum(weights[j] / x[j] for j in range(3 * k, 3 * k + 3))
    return total


def _floor_message(design: Design, conv, goal: float) -> str:
    floors = np.repeat([getattr(design.budget, kind).floor for kind in ERROR_KINDS], 3)
    wc = worst_case(ErrorSet.from_vector(floors), conv)
    shares = np.array(wc.contributions)
    order = np.argsort(-shares)[:3]
    parts = [
        f"{ERROR_KINDS[j // 3]} floor {floors[j] / A:g} arcsec on the {AXIS_NAMES[j % 3]} axis ({shares[j]:.0%})"
        for j in order
    ]
    return (
        f"no allocation meets {goal / A:g} arcsec: the technology floors alone (budget.*.floor_arcsec) give a"
        f" certified worst case of {wc.value / A:.4g} arcsec; binding: " + ", ".join(parts)
    )


def allocate_pointing(
    design: Design, goal: float | None = None, objective: str = "equal", max_iterations: int = 60
) -> PointingAllocation:
    """Allocate the nine pointing tolerances so the certified worst case is within ``goal`` (rad).

    Raises :class:`BudgetInfeasible` naming the binding technology floors when none exists.
    """
    if objective not in ("equal", "cost"):
        raise ValueError(f"objective must be 'equal' or 'cost', got {objective!r}")
    goal = design.pointing.goal if goal is None else goal
    if not (goal > 0 and math.isfinite(goal)):
        raise ValueError(f"goal must be a positive number of arcsec, got {goal / A!r}")
    _, conv = from_section(design.pointing)
    unit = _tolerance_unit(goal / A)  # the program's tolerances are in this many arcsec
    g = goal / A * (1.0 - 1e-5)  # room for the certificate gap and the linearization bound
    cap = min(g, TOLERANCE_CAP_ARCSEC)
    floors = (
        np.repeat([getattr(design.budget, kind).floor / A for kind in ERROR_KINDS], 3)
        if objective == "cost"
        else np.full(9, 1e-9 * unit)
    )
    if objective == "cost":
        if np.any(floors > cap):
            raise BudgetInfeasible(_floor_message(design, conv, goal))
        floor_wc = worst_case(ErrorSet.from_vector(floors * A), conv)
        if floor_wc.value > goal:
            raise BudgetInfeasible(_floor_message(design, conv, goal))
    ones = ErrorSet.from_vector(np.full(9, A))
    equal_split = goal / worst_case(ones, conv).upper_bound * A

    cuts: list[np.ndarray] = []
    # Start from the worst orientation of the equal split.
    start = worst_case(ErrorSet.from_vector(np.full(9, min(equal_split, cap * A))), conv)
    cuts.append(_cut(start, conv))
    for iteration in range(1, max_iterations + 1):
        prog, x = _pointing_program(design, objective, floors / unit, min(g, cap) / unit, g / unit, cuts, unit)
        result = _solve(prog)
        if not result.is_success():
            if objective == "cost":
                raise BudgetInfeasible(_floor_message(design, conv, goal))
            raise BudgetInfeasible(
                f"no allocation found for {goal / A:g} arcsec ({_status(result)} at cutting-plane iteration"
                f" {iteration}, {len(cuts)} cuts)"
            )
        xs = np.maximum(result.GetSolution(x), 0.0) * unit
        tolerances = ErrorSet.from_vector(xs * A)
        wc = worst_case(tolerances, conv)
        if wc.upper_bound <= goal:
            notes = []
            if np.all(xs >= TOLERANCE_CAP_ARCSEC * (1 - 1e-6)):
                notes.append(
                    f"the goal does not bind: every tolerance is at its cap of {TOLERANCE_CAP_ARCSEC:g} arcsec"
                    " (the largest pointing.*_arcsec allows)"
                )
            return PointingAllocation(
                objective,
                tolerances,
                wc,
                goal,
                float(pointing_cost(design, xs)),
                iteration,
                SOLVER_NAME,
                equal_split,
                notes,
            )
        if wc.upper_bound_linear <= g * (1 + 1e-9):
            # The cuts hold the small-angle worst case; what is left over the goal is the
            # certificate's allowance for second-order terms: tighten the cut level by it.
            g -= (wc.upper_bound - goal) / A + 1e-12
        else:
            cuts.append(_cut(wc, conv))
    raise BudgetInfeasible(
        f"the cutting planes did not converge in {max_iterations} iterations for {goal / A:g} arcsec ({SOLVER_NAME})"
    )


def _pointing_program(design: Design, objective: str, floors, cap: float, level: float, cuts, unit: float):
    """The conic program of one cutting-plane iteration, tolerances in ``unit`` arcsec: each
    between its floor and ``cap``, the small-angle error at every cut within ``level``."""
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(9, "tolerance")
    for j in range(9):
        c = prog.AddBoundingBoxConstraint(floors[j], cap, x[j])
        c.evaluator().set_description(f"{ERROR_KINDS[j // 3]} {AXIS_NAMES[j % 3]}: floor <= tolerance <= cap")
    for i, v in enumerate(cuts):
        a = np.vstack([np.zeros((1, 9)), v])
        b = np.r_[level, 0.0, 0.0, 0.0]
        c = prog.AddLorentzConeConstraint(a, b, x)
        c.evaluator().set_description(f"worst-case cut {i}: |error rotation| <= goal at a found orientation")
    if objective == "equal":
        t = prog.NewContinuousVariables(9, "log_tolerance")
        for j in range(9):
            c = prog.AddExponentialConeConstraint(
                np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]]), np.array([0.0, 1.0, 0.0]), [x[j], t[j]]
            )
            c.evaluator().set_description(f"log of tolerance {j}")
        prog.AddLinearCost(-np.ones(9), t)
    else:
        s = prog.NewContinuousVariables(9, "cost")
        weights = pointing_cost_weights(design)
        for j in range(9):
            k = math.sqrt(max(weights[j] / unit, 0.0))
            c = prog.AddRotatedLorentzConeConstraint(
                np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]), np.array([0.0, 0.0, k]), [s[j], x[j]]
            )
            c.evaluator().set_description(f"cost of tolerance {j} >= weight * reference / tolerance")
        prog.AddLinearCost(np.ones(9), s)
    return prog, x


def _cut(wc: WorstCase, conv) -> np.ndarray:
    """The small-angle error vector per unit tolerance at a worst case's angles and signs (3 x 9)."""
    u = error_vectors(np.array(wc.angles)[None, :], conv)[0]
    signs = np.array([s if s != 0 else 1 for s in wc.signs], dtype=float)
    return u * signs  # column j: the error rotation per arcsec of tolerance j (unit-free scale)


# -- rate budget ---------------------------------------------------------------------------------


@dataclasses.dataclass
class RateAllocation:
    """Allocated Table 4 items (their units: ft-lb for B and phi2, arcsec otherwise)."""

    objective: str
    items: dict[str, float]
    table4: dict[str, float]
    goal_ppm: float
    worst_ppm: float
    worst_point: tuple[str, float]
    solver: str
    points: int

    def as_dict(self) -> dict:
        return {
            "objective": self.objective,
            "solver": self.solver,
            "goal_ppm": self.goal_ppm,
            "allocation": {
                k: {
                    "value": v,
                    "unit": "ft-lb" if k in ("B", "phi2") else "arcsec",
                    "table4": self.table4[k],
                    "ratio_to_table4": v / self.table4[k] if self.table4[k] else None,
                }
                for k, v in self.items.items()
            },
            "worst_interval_ppm": self.worst_ppm,
            "worst_point": {"axis": self.worst_point[0], "rate_dps": self.worst_point[1]},
            "operating_points": self.points,
        }


def _items(budget: RateBudget) -> dict[str, float]:
    """The Table 4 items of a budget in their file units."""
    return {k: getattr(budget, k) / unit for k, (unit, _) in RATE_ITEMS.items()}


def rate_design(design: Design, items: dict[str, float]) -> Design:
    """``design`` with the Table 4 items replaced (file units); the loop, its Kalman gains
    included, stays as designed (the estimator has noise settings of its own)."""
    new: dict[str, Any] = {k: items[k] * RATE_ITEMS[k][0] for k in items}
    return dataclasses.replace(design, rate_budget=dataclasses.replace(design.rate_budget, **new))


def table4_items() -> dict[str, float]:
    """The paper's Table 4 budgets by item, in their file units (the allocation's reference)."""
    t = reference()["table4"]
    c = t["C_arcsec"]
    return {
        "B": t["B_ftlb"],
        "phi1": t["phi1_arcsec"],
        "phi2": t["phi2_ftlb"],
        "phi3": t["phi3_arcsec"],
        "A0": t["A0_arcsec"],
        "A1": t["A1_arcsec"],
        "A2": t["A2_arcsec"],
        "C1": c,
        "C2": c,
        "C3": c,
    }


def _unit_responses(design: Design, analyzer: RateAnalyzer, rates) -> list[tuple[str, float, np.ndarray, float]]:
    """Per operating point: (axis, rate, interval variance per unit item^2 for each item, fixed
    variance of what the budget does not cover), in units of theta0^2 ppm^2."""
    # Each item's share is its unit response times the item squared (the sources are
    # independent and the loop does not depend on them), so the analysis runs at one unit each.
    theta0 = design.rate_test.interval
    scale = (theta0 * units.PPM) ** 2  # one ppm over theta0, squared
    out = []
    names = list(RATE_ITEMS)
    for axis in range(3):
        for rate in rates:
            result = analyzer.analyze(axis, rate)
            unit = np.zeros(len(names))
            fixed = 0.0
            for c in result.contributions:
                item = next((k for k, (_, srcs) in RATE_ITEMS.items() if c.source.name in srcs), None)
                if item is None:
                    fixed += c.interval_variance / scale
                else:
                    unit[names.index(item)] += c.interval_variance / scale
            out.append((AXIS_NAMES[axis], rate, unit, fixed))
    return out


def allocate_rate(design: Design, goal_ppm: float = 1.0, objective: str = "equal") -> RateAllocation:
    """Allocate the Table 4 items so the 1-deg rate stability is within ``goal_ppm`` at every
    sweep rate on every axis (the loop as designed). ``objective="equal"`` maximises the sum of
    the logs of the items relative to Table 4.

    Raises :class:`BudgetInfeasible` naming the operating points where the part the budget does
    not cover (the unbalance residual) or the items' floors alone exceed the goal.
    """
    if objective != "equal":
        raise ValueError("the rate budget has one objective: 'equal' (equal difficulty relative to Table 4)")
    if not (goal_ppm > 0 and math.isfinite(goal_ppm)):
        raise ValueError(f"goal must be a positive number of ppm, got {goal_ppm!r}")
    unit = rate_design(design, dict.fromkeys(RATE_ITEMS, 1.0))
    rates = sweep_rates(design)
    points = _unit_responses(unit, RateAnalyzer(unit), rates)
    names = list(RATE_ITEMS)
    table4 = table4_items()
    floors = _items(design.budget.rate_floors)
    caps = _items(design.budget.rate_caps)
    goal2 = goal_ppm**2
    floor_items = np.array([floors[k] for k in names])
    blocked = [(ax, r, f) for ax, r, _, f in points if f >= goal2]
    at_floor = [(ax, r, float(u @ floor_items**2) + f) for ax, r, u, f in points]
    blocked_floor = [(ax, r, v) for ax, r, v in at_floor if v > goal2]
    if blocked or blocked_floor:
        worst = sorted(blocked or blocked_floor, key=lambda p: -p[2])[:3]
        parts = ", ".join(f"{ax} axis at {r / units.DEG:.3g} deg/s ({math.sqrt(v):.3g} ppm)" for ax, r, v in worst)
        if blocked:
            what = "the unbalance the feedforward leaves (not a Table 4 item)"
            binding = "structure.test_package_unbalance_inlb, servo.unbalance_compensation_fraction"
        else:
            what = "the items' floors"
            ax, r, _ = worst[0]
            u = next(p[2] for p in points if p[0] == ax and p[1] == r)
            top = names[int(np.argmax(u * floor_items**2))]
            binding = f"{top} at its floor budget.rate_floors.{top} = {floors[top]:g}"
        raise BudgetInfeasible(
            f"no allocation meets {goal_ppm:g} ppm over 1 deg: {what} alone exceed it at {parts}; binding: {binding}"
        )
    prog = MathematicalProgram()
    y = prog.NewContinuousVariables(len(names), "item_over_table4")
    t = prog.NewContinuousVariables(len(names), "log_item_over_table4")
    for i, name in enumerate(names):
        c = prog.AddBoundingBoxConstraint(floors[name] / table4[name], caps[name] / table4[name], y[i])
        c.evaluator().set_description(f"{name}: technology floor <= item <= Table 10 requirement")
        c = prog.AddExponentialConeConstraint(
            np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]]), np.array([0.0, 1.0, 0.0]), [y[i], t[i]]
        )
        c.evaluator().set_description(f"log of {name}")
    for ax, r, response, fixed in points:
        # sum_i (y_i table4_i)^2 unit_i + fixed <= goal^2: a cone in y, divided by the goal so
        # that the solver sees numbers near 1 for any goal.
        weights = np.sqrt(response) * np.array([table4[k] for k in names]) / goal_ppm
        a = np.vstack([np.zeros((1, len(names))), np.diag(weights)])
        b = np.r_[math.sqrt(goal2 - fixed) / goal_ppm, np.zeros(len(names))]
        c = prog.AddLorentzConeConstraint(a, b, y)
        c.evaluator().set_description(f"{ax} axis at {r / units.DEG:.4g} deg/s: rate stability over 1 deg <= goal")
    prog.AddLinearCost(-np.ones(len(names)), t)
    result = _solve(prog)
    if not result.is_success():
        raise BudgetInfeasible(f"no rate allocation found for {goal_ppm:g} ppm over 1 deg ({_status(result)})")
    ys = result.GetSolution(y)
    items = {k: float(ys[i] * table4[k]) for i, k in enumerate(names)}
    totals = [math.sqrt(float(u @ np.array([items[k] for k in names]) ** 2) + f) for _, _, u, f in points]
    at = int(np.argmax(totals))
    return RateAllocation(
        objective,
        items,
        table4,
        goal_ppm,
        totals[at],
        (points[at][0], points[at][1] / units.DEG),
        SOLVER_NAME,
        len(points),
    )
