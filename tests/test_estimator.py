"""Estimator (Fig. 4): gains are the Riccati solution; the Diagram filters as the formula says."""

import numpy as np
import pytest
from scipy import linalg

from ttdesign.design import units
from ttdesign.models.systems.estimator import AxisEstimator, EstimatorParams, kalman_gains, model_matrices

T = 1 / 1024


@pytest.mark.parametrize("kind", ["two_state", "three_state"])
def test_gains_equal_the_riccati_solution(kind):
    """Against scipy's DARE (an independent solver) for the filter problem."""
    j, q, r = 2.8, (5e-5 * units.FT_LB) ** 2, (0.01 * units.ARCSEC) ** 2
    qd = 1e-10 if kind == "three_state" else 0.0
    gain, p = kalman_gains(T, j, q, r, kind, qd)
    a, b, c = model_matrices(T, j, kind)
    qm = q * np.outer(b, b)
    if kind == "three_state":
        qm[2, 2] += qd
    p_ref = linalg.solve_discrete_are(a.T, c[:, None], qm, np.array([[r]]))
    assert p == pytest.approx(p_ref, rel=1e-6, abs=1e-30)
    assert gain == pytest.approx(p_ref @ c / (c @ p_ref @ c + r), rel=1e-6)
    # The steady state: the a-priori covariance is reproduced by one predict-update cycle.
    post = (np.eye(len(gain)) - np.outer(gain, c)) @ p
    assert a @ post @ a.T + qm == pytest.approx(p, rel=1e-6, abs=1e-30)


def test_continuous_limit_bandwidth():
    """For a double integrator the filter's natural frequency is (q_c / r_c)^(1/4)."""
    j, tau, sigma = 2.8, 5e-5 * units.FT_LB, 0.01 * units.ARCSEC
    gain, _ = kalman_gains(T, j, tau**2, sigma**2)
    # Continuous equivalents: accel PSD q_c = (tau/J)^2 T, measurement PSD r_c = sigma^2 T.
    wn = ((tau / j) ** 2 / sigma**2) ** 0.25
    # l2 / T approaches wn^2 and l1 / T approaches sqrt(2) wn when wn T << 1.
    assert gain[1] / T == pytest.approx(wn**2, rel=0.05)
    assert gain[0] / T == pytest.approx(np.sqrt(2) * wn, rel=0.05)


def run(estimator, measured, torques, start=(0.0, 0.0)):
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    builder = DiagramBuilder()
    est = builder.AddSystem(estimator)
    y = builder.AddSystem(ConstantVectorSource([measured]))
    u = builder.AddSystem(ConstantVectorSource([torques]))
    builder.Connect(y.get_output_port(), est.GetInputPort("measured_angle"))
    builder.Connect(u.get_output_port(), est.GetInputPort("applied_torque"))
    zero = builder.AddSystem(ConstantVectorSource([0.0]))
    builder.Connect(zero.get_output_port(), est.GetInputPort("compensation_torque"))
    diagram = builder.Build()
    sim = Simulator(diagram)
    est.set_estimate(sim.get_mutable_context(), start)
    return est, sim


def test_one_tick_is_predict_then_correct():
    params = EstimatorParams.design(T, 2.8, "two_state", 1e-9, 1e-13)
    a, b, _ = model_matrices(T, 2.8, "two_state")
    est, sim = run(AxisEstimator(params), 0.01, 0.5, start=(0.002, 0.3))
    x = est.posterior(sim.get_context())
    sim.AdvanceTo(T / 2)  # one tick, at t = 0
    prior = a @ x + b * 0.5
    expected = prior + np.array(params.gains) * (0.01 - prior[0])
    assert est.posterior(sim.get_context()) == pytest.approx(expected, rel=1e-12)
    # The outputs are the prediction for the present tick.
    ctx = est.GetMyContextFromRoot(sim.get_context())
    out = est.GetOutputPort("estimated_angle").Eval(ctx)[0]
    assert out == pytest.approx((a @ expected + b * 0.5)[0], rel=1e-12)


def test_ports_and_three_state_disturbance():
    params = EstimatorParams.design(T, 2.8, "three_state", 1e-9, 1e-13, 1e-12)
    est = AxisEstimator(params)
    names = [est.get_output_port(i).get_name() for i in range(est.num_output_ports())]
    assert names == ["estimated_angle", "estimated_rate", "estimated_disturbance"]
    assert [est.get_input_port(i).get_name() for i in range(3)] == [
        "measured_angle",
        "applied_torque",
        "compensation_torque",
    ]
    # A constant unknown torque d on a resting axis: the disturbance estimate converges to it.
    j, d = 2.8, 0.05
    a, _, _ = model_matrices(T, j, "three_state")
    x_true, x_hat = np.zeros(3), np.zeros(3)
    gain = np.array(params.gains)
    for _ in range(40000):
        x_true = np.array([x_true[0] + T * x_true[1] + T * T / (2 * j) * d, x_true[1] + T / j * d, 0.0])
        prior = a @ x_hat
        x_hat = prior + gain * (x_true[0] - prior[0])
    assert x_hat[2] == pytest.approx(d, rel=1e-3)


@pytest.mark.parametrize("lam_scale", [1e-14, 1e-6, 1.0, 1e6])
def test_two_state_gains_hold_for_any_tracking_index(lam_scale):
    """The closed form at tracking indices from 1e-14 to 1e6 of the default (where a Riccati
    solver loses the problem): the a-priori covariance is reproduced by one predict-update
    cycle, and the gains are those of the Riccati update ``L = P c / (c P c + r)``."""
    j, q, r = 2.8, (5e-5 * units.FT_LB) ** 2 * lam_scale**2, (0.01 * units.ARCSEC) ** 2
    gain, p = kalman_gains(T, j, q, r)
    a, b, c = model_matrices(T, j, "two_state")
    assert np.all(np.isfinite(gain)) and 0 < gain[0] < 1 and gain[1] > 0
    assert gain == pytest.approx(p @ c / (c @ p @ c + r), rel=1e-9)
    post = (np.eye(2) - np.outer(gain, c)) @ p
    assert a @ post @ a.T + q * np.outer(b, b) == pytest.approx(p, rel=1e-6, abs=1e-12 * np.abs(p).max())


def test_three_state_below_the_tracking_index_limit_is_an_error_not_an_abort():
    """Drake's DARE aborts the process on a numerically unstabilizable problem; the design is
    refused first, with the tracking index."""
    from ttdesign.models.systems.estimator import MIN_TRACKING_INDEX, EstimatorDesignError, tracking_index

    j, r = 2.8, (0.01 * units.ARCSEC) ** 2
    q = (MIN_TRACKING_INDEX * 0.5 * np.sqrt(r) * j / T**2) ** 2
    assert tracking_index(T, j, q, r) == pytest.approx(0.5 * MIN_TRACKING_INDEX)
    with pytest.raises(EstimatorDesignError, match="tracking index"):
        kalman_gains(T, j, q, r, "three_state", 1e-12)
    gain, _ = kalman_gains(T, j, 4 * q, r, "three_state", 1e-12)  # twice the limit: designed
    assert np.all(np.isfinite(gain))
