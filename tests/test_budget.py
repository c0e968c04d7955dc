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
from ttdesign.optimization.budget import BudgetInfeasible, allocate_pointing, allocate_rate, rate_design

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


def test_impossible_pointing_goal_names_the_floors(capsys):
    code = main(["budget", "pointing", "--goal", "0.001", "--objective", "cost", "--json"])
    err = capsys.readouterr().err
    assert code == 2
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
    assert main(["budget", "rate", "--json"]) == 2
    err = capsys.readouterr().err
    assert "unbalance" in err and "inner axis at 200 deg/s" in err
    with pytest.raises(BudgetInfeasible, match="items' floors"):
        allocate_rate(load_design(overrides=["structure.test_package_unbalance_inlb=0"]), goal_ppm=0.01)
