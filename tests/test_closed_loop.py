"""The closed loop assembled by matrix algebra around the plant linearized once equals the
retuned Diagram linearized again, and the batched interval statistic equals the per-rate one."""

from __future__ import annotations

import numpy as np
import pytest

from ttdesign.analysis.closed_loop import OpenLoop, close_loop, closed_loop_names, controller_matrices
from ttdesign.analysis.linearize import Linearizer, reduced
from ttdesign.analysis.rate_stability import RateAnalyzer, broadband_only, sweep_rates
from ttdesign.design import load_design, units
from ttdesign.models.diagram import build_table_diagram
from ttdesign.models.params import retuned_model, table_model
from ttdesign.optimization.tuning import LoopGains, with_gains

DEG = units.DEG
RATES = (1e-3 * DEG, 0.7 * DEG, 150.0 * DEG)
OMEGA = 2 * np.pi * np.array([0.05, 1.0, 20.0, 400.0])


def _assert_same_response(h: np.ndarray, reference: np.ndarray, rtol: float) -> None:
    """Equal frequency responses (frequency, output, input), each input-output pair relative to
    its own size; a pair with no path at all (zero) gets roundoff relative to its output's
    other inputs."""
    scale = np.abs(reference).max(axis=0, keepdims=True)
    floor = 1e-15 * scale.max(axis=2, keepdims=True)
    assert (np.abs(h - reference) < rtol * scale + floor).all(), float((np.abs(h - reference) / (scale + floor)).max())


def _relinearized(model, axis: int, rate: float):
    """The closed loop of ``model`` by linearizing its own closed-loop analysis Diagram afresh."""
    linearizer = Linearizer(build_table_diagram(broadband_only(model), mode="analysis"))
    speeds = [0.0, 0.0, 0.0]
    speeds[axis] = rate
    full = linearizer.at(list(model.design.rate_test.hold_angles), speeds)
    return reduced(full.select(*closed_loop_names(axis)))


@pytest.mark.parametrize("kind", ["two_state", "three_state"])
@pytest.mark.parametrize("axis", [0, 2])
def test_assembled_closed_loop_equals_the_relinearized_diagram(kind, axis):
    """The plant is linearized once with the design's loops, the axis's controller then changed
    (other gains, another Kalman weight): the assembled loop's frequency response from every
    input to every output equals that of the retuned Diagram linearized again, and so does the
    interval rate stability. The state bases differ (responses are compared, not matrices); the
    resolvent ``zI - A`` of these loops, whose states mix rad, N m and m, has a condition number
    of 1e9-1e12 below 1 Hz, so roundoff there is of order 1e-9 (measured at most 1.5e-9); the
    bound is 1e-8. A wrong term of the assembly moves a response by its own size."""
    design = load_design(overrides=[f"estimator.kind={kind}"])
    three = kind == "three_state"
    retuned = with_gains(design, axis, LoopGains(0.7, 9.0, 1.5, 300.0, 3e-5 if three else None), kind)
    model = table_model(design)
    plant = OpenLoop(broadband_only(model), axis)
    new = retuned_model(model, retuned)
    controller = controller_matrices(new.axes[axis].servo, new.axes[axis].estimator)
    for rate in RATES:
        assembled = close_loop(plant.plant_at(rate), controller, axis)
        fresh = _relinearized(new, axis, rate)
        _assert_same_response(assembled.frequency_response(OMEGA), fresh.frequency_response(OMEGA), 1e-8)
    sweep = RateAnalyzer(retuned).sweep_model(axis, RATES)
    fresh = [_relinearized(new, axis, rate) for rate in RATES]
    # The relinearized loop is the rougher of the two (its 63 states reduced afresh): 1e-8 measured.
    np.testing.assert_allclose(sweep.ppm(controller), sweep.ppm_of_loops(fresh), rtol=1e-7)


def test_the_plant_holds_only_what_the_loop_sees(design):
    """The reduced plant keeps every input-output response of the unreduced one (the unit
    modes dropped are unreached: a held bearing's anchor, a resting ring's stick point)."""
    loop = OpenLoop(broadband_only(table_model(design)), 1)
    speeds = [0.0, 0.2 * DEG, 0.0]
    full = loop.linearizer.at(list(design.rate_test.hold_angles), speeds).select(loop.inputs, loop.outputs)
    small = loop.plant_at(0.2 * DEG)
    assert small.A.shape[0] < full.A.shape[0] - 20
    # The open axis's rigid body (a double integrator, eigenvalue 1 twice: roundoff e moves such
    # a Jordan pair by sqrt(e), ~1e-10) and the unit modes of the held bearings and rings.
    assert np.abs(np.linalg.eigvals(full.A)).max() == pytest.approx(1.0, abs=1e-7)
    _assert_same_response(small.frequency_response(OMEGA), full.frequency_response(OMEGA), 1e-10)


def test_batched_sweep_equals_one_rate_at_a_time(design):
    analyzer = RateAnalyzer(design)
    rates = sweep_rates(design)
    batched = analyzer.interval_ppms(2, rates)
    single = [analyzer.analyze(2, float(r)).interval_ppm for r in rates]
    np.testing.assert_allclose(batched, single, rtol=1e-12)
