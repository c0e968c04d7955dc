"""The synthesis's parts against independent computations: the cost model against the design
it is applied to, the screen's prune, the rate model of a held loop against fresh closed
forms, the conic program against a brute-force search."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from ttdesign.analysis.rate_stability import RateAnalyzer, sweep_rates
from ttdesign.design import design_from_dict, design_to_dict, load_design, units
from ttdesign.optimization import synthesis as S

A = units.ARCSEC


@pytest.fixture(scope="module")
def components():
    return load_design(overrides=["simulation.disturbances=components"])


def test_every_combination_once_with_the_cost_of_the_design_it_makes(components):
    pool = S.candidates(components)
    sensors = 2 + len(S.ENCODER_HEADS) * len(S.ENCODER_BITS)
    assert len(pool) == sensors * 2 * 4 * 2 * 2 * 2
    assert len({c.settings for c in pool}) == len(pool)
    assert [c.cost for c in pool] == sorted(c.cost for c in pool)
    base = design_to_dict(components)
    for c in pool[:: len(pool) // 40]:
        # design_cost reads the design; the candidate's cost was summed from the choices.
        made = design_from_dict(S._with(base, c.settings))
        assert S.design_cost(made) - S._continuous_cost(made) == pytest.approx(c.cost, abs=1e-12)


def test_the_paper_table_costs_what_its_choices_add_up_to(components):
    c = components.cost
    expected = (
        c.inductosyn
        + c.inductosyn_calibration
        + c.magnetic_bearing
        + c.induction_laminated_copper
        + c.roll_rings
        + c.cfrp
    )
    assert S.design_cost(components) == pytest.approx(expected)  # continuous values at their references


def test_a_wobbling_bearing_is_dropped_without_tuning(components):
    base = design_to_dict(components)
    pool = S.candidates(components)
    air = next(c for c in pool if dict(c.settings)[S.BEARING] == "air")
    result = S.screen(base, air, 0.0)
    assert result.data is None
    wobble = {ln.line: ln for ln in result.failed}["axis wobble"]
    # Certified: the bearing's wobble is no continuous value's business (Table 6: ~0.5 arcsec).
    assert wobble.predicted == pytest.approx(max(components.bearing.air.wobble) / A)


def test_the_noise_line_sets_the_drive_noise_it_needs(components):
    """The screen's bisection against the closed form hypot(drive, thermal) <= 0.01 arcsec."""
    base = design_to_dict(components)
    paper = next(
        c
        for c in S.candidates(components)
        if dict(c.settings)
        == {
            **dict(c.settings),
            S.SENSOR: "inductosyn",
            S.CALIBRATED: True,
            S.BEARING: "magnetic",
            S.MOTOR: "induction_laminated_copper",
            S.RINGS: "roll_rings",
            S.MATERIAL: "cfrp",
            S.ESTIMATOR: "two_state",
        }
    )
    result = S.screen(S._with(base, [("materials.cfrp.gravity_1inlb_unbalance_arcsec", 0.0009)]), paper, 0.0)
    thermal = components.sensor.inductosyn.thermal_noise / A
    exact = math.sqrt(0.01**2 - thermal**2)
    assert S._get(result.data, S.DRIVE_NOISE) == pytest.approx(exact, rel=2 * S.BISECTION_TOL)
    assert S._get(result.data, S.DRIVE_NOISE) <= exact


@pytest.fixture(scope="module")
def held(components):
    """A loop held fixed and its rate model (the design's own loop: no tuning needed)."""
    return S.rate_points(components), components


def test_the_held_loop_model_is_the_closed_form_at_other_values(held):
    """Quadratic in the unbalance residual, proportional to the sensor variance: checked
    against fresh closed forms with the values written into the design."""
    points, design = held
    theta0 = design.rate_test.interval
    rates = sweep_rates(design)
    for noise, residual in ((0.01, 0.1), (0.004, 0.1), (0.01, 0.02), (0.006, 0.5)):
        changed = load_design(
            overrides=[
                "simulation.disturbances=components",
                f"{S.DRIVE_NOISE}={noise}",
                f"{S.UNBALANCE}={1.0 - residual}",
            ]
        )
        analyzer = RateAnalyzer(changed)
        fresh = np.concatenate([analyzer.interval_ppms(axis, rates) for axis in range(3)])
        model = np.sqrt(points.variance(noise, residual))
        np.testing.assert_allclose(model, fresh, rtol=1e-8)
    assert theta0 > 0


def test_the_program_finds_the_cheapest_values_a_grid_finds(held):
    """Clarabel's optimum against a brute-force grid over (drive noise, residual): no grid
    point meeting the goal is cheaper, and the optimum meets it."""
    points, design = held
    goal = 0.9 * float(np.sqrt(points.variance(0.01, 0.1).max()))
    choice = S.rate_program(points, design, goal, 0.01)
    assert isinstance(choice, S.RateChoice)
    assert choice.worst_ppm <= goal
    c = design.cost

    def cost(s: float, w: float) -> float:
        return S._tightening(c.unbalance_residual, w) + S._tightening(c.inductosyn_drive_noise, s * A)

    assert choice.cost == pytest.approx(cost(choice.drive_noise_arcsec, choice.unbalance_residual), abs=1e-7)
    grid_s = np.geomspace(c.inductosyn_drive_noise.floor / A, 0.01, 120)
    grid_w = np.geomspace(c.unbalance_residual.floor, 1.0, 160)
    best = min(
        (cost(s, w) for s, w in itertools.product(grid_s, grid_w) if points.variance(s, w).max() <= goal**2),
        default=math.inf,
    )
    assert choice.cost <= best + 1e-9
    # Locally optimal too: a step toward cheaper (a noisier drive, a larger residual) breaks
    # the goal, unless the value already sits at its cheap end.
    s, w = choice.drive_noise_arcsec, choice.unbalance_residual
    for s_step, w_step in ((s * 1.001, w), (s, w * 1.001)):
        at_end = s_step > 0.01 or w_step > 1.0 or cost(s_step, w_step) == cost(s, w)
        assert at_end or points.variance(s_step, w_step).max() > goal**2


def test_a_goal_out_of_reach_names_the_points(held):
    points, design = held
    floor = S.rate_program(points, design, 1e-3, 0.01)
    assert isinstance(floor, list) and floor
    assert all("deg/s" in name for name in floor)
