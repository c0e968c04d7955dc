"""The Diagram's exact linearization (AutoDiffXd) against finite differences of the same Diagram."""

import numpy as np
import pytest

from ttdesign import units
from ttdesign.diagram import build_table_diagram, set_operating_point, table_model
from ttdesign.linearize import MarginalModeError, jacobians, linearize_table, stable_part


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
