"""Servo and estimator tuning: better than the baseline, margins that hold when recomputed
another way, the closed form of the tuned loop against its simulation, an impossible goal."""

import cmath
import json
import math

import numpy as np
import pytest

from ttdesign.analysis.linearize import Linearizer, LinearModel, reduced
from ttdesign.analysis.margins import loop_margins, loop_model
from ttdesign.analysis.performance import ACTIVE_RTOL, active_points
from ttdesign.analysis.rate_simulation import simulate_point
from ttdesign.analysis.rate_stability import RateAnalyzer, broadband_only
from ttdesign.analysis.torque_demand import peak_torque
from ttdesign.cli import main
from ttdesign.design import load_design, units, with_overrides
from ttdesign.models.diagram import AXIS_NAMES, build_table_diagram
from ttdesign.models.params import axis_inertias, table_model
from ttdesign.optimization import tuning
from ttdesign.optimization.loop_gains import LoopGains, gains_of, with_gains
from ttdesign.optimization.tuning import TuningError, tune, tune_axes, tune_axis
from ttdesign.report.results import RateCurve

DEG = units.DEG
INNER = 2


def _closed_loop_radius(model: LinearModel, gain: complex) -> float:
    """Spectral radius of the loop with its gain multiplied by ``gain`` (complex: a phase
    rotation), closed through the injection: ``d = (gain - 1) c`` makes the drive see
    ``gain * c``. Eigenvalues of the state matrix, no frequency response involved."""
    g = gain - 1.0
    d = complex(model.D[0, 0])
    a = model.A + np.outer(model.B[:, 0], model.C[0]) * (g / (1.0 - g * d))
    return float(np.abs(np.linalg.eigvals(a)).max())


def _loop(design, axis, rate):
    """The loop from the injection to the torque command of the design's closed-loop Diagram,
    linearized afresh (not the assembled loop the tuner uses)."""
    n = AXIS_NAMES[axis]
    linearizer = Linearizer(build_table_diagram(broadband_only(table_model(design)), mode="analysis"))
    speeds = [0.0, 0.0, 0.0]
    speeds[axis] = rate
    full = linearizer.at(list(design.rate_test.hold_angles), speeds)
    return reduced(full.select([f"{n}_torque_injection"], [f"{n}_torque_command"]))


def test_the_assembled_loop_is_the_diagrams(design):
    """:func:`loop_model` (assembled) and the Diagram's own loop, at the margins' rate."""
    omega = 2 * np.pi * np.array([0.1, 2.0, 30.0])
    rate = design.rate_test.rate_min
    assembled = loop_model(RateAnalyzer(design), 0, rate)
    np.testing.assert_allclose(
        assembled.frequency_response(omega), _loop(design, 0, rate).frequency_response(omega), rtol=1e-9
    )


@pytest.fixture(scope="module")
def tuned(design):
    return tune_axis(design, INNER, max_iterations=25)


def test_margins_are_where_the_closed_loop_poles_reach_the_unit_circle(design):
    """The frequency-domain margins of the baseline outer loop, checked by eigenvalues: just
    inside each margin the closed loop is stable, just beyond it a pole is outside."""
    model = _loop(design, 0, design.rate_test.rate_min)
    m = loop_margins(model)
    lower = 10 ** (-m.lower_gain_margin_db / 20)
    upper = 10 ** (m.upper_gain_margin_db / 20)
    assert _closed_loop_radius(model, lower * 1.01) < 1 < _closed_loop_radius(model, lower * 0.99)
    assert _closed_loop_radius(model, upper * 0.99) < 1 < _closed_loop_radius(model, upper * 1.01)
    pm = math.radians(m.phase_margin_deg)
    inside = [_closed_loop_radius(model, cmath.exp(s * 0.99j * pm)) for s in (1, -1)]
    beyond = [_closed_loop_radius(model, cmath.exp(s * 1.01j * pm)) for s in (1, -1)]
    assert max(inside) < 1 < max(beyond)
    # The baseline (2/8/0.5 Hz, Kalman weights 1) has only 3.6 dB of gain reduction on the
    # heavy outer axis: why the tuner has the margins as constraints.
    assert m.gain_margin_db < design.tuning.gain_margin_db


def test_peak_torque_settles_to_inertia_times_acceleration(design):
    """Late in the acceleration the torque is J a (J from Drake's mass matrix) plus what holds
    the axis; the peak adds the loop's overshoot on top."""
    analyzer = RateAnalyzer(design)
    a = design.tuning.max_acceleration[INNER]
    j = axis_inertias(design)[INNER]
    hold = peak_torque(analyzer, INNER, 0.0)
    peak = peak_torque(analyzer, INNER, a)
    assert j * a + hold <= peak <= 1.5 * j * a + hold
    doubled = peak_torque(analyzer, INNER, 2 * a)
    assert doubled - hold == pytest.approx(2 * (peak - hold), rel=1e-9)  # linear in a


def test_tuned_loop_beats_the_baseline(tuned):
    assert tuned.solver in ("SNOPT", "IPOPT")
    assert tuned.after.worst_ppm < 0.2 * tuned.before.worst_ppm  # 17.8 ppm before
    # Re-evaluated from scratch with the tuned design file values, the same objective.
    analyzer = RateAnalyzer(tuned.design)
    from ttdesign.analysis.rate_stability import sweep_rates

    rates = sweep_rates(tuned.design)
    values = [analyzer.analyze(INNER, r).interval_ppm for r in rates]
    assert max(values) == pytest.approx(tuned.after.worst_ppm, rel=1e-6)
    # The worst points named are the active points of the fresh evaluation, all of them.
    assert tuned.worst_rates_after == pytest.approx([rates[i] for i in active_points(values)], rel=1e-12)
    assert len(tuned.dominant_after) == len(tuned.worst_rates_after)


@pytest.mark.parametrize("order", [1, -1])
def test_tied_worst_points_are_all_named_whatever_rounding_picks(order):
    """Two points equal to 12 digits (the tuned inner loop's 15.727 and 200 deg/s under two
    BLAS kernels): both are the worst, in rate order, whichever rounding makes larger; a point
    further than ACTIVE_RTOL below is not."""
    ppm = [1.2877810830557, 1.0, 1.2877810830553][::order]
    assert active_points(ppm) == [0, 2]
    assert active_points([1.0, 1.0 - 2 * ACTIVE_RTOL]) == [0]
    curve = RateCurve("tuned loop", "inner", (15.727, 60.0, 200.0), tuple(ppm), ("phi3", "B", "unbalance"))
    assert curve.worst == (max(ppm), ((15.727, "phi3"), (200.0, "unbalance")))


def test_tuned_margins_hold_when_recomputed_from_the_diagram(tuned):
    """At three rates across the range, by eigenvalues of the freshly linearized Diagram: the
    loop stays stable for every gain within +-6 dB and every phase shift within +-45 deg."""
    design = tuned.design
    gm = 10 ** (design.tuning.gain_margin_db / 20)
    pm = design.tuning.phase_margin
    for rate in (design.rate_test.rate_min, 1.0 * DEG, design.rate_test.rate_max):
        model = _loop(design, INNER, rate)
        for k in np.geomspace(1 / gm, gm, 13):
            assert _closed_loop_radius(model, k) < 1.0, (rate, k)
        for phi in np.linspace(-pm, pm, 13):
            assert _closed_loop_radius(model, cmath.exp(1j * phi)) < 1.0, (rate, phi)
    assert (
        tuned.after.crossover_hz
        <= design.bearing.variants["magnetic"].natural_frequency / design.tuning.bandwidth_factor
    )
    assert tuned.after.peak_torque <= design.motor.peak_torque


def test_tuned_loop_simulation_agrees_with_its_closed_form(tuned):
    """64 deg/s, every source: 1 deg is 16 servo periods, a batch one revolution."""
    design = tuned.design
    rate = 64.0 * DEG
    closed = RateAnalyzer(design).analyze(INNER, rate)
    _, _, interval_var = closed.coherent_totals()
    sim = simulate_point(design, INNER, rate, 4 * 5.625, batches=4)
    closed_ppm = math.sqrt(interval_var) / design.rate_test.interval * 1e6
    assert abs(closed_ppm - sim.interval_ppm) <= sim.interval_ppm_ci, (closed_ppm, sim.interval_ppm)


def test_retuned_analyzer_equals_a_fresh_build(design):
    gains = LoopGains(1.0, 12.0, 2.0, 100.0)
    changed = with_gains(design, INNER, gains)
    reused = RateAnalyzer(design)
    reused.retune(changed)
    fresh = RateAnalyzer(changed)
    for rate in (1e-3 * DEG, 3.0 * DEG, 150.0 * DEG):
        assert reused.analyze(INNER, rate).interval_ppm == fresh.analyze(INNER, rate).interval_ppm
        assert reused.interval_ppm(INNER, rate) == pytest.approx(fresh.analyze(INNER, rate).interval_ppm, rel=1e-6)
    assert gains_of(changed, INNER) == gains


def test_impossible_goal_names_what_binds_and_writes_the_design(tmp_path, capsys):
    out = tmp_path / "tuned.toml"
    args = ["tune", "--axis", "inner", "--goal", "0.01", "--max-iterations", "3", "--json", "--quiet"]
    code = main([*args, "--write", str(out)])
    captured = capsys.readouterr()
    assert code == 1
    result = json.loads(captured.out)
    inner = result["axes"]["inner"]
    assert not result["goal_met"] and inner["worst_interval_ppm_after"] < inner["worst_interval_ppm_before"]
    for key in (
        "gain_margin_db",
        "phase_margin_deg",
        "solver",
        "worst_interval_ppm_before",
        "worst_interval_ppm_after",
    ):
        assert key in inner
    message = captured.err.strip().splitlines()[-1]
    assert "goal 0.01 ppm not reached" in message and "best" in message and "binding" in message
    assert f"{inner['worst_interval_ppm_after']:.4g} ppm" in message
    written = load_design(out)
    assert gains_of(written, INNER).rate_bandwidth_hz == pytest.approx(inner["gains"]["rate_bandwidth_hz"])


def test_bad_goal_is_a_usage_error(capsys):
    assert main(["tune", "--goal", "-1"]) == 2
    assert "--goal" in capsys.readouterr().err


def test_tuned_design_stays_in_the_box_and_loads_again(tuned):
    """The tuned loop is inside the search box (and so inside the design file's allowed
    ranges): a design written by `ttdesign tune --write` loads again unchanged."""
    from ttdesign.design import design_from_dict, design_to_dict
    from ttdesign.optimization.tuning import SEARCH_BOX

    gains = gains_of(tuned.design, INNER)
    for name in gains.names():
        lo, hi = SEARCH_BOX[name]
        assert lo <= getattr(gains, name) <= hi, name
    again = design_from_dict(design_to_dict(tuned.design))
    assert gains_of(again, INNER).vector() == pytest.approx(gains.vector(), rel=1e-12, abs=1e-12)


def test_a_failing_axis_stops_the_rest_with_the_same_reason():
    """With slip rings, the best outer loop the search finds needs over 40 ft-lb to follow the
    acceleration command (46 ft-lb at this writing) against the drive's 5 ft-lb, so no outer
    loop meets the constraints (the synthesis's cheapest candidates fail there the same way).
    ``stop_at_failure`` leaves the later axes untuned and reports the outer axis
    as tuning it alone does; ``tune`` raises with that reason."""
    design = with_overrides(
        load_design(), ["signal_transmission.type=slip_rings", "simulation.disturbances=components"]
    )
    alone = tune_axes(design, [0], workers=1)
    assert alone[0][0] is None and alone[0][1].startswith("outer axis: no loop in the search box meets the margins")
    stopped = tune_axes(design, [0, 1, 2], workers=1, stop_at_failure=True)
    assert stopped == [alone[0], (None, ""), (None, "")]
    with pytest.raises(TuningError) as caught:
        tune(design, workers=1)
    assert str(caught.value) == alone[0][1]


def test_the_last_axis_beside_this_process_is_tuned_as_here(design, monkeypatch):
    """On 2 CPUs the last axis is tuned on a spawned worker while this process tunes the others
    (the worker's start-up overlaps this process's first axis): the same loops as all in this
    process (to the solver's optimality tolerance, 1e-6: the worker's arithmetic may differ in
    the last bits), and a failing first axis still stops the rest with its own reason (the
    worker's axis left untuned; that the worker is ended rather than waited for is not timed
    here)."""
    monkeypatch.setattr(tuning, "available_cpus", lambda: 2)
    here = tune_axes(design, [1, 2], workers=1)
    beside = tune_axes(design, [1, 2])
    for (a, _), (b, _) in zip(here, beside, strict=True):
        assert a is not None and b is not None
        assert b.axis == a.axis and b.after.worst_ppm == pytest.approx(a.after.worst_ppm, rel=1e-6)
        assert b.after.gains.vector() == pytest.approx(a.after.gains.vector(), rel=1e-6)
    slip = with_overrides(design, ["signal_transmission.type=slip_rings", "simulation.disturbances=components"])
    alone = tune_axes(slip, [0], workers=1)
    assert tune_axes(slip, [0, 1, 2], stop_at_failure=True) == [alone[0], (None, ""), (None, "")]
