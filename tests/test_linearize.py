"""The Diagram's exact linearization (AutoDiffXd) against finite differences of the same Diagram."""

import numpy as np
import pytest

from ttdesign.analysis.linearize import MarginalModeError, jacobians, linearize_table, stable_part
from ttdesign.design import units
from ttdesign.models.diagram import build_table_diagram, set_operating_point
from ttdesign.models.params import table_model


def _groups(context):
    ds = context.get_discrete_state()
    return [ds.get_vector(i).CopyToVector() for i in range(ds.num_groups())]


def _set(context, flat, sizes):
    ds = context.get_mutable_discrete_state()
    offset = 0
    for g, size in enumerate(sizes):
        ds.get_mutable_vector(g).SetFromVector(flat[offset : offset + size])
        offset += size


def _update(table, context):
    update = table.diagram.EvalUniquePeriodicDiscreteUpdate(context)
    return np.concatenate([update.get_vector(g).CopyToVector() for g in range(update.num_groups())])


def test_autodiff_jacobian_matches_finite_differences(design):
    """A and B from Drake's AutoDiffXd equal central differences of the double-valued update."""
    model = table_model(design)
    table = build_table_diagram(model, mode="analysis")
    context = table.diagram.CreateDefaultContext()
    rates = [0.0, 0.0, 10 * units.DEG]
    set_operating_point(table, context, design.rate_test.hold_angles, rates)
    lin = jacobians(table, context)
    sizes = [g.size for g in _groups(context)]
    x0 = np.concatenate(_groups(context))
    probe = context.Clone()

    def central(j, h):
        _set(probe, x0 + h * np.eye(x0.size)[j], sizes)
        up = _update(table, probe)
        _set(probe, x0 - h * np.eye(x0.size)[j], sizes)
        return (up - _update(table, probe)) / (2 * h)

    # Every column: the best of several steps (truncation error falls with h, roundoff rises).
    for j in range(x0.size):
        scale = max(1.0, abs(x0[j]))
        errors = []
        for h in (1e-5, 1e-6, 1e-7, 1e-8, 1e-9):
            diff = np.abs(lin.A[:, j] - central(j, h * scale)).max()
            errors.append(diff / max(np.abs(lin.A[:, j]).max(), 1e-300))
        assert min(errors) < 2e-4, (j, errors)
    name = "inner_torque_noise"
    port = table.diagram.GetInputPort(name)
    h = 1e-6
    probe = context.Clone()
    port.FixValue(probe, [h])
    up = _update(table, probe)
    port.FixValue(probe, [-h])
    down = _update(table, probe)
    assert lin.B[:, lin.input_index(name)] == pytest.approx((up - down) / (2 * h), rel=1e-5, abs=1e-14)


def test_closed_loop_is_stable_and_held_anchors_are_unreachable(design):
    lin = linearize_table(table_model(design), design.rate_test.hold_angles, [0.0, 0.0, 1 * units.DEG])
    # Held axes: the bearing anchor and the ring bristle anchor are exact unit eigenvalues ...
    assert lin.spectral_radius() == pytest.approx(1.0, abs=1e-12)
    # ... that no input reaches; what is left is strictly stable.
    stable = stable_part(lin)
    assert stable.spectral_radius() < 1.0 - 1e-6
    assert stable.A.shape[0] < lin.A.shape[0]


def test_an_unstable_loop_is_reported(design):
    from ttdesign.design import load_design

    wild = load_design(overrides=["servo.rate_bandwidth_hz=400", "servo.position_bandwidth_hz=150"])
    lin = linearize_table(table_model(wild), wild.rate_test.hold_angles, [0.0, 0.0, 1 * units.DEG])
    with pytest.raises(MarginalModeError, match="unstable"):
        stable_part(lin)


@pytest.mark.parametrize("kind", ["two_state", "three_state"])
def test_operating_point_is_steady_for_both_estimators(kind):
    """One servo period from the operating point: the estimates advance by rate x T, the
    torque command and the disturbance estimate stay (the three-state estimator carries the
    constant load in its disturbance state, the integral rests)."""
    from ttdesign.analysis.rate_stability import broadband_only
    from ttdesign.design import load_design

    design = load_design(overrides=[f"estimator.kind={kind}"])
    table = build_table_diagram(broadband_only(table_model(design)), mode="analysis")
    context = table.diagram.CreateDefaultContext()
    rate = 10 * units.DEG
    angles = list(design.rate_test.hold_angles)
    set_operating_point(table, context, angles, [0.0, 0.0, rate])
    names = ("inner_estimated_angle", "inner_estimated_rate", "inner_estimated_disturbance", "inner_torque_command")

    def outputs(ctx):
        return np.array([table.diagram.GetOutputPort(n).Eval(ctx)[0] for n in names])

    before = outputs(context)
    after_context = context.Clone()
    _set(after_context, _update(table, context), [g.size for g in _groups(context)])
    t = design.simulation.servo_period
    table.diagram.GetInputPort("inner_commanded_angle").FixValue(after_context, [angles[2] + rate * t])
    after = outputs(after_context)
    assert after[0] - before[0] == pytest.approx(rate * t, rel=1e-9)
    np.testing.assert_allclose(after[1:], before[1:], rtol=1e-9, atol=1e-15)
    if kind == "three_state":
        assert abs(before[2]) > 1e-3  # drag and unbalance residual, N m


def test_doubling_lyapunov_equals_the_summed_impulse_response(design):
    """The angle variance for unit white sensor noise, outer axis at 72.3 deg/s, against the
    sum of the squared Markov parameters (a second method: no equation solved)."""
    from ttdesign.analysis.linearize import discrete_lyapunov
    from ttdesign.analysis.rate_stability import RateAnalyzer

    model = RateAnalyzer(design).linear_model(0, 72.3 * units.DEG)
    a, b, c = model.A, model.B[:, model.input_index("outer_sensor_noise")], model.C[0]
    p = discrete_lyapunov(a, np.outer(b, b))
    np.testing.assert_allclose(a @ p @ a.T - p + np.outer(b, b), 0.0, atol=1e-11 * np.abs(p).max())  # roundoff
    total, v = 0.0, b.copy()
    while np.abs(v).max() > 1e-30 * np.abs(b).max():
        h = c @ v
        total += h * h
        v = a @ v
    assert c @ p @ c == pytest.approx(total, rel=1e-9)
