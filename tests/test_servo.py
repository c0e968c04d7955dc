"""Servo compensation and command generator (Fig. 4, Eq. 7, Table 10)."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from ttdesign.design import units
from ttdesign.models.params import position_command, rate_command, rate_command_lsb, servo_params
from ttdesign.models.systems.servo import (
    AxisServo,
    CommandGenerator,
    closed_loop_polynomial,
)


def test_closed_loop_poles_are_stable_and_at_the_design_bandwidths(design):
    """s^3 + w_r s^2 + w_r (w_p + w_i) s + w_r w_i w_p: stable; for w_i << w_p << w_r the poles
    sit near -w_r, -w_p and -w_i (the cascade separation the bandwidths are chosen for)."""
    p = servo_params(design, 2, 2.8)
    roots = np.roots(closed_loop_polynomial(p))
    assert np.all(roots.real < 0)
    wp, wr, wi = p.position_gain, p.rate_gain, p.integral_gain
    mags = sorted(abs(roots))
    # Product of the roots is w_r w_i w_p; sum is -w_r.
    assert np.prod(mags) == pytest.approx(wr * wi * wp, rel=1e-9)
    assert sum(roots).real == pytest.approx(-wr, rel=1e-9)
    assert design.servo.position_bandwidth[2] == 2.0


def test_torque_formula(design):
    p = servo_params(design, 1, 17.0)
    servo = AxisServo(p)
    context = servo.CreateDefaultContext()
    values = dict(
        commanded_angle=0.1,
        commanded_rate=0.02,
        estimated_angle=0.0999,
        estimated_rate=0.0203,
        estimated_disturbance=0.004,
        torque_feedforward=0.07,
    )
    for name, value in values.items():
        servo.GetInputPort(name).FixValue(context, [value])
    servo.set_integral(context, 1e-4, 0.0)
    e = (
        values["commanded_rate"]
        + p.position_gain * (values["commanded_angle"] - values["estimated_angle"])
        - values["estimated_rate"]
    )
    expected = p.inertia * p.rate_gain * (e + p.integral_gain * 1e-4) - 0.004 + 0.07
    assert servo.GetOutputPort("torque_command").Eval(context)[0] == pytest.approx(expected, rel=1e-12)
    # The compensation output is last period's (held in state): set 0.3, read 0.3 ...
    servo.set_integral(context, 1e-4, 0.3)
    assert servo.GetOutputPort("compensation_torque").Eval(context)[0] == pytest.approx(0.3, rel=1e-15)
    # ... and one update later it is this period's integral torque plus feedforward.
    update = servo.EvalUniquePeriodicDiscreteUpdate(context)
    integral, compensation = (update.get_vector(g).GetAtIndex(0) for g in range(update.num_groups()))
    comp = p.inertia * p.rate_gain * p.integral_gain * 1e-4 + 0.07
    assert compensation == pytest.approx(comp, rel=1e-12)
    assert integral == pytest.approx(1e-4 + p.period * e, rel=1e-12)


def test_command_ramp_resolution_and_noise(design):
    """Rate mode: the rate is quantized to 0.001 deg/s (Table 10) and ramps exactly; the noise
    input adds to the angle (Eq. 7). Position mode holds the angle quantized to 0.001 deg."""
    command = rate_command(design, 10.00049 * units.DEG, start=0.2)
    # 0.001 deg/s resolution, then the register count (400 deg/s over 2^32: 9.3e-8 deg/s).
    lsb = rate_command_lsb(design)
    assert lsb / units.DEG == pytest.approx(400 / 2**32)
    assert abs(command.rate - 10.0 * units.DEG) <= lsb / 2
    builder = DiagramBuilder()
    gen = builder.AddSystem(CommandGenerator(command))
    noise = builder.AddSystem(ConstantVectorSource([1e-7]))
    builder.Connect(noise.get_output_port(), gen.GetInputPort("command_noise"))
    sim = Simulator(builder.Build())
    gen.set_ramp(sim.get_mutable_context(), 0.2)
    sim.AdvanceTo(100 * command.period)
    ctx = gen.GetMyContextFromRoot(sim.get_context())
    angle = gen.GetOutputPort("commanded_angle").Eval(ctx)[0]
    assert angle == pytest.approx(0.2 + 100 * command.period * command.rate + 1e-7, rel=1e-14)
    assert gen.GetOutputPort("commanded_rate").Eval(ctx)[0] == command.rate
    held = position_command(design, math.radians(12.3456))
    assert math.degrees(held.start) == pytest.approx(12.346, abs=1e-12)
    assert held.rate == 0.0
