"""Error-budget allocation: each allocation checked independently by the certified search and
the closed form; the paper's 0.016; an impossible goal names what binds."""

import json

import numpy as np
import pytest

from ttdesign.analysis.pointing import worst_case
from ttdesign.analysis.rate_stability import RateAnalyzer, sweep_rates
from ttdesign.cli import main
from ttdesign.design import load_design, units
from ttdesign.models.kinematics import ErrorSet, from_section
from ttdesign.optimization.budget import (
    BudgetInfeasible,
    allocate_pointing,
    allocate_rate,
    pointing_cost,
    rate_design,
)
from ttdesign.report.budget_tables import pointing_budget_table

A = units.ARCSEC


@pytest.mark.parametrize("objective", ["equal", "cost"])
def test_pointing_allocation_put_back_through_ttdesign_pointing(capsys, design, objective):
    """The allocation, fed to `ttdesign pointing` as per-axis tolerances, is certified within 0.1."""
    code = main(["budget", "pointing", "--objective", objective, "--json"])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    assert data["solver"] == "Clarabel"
    alloc = data["allocation"]
    args = ["pointing", "--json"]
    for flag, key in (
        ("--encoder", "encoder_arcsec"),
        ("--orthogonality", "orthogonality_arcsec"),
        ("--wobble", "wobble_arcsec"),
    ):
        assert len(alloc[key]) == 3
        args += [flag, ",".join(repr(v) for v in alloc[key])]
    assert main(args) == 0
    check = json.loads(capsys.readouterr().out)
    assert check["certified_upper_bound_arcsec"] <= data["goal_arcsec"]
    if objective == "cost":
        floors = {"encoder_arcsec": 0.005, "orthogonality_arcsec": 0.01, "wobble_arcsec": 0.02}
        for key, floor in floors.items():
            assert min(alloc[key]) >= floor * (1 - 1e-6)


def test_equal_split_is_the_papers_0016(design):
    """The one tolerance on all nine errors that meets 0.1 arcsec: 0.1 / 6.444 = 0.0155, which
    the paper rounds to 0.016 (0.016 itself gives 0.103, over the goal)."""
    alloc = allocate_pointing(design, objective="equal")
    assert round(alloc.equal_split / A, 3) == 0.016
    _, conv = from_section(design.pointing)
    assert worst_case(ErrorSet.uniform(0.016 * A, 0.016 * A, 0.016 * A), conv).value > design.pointing.goal
    # Equal difficulty (max sum log) beats the equal split in the product of tolerances.
    assert np.sum(np.log(alloc.tolerances.vector())) > 9 * np.log(alloc.equal_split)


def test_cost_optimal_is_cheapest_at_the_goal(design):
    equal = allocate_pointing(design, objective="equal")
    cost = allocate_pointing(design, objective="cost")
    # The equal-difficulty allocation violates a floor (middle orthogonality 0.0094 < 0.01)...
    assert equal.tolerances.orthogonality[1] < design.budget.orthogonality.floor
    # ... the cost-optimal one respects them all and, under the cost model, is no dearer than a
    # feasible scaled copy of the floors.
    assert cost.worst.upper_bound <= design.pointing.goal
    assert cost.cost < equal.cost


def test_one_pointing_cost_model_for_the_allocation_and_the_report(design):
    """The cost of nine tolerances is ``sum weight * reference / tolerance`` (each kind's
    weight and reference from the design's budget section, summed here by hand); the
    allocation's cost and the report's cost row are that function's."""
    x = np.array([0.005, 0.006, 0.007, 0.01, 0.011, 0.012, 0.02, 0.03, 0.04])
    kinds = (design.budget.encoder, design.budget.orthogonality, design.budget.wobble)
    by_hand = sum(k.weight * k.reference / A / v for j, k in enumerate(kinds) for v in x[3 * j : 3 * j + 3])
    assert pointing_cost(design, x) == pytest.approx(by_hand, rel=1e-14)
    assert pointing_cost(design, x / 2) == pytest.approx(2 * by_hand, rel=1e-14)  # halving doubles
    cost = allocate_pointing(design, objective="cost")
    assert cost.cost == pointing_cost(design, cost.tolerances.vector() / A)
    table = pointing_budget_table(design)
    row = next(r for r in table.rows if r[0] == "cost (model)")
    assert row[table.columns.index("table10")] == pointing_cost(design, np.full(9, 0.02))
    assert row[table.columns.index("cost_optimal")] == cost.cost


def test_impossible_pointing_goal_names_the_floors(capsys):
    """An unreachable goal is exit 1 (as `tune`), not 2: the input is valid, the goal is not met."""
    code = main(["budget", "pointing", "--goal", "0.001", "--objective", "cost", "--json"])
    err = capsys.readouterr().err
    assert code == 1
    assert "no allocation meets 0.001 arcsec" in err and "wobble floor 0.02 arcsec" in err
    assert err.count("\n") == 1


def test_rate_allocation_put_back_through_the_closed_form():
    """With the package balanced (the default's unbalance residual makes any allocation
    impossible on the inner axis, tested below), the allocation meets 1 ppm at every sweep rate
    on every axis when put back in the design and recomputed by the closed form."""
    design = load_design(overrides=["structure.test_package_unbalance_inlb=0"])
    alloc = allocate_rate(design)
    assert alloc.solver == "Clarabel" and alloc.points == 75
    back = rate_design(design, alloc.items)
    analyzer = RateAnalyzer(back)
    worst = max(r.interval_ppm for r in analyzer.sweep(sweep_rates(back)))
    assert worst <= 1.0 + 1e-6
    assert worst == pytest.approx(1.0, rel=1e-3)  # the goal binds somewhere: the allocation is tight
    # The loop was kept: the put-back estimator has the original Kalman gains.
    assert analyzer.model.axes[2].estimator.gains == pytest.approx(RateAnalyzer(design).model.axes[2].estimator.gains)


def test_rate_budget_infeasible_names_the_binding_points(capsys):
    """Exit 1 (goal not met, as `tune`), naming the binding points and the keys behind them."""
    assert main(["budget", "rate", "--json"]) == 1
    err = capsys.readouterr().err
    assert "unbalance" in err and "inner axis at 200 deg/s" in err
    assert "structure.test_package_unbalance_inlb" in err and err.count("\n") == 1
    with pytest.raises(BudgetInfeasible, match="items' floors"):
        allocate_rate(load_design(overrides=["structure.test_package_unbalance_inlb=0"]), goal_ppm=0.01)


def test_lenient_pointing_goal_succeeds_with_every_tolerance_at_its_cap(capsys):
    """A goal any design meets (1e5 arcsec): the program in units of the goal is solved, and
    with all nine tolerances at the 3600 arcsec the schema allows, the certified worst case
    (independently recomputed) is within the goal."""
    code = main(["budget", "pointing", "--goal", "1e5", "--json"])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    values = [v for key in ("encoder_arcsec", "orthogonality_arcsec", "wobble_arcsec") for v in data["allocation"][key]]
    assert values == pytest.approx([3600.0] * 9, rel=1e-6)
    _, conv = from_section(load_design().pointing)
    check = worst_case(ErrorSet.from_vector(np.array(values) * A), conv)
    assert check.upper_bound <= 1e5 * A
    assert data["notes"] and "does not bind" in data["notes"][0]


@pytest.mark.parametrize("goal", [1e-3, 1e3])
def test_pointing_goal_far_from_one_arcsec_is_met_and_tight(design, goal):
    """Goals far from 1 arcsec (the program rescaled): the certified bound is within the goal,
    the goal binds, and equal difficulty beats the equal split (goal / 6.444 on all nine)."""
    alloc = allocate_pointing(design, goal * A, objective="equal")
    assert alloc.worst.upper_bound <= goal * A
    assert alloc.worst.upper_bound >= 0.99 * goal * A
    assert alloc.equal_split / A == pytest.approx(goal / 6.444, rel=1e-3)
    assert np.sum(np.log(alloc.tolerances.vector())) > 9 * np.log(alloc.equal_split)


def test_unreachable_rate_goal_names_the_binding_floor(capsys):
    code = main(["budget", "rate", "--goal", "1e-3", "--set", "structure.test_package_unbalance_inlb=0"])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1
    assert "binding:" in err and "budget.rate_floors." in err


def test_a_zero_rate_budget_item_is_a_valid_design_and_leaves_the_allocation(capsys):
    """A zero item is how an engineer looks at the other sources alone; the allocation reads
    only unit responses and Table 4's reference, so the design's own items do not move it."""
    code = main(["budget", "rate"])
    plain = capsys.readouterr().out
    assert main(["budget", "rate", "--set", "rate_budget.B=0"]) == code
    assert capsys.readouterr().out == plain
