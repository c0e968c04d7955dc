"""The best loop with margins (:mod:`ttdesign.analysis.youla`, its program in
:mod:`~ttdesign.analysis.youla_program`): its basis, the affine maps around the design's loop
(checked against the closed form of the very loop the filter makes), a small case whose answer
is the limit of any LTI loop (the DARE construction), the limit study's three numbers in order,
and the filter flown in the Diagram."""

from __future__ import annotations

import cmath
import dataclasses
import itertools
import math
import tomllib
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.signal import place_poles

from ttdesign.analysis.closed_loop import Controller, close_loop, with_filter
from ttdesign.analysis.interval import IntervalProblem
from ttdesign.analysis.limit import VERDICTS, LimitPlant, interval_limit, limit_study, predictor
from ttdesign.analysis.linearize import Linearizer, LinearModel, discrete_lyapunov, reduced
from ttdesign.analysis.rate_simulation import simulate_point
from ttdesign.analysis.rate_stability import RateAnalyzer, broadband_only, sweep_rates
from ttdesign.analysis.youla import (
    band_edges,
    compact_filter,
    design_schedule,
    margin_limit,
    plant_gain_figures,
    with_schedule,
)
from ttdesign.analysis.youla_program import (
    MarginBounds,
    OrthonormalBasis,
    YoulaProgram,
    break_points,
    loop_maps,
    optimum,
    youla_filter,
    youla_loop,
)
from ttdesign.design import DesignError, design_from_dict, design_to_dict, load_design, to_toml, units, with_overrides
from ttdesign.models.diagram import build_table_diagram
from ttdesign.models.params import table_model
from ttdesign.models.systems.youla import YoulaSchedule
from ttdesign.optimization.loop_gains import gains_of
from ttdesign.optimization.tuning import tune, tuned_design
from ttdesign.report.rate_tables import aliasing_table
from ttdesign.report.sections import SECTIONS, YOULA_KEPT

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
    ppm = units.ppm(math.sqrt(program.variance(np.zeros(program.size))) / analyzer.design.rate_test.interval)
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


def test_limit_then_the_limit_with_margins_then_the_design_loop(design):
    """On each axis at the inner axis's worst rate of the tuned loop (the first basis level, for
    time; tests/test_limit.py's command test has two more rates): the limit of any LTI loop is
    below the best loop with margins (a loop of the same class with more asked of it, harmonics
    and command noise counted), which is below the design's loop (one of the loops the program
    ranges over, with its margins); the margins hold."""
    tuned = design  # the design file's loop keeps the margins of [tuning] (tests/test_tuning.py)
    study = limit_study(tuned, rates=[5.687 * units.DEG], margins=True, levels=(0,))
    for ax in study:
        for point, best, design_ppm in zip(ax.points, ax.margins, ax.tuned_ppm, strict=True):
            assert point.ppm <= best.ppm * (1 + 1e-9)
            assert best.ppm <= design_ppm * (1 + 1e-9)
            assert best.design_ppm == pytest.approx(design_ppm, rel=1e-9)
            assert best.margins_met
            assert best.gain_margin_db >= tuned.tuning.gain_margin_db * (1 - 1e-9)
            assert best.phase_margin_deg >= math.degrees(tuned.tuning.phase_margin) * (1 - 1e-9)
            assert best.peak_torque <= tuned.motor.peak_torque * (1 + 1e-6)
        assert ax.verdict in VERDICTS


# -- the loop in the Diagram ------------------------------------------------------------------------

#: Rates of the filters the tests fly (deg/s): the inner axis's two worst of the tuned loop, the top.
FLOWN = (5.687, 15.73, 200.0)


@pytest.fixture(scope="module")
def flown(design):
    """The design with Youla filters on the inner axis, one band about each of ``FLOWN`` (the
    first basis level, for time; as :func:`~ttdesign.analysis.youla.design_schedule` makes
    them), and the program's point at 15.73 deg/s."""
    analyzer = RateAnalyzer(design)
    rates = [r * units.DEG for r in FLOWN]
    points = [margin_limit(analyzer, INNER, r, (0,)) for r in rates]
    schedule = YoulaSchedule(band_edges(rates), tuple(compact_filter(p)[0] for p in points))
    return with_schedule(design, INNER, schedule), points[1]


def _closed_loop_radius(model: LinearModel, gain: complex) -> float:
    """Spectral radius of the loop with its gain multiplied by ``gain`` (complex: a phase
    rotation), closed through the break's input: ``d = (gain - 1) c`` makes the plant see
    ``gain * c`` (as tests/test_tuning.py)."""
    g = gain - 1.0
    d = complex(model.D[0, 0])
    a = model.A + np.outer(model.B[:, 0], model.C[0]) * (g / (1.0 - g * d))
    return float(np.abs(np.linalg.eigvals(a)).max())


def _breaks(design, rate: float):
    """The loop broken at the drive's command, from the closed-loop Diagram (with the filter of
    the rate's band) linearized afresh, not assembled; and at the gimbal torque (torque noise
    to the drive's modelled torque, which the closed axis does not export) from the loop
    assembled around the linearized open-loop axis."""
    rates = [0.0, 0.0, rate]
    linearizer = Linearizer(build_table_diagram(broadband_only(table_model(design)), mode="analysis", rates=rates))
    full = linearizer.at(list(design.rate_test.hold_angles), rates)
    drive = reduced(full.select(["inner_torque_injection"], ["inner_torque_command"]))
    return drive, break_points(youla_loop(RateAnalyzer(design), INNER, rate, None), INNER)[1]


def _assert_margins(design, rate: float) -> None:
    """By eigenvalues (no frequency response) of the loop with the Youla filter, at the drive's
    command (the Diagram linearized afresh) and at the gimbal torque: stable for every gain
    within the design's gain margin (6 dB) and every phase within its phase margin (45 deg)."""
    gm = 10 ** (design.tuning.gain_margin_db / 20)
    pm = design.tuning.phase_margin
    for model in _breaks(design, rate):
        for k in np.geomspace(1 / gm, gm, 13):
            assert _closed_loop_radius(model, k) < 1.0, (rate / units.DEG, k)
        for phi in np.linspace(-pm, pm, 13):
            assert _closed_loop_radius(model, cmath.exp(1j * phi)) < 1.0, (rate / units.DEG, phi)


@pytest.mark.parametrize("rate_dps", FLOWN)
def test_flown_margins_hold_when_recomputed_from_the_diagram(flown, rate_dps):
    """The margins of the flown loop (:func:`_assert_margins`) at each band's rate."""
    design, _ = flown
    _assert_margins(design, rate_dps * units.DEG)


def test_the_goal_where_the_tuned_cascade_misses_it():
    """The issue's goal where it is hardest: the paper's table as `check` and the report judge
    it (component models' disturbances, the inner loop tuned), at the sweep rates where the
    tuned cascade misses 1 ppm (1.016 ppm at 15.7 and 200 deg/s at this writing), a Youla
    filter about each rate (its first basis level, an upper bound of the converged optimum)
    meets 1 ppm there, keeping 6 dB and 45 deg. (The whole sweep, 25 bands at every level, is
    `ttdesign tune --structure youla`: README and docs/model.md give its measured figures.)"""
    design = load_design(overrides=["simulation.disturbances=components"])
    _, tuned = tune(design, axes=[INNER], kind=design.estimator.kind)
    rates = [float(r) for r in sweep_rates(tuned)]
    goal = tuned.tuning.goal_ppm
    missed = [r for r, p in zip(rates, RateAnalyzer(tuned).interval_ppms(INNER, rates), strict=True) if p > goal]
    assert missed  # the cascade does miss it
    filtered = with_schedule(tuned, INNER, design_schedule(tuned, INNER, missed, levels=(0,)))
    ppm = RateAnalyzer(filtered).interval_ppms(INNER, missed)
    assert max(ppm) <= goal, [(r / units.DEG, p) for r, p in zip(missed, ppm, strict=True)]
    for rate in missed:
        _assert_margins(filtered, rate)


def test_closed_form_of_the_flown_loop_is_the_program_optimum(flown):
    """The rate analyzer's closed form of the design with the filter (the Diagram's loop, the
    assembled form checked against the linearized Diagram above) equals the program's
    statistic at its optimum; the tolerance is the closed form's own spread (its one-rate and
    batched forms, two Lyapunov solvers) or 1e-6, whichever is larger."""
    design, point = flown
    analyzer = RateAnalyzer(design)
    rate = 15.73 * units.DEG
    single, batched = analyzer.interval_ppm(INNER, rate), analyzer.interval_ppms(INNER, [rate])[0]
    spread = abs(single - batched) / single
    assert single == pytest.approx(point.ppm, rel=max(1e-6, 4 * spread))


@pytest.mark.parametrize("rate_dps", [5.687, 15.73])
def test_flown_simulation_agrees_with_its_closed_form(flown, rate_dps):
    """The nonlinear Diagram with the filter (its fast form), every source, after three
    revolutions (the filter's poles settle within one), four batches of a revolution each:
    the closed form is inside the simulation's 95 % interval."""
    design, _ = flown
    rate = rate_dps * units.DEG
    closed = RateAnalyzer(design).analyze(INNER, rate)
    _, _, interval_var = closed.coherent_totals()
    revolution = 2 * math.pi / rate
    sim = simulate_point(design, INNER, rate, 4 * revolution, warmup=3 * revolution, batches=4)
    closed_ppm = units.ppm(math.sqrt(interval_var) / design.rate_test.interval)
    assert abs(closed_ppm - sim.interval_ppm) <= sim.interval_ppm_ci, (closed_ppm, sim.interval_ppm)


@pytest.mark.parametrize("rate_dps", [5.687, 200.0])
def test_flown_loop_is_stable_at_plant_gain_0p8_and_1p2(flown, rate_dps):
    """The torque the gimbal receives 20 % below and above the model's, the controller not
    told: the loop stays stable (the margins at the gimbal torque allow a factor 2 either way)
    and the 1-deg figure stays finite."""
    design, _ = flown
    for gain, radius, ppm in plant_gain_figures(RateAnalyzer(design), INNER, rate_dps * units.DEG):
        assert radius < 1.0 and math.isfinite(ppm), (gain, radius, ppm)


def test_the_design_file_keeps_the_filter_to_the_bit(flown):
    """Written and read back, the filters are the same numbers (every digit kept)."""
    design, _ = flown
    again = design_from_dict(tomllib.loads(to_toml(design_to_dict(design))))
    assert again.youla == design.youla
    assert table_model(again).axes[INNER].youla.at(15.73 * units.DEG) == table_model(design).axes[INNER].youla.at(
        15.73 * units.DEG
    )


def test_the_filters_servo_period_is_the_designs(flown, design):
    """The file records the period the filters were designed at, and a design whose servo
    period is another (a ``--set``, a trade, a file edited by hand, one written before the
    period was recorded) is refused with the key, not flown at the wrong period; removing the
    filters lets the period change."""
    filtered, _ = flown
    table = design_to_dict(filtered)["youla"]
    assert table["inner"]["servo_period_s"] == design.simulation.servo_period
    assert table["outer"]["model_states"] == [] and table["outer"]["servo_period_s"] == 0.0
    quarter = f"simulation.servo_period_s={design.simulation.servo_period / 4!r}"
    with pytest.raises(DesignError, match=r"^youla\.inner\.servo_period_s: .*simulation\.servo_period_s"):
        with_overrides(filtered, [quarter])
    old = design_to_dict(filtered)
    old["youla"]["inner"]["servo_period_s"] = 0.0
    with pytest.raises(DesignError, match=r"^youla\.inner\.servo_period_s: got 0\.0"):
        design_from_dict(old)
    bare = with_overrides(with_schedule(filtered, INNER, None), [quarter])
    assert bare.simulation.servo_period == design.simulation.servo_period / 4
    stale = dataclasses.replace(filtered, simulation=bare.simulation)
    with pytest.raises(DesignError, match="discrete systems of their own period"):
        table_model(stale)


def test_an_axis_with_filters_keeps_its_loop_in_the_design_state(flown):
    """The report's tuning of an axis with Youla filters keeps the file's loop (the filters
    were designed around it), and a retuned axis loses its filters."""
    design, _ = flown
    result = SECTIONS["tuning_inner"].compute(design)
    assert result.data.tuning is None and result.data.reason == YOULA_KEPT
    gains = gains_of(design, INNER)
    retuned = tuned_design(design, [SimpleNamespace(axis=INNER, after=SimpleNamespace(gains=gains), kind=None)])
    assert table_model(retuned).axes[INNER].youla is None and table_model(design).axes[INNER].youla is not None


def test_a_held_axis_runs_its_cascade_alone(flown, design):
    """The other axes' plants see the filtered axis held still, where it runs no filter (its
    bands' filters are designed around the loop turning): the outer axis's open plant with the
    inner axis's filters is the one without them, to the bit, and the outer and middle axes
    evaluate. With the first band's filter flown at rest, a design written by `ttdesign tune
    --structure youla` left the outer and middle loops a marginal pair of modes (|lambda| =
    1 + 7e-8) and `check` read its rate line as infinite."""
    filtered, _ = flown
    assert table_model(filtered).axes[INNER].youla.flown(0.0) is None
    assert table_model(filtered).axes[INNER].youla.flown(1e-9) is not None
    rate = 1.0 * units.DEG
    analyzer = RateAnalyzer(filtered)
    held, bare = analyzer.open_loop(0).plant_at(rate), RateAnalyzer(design).open_loop(0).plant_at(rate)
    for name in ("A", "B", "C", "D"):
        np.testing.assert_array_equal(getattr(held, name), getattr(bare, name))
    for axis in (0, 1):
        assert math.isfinite(analyzer.interval_ppm(axis, rate))


def test_another_servo_period_runs_the_cascade_alone(flown, design):
    """The aliasing table's shorter servo period: the Youla filters are discrete systems of the
    design's own period, so there the servo computer runs the cascade alone (with the filters
    kept, the report on a design written by `ttdesign tune --structure youla` stopped on an
    unstable loop, |lambda| = 1.0063). Its columns at the shorter period are the design's
    without filters, to the bit, and a note says so."""
    filtered, _ = flown
    table, bare = aliasing_table(filtered), aliasing_table(design)
    fast = [i for i, c in enumerate(bare.columns) if c.endswith("_fast")]
    assert fast
    assert [[row[i] for i in fast] for row in table.rows] == [[row[i] for i in fast] for row in bare.rows]
    assert any("the cascade alone" in note for note in table.notes)
    assert not any("the cascade alone" in note for note in bare.notes)
