"""Slip-ring and roll-ring friction (paper, signal transmission): discrete LuGre model."""

import dataclasses
import math

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, Integrator
from scipy.integrate import solve_ivp

from ttdesign.design import units
from ttdesign.models.params import check_ring_rate, ring_params
from ttdesign.models.systems.transmission import SignalTransmission, steady_friction

A, DPS, OZ = units.ARCSEC, units.DEG, units.IN_OZ
RPM = 2.0 * math.pi / 60.0


def with_lines(design, lines):
    st = dataclasses.replace(design.signal_transmission, lines=lines)
    return dataclasses.replace(design, signal_transmission=st)


def advance(system, context):
    """Replace every discrete state group of ``context`` by its periodic update."""
    update = system.EvalUniquePeriodicDiscreteUpdate(context)
    for group in range(update.num_groups()):
        context.SetDiscreteState(group, update.get_vector(group).CopyToVector())


def run(system, context, rate, ticks):
    """Apply ``ticks`` discrete updates with the axis turning at a constant ``rate`` (rad/s): from
    the context's last angle a0 the k-th tick samples the angle a0 + k rate T. Return the held
    torque (N m)."""
    angle_in = system.GetInputPort("true_angle")
    start = context.get_discrete_state(0).GetAtIndex(2)
    for k in range(1, ticks + 1):
        angle_in.FixValue(context, [start + k * rate * system.params.period])
        advance(system, context)
    return system.GetOutputPort("friction_torque").Eval(context)[0]


def g_closed(v, start, run_, vs):
    return run_ + (start - run_) * math.exp(-((v / vs) ** 2))


def test_params_from_design(design):
    """Paper defaults per 100 lines: slip rings 40 in-oz starting, 20 running; roll rings 1 and 1
    (no breakaway peak), rated 100 rpm; sigma0 = starting torque / presliding displacement."""
    assert design.signal_transmission.lines == 100
    slip = ring_params(design, "slip_rings")
    roll = ring_params(design)  # the default design's type
    assert roll.name == design.signal_transmission.type == "roll_rings"
    assert slip.starting_torque == pytest.approx(40 * OZ, rel=1e-12)
    assert slip.running_torque == pytest.approx(20 * OZ, rel=1e-12)
    assert roll.starting_torque == pytest.approx(1 * OZ, rel=1e-12)
    assert roll.running_torque == pytest.approx(1 * OZ, rel=1e-12)
    assert roll.max_rate == pytest.approx(100 * RPM, rel=1e-12)
    assert slip.stiffness == pytest.approx(40 * OZ / (1.0 * A), rel=1e-12)  # 1 arcsec presliding
    assert slip.period == design.simulation.servo_period == 1 / 1024
    with pytest.raises(ValueError, match="ring type"):
        ring_params(design, "brushes")


def test_ports_state_and_event(design):
    p = ring_params(design, "slip_rings")
    system = SignalTransmission(p)
    assert system.num_input_ports() == 1 and system.num_output_ports() == 1
    assert system.get_input_port(0).get_name() == "true_angle"
    assert system.GetInputPort("true_angle").size() == 1
    assert not system.HasInputPort("true_rate")
    assert system.GetOutputPort("friction_torque").size() == 1
    context = system.CreateDefaultContext()
    assert context.num_continuous_states() == 0
    # group 0 [z, friction_torque, previous_angle]; group 1 [friction_torque] mirrors it
    assert context.num_discrete_state_groups() == 2
    assert [context.get_discrete_state(g).size() for g in range(2)] == [3, 1]
    attr = system.GetUniquePeriodicDiscreteUpdateAttribute()
    assert attr.period_sec() == design.simulation.servo_period and attr.offset_sec() == 0.0
    assert not system.HasDirectFeedthrough(0, 0)  # held output, from state only
    # set_deflection sets z, the torque -sigma0 z, the last angle and the mirror
    z0 = 0.3 * A
    system.set_deflection(context, z0, 1.25)
    state = context.get_discrete_state(0).CopyToVector()
    assert list(state) == [z0, -p.stiffness * z0, 1.25]
    assert context.get_discrete_state(1)[0] == state[1]
    assert system.GetOutputPort("friction_torque").Eval(context)[0] == state[1]
    # an update records the sampled angle and writes the mirror from group 0's torque
    system.GetInputPort("true_angle").FixValue(context, [1.25 + 0.2 * A])
    update = system.EvalUniquePeriodicDiscreteUpdate(context)
    assert update.num_groups() == 2
    z, torque, angle = update.get_vector(0).CopyToVector()
    assert angle == 1.25 + 0.2 * A and torque == -p.stiffness * z and z != z0
    assert update.get_vector(1)[0] == torque
    advance(system, context)
    assert system.GetOutputPort("friction_torque").Eval(context)[0] == torque


def test_steady_friction_stribeck_curve(design):
    """g(v_s) = T_run + (T_start - T_run)/e; opposite in sign to the rate; zero at rest."""
    p = ring_params(design, "slip_rings")
    vs = p.stribeck_velocity
    assert steady_friction(vs, p) == pytest.approx(-(20 + 20 / math.e) * OZ, rel=1e-12)
    assert steady_friction(-vs, p) == pytest.approx((20 + 20 / math.e) * OZ, rel=1e-12)
    assert steady_friction(0.0, p) == 0.0
    rates = np.array([-100 * vs, -1e-3 * vs, 1e-3 * vs, 100 * vs])
    expected = np.array([20.0, 40.0, -40.0, -20.0]) * OZ
    assert np.allclose(steady_friction(rates, p), expected, rtol=1e-5, atol=0.0)


@pytest.mark.parametrize(("kind", "running_inoz"), [("slip_rings", 20.0), ("roll_rings", 1.0)])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_fast_sliding_gives_running_torque(design, kind, running_inoz, sign):
    """Far above the Stribeck velocity (10 deg/s = 1000 v_s) the torque is -T_run sign(v)."""
    system = SignalTransmission(ring_params(design, kind))
    context = system.CreateDefaultContext()
    torque = run(system, context, sign * 10 * DPS, 20)
    assert torque == pytest.approx(-sign * running_inoz * OZ, rel=1e-9)


def test_slow_sliding_approaches_starting_torque(design):
    """At the paper's 0.001 deg/s (0.1 v_s) slip rings slide near their 40 in-oz breakaway
    torque, twice the running torque; roll rings stay at 1 in-oz. After n ticks from rest the
    deflection is z_ss (1 - exp(-n |v| T / z_ss)) (constant-rate LuGre solution)."""
    v = 0.001 * DPS
    ticks = 8 * 1024
    for kind, start_inoz in (("slip_rings", 40.0), ("roll_rings", 1.0)):
        p = ring_params(design, kind)
        system = SignalTransmission(p)
        torque = run(system, system.CreateDefaultContext(), v, ticks)
        g = g_closed(v, p.starting_torque, p.running_torque, p.stribeck_velocity)
        z_ss = g / p.stiffness
        closed = -p.stiffness * z_ss * (1 - math.exp(-ticks * v * p.period / z_ss))
        assert torque == pytest.approx(closed, rel=1e-9)
        assert torque == pytest.approx(-start_inoz * OZ, rel=0.01)
    assert abs(steady_friction(v, ring_params(design, "slip_rings"))) > 1.9 * 20 * OZ


def test_presliding_is_a_spring(design):
    """Small displacement x from rest: torque = -sigma0 z_ss (1 - exp(-x / z_ss)), which lies
    between -sigma0 x (1 - x / (2 z_ss)) and -sigma0 x: a spring of stiffness sigma0."""
    p = ring_params(design, "slip_rings")
    system = SignalTransmission(p)
    for v in (1e-4 * DPS, -3e-4 * DPS):
        context = system.CreateDefaultContext()
        ticks = 10
        x = v * ticks * p.period  # a few milliarcsec
        z_ss = g_closed(v, p.starting_torque, p.running_torque, p.stribeck_velocity) / p.stiffness
        torque = run(system, context, v, ticks)
        closed = -p.stiffness * math.copysign(z_ss, v) * (1 - math.exp(-abs(x) / z_ss))
        assert torque == pytest.approx(closed, rel=1e-12)
        ratio = torque / (-p.stiffness * x)
        assert 1 - abs(x) / (2 * z_ss) <= ratio <= 1.0
        assert abs(x) < 0.02 * A and ratio > 0.99


@pytest.mark.parametrize(
    ("z0_arcsec", "v_dps"),
    [(0.0, 1e-4), (0.0, 0.1), (0.3, -0.05), (-0.8, 0.02), (2.0, 0.1), (-1.5, -0.3), (0.5, 0.003)],
)
def test_exact_update_matches_ode(design, z0_arcsec, v_dps):
    """One tick equals a fine numerical integration of the LuGre ODE over one period."""
    p = ring_params(design, "slip_rings")
    system = SignalTransmission(p)
    context = system.CreateDefaultContext()
    z0, v = z0_arcsec * A, v_dps * DPS
    system.set_deflection(context, z0, 0.0)
    torque = run(system, context, v, 1)
    g = g_closed(v, p.starting_torque, p.running_torque, p.stribeck_velocity)
    sol = solve_ivp(
        lambda t, z: v - p.stiffness * abs(v) * z / g,
        (0.0, p.period),
        [z0],
        method="DOP853",
        rtol=1e-12,
        atol=1e-22,
    )
    assert sol.success
    expected = -p.stiffness * sol.y[0, -1]
    assert torque == pytest.approx(expected, rel=1e-9, abs=1e-12 * p.starting_torque)
    state = context.get_discrete_state(0).CopyToVector()
    assert state[1] == pytest.approx(-p.stiffness * state[0], rel=1e-15)
    assert state[2] == v * p.period  # the angle sampled at the tick
    assert context.get_discrete_state(1)[0] == state[1]


def test_rest_keeps_deflection(design):
    """At v = 0 the bristles hold their deflection: the static torque stays."""
    p = ring_params(design, "slip_rings")
    system = SignalTransmission(p)
    context = system.CreateDefaultContext()
    system.set_deflection(context, 0.5 * A, 0.7)
    assert run(system, context, 0.0, 5) == pytest.approx(-p.stiffness * 0.5 * A, rel=1e-15)


def test_torque_scales_with_lines(design):
    """Twice the lines, twice the running and sliding torque; same presliding deflection."""
    v = 0.002 * DPS
    results = {}
    for lines in (50, 100, 200):
        p = ring_params(with_lines(design, lines), "slip_rings")
        assert p.running_torque == pytest.approx(20 * OZ * lines / 100, rel=1e-12)
        system = SignalTransmission(p)
        context = system.CreateDefaultContext()
        fast = run(system, context, 10 * DPS, 5)
        slow = run(system, system.CreateDefaultContext(), v, 300)
        results[lines] = (fast, slow, context.get_discrete_state(0)[0])
    for lines in (50, 200):
        k = lines / 100
        assert results[lines][0] == pytest.approx(k * results[100][0], rel=1e-12)
        assert results[lines][1] == pytest.approx(k * results[100][1], rel=1e-12)
        assert results[lines][2] == pytest.approx(results[100][2], rel=1e-12)
    assert results[200][0] == pytest.approx(-40 * OZ, rel=1e-9)


def test_check_rate(design):
    """Roll rings are rated 100 rpm: 101 rpm (606 deg/s) is rejected, 200 deg/s accepted."""
    roll = ring_params(design, "roll_rings")
    for rate in (101 * RPM, -101 * RPM):
        with pytest.raises(ValueError, match=r"roll rings.*606 deg/s.*600 deg/s.*100 rpm"):
            check_ring_rate(rate, roll)
    check_ring_rate(200 * DPS, roll)
    check_ring_rate(-200 * DPS, roll)
    check_ring_rate(101 * RPM, ring_params(design, "slip_rings"))  # 1000 rpm rated


def test_simulator_holds_running_torque(design):
    """In a Diagram under a Simulator, a constant 1 deg/s (the angle ramp integrated from it) gives
    -20 in-oz (slip rings)."""
    builder = DiagramBuilder()
    rings = builder.AddSystem(SignalTransmission(ring_params(design, "slip_rings")))
    source = builder.AddSystem(ConstantVectorSource([1.0 * DPS]))
    angle = builder.AddSystem(Integrator(1))
    builder.Connect(source.get_output_port(), angle.get_input_port())
    builder.Connect(angle.get_output_port(), rings.GetInputPort("true_angle"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(0.05)
    ctx = rings.GetMyContextFromRoot(simulator.get_context())
    assert rings.GetOutputPort("friction_torque").Eval(ctx)[0] == pytest.approx(-20 * OZ, rel=1e-9)


def _ad_update(ad_system, z, v):
    """Updated torque (AutoDiffXd) for z and v each carrying a unit derivative [dz, dv]: the last
    angle is 0 and the tick samples the angle v T, which carries the derivative dv T."""
    context = ad_system.CreateDefaultContext()
    zz = AutoDiffXd(z, np.array([1.0, 0.0]))
    ad_system.set_deflection(context, zz, AutoDiffXd(0.0, np.zeros(2)))
    period = ad_system.params.period
    angle = AutoDiffXd(v * period, np.array([0.0, period]))
    ad_system.GetInputPort("true_angle").FixValue(context, np.array([angle]))
    return ad_system.EvalUniquePeriodicDiscreteUpdate(context).get_vector(0).GetAtIndex(1)


def _double_update(system, z, v):
    """Updated torque (N m) from deflection z and last angle 0 after one period at rate v."""
    context = system.CreateDefaultContext()
    system.set_deflection(context, z, 0.0)
    system.GetInputPort("true_angle").FixValue(context, [v * system.params.period])
    return system.EvalUniquePeriodicDiscreteUpdate(context).get_vector(0).GetAtIndex(1)


@pytest.mark.parametrize(("z_arcsec", "v_dps"), [(0.2, 0.05), (-0.4, -0.02), (0.1, 0.005)])
def test_autodiff_derivatives_match_finite_differences(design, z_arcsec, v_dps):
    p = ring_params(design, "slip_rings")
    system = SignalTransmission(p)
    ad = system.ToAutoDiffXd()
    z, v = z_arcsec * A, v_dps * DPS
    torque = _ad_update(ad, z, v)
    assert torque.value() == pytest.approx(_double_update(system, z, v), rel=1e-14)
    hv, hz = 1e-4 * abs(v), 1e-4 * A
    dv = (_double_update(system, z, v + hv) - _double_update(system, z, v - hv)) / (2 * hv)
    dz = (_double_update(system, z + hz, v) - _double_update(system, z - hz, v)) / (2 * hz)
    assert torque.derivatives()[1] == pytest.approx(dv, rel=1e-6)
    assert torque.derivatives()[0] == pytest.approx(dz, rel=1e-6)


def test_autodiff_at_rest_is_the_presliding_spring(design):
    """Linearized at rest (z = 0, v = 0) one tick gives d torque / dv = -sigma0 T (the symmetric
    finite difference agrees) and d torque / dz = -sigma0."""
    p = ring_params(design, "slip_rings")
    system = SignalTransmission(p)
    torque = _ad_update(system.ToAutoDiffXd(), 0.0, 0.0)
    assert torque.value() == 0.0
    h = 1e-6 * DPS
    fd = (_double_update(system, 0.0, h) - _double_update(system, 0.0, -h)) / (2 * h)
    assert torque.derivatives()[1] == pytest.approx(-p.stiffness * p.period, rel=1e-12)
    assert fd == pytest.approx(-p.stiffness * p.period, rel=1e-5)
    assert torque.derivatives()[0] == pytest.approx(-p.stiffness, rel=1e-15)


def test_no_lines_no_friction(design):
    """Zero lines: no torque at any rate, with either scalar type."""
    p = ring_params(with_lines(design, 0), "slip_rings")
    assert p.starting_torque == p.running_torque == p.stiffness == 0.0
    system = SignalTransmission(p)
    assert run(system, system.CreateDefaultContext(), 1e-3 * DPS, 3) == 0.0
    assert _ad_update(system.ToAutoDiffXd(), 0.0, 1e-3 * DPS).value() == 0.0
