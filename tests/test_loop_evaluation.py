"""The tuner's functions and their exact gradients: equal to central differences of the same
functions, knob by knob, for both estimators; the closed-loop values equal the analyzer's."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from ttdesign.analysis.margins import loop_slacks
from ttdesign.analysis.rate_stability import RateAnalyzer
from ttdesign.design import load_design
from ttdesign.optimization.loop_evaluation import AxisEvaluator, controller_at
from ttdesign.optimization.loop_gains import LoopGains, gains_of, with_gains
from ttdesign.optimization.tuning import _constraint_limits

H = 1e-5  # central-difference step in log knobs: truncation ~H^2, roundoff ~1e-16 / H
#: Relative roundoff of a function value: the resolvent solves near the unit circle and the
#: Lyapunov solution carry about a thousand ulps (two BLAS kernels give values 2e-14 apart).
VALUE_ROUNDOFF = 1e3 * np.finfo(float).eps


def _fd_tolerance(up: float, down: float) -> float:
    """The central difference's own error from roundoff, ``VALUE_ROUNDOFF |f| / H`` (its
    truncation, ``H^2 |f'''| / 6``, is within the relative 1e-6)."""
    return VALUE_ROUNDOFF * max(abs(up), abs(down)) / H


def _evaluator(design, axis: int, kind: str) -> AxisEvaluator:
    limits = _constraint_limits(design, axis)

    def slacks(loop):
        return loop_slacks(loop, limits["gain_margin_db"], limits["phase_margin_deg"], limits["crossover_hz"])

    return AxisEvaluator(design, axis, kind, slacks)


@functools.cache
def _case(kind: str):
    design = load_design(overrides=[f"estimator.kind={kind}"])
    evaluator = _evaluator(design, 2, kind)
    # Away from the design's loop, so nothing sits at a special point.
    x = gains_of(design, 2).vector() + np.array([0.1, 0.2, -0.1, 3.0, 0.4][: 5 if kind == "three_state" else 4])
    return evaluator, x, evaluator.evaluate(x, gradient=True)


@pytest.mark.parametrize("kind", ["two_state", "three_state"])
def test_the_closed_loop_values_are_the_analyzers(kind):
    """At the candidate, the evaluator's rate stability equals a RateAnalyzer's for the design
    with those knobs written in (one controller from the knobs, one from the design file)."""
    evaluator, x, values = _case(kind)
    design = with_gains(evaluator.design, 2, LoopGains.from_vector(x, kind == "three_state"), kind)
    analyzer = RateAnalyzer(design)
    expected = analyzer.interval_ppms(2, evaluator.rates)
    np.testing.assert_allclose(values.ppm, expected, rtol=1e-12)
    assert controller_at(evaluator.design, 2, evaluator.inertia, kind, x).A == pytest.approx(
        analyzer.controller(2).A, rel=1e-12, abs=1e-15
    )


#: The knobs (log gains) of each estimator: four for the two-state, five for the three-state.
KNOBS = [("two_state", k) for k in range(4)] + [("three_state", k) for k in range(5)]


@pytest.mark.parametrize(("kind", "knob"), KNOBS)
def test_exact_gradient_equals_central_differences(kind, knob):
    """Every function the program holds: the interval rate stability at all 25 sweep rates
    (reverse mode through the Lyapunov equation, the matrix power and the harmonics), the
    margin and bandwidth slacks (envelope theorem at the least frequency, the crossing of two
    pieces where the least sits on one), the peak torque (the augmented matrix power)."""
    evaluator, x, values = _case(kind)
    step = np.zeros(x.size)
    step[knob] = H
    up, down = evaluator.evaluate(x + step), evaluator.evaluate(x - step)
    fd = (up.ppm - down.ppm) / (2 * H)
    np.testing.assert_allclose(values.ppm_grad[:, knob], fd, rtol=1e-6, atol=1e-7 * np.abs(fd).max())
    for name, grad in (
        ("margin_slack", values.margin_grad),
        ("bandwidth_slack", values.bandwidth_grad),
        ("peak_torque", values.torque_grad),
    ):
        fd = (getattr(up, name) - getattr(down, name)) / (2 * H)
        tolerance = _fd_tolerance(getattr(up, name), getattr(down, name))
        assert grad[knob] == pytest.approx(fd, rel=1e-6, abs=tolerance), name
