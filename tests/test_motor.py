"""The two-phase ac induction motor drive: linearizer chain, lag, Eq. 8 ripple, Table 8, AutoDiffXd."""

import dataclasses
import math

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.analysis import Simulator

from ttdesign.design import MOTORS, DesignError, load_design, units
from ttdesign.models.params import drive_budget_params, drive_params
from ttdesign.models.systems.motor import (
    InductionMotorDrive,
    MotorDriveParams,
    absolute_value_circuit,
    phase_currents,
    saturate,
    square_root_linearizer,
    static_torque,
    torque_from_currents,
)

FT_LB = units.FT_LB
PEAK = 5.0 * FT_LB

#: Table 8, percent of the command: (cogging, ripple).
TABLE8_PERCENT = {
    "synchronous_surface_wound": (0.005, 0.01),
    "synchronous_ironless": (0.0, 0.01),
    "induction_laminated_copper": (0.005, 0.05),
    "induction_ironless_drag_cup": (0.0, 0.01),
}


def _params(design, **changes) -> MotorDriveParams:
    base = drive_params(design, np.random.default_rng(3))
    return dataclasses.replace(base, **changes)


def _with_motor_type(design, name):
    return dataclasses.replace(design, motor=dataclasses.replace(design.motor, type=name))


def _advance(system, context) -> None:
    """Replace every discrete state group of ``context`` by its periodic update."""
    update = system.EvalUniquePeriodicDiscreteUpdate(context)
    for group in range(update.num_groups()):
        context.SetDiscreteState(group, update.get_vector(group).CopyToVector())


def _step(system, context, state, command, angle, noise=0.0) -> np.ndarray:
    """One discrete update from ``state`` = [lagged, axis] with the given inputs (double system)."""
    lagged, axis = (float(v) for v in state)
    system.set_torque(context, lagged, axis)
    system.GetInputPort("torque_command").FixValue(context, [command])
    system.GetInputPort("true_angle").FixValue(context, [angle])
    system.GetInputPort("torque_noise").FixValue(context, [noise])
    return system.EvalUniquePeriodicDiscreteUpdate(context).get_vector(0).CopyToVector()


def _harmonic_fit(theta, values, orders):
    """Least-squares fit of ``c0 + sum_k (s_k sin k theta + c_k cos k theta)``: (c0, amplitudes,
    phases as in ``amp sin(k theta + phase)``, residual)."""
    columns = [np.ones_like(theta)]
    for k in orders:
        columns += [np.sin(k * theta), np.cos(k * theta)]
    basis = np.column_stack(columns)
    coef, *_ = np.linalg.lstsq(basis, values, rcond=None)
    s, c = coef[1::2], coef[2::2]
    residual = values - basis @ coef
    return coef[0], np.hypot(s, c), np.arctan2(c, s) % (2 * math.pi), residual


def _revolution_of_updates(system, lagged, command, n=1024):
    """Axis torque after one update at n angles spread over a revolution, lag settled at ``lagged``."""
    context = system.CreateDefaultContext()
    theta = 2 * math.pi * np.arange(n) / n
    axis = np.array([_step(system, context, [lagged, 0.0], command, t)[1] for t in theta])
    return theta, axis


# --- the linearizer chain ---------------------------------------------------------------------


def test_linearizer_makes_torque_proportional_to_command(design):
    """sqrt currents, sign on phase a only, product times peak is the command; the whole chain is
    the identity over (-5, 5) ft-lb."""
    params = _params(design)
    assert params.peak_torque == pytest.approx(PEAK)
    rng = np.random.default_rng(0)
    commands = np.r_[np.linspace(-4.999, 4.999, 101), rng.uniform(-5, 5, 200), 1e-9, -1e-9] * FT_LB
    for u in commands:
        magnitude, negative = absolute_value_circuit(u)
        assert magnitude == abs(u) and negative == (u < 0.0)
        i_a, i_b = phase_currents(u, PEAK)
        assert i_b >= 0.0 and abs(i_a) == i_b
        assert math.copysign(1.0, i_a) == math.copysign(1.0, u)
        assert i_b == pytest.approx(math.sqrt(abs(u) / PEAK), rel=1e-15)
        assert i_b == square_root_linearizer(abs(u), PEAK)
        assert i_a * i_b * PEAK == pytest.approx(u, rel=1e-14)
        assert torque_from_currents(i_a, i_b, PEAK) == pytest.approx(u, rel=1e-14)
        assert static_torque(u, params) == pytest.approx(u, rel=1e-14)
    assert phase_currents(PEAK, PEAK) == (1.0, 1.0)
    assert phase_currents(-PEAK, PEAK) == (-1.0, 1.0)
    assert static_torque(0.0, params) == 0.0
    with pytest.raises(ValueError):
        square_root_linearizer(-1.0, PEAK)


@pytest.mark.parametrize("gain_error", [0.0, 0.05, -0.2])
def test_torque_limits_at_exactly_the_peak(design, gain_error):
    """Commands beyond 5 ft-lb give exactly the peak torque (times 1 + gain error), either sign."""
    params = _params(design, gain_error=gain_error)
    for k in (1.0, 1.000001, 1.5, 10.0, 1e6):
        assert static_torque(k * PEAK, params) == pytest.approx((1 + gain_error) * PEAK, rel=1e-15)
        assert static_torque(-k * PEAK, params) == pytest.approx(-(1 + gain_error) * PEAK, rel=1e-15)
    assert saturate(7.0, 5.0) == 5.0 and saturate(-7.0, 5.0) == -5.0 and saturate(-3.0, 5.0) == -3.0


@pytest.mark.parametrize("gain_error", [-0.1, 0.02, 0.3])
def test_gain_error_scales_torque(design, gain_error):
    params = _params(design, gain_error=gain_error)
    for u in np.array([-4.5, -1.0, 0.01, 2.0, 4.9]) * FT_LB:
        i_a, i_b = phase_currents(u, PEAK)
        assert torque_from_currents(i_a, i_b, PEAK, gain_error) == pytest.approx((1 + gain_error) * u, rel=1e-14)
        assert static_torque(u, params) == pytest.approx((1 + gain_error) * u, rel=1e-14)
    # through the system: the settled modelled torque
    system = InductionMotorDrive(dataclasses.replace(params, ripple_fraction=0.0, cogging_fraction=0.0))
    state = _step(system, system.CreateDefaultContext(), [1.2, 0.0], 1.2, 0.4)
    a = math.exp(-params.period / params.time_constant)
    assert state[0] == pytest.approx(a * 1.2 + (1 - a) * (1 + gain_error) * 1.2, rel=1e-14)


# --- the system -------------------------------------------------------------------------------


def test_ports_state_and_event(design):
    params = _params(design)
    system = InductionMotorDrive(params)
    inputs = [system.get_input_port(i) for i in range(system.num_input_ports())]
    outputs = [system.get_output_port(i) for i in range(system.num_output_ports())]
    assert [(p.get_name(), p.size()) for p in inputs] == [
        ("torque_command", 1),
        ("true_angle", 1),
        ("torque_noise", 1),
    ]
    assert [(p.get_name(), p.size()) for p in outputs] == [("axis_torque", 1), ("modelled_torque", 1)]
    context = system.CreateDefaultContext()
    # group 0 [lagged, axis]; groups 1 [axis] and 2 [modelled] mirror it for the output ports
    assert context.num_discrete_state_groups() == 3
    assert [context.get_discrete_state(g).size() for g in range(3)] == [2, 1, 1]
    assert context.num_continuous_states() == 0
    assert not system.HasAnyDirectFeedthrough()
    event = system.GetUniquePeriodicDiscreteUpdateAttribute()
    assert event.period_sec() == design.simulation.servo_period == 1 / 1024
    assert event.offset_sec() == 0.0
    # held outputs: the state, whatever the inputs do
    system.set_torque(context, 0.3, 0.31)
    assert list(context.get_discrete_state(0).CopyToVector()) == [0.3, 0.31]
    assert context.get_discrete_state(1)[0] == 0.31 and context.get_discrete_state(2)[0] == 0.3
    for u in (0.0, 2.0):
        system.GetInputPort("torque_command").FixValue(context, [u])
        system.GetInputPort("true_angle").FixValue(context, [u])
        system.GetInputPort("torque_noise").FixValue(context, [u])
        assert system.GetOutputPort("axis_torque").Eval(context)[0] == 0.31
        assert system.GetOutputPort("modelled_torque").Eval(context)[0] == 0.3
    # every update writes the mirrors from group 0's entries, so the outputs follow the state
    for u in (1.3, -0.7):
        system.GetInputPort("torque_command").FixValue(context, [u])
        system.GetInputPort("true_angle").FixValue(context, [0.2 * u])
        system.GetInputPort("torque_noise").FixValue(context, [1e-3 * u])
        update = system.EvalUniquePeriodicDiscreteUpdate(context)
        assert update.num_groups() == 3
        lagged, axis = update.get_vector(0).CopyToVector()
        assert update.get_vector(1)[0] == axis and update.get_vector(2)[0] == lagged
        _advance(system, context)
        assert system.GetOutputPort("axis_torque").Eval(context)[0] == axis
        assert system.GetOutputPort("modelled_torque").Eval(context)[0] == lagged


@pytest.mark.parametrize("tau", [1e-3, 5e-3, 0.0])
def test_lag_step_response(design, tau):
    """Simulated step: after k ticks (at 0 .. (k - 1) T) the torque is u (1 - a^k), a = exp(-T /
    tau) (a = 0 for tau = 0); outputs hold between ticks; with ripple off the axis torque adds
    just the noise."""
    params = _params(design, time_constant=tau, ripple_fraction=0.0, cogging_fraction=0.0)
    period = params.period
    a = math.exp(-period / tau) if tau > 0 else 0.0
    assert params.lag_factor == a
    system = InductionMotorDrive(params)
    context = system.CreateDefaultContext()
    u, noise = 3.0 * FT_LB, 2e-5 * FT_LB
    system.GetInputPort("torque_command").FixValue(context, [u])
    system.GetInputPort("true_angle").FixValue(context, [0.25])
    system.GetInputPort("torque_noise").FixValue(context, [noise])
    simulator = Simulator(system, context)
    modelled_port, axis_port = system.GetOutputPort("modelled_torque"), system.GetOutputPort("axis_torque")
    for k in range(1, 13):
        simulator.AdvanceTo(k * period)
        expected = u * (1 - a**k)
        assert modelled_port.Eval(context)[0] == pytest.approx(expected, rel=1e-13, abs=1e-15)
        assert axis_port.Eval(context)[0] == pytest.approx(expected + noise, rel=1e-13)
        # Drake handles the tick at k T when it steps on from k T: between ticks the output holds
        # the value of k + 1 updates
        held = u * (1 - a ** (k + 1))
        for fraction in (0.25, 0.9):
            simulator.AdvanceTo((k + fraction) * period)
            assert modelled_port.Eval(context)[0] == pytest.approx(held, rel=1e-13, abs=1e-15)


def test_ripple_and_cogging_of_table8_induction_laminated(design):
    """Default motor (Table 8 induction laminated with copper): at a settled constant command the
    axis torque over one revolution has 0.05 % of the command at m = 64 cycles/rev and 0.005 %
    cogging at 128, at the params' phases, nothing else."""
    assert design.motor.type == "induction_laminated_copper"
    params = _params(design)
    assert params.ripple_fraction == pytest.approx(0.0005) and params.cogging_fraction == pytest.approx(5e-5)
    assert (params.ripple_cycles, params.cogging_cycles) == (64, 128)
    system = InductionMotorDrive(params)
    for u in (2.0 * FT_LB, -4.0 * FT_LB):
        theta, axis = _revolution_of_updates(system, u, u)
        mean, amp, phase, residual = _harmonic_fit(theta, axis, [64, 128])
        assert mean == pytest.approx(u, rel=1e-12)
        assert amp[0] == pytest.approx(0.0005 * abs(u), rel=1e-9)
        assert amp[1] == pytest.approx(5e-5 * abs(u), rel=1e-9)
        assert phase[0] == pytest.approx(params.ripple_phase, abs=1e-8)
        assert phase[1] == pytest.approx(params.cogging_phase, abs=1e-8)
        assert np.abs(residual).max() < 1e-12 * abs(u)


@pytest.mark.parametrize("name", list(TABLE8_PERCENT))
def test_table8_types(design, name):
    """The four Table 8 motors, their cogging and ripple fractions, and the ripple they produce."""
    assert tuple(TABLE8_PERCENT) == tuple(MOTORS)
    cogging, ripple = (v / 100 for v in TABLE8_PERCENT[name])
    kind = design.motor.types[name]
    assert (kind.cogging, kind.ripple) == pytest.approx((cogging, ripple), rel=1e-12, abs=0.0)
    params = drive_params(_with_motor_type(design, name), np.random.default_rng(5))
    assert (params.cogging_fraction, params.ripple_fraction) == (kind.cogging, kind.ripple)
    assert params.ripple_peak == 0.0
    u = 1.0 * FT_LB
    system = InductionMotorDrive(params)
    # direct evaluation at a few angles against the closed form
    context = system.CreateDefaultContext()
    for theta in (0.0, 0.013, 1.0, 4.2):
        expected = u * (
            1
            + ripple * math.sin(64 * theta + params.ripple_phase)
            + cogging * math.sin(128 * theta + params.cogging_phase)
        )
        assert _step(system, context, [u, 0.0], u, theta)[1] == pytest.approx(expected, rel=1e-14)


def test_from_design_components_view(design):
    p1 = drive_params(design, np.random.default_rng(11))
    p2 = drive_params(design, np.random.default_rng(11))
    p3 = drive_params(design, np.random.default_rng(12))
    assert p1 == p2 and p1.ripple_phase != p3.ripple_phase
    for p in (p1, p3):
        assert 0.0 <= p.ripple_phase < 2 * math.pi and 0.0 <= p.cogging_phase < 2 * math.pi
    assert p1.period == 1 / 1024
    assert p1.time_constant == pytest.approx(1e-3)
    assert p1.noise_rms == pytest.approx(3e-5 * FT_LB)
    assert p1.gain_error == 0.0
    with pytest.raises(ValueError):
        dataclasses.replace(p1, time_constant=-1e-3)


def test_from_budget_ripple_is_B_at_m_cycles(design, paper):
    """Table 4 view: B = 5e-5 ft-lb peak at m cycles/rev whatever the command, noise phi2; both
    inside the Table 10 actuator limits."""
    psi1 = 0.7
    params = drive_budget_params(design, psi1)
    assert params.ripple_peak == pytest.approx(5e-5 * FT_LB)
    assert params.noise_rms == pytest.approx(5e-5 * FT_LB)
    assert params.ripple_fraction == 0.0 and params.cogging_fraction == 0.0
    t10 = paper["table10"]
    assert params.peak_torque == pytest.approx(t10["actuator_peak_torque_ftlb"] * FT_LB)
    assert params.ripple_peak < t10["actuator_ripple_ftlb"] * FT_LB
    assert params.noise_rms <= t10["actuator_noise_ftlb_rms"] * FT_LB * (1 + 1e-12)
    system = InductionMotorDrive(params)
    for u in (0.0, 3.0 * FT_LB):
        theta, axis = _revolution_of_updates(system, u, u)
        mean, amp, phase, residual = _harmonic_fit(theta, axis, [64, 128])
        assert mean == pytest.approx(u, rel=1e-13, abs=1e-15)
        assert amp[0] == pytest.approx(5e-5 * FT_LB, rel=1e-9)
        assert phase[0] == pytest.approx(psi1, abs=1e-8)
        assert amp[1] < 1e-15
        assert np.abs(residual).max() < 1e-15 + 1e-14 * abs(u)


# --- ripple compensation ----------------------------------------------------------------------


@pytest.mark.parametrize("residual", [0.0, 0.3])
def test_compensation_table_leaves_the_residual_in_phase(design, residual):
    """The angle-indexed table takes ``1 - residual`` of each harmonic off: over a revolution the
    64- and 128-cycle amplitudes are ``residual`` times Table 8's (0.05 % and 0.005 % of the
    command), at the same phases; with residual 0 the axis torque is the drive's lagged torque
    exactly (the ripple term is an exact zero, at every angle)."""
    params = _params(design, ripple_residual=residual)
    system = InductionMotorDrive(params)
    context = system.CreateDefaultContext()
    for u in (2.0 * FT_LB, -4.0 * FT_LB):
        theta, axis = _revolution_of_updates(system, u, u)
        if residual == 0.0:
            lagged = [_step(system, context, [u, 0.0], u, t)[0] for t in theta]
            assert (axis == np.array(lagged)).all()
            continue
        mean, amp, phase, res = _harmonic_fit(theta, axis, [64, 128])
        assert mean == pytest.approx(u, rel=1e-12)
        assert amp[0] == pytest.approx(residual * 0.0005 * abs(u), rel=1e-9)
        assert amp[1] == pytest.approx(residual * 5e-5 * abs(u), rel=1e-9)
        assert phase[0] == pytest.approx(params.ripple_phase, abs=1e-8)
        assert phase[1] == pytest.approx(params.cogging_phase, abs=1e-8)
        assert np.abs(res).max() < 1e-12 * abs(u)


@pytest.mark.parametrize("residual", [0.0, 0.25, 1.0])
def test_compensation_residual_scales_the_disturbance_records(design, residual):
    """What the closed form reads: each ripple record's phasor is ``residual`` times the
    uncompensated one (variance ``residual^2``); none at 0. The noise N2 is not touched."""
    full = {d.name: d for d in _params(design).disturbances(3.0 * FT_LB)}
    left = {d.name: d for d in _params(design, ripple_residual=residual).disturbances(3.0 * FT_LB)}
    assert left["phi2"] == full["phi2"]
    assert set(left) == ({"phi2"} if residual == 0.0 else {"phi2", "B", "cogging"})
    for name in set(left) - {"phi2"}:
        assert left[name].phasor == pytest.approx(residual * full[name].phasor, rel=1e-15)
        assert left[name].order == full[name].order


def test_compensation_residual_from_the_design():
    """``motor.ripple_compensation_residual`` reaches the components view; the budget view's B
    is already the residual Table 4 allows and stays whole; out of range is one error line."""
    design = load_design(overrides=["motor.ripple_compensation_residual=0.1"])
    assert drive_params(design, np.random.default_rng(0)).ripple_residual == pytest.approx(0.1)
    assert drive_budget_params(design, 0.0).ripple_residual == 1.0
    assert drive_params(load_design(), np.random.default_rng(0)).ripple_residual == 1.0
    with pytest.raises(DesignError, match=r"motor.ripple_compensation_residual: got 1.5; allowed: .*<= 1"):
        load_design(overrides=["motor.ripple_compensation_residual=1.5"])
    with pytest.raises(ValueError, match="ripple_residual"):
        _params(design, ripple_residual=-0.1)


# --- AutoDiffXd -------------------------------------------------------------------------------


def _autodiff_update(ad_system, state, command, angle, noise):
    """The discrete update with derivatives with respect to [lagged, axis, command, angle, noise]."""
    values = [*state, command, angle, noise]
    seeds = [AutoDiffXd(v, np.eye(5)[i]) for i, v in enumerate(values)]
    context = ad_system.CreateDefaultContext()
    ad_system.set_torque(context, seeds[0], seeds[1])
    for name, seed in zip(("torque_command", "true_angle", "torque_noise"), seeds[2:], strict=True):
        ad_system.GetInputPort(name).FixValue(context, np.array([seed]))
    update = ad_system.EvalUniquePeriodicDiscreteUpdate(context)
    xd = update.get_vector(0).CopyToVector()
    # the mirror groups carry group 0's entries, value and derivatives
    for group, index in ((1, 1), (2, 0)):
        mirror = update.get_vector(group).GetAtIndex(0)
        assert mirror.value() == xd[index].value()
        np.testing.assert_array_equal(mirror.derivatives(), xd[index].derivatives())
    outputs = [ad_system.GetOutputPort(n).Eval(context)[0] for n in ("modelled_torque", "axis_torque")]
    return xd, outputs


def _finite_difference(system, point, h=1e-7):
    context = system.CreateDefaultContext()
    jac = np.zeros((2, 5))
    for i in range(5):
        hi, lo = np.array(point, dtype=float), np.array(point, dtype=float)
        step = h * max(1.0, abs(point[i]))
        hi[i] += step
        lo[i] -= step
        jac[:, i] = (_step(system, context, hi[:2], *hi[2:]) - _step(system, context, lo[:2], *lo[2:])) / (2 * step)
    return jac


@pytest.mark.parametrize("gain_error", [0.0, 0.1])
def test_autodiff_without_ripple_gain_is_one_minus_a(design, gain_error):
    """d(axis_torque)/d(command) = (1 - a)(1 + gain error) in the linear range, including zero
    command (where the square root alone has an infinite slope); 0 in saturation;
    d/d(lagged) = a, d/d(noise) = 1."""
    params = _params(design, ripple_fraction=0.0, cogging_fraction=0.0, gain_error=gain_error)
    a = math.exp(-params.period / params.time_constant)
    g = 1 + gain_error
    ad = InductionMotorDrive(params).ToAutoDiffXd()
    for u in (0.0, 0.5 * FT_LB, -4.9 * FT_LB):
        xd, outputs = _autodiff_update(ad, [0.1, 0.2], u, 0.3, 1e-6)
        np.testing.assert_allclose(xd[0].derivatives(), [a, 0.0, (1 - a) * g, 0.0, 0.0], rtol=1e-14)
        np.testing.assert_allclose(xd[1].derivatives(), [a, 0.0, (1 - a) * g, 0.0, 1.0], rtol=1e-14)
        assert xd[0].value() == pytest.approx(a * 0.1 + (1 - a) * g * u, rel=1e-14)
        # outputs carry the state's derivatives
        np.testing.assert_array_equal(outputs[0].derivatives(), np.eye(5)[0])
        np.testing.assert_array_equal(outputs[1].derivatives(), np.eye(5)[1])
    xd, _ = _autodiff_update(ad, [0.1, 0.2], 6.0 * FT_LB, 0.3, 0.0)
    assert xd[0].derivatives()[2] == 0.0
    assert xd[0].value() == pytest.approx(a * 0.1 + (1 - a) * g * PEAK, rel=1e-14)


def test_autodiff_with_ripple_matches_finite_differences_and_closed_form(design):
    """Full Jacobian of the update (ripple and cogging on, large to be visible) against central
    differences of the double system and against the differentiated closed form."""
    params = _params(design, ripple_fraction=0.01, cogging_fraction=0.004, ripple_peak=1e-3)
    system = InductionMotorDrive(params)
    ad = system.ToAutoDiffXd()
    a = math.exp(-params.period / params.time_constant)
    for point in ([0.2, 0.0, 1.5, 0.77, 0.0], [-0.4, 0.1, -2.0, 2.1, 1e-5]):
        xd, _ = _autodiff_update(ad, point[:2], *point[2:])
        jac = np.array([x.derivatives() for x in xd])
        np.testing.assert_allclose(jac, _finite_difference(system, point), rtol=1e-6, atol=1e-8)
        lagged = a * point[0] + (1 - a) * point[2]
        s, theta = math.copysign(1.0, lagged), point[3]
        rip = math.sin(64 * theta + params.ripple_phase)
        cog = math.sin(128 * theta + params.cogging_phase)
        d_lagged = 1 + s * (0.01 * rip + 0.004 * cog)
        d_theta = (1e-3 + 0.01 * abs(lagged)) * 64 * math.cos(64 * theta + params.ripple_phase) + 0.004 * abs(
            lagged
        ) * 128 * math.cos(128 * theta + params.cogging_phase)
        expected = [a * d_lagged, 0.0, (1 - a) * d_lagged, d_theta, 1.0]
        np.testing.assert_allclose(jac[1], expected, rtol=1e-12, atol=1e-15)
        assert xd[1].value() == pytest.approx(_step(system, system.CreateDefaultContext(), point[:2], *point[2:])[1])
