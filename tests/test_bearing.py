"""Bearings (paper: Bearings, Fig. 13-14, Table 6): magnetic-bearing hysteresis drag, suspension
dynamic stiffness and runout wobble; air-bearing viscous drag; AutoDiffXd support."""

import itertools
import math

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, Integrator, VectorLogSink

from ttdesign.design import load_design, units
from ttdesign.models.systems.bearing import (
    AirBearing,
    MagneticBearing,
    dynamic_stiffness,
    hysteresis_step,
    suspension_matrices,
    transmissibility,
    wobble_amplitude,
)
from ttdesign.models.variants import bearing_kind
from ttdesign.models.variants.bearings import air_bearing_params, magnetic_bearing_params

REV = 2.0 * math.pi
M_INNER = 200.0 * units.LB  # the weight the paper's inner-axis magnetic bearing supports


@pytest.fixture(scope="module")
def outer(design):
    return magnetic_bearing_params(design, 0, 400.0 * units.LB, np.random.default_rng(3))


@pytest.fixture(scope="module")
def inner(design):
    return magnetic_bearing_params(design, 2, M_INNER, np.random.default_rng(4))


def _advance(system, context):
    """Replace every discrete state group of ``context`` by its periodic update."""
    update = system.EvalUniquePeriodicDiscreteUpdate(context)
    for group in range(update.num_groups()):
        context.SetDiscreteState(group, update.get_vector(group).CopyToVector())


def _run(system, angles, rates=None):
    """Step ``system`` tick by tick through ``angles`` (rad); the held torque after each tick."""
    context = system.CreateDefaultContext()
    angle_in, rate_in = system.GetInputPort("true_angle"), system.GetInputPort("true_rate")
    out = system.GetOutputPort("drag_torque")
    rates = np.zeros(len(angles)) if rates is None else rates
    torques = np.empty(len(angles))
    for i, (theta, rate) in enumerate(zip(angles, rates, strict=True)):
        angle_in.FixValue(context, [theta])
        rate_in.FixValue(context, [rate])
        _advance(system, context)
        torques[i] = out.Eval(context)[0]
    return torques


def _play(angles, lin):
    """Independent play operator: the anchor is the angle clamped to within lin of the path."""
    anchor, out = 0.0, []
    for theta in angles:
        anchor = min(max(anchor, theta - lin), theta + lin)
        out.append(theta - anchor)
    return np.array(out)


def test_params_from_design(design, outer, inner):
    mb = design.bearing.variants["magnetic"]
    assert outer.running_torque == pytest.approx(0.8 * units.IN_LB, rel=1e-12)  # paper, outer axis
    assert outer.linear_range == pytest.approx(2 * 0.5e-3 / (8.0 * units.INCH), rel=1e-12)
    assert outer.hysteresis_slope == pytest.approx(outer.running_torque / outer.linear_range, rel=1e-15)
    assert outer.period == 1.0 / 1024.0
    assert inner.natural_frequency == pytest.approx(REV * 100.0, rel=1e-12)
    assert inner.integral_corner == pytest.approx(REV * 20.0, rel=1e-12)
    assert inner.damping_ratio == 0.25
    assert inner.runout == pytest.approx(0.05e-6, rel=1e-12)
    assert inner.span == mb.bearing_span[2]
    assert 0.0 <= inner.runout_phase < REV
    with pytest.raises(ValueError):
        magnetic_bearing_params(design, 3, 1.0, np.random.default_rng(0))
    with pytest.raises(ValueError):
        magnetic_bearing_params(design, 0, 0.0, np.random.default_rng(0))


def test_drag_linear_then_saturates_at_the_running_torque(outer):
    """Fig. 13: from rest at 0, slope -k_h up to theta_lin, then the constant running torque."""
    lin, t_run = outer.linear_range, outer.running_torque
    angles = np.linspace(0.0, 3.0 * lin, 61)[1:]
    torques = _run(MagneticBearing(outer), angles)
    expected = np.where(angles <= lin, -outer.hysteresis_slope * angles, -t_run)
    assert np.allclose(torques, expected, rtol=1e-12, atol=1e-15 * t_run)
    assert np.all(torques[angles > lin] == pytest.approx(-t_run, rel=1e-12))
    assert np.all(np.abs(torques) <= t_run * (1 + 1e-12))


@pytest.mark.parametrize("first", [-1.0, 1.0])
def test_reversal_of_twice_the_linear_range_swings_the_full_torque(outer, first):
    """Saturated going one way (torque -+T_run opposing motion); a reversal of 2 theta_lin takes
    the torque linearly (slope k_h) to the opposite running torque, and it stays there."""
    lin, t_run, k_h = outer.linear_range, outer.running_torque, outer.hysteresis_slope
    peak = first * 2.5 * lin
    out = np.linspace(0.0, peak, 41)[1:]
    back = peak - first * np.linspace(0.0, 3.0 * lin, 61)[1:]  # reversal distance 0 .. 3 lin
    torques = _run(MagneticBearing(outer), np.r_[out, back])
    assert torques[len(out) - 1] == pytest.approx(-first * t_run, rel=1e-12)
    swing = np.abs(back - peak)
    expected = np.where(swing <= 2 * lin, -first * t_run + first * k_h * swing, first * t_run)
    assert np.allclose(torques[len(out) :], expected, rtol=1e-12, atol=1e-12 * t_run)
    assert torques[len(out) + 39] == pytest.approx(first * t_run, rel=1e-12)  # swing exactly 2 lin


def test_drag_is_rate_independent_and_a_play_operator(outer):
    """The same angle path at two speeds (4x apart, with the true rate fed in): identical torques
    at the same angles, equal to an independent play operator."""
    lin = outer.linear_range
    corners = np.array([0.0, 3.0, -1.5, 0.4, -0.2, 2.2, 1.9, -4.0, 0.0]) * lin
    per_segment = 40
    slow = np.concatenate([np.linspace(a, b, per_segment + 1)[1:] for a, b in itertools.pairwise(corners)])
    fast = slow[3::4]  # every 4th slow sample: the same angles, at 4x the speed
    dt = outer.period
    slow_rates = np.gradient(slow, dt)
    fast_rates = np.gradient(fast, dt)
    system = MagneticBearing(outer)
    t_slow = _run(system, slow, slow_rates)
    t_fast = _run(system, fast, fast_rates)
    assert np.array_equal(t_fast, t_slow[3::4])
    # each segment corner is a sample of both runs, so the sampled play operators agree exactly
    expected = -outer.hysteresis_slope * _play(slow, lin)
    assert np.allclose(t_slow, expected, rtol=1e-12, atol=1e-12 * outer.running_torque)
    assert np.abs(t_slow).max() == pytest.approx(outer.running_torque, rel=1e-12)


def test_hysteresis_step_function(outer):
    lin, k_h = outer.linear_range, outer.hysteresis_slope
    assert hysteresis_step(0.0, 0.5 * lin, outer) == (0.0, pytest.approx(-0.5 * lin * k_h, rel=1e-14))
    anchor, torque = hysteresis_step(0.0, 5.0 * lin, outer)
    assert anchor == pytest.approx(4.0 * lin, rel=1e-14)
    assert torque == pytest.approx(-outer.running_torque, rel=1e-12)
    anchor, torque = hysteresis_step(1.0, 1.0 - 7.0 * lin, outer)
    assert anchor == pytest.approx(1.0 - 6.0 * lin, rel=1e-14)
    assert torque == pytest.approx(outer.running_torque, rel=1e-9)


def test_fig14_dynamic_stiffness_for_200_lb(inner):
    """Fig. 14 (inner axis, ~200 lb): minimum near 100 Hz and of order 0.1e6 lb/in, above 2e6
    lb/in below 1 Hz, mass line m w^2 at high frequency."""
    f = np.logspace(-3, 4, 7001)
    k_lbin = np.abs(dynamic_stiffness(f, inner)) / units.LB_PER_IN
    i = np.argmin(k_lbin)
    assert 100.0 / 1.5 < f[i] < 100.0 * 1.5
    assert 0.05e6 < k_lbin[i] < 0.2e6
    assert np.all(k_lbin[f < 1.0] > 2e6)
    assert inner.stiffness / units.LB_PER_IN == pytest.approx(0.2e6, rel=0.05)  # m w_n^2
    # |K| / (m w^2) -> 1: the other terms are bounded by (fn/f)^2 (1 + fi/f) + 2 zeta fn/f
    for fh in (1e3, 1e4, 1e5):
        ratio = abs(dynamic_stiffness(fh, inner)) / (inner.rotor_mass * (REV * fh) ** 2)
        r = 100.0 / fh
        bound = r**2 * (1 + 20.0 / fh) + 2 * 0.25 * r
        assert abs(ratio - 1.0) <= bound
    assert abs(ratio - 1.0) <= r**2  # to second order |ratio - 1| = r^2 (1 - 2 zeta^2)


def test_dynamic_stiffness_against_force_driven_state_space(inner):
    """Second method: K = F / X from the rotor and servo equations driven by a force."""
    m, c, k, ki = inner.rotor_mass, inner.damping, inner.stiffness, inner.integral_gain
    a = np.array([[0.0, 1.0, 0.0], [-k / m, -c / m, -ki / m], [1.0, 0.0, 0.0]])  # [x, x', int x]
    b = np.array([0.0, 1.0 / m, 0.0])
    f = np.array([0.05, 3.0, 20.0, 95.0, 400.0, 5e3])
    k_ss = [1.0 / np.linalg.solve(REV * 1j * fi * np.eye(3) - a, b)[0] for fi in f]
    assert np.allclose(dynamic_stiffness(f, inner), k_ss, rtol=1e-9)
    assert dynamic_stiffness(0.0, inner) == complex(math.inf, 0.0)


def test_transmissibility_realisation(inner):
    """The discretised realisation has C (sI - A)^-1 B = T(s); T(0) = 1, T -> c/(m s)."""
    a, b, c = suspension_matrices(inner)
    f = np.array([0.0, 0.3, 10.0, 100.0, 250.0, 3e3])
    t_ss = [c @ np.linalg.solve(REV * 1j * fi * np.eye(3) - a, b) for fi in f]
    assert np.allclose(transmissibility(f, inner), t_ss, rtol=1e-9, atol=0)
    assert transmissibility(0.0, inner) == 1.0
    # next term relative to c/m: (w_n / w) (1 - 4 zeta^2) / (2 zeta) = 1.5e-4 at 1 MHz
    fh = 1e6
    high = transmissibility(fh, inner) * (REV * 1j * fh)
    assert high == pytest.approx(inner.damping / inner.rotor_mass, rel=2e-4)


def _zoh_amplitude(rate, params, lines=20000):
    """|x_n| / r0 of the sampled steady state for a held (ZOH) sinusoidal runout, by a second
    method: the held sinusoid's spectral lines w + k w_s (weights g_k) through T, sampled."""
    dt = params.period
    k = np.arange(-lines, lines + 1)
    omega = rate + k * REV / dt
    g = (1.0 - np.exp(-1j * omega * dt)) / (1j * omega * dt)
    return abs(np.sum(transmissibility(omega / REV, params) * g))


def _simulate_wobble(system, rate, duration):
    builder = DiagramBuilder()
    bearing = builder.AddSystem(system)
    speed = builder.AddSystem(ConstantVectorSource([rate]))
    angle = builder.AddSystem(Integrator(1))
    builder.Connect(speed.get_output_port(), angle.get_input_port())
    builder.Connect(angle.get_output_port(), bearing.GetInputPort("true_angle"))
    builder.Connect(speed.get_output_port(), bearing.GetInputPort("true_rate"))
    log = builder.AddSystem(VectorLogSink(1, system.params.period))
    builder.Connect(bearing.GetOutputPort("wobble"), log.get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(duration)
    data = log.FindLog(simulator.get_context())
    return data.sample_times(), data.data()[0]


@pytest.mark.parametrize("rev_per_s", [1.0, 30.0])
def test_simulated_wobble_matches_closed_form(inner, rev_per_s):
    """Steady once-per-rev wobble under theta = w t: sampled amplitude equals the held-runout
    spectral sum (tight), and the continuous closed form within the ZOH bound: the fundamental's
    sinc(w dt/2) loss plus the aliased lines' |T| |g_k|."""
    rate = REV * rev_per_s
    times, wobble = _simulate_wobble(MagneticBearing(inner), rate, 1.25)
    steady = times >= 0.25  # the slowest suspension pole decays at 90 1/s: e^-22 by then
    basis = np.c_[np.sin(rate * times[steady]), np.cos(rate * times[steady])]
    coef, *_ = np.linalg.lstsq(basis, wobble[steady], rcond=None)
    assert np.abs(basis @ coef - wobble[steady]).max() < 1e-8 * np.abs(coef).max()  # pure sinusoid
    amplitude = math.hypot(*coef)
    scale = 2.0 * inner.runout / inner.span
    # lines beyond +-20000 w_s fall off as 1/k^2: under 2e-7 of the sum at 30 rev/s
    assert amplitude == pytest.approx(scale * _zoh_amplitude(rate, inner), rel=1e-6)
    closed = wobble_amplitude(rate, inner)
    dt = inner.period
    half = rate * dt / 2
    k = np.r_[np.arange(-20000, 0), np.arange(1, 20001)]
    omega = rate + k * REV / dt
    aliased = np.sum(np.abs(transmissibility(omega / REV, inner)) * abs(math.sin(half)) / np.abs(omega * dt / 2))
    # triangle inequality over the same lines (the tail past +-20000 lines adds ~1.4e-7 relative)
    bound = closed * (1.0 - math.sin(half) / half) + scale * aliased
    assert abs(amplitude - closed) <= bound
    assert bound < 0.01 * closed  # the 1024 Hz sampling resolves these rates


def test_wobble_amplitude_closed_form(inner):
    """Paper: runout is the main wobble source; at low speed the rotor follows it (T = 1)."""
    static = 2.0 * inner.runout / inner.span
    assert wobble_amplitude(0.0, inner) == pytest.approx(static, rel=1e-12)
    assert wobble_amplitude(-REV, inner) == wobble_amplitude(REV, inner)
    # 0.05 um over the inner 20 in span: the 0.04 arcsec upper end of Table 6's wobble
    assert static / units.ARCSEC == pytest.approx(0.04, rel=0.02)
    rates = REV * np.array([0.1, 10.0, 80.0])
    assert np.allclose(wobble_amplitude(rates, inner), static * np.abs(transmissibility(rates / REV, inner)))


def test_static_runout_is_followed(inner):
    """At rest the integral action puts the rotor on the ring: wobble 2 r(theta) / span."""
    theta = 0.7
    system = MagneticBearing(inner)
    context = system.CreateDefaultContext()
    system.GetInputPort("true_angle").FixValue(context, [theta])
    system.GetInputPort("true_rate").FixValue(context, [0.0])
    for _ in range(1024):
        _advance(system, context)
    expected = 2.0 * inner.runout * math.sin(theta + inner.runout_phase) / inner.span
    assert system.GetOutputPort("wobble").Eval(context)[0] == pytest.approx(expected, rel=1e-9)


def _ports(system):
    ins = [(system.get_input_port(i).get_name(), system.get_input_port(i).size()) for i in range(2)]
    outs = [(system.get_output_port(i).get_name(), system.get_output_port(i).size()) for i in range(2)]
    return system.num_input_ports(), system.num_output_ports(), ins, outs


def test_ports_and_state(design, outer):
    expected = (2, 2, [("true_angle", 1), ("true_rate", 1)], [("drag_torque", 1), ("wobble", 1)])
    magnetic = MagneticBearing(outer)
    air = AirBearing(air_bearing_params(design, 0))
    for system in (magnetic, air):
        assert _ports(system) == expected
        for i in range(2):
            for j in range(2):
                assert not system.HasDirectFeedthrough(i, j)
    # magnetic: group 0 [anchor, drag_torque, x, xdot, x_integral], mirrors [drag_torque] and [wobble]
    context = magnetic.CreateDefaultContext()
    assert context.num_discrete_state_groups() == 3
    assert [context.get_discrete_state(g).size() for g in range(3)] == [5, 1, 1]
    air_context = air.CreateDefaultContext()
    assert air_context.num_discrete_state_groups() == 1
    assert air_context.get_discrete_state_vector().size() == 1
    # set_state sets the 5-vector and the mirrors; an update writes the mirrors from group 0
    state = [0.1 * outer.linear_range, -0.1 * outer.running_torque, 2e-8, -1e-7, 3e-10]
    magnetic.set_state(context, state)
    assert list(context.get_discrete_state(0).CopyToVector()) == state
    assert context.get_discrete_state(1)[0] == state[1]
    assert context.get_discrete_state(2)[0] == pytest.approx(2.0 * state[2] / outer.span, rel=1e-15)
    magnetic.GetInputPort("true_angle").FixValue(context, [0.9 * outer.linear_range])
    magnetic.GetInputPort("true_rate").FixValue(context, [0.0])
    update = magnetic.EvalUniquePeriodicDiscreteUpdate(context)
    assert update.num_groups() == 3
    new = update.get_vector(0).CopyToVector()
    assert update.get_vector(1)[0] == new[1]
    assert update.get_vector(2)[0] == pytest.approx(2.0 * new[2] / outer.span, rel=1e-15)
    _advance(magnetic, context)
    assert magnetic.GetOutputPort("drag_torque").Eval(context)[0] == new[1]
    assert magnetic.GetOutputPort("wobble").Eval(context)[0] == update.get_vector(2)[0]
    assert magnetic.GetUniquePeriodicDiscreteUpdateAttribute().period_sec() == design.simulation.servo_period
    assert air.GetUniquePeriodicDiscreteUpdateAttribute().offset_sec() == 0.0


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_air_bearing_viscous_drag_and_fixed_wobble(design, axis):
    params = air_bearing_params(design, axis)
    assert params.stiffness == pytest.approx(10e6 * units.LB_PER_IN, rel=1e-12)
    system = AirBearing(params)
    context = system.CreateDefaultContext()
    system.GetInputPort("true_angle").FixValue(context, [0.3])
    drag = system.GetOutputPort("drag_torque")
    for rate in (0.0, 1e-4, -0.02, 3.0, -200.0 * units.DEG):
        system.GetInputPort("true_rate").FixValue(context, [rate])
        context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context).value())
        assert drag.Eval(context)[0] == -(0.1 * units.IN_LB) * rate
    system.GetInputPort("true_rate").FixValue(context, [5.0])  # held until the next tick
    assert drag.Eval(context)[0] == -(0.1 * units.IN_LB) * (-200.0 * units.DEG)
    assert system.GetOutputPort("wobble").Eval(context)[0] == pytest.approx(0.5 * units.ARCSEC, rel=1e-12)


def _autodiff_update(system, theta, rate):
    ad = system.ToAutoDiffXd()
    context = ad.CreateDefaultContext()
    ad.GetInputPort("true_angle").FixValue(context, [AutoDiffXd(theta, [1.0, 0.0])])
    ad.GetInputPort("true_rate").FixValue(context, [AutoDiffXd(rate, [0.0, 1.0])])
    return ad, context, ad.EvalUniquePeriodicDiscreteUpdate(context).get_vector(0).CopyToVector()


def _double_update(system, theta, rate):
    context = system.CreateDefaultContext()
    system.GetInputPort("true_angle").FixValue(context, [theta])
    system.GetInputPort("true_rate").FixValue(context, [rate])
    return system.EvalUniquePeriodicDiscreteUpdate(context).get_vector(0).CopyToVector()


def test_magnetic_bearing_autodiff(inner):
    system = MagneticBearing(inner)
    lin, k_h = inner.linear_range, inner.hysteresis_slope
    _, _, linear = _autodiff_update(system, 0.4 * lin, 1.0)
    assert linear[1].value() == pytest.approx(-0.4 * lin * k_h, rel=1e-12)
    assert linear[1].derivatives() == pytest.approx([-k_h, 0.0], rel=1e-12)
    ad, context, saturated = _autodiff_update(system, 3.0 * lin, 1.0)
    assert saturated[1].value() == pytest.approx(-inner.running_torque, rel=1e-12)
    assert np.array_equal(saturated[1].derivatives(), [0.0, 0.0])
    # suspension position after one tick against a central finite difference of the double system
    theta, h = 0.3, 1e-6
    _, _, update = _autodiff_update(system, theta, 1.0)
    fd = (_double_update(system, theta + h, 1.0) - _double_update(system, theta - h, 1.0)) / (2 * h)
    for i in (2, 3, 4):
        assert update[i].derivatives()[0] == pytest.approx(fd[i], rel=1e-6)
        assert update[i].derivatives()[1] == 0.0
    ad.set_state(context, np.array([AutoDiffXd(v.value()) for v in saturated]))
    assert ad.GetOutputPort("drag_torque").Eval(context)[0].value() == pytest.approx(-inner.running_torque)


def test_air_bearing_autodiff(design):
    params = air_bearing_params(design, 1)
    ad, context, update = _autodiff_update(AirBearing(params), 0.2, 0.7)
    assert update[0].value() == -params.viscous * 0.7
    assert update[0].derivatives() == pytest.approx([0.0, -params.viscous], rel=1e-15)
    assert ad.GetOutputPort("wobble").Eval(context)[0].value() == params.wobble


def test_make_bearing_follows_the_design_type(design):
    rng = np.random.default_rng(0)
    assert design.bearing.type == "magnetic"
    kind = bearing_kind(design)
    assert isinstance(kind.system(kind.params(design, 2, M_INNER, rng)), MagneticBearing)
    air = load_design(overrides=["bearing.type=air"])
    kind = bearing_kind(air)
    assert isinstance(kind.system(kind.params(air, 2, M_INNER, rng)), AirBearing)
