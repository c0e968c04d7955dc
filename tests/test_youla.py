"""The best loop with margins (:mod:`ttdesign.analysis.youla`): its basis, the affine maps
around the design's loop (checked against the closed form of the very loop the filter makes),
a small case whose answer is the limit of any LTI loop (the DARE construction), and the limit
study's three numbers in order."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.signal import place_poles

from ttdesign.analysis.closed_loop import Controller, close_loop, with_filter
from ttdesign.analysis.interval import IntervalProblem
from ttdesign.analysis.limit import LimitPlant, interval_limit, limit_study, predictor
from ttdesign.analysis.linearize import LinearModel, discrete_lyapunov
from ttdesign.analysis.rate_stability import RateAnalyzer
from ttdesign.analysis.youla import (
    MarginBounds,
    OrthonormalBasis,
    YoulaProgram,
    break_points,
    loop_maps,
    optimum,
    youla_filter,
    youla_loop,
)
from ttdesign.design import units
from ttdesign.optimization.tuning import tune

INNER = 2
INF = math.inf


def test_basis_is_orthonormal_and_its_closed_forms_are_its_state_space():
    """Real poles, pole pairs (one 1e-6 from the unit circle), delays: the Gramian of the
    cascade's functions is the identity, and the sections' closed forms are ``C (zI - A)^-1 B``."""
    basis = OrthonormalBasis((0.5, complex(0.3, 0.2), 0.0, 0.0, 0.99, complex(np.exp((-1e-3 + 1j) * 1e-3)), -0.4))
    a, b, c = basis.matrices()
    gram = c @ discrete_lyapunov(a, np.outer(b, b)) @ c.T
    np.testing.assert_allclose(gram, np.eye(basis.size), atol=1e-9)
    z = np.exp(1j * np.array([1e-4, 0.01, 0.5, 3.0]))
    direct = np.array([c @ np.linalg.solve(zz * np.eye(a.shape[0]) - a, b) for zz in z])
    np.testing.assert_allclose(basis.response(z), direct, rtol=1e-9, atol=1e-12)


@pytest.fixture(scope="module")
def analyzer(design):
    return RateAnalyzer(design)


@pytest.fixture(scope="module")
def program(analyzer):
    return YoulaProgram.build(analyzer, INNER, 5.687 * units.DEG, level=0)


def test_no_filter_is_the_design_loop(analyzer, program):
    """``Q = G = 0``: the program's statistic is the closed form of the design's loop."""
    ppm = math.sqrt(program.variance(np.zeros(program.size))) / analyzer.design.rate_test.interval * 1e6
    assert ppm == pytest.approx(analyzer.interval_ppm(INNER, 5.687 * units.DEG), rel=1e-9)


@pytest.mark.parametrize("seed", [0, 1])
def test_every_map_is_affine_in_the_filter(analyzer, program, seed):
    """For random coefficients (seeded, of order one: far from small), the filter the
    coefficients make closed around the design's loop: the loop is stable (every stable
    filter is), its closed-form statistic (the rate analyzer's, a Lyapunov equation of the
    whole loop) is the program's quadratic, and its sensitivities at both break points are
    the program's affine responses."""
    rate = 5.687 * units.DEG
    c = np.random.default_rng(seed).normal(size=program.size)
    filt = youla_filter(program, c)
    loop = youla_loop(analyzer, INNER, rate, filt)
    assert loop.spectral_radius() < 1.0
    sweep = analyzer.sweep_model(INNER, [rate])
    closed = sweep.variance(with_filter(analyzer.controller(INNER), *filt.matrices()))[0]
    assert closed == pytest.approx(program.variance(c), rel=1e-6)
    omega = 2 * np.pi * np.array([0.02, 0.25, 1.01, 7.0, 60.0, 400.0])
    responses = program.responses(omega)
    for model, key in zip(break_points(loop, INNER), ("S", "S_torque"), strict=True):
        s0, coeff = responses[key]
        np.testing.assert_allclose(1.0 + model.frequency_response(omega)[:, 0, 0], s0 + coeff @ c, rtol=1e-7)


# -- a small case with a known answer ----------------------------------------------------------------

PERIOD, SIGMA_T, SIGMA_S, STEPS = 1 / 1024, 1e-3, 1e-6, 12.5
_A = np.array([[1.0, PERIOD], [0.0, 1.0]])
_B = np.array([PERIOD**2 / 2, PERIOD])  # unit inertia


def _double_integrator() -> LinearModel:
    """A unit inertia in the closed loop's form (torque held over a period, noise at the
    torque, white sensor noise): inputs command, sensor noise, torque noise, gravity; outputs
    measured angle, modelled torque (none), angle, rate, axis torque (none)."""
    b = np.column_stack([_B, np.zeros(2), _B, np.zeros(2)])
    c = np.array([[1.0, 0.0], [0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    d = np.zeros((5, 4))
    d[0, 1] = 1.0
    inputs = ["inner_torque_command", "inner_sensor_noise", "inner_torque_noise", "joint_torque[2]"]
    outputs = ["inner_measured_angle", "inner_modelled_torque", "state[2]", "state[5]", "inner_axis_torque"]
    return LinearModel(_A, b, c, d, PERIOD, inputs, outputs)


def _limit_plant() -> LimitPlant:
    noise = np.column_stack([_B * SIGMA_T, np.zeros(2)])
    return LimitPlant(_A, _B, noise, np.array([1.0, 0.0]), np.array([1.0, 0.0]), np.array([0.0, SIGMA_S]), PERIOD)


def _controller(plant: LimitPlant, bandwidth_hz: float) -> Controller:
    """A stabilizing loop to start from: the Kalman predictor and a state feedback (poles at
    ``bandwidth_hz``), the torque from the measurements up to the last period."""
    gain = predictor(plant).gain
    p = math.exp(-2 * math.pi * bandwidth_hz * PERIOD)
    k = place_poles(_A, _B[:, None], [p, 0.999 * p]).gain_matrix[0]
    b = np.zeros((2, 5))
    b[:, 0] = gain
    return Controller(_A - np.outer(_B, k) - np.outer(gain, [1.0, 0.0]), b, -k[None, :], np.zeros((1, 5)))


def _problem() -> IntervalProblem:
    """White sensor and torque noise, no harmonic, ``STEPS`` periods (a fractional interval:
    the limit is exact), at 1 rad/s (the filter's poles settle within a revolution, 6.3 s)."""
    empty = np.zeros((1, 0))
    return IntervalProblem(
        np.array([1.0]), (3, 4), np.array([[SIGMA_S, SIGMA_T]]), np.zeros((1, 0, 7), complex), empty, empty,
        np.array([STEPS]), PERIOD, 1.0,
    )  # fmt: skip


@pytest.fixture(scope="module")
def small():
    plant = _limit_plant()
    limit, exact, _ = interval_limit(plant, STEPS)
    assert exact
    maps = loop_maps(close_loop(_double_integrator(), _controller(plant, 20.0), INNER, measurements=True), INNER)
    return limit, maps


def test_small_case_comes_down_to_the_limit_of_any_lti_loop(small):
    """No margin: the optimum falls with every basis level (each holds the one before) and
    ends within 1 % of the DARE construction's infimum, never below it."""
    limit, maps = small
    free = MarginBounds(INF, INF, INF, INF, INF, INF, INF)
    values = []
    for level in range(4):
        program = YoulaProgram.of_maps(maps, _problem(), level)
        c, status, held = optimum(program, free)
        assert held and status.startswith("kSolutionFound")
        values.append(program.variance(c))
    assert values[0] < program.variance(np.zeros(program.size))  # the start is far from it
    assert all(later <= earlier * (1 + 1e-9) for earlier, later in itertools.pairwise(values))
    assert limit * (1 - 1e-9) <= values[-1] <= 1.01 * limit


def test_small_case_rises_as_the_sensitivity_bound_falls(small):
    """With ``|S| <= Ms`` at the drive: above the unconstrained optimum once the bound binds,
    monotone as ``Ms`` falls, and the bound held at every frequency checked."""
    limit, maps = small
    program = YoulaProgram.of_maps(maps, _problem(), 2)
    values = []
    for ms in (INF, 1.3, 1.15, 1.08, 1.04):
        c, status, held = optimum(program, MarginBounds(ms, INF, INF, INF, INF, INF, INF))
        assert held and status.startswith("kSolutionFound")
        values.append(program.variance(c))
    assert limit <= values[0]
    assert all(later >= earlier * (1 - 1e-7) for earlier, later in itertools.pairwise(values))
    assert values[-1] > values[0] * 1.01  # the tightest bound binds


# -- the limit study -----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def tuned(design):
    """The default design with its three loops tuned (each meets the margins of [tuning])."""
    return tune(design)[1]


def test_limit_then_the_limit_with_margins_then_the_design_loop(tuned):
    """At four rates of each axis (the low end, the inner axis's two worst, the top; the first
    basis level, for time): the
    limit of any LTI loop is below the best loop with margins (a loop of the same class with
    more asked of it, harmonics and command noise counted), which is below the design's loop
    (one of the loops the program ranges over, with its margins); the margins hold."""
    rates = [r * units.DEG for r in (0.001, 5.687, 15.73, 200.0)]
    study = limit_study(tuned, rates=rates, margins=True, levels=(0,))
    for ax in study:
        for point, best, design_ppm in zip(ax.points, ax.margins, ax.tuned_ppm, strict=True):
            assert point.ppm <= best.ppm * (1 + 1e-9)
            assert best.ppm <= design_ppm * (1 + 1e-9)
            assert best.design_ppm == pytest.approx(design_ppm, rel=1e-9)
            assert best.margins_met
            assert best.gain_margin_db >= tuned.tuning.gain_margin_db * (1 - 1e-9)
            assert best.phase_margin_deg >= math.degrees(tuned.tuning.phase_margin) * (1 - 1e-9)
            assert best.peak_torque <= tuned.motor.peak_torque * (1 + 1e-6)
        assert ax.verdict in ("meets", "loop problem", "hardware problem")
