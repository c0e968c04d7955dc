"""Every component's fast form (C++ Drake systems, what simulation runs) against its reference
form (the TemplateSystem that linearization differentiates) at random states and inputs, and
the whole fast Diagram against the reference Diagram.

The two forms compute the same function; they may differ only in the order of floating-point
sums, so each update is compared to 1e-12 of its scale (a few ulps of the state's magnitude).
Whole trajectories drift apart by roundoff accumulated in the loop's integrators; they are
compared to 1e-10 of the range for the gimbal state and 1e-8 for the other signals: orders of
magnitude below the 1e-6 (ppm) scale of every statistic the simulation feeds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ttdesign.analysis.simulate import rate_commands, simulate
from ttdesign.design import load_design, units
from ttdesign.models.diagram import subsystem_names
from ttdesign.models.fast_diagram import simulation_table
from ttdesign.models.params import (
    air_bearing_params,
    drive_budget_params,
    drive_params,
    encoder_params,
    inductosyn_params,
    magnetic_bearing_params,
    rate_command,
    ring_params,
    table_model,
)
from ttdesign.models.systems.bearing import AirBearing, MagneticBearing
from ttdesign.models.systems.encoder import OpticalEncoder
from ttdesign.models.systems.estimator import AxisEstimator
from ttdesign.models.systems.fast import (
    FastAirBearing,
    FastCommand,
    FastDrive,
    FastEstimator,
    FastMagneticBearing,
    FastNoise,
    FastRings,
    FastServo,
    FastUnbalance,
    fast_sensor,
)
from ttdesign.models.systems.inductosyn import Inductosyn
from ttdesign.models.systems.motor import InductionMotorDrive
from ttdesign.models.systems.noise import NoiseParams, noise_samples
from ttdesign.models.systems.servo import AxisServo, CommandGenerator
from ttdesign.models.systems.transmission import SignalTransmission
from ttdesign.models.systems.unbalance import UnbalanceCompensation

SAMPLES = 30


def _reference(system, inputs: dict, state) -> np.ndarray:
    """Discrete update (every group) and outputs of a reference leaf at fixed inputs."""
    context = system.CreateDefaultContext()
    for name, value in inputs.items():
        system.GetInputPort(name).FixValue(context, [value])
    if state is not None:
        context.get_mutable_discrete_state(0).SetFromVector(state)
    out = []
    if context.num_discrete_state_groups():
        out += list(system.EvalUniquePeriodicDiscreteUpdate(context).get_vector(0).CopyToVector())
    for i in range(system.num_output_ports()):
        out += list(system.get_output_port(i).Eval(context))
    return np.array(out)


def _fast(form, inputs: dict, state) -> np.ndarray:
    """The same of a fast form: its input vector laid out by ``form.inputs``."""
    system = form.system
    context = system.CreateDefaultContext()
    vector = []
    for name, size in form.inputs:
        value = inputs.get(name, 0.0)
        vector += list(np.broadcast_to(value, (size,)))
    system.get_input_port().FixValue(context, vector)
    if state is not None:
        context.get_mutable_discrete_state(0).SetFromVector(state)
    out = []
    if context.num_discrete_state_groups():
        out += list(system.EvalUniquePeriodicDiscreteUpdate(context).get_vector(0).CopyToVector())
    out += list(system.get_output_port().Eval(context))
    return np.array(out)


def _close(fast, reference, label):
    scale = max(float(np.abs(reference).max()), 1e-300)
    np.testing.assert_allclose(fast, reference, rtol=0, atol=1e-12 * scale, err_msg=label)


_OVERRIDES = ["simulation.disturbances=components", "motor.type=induction_laminated_copper"]


def _components_design():
    return load_design(overrides=_OVERRIDES)


@pytest.mark.parametrize("view", ["components", "budget", "compensated"])
def test_drive(view):
    design = _components_design()
    if view == "compensated":
        # The ripple-compensation table's residual must scale the fast form's harmonics too.
        design = load_design(overrides=[*_OVERRIDES, "motor.ripple_compensation_residual=0.3"])
    params = drive_budget_params(design, 0.7) if view == "budget" else drive_params(design, np.random.default_rng(3))
    reference, fast = InductionMotorDrive(params), FastDrive(params)
    rng = np.random.default_rng(1)
    peak = params.peak_torque
    for _ in range(SAMPLES):
        u = {
            "torque_command": rng.uniform(-1.5, 1.5) * peak,
            "true_angle": rng.uniform(-10, 10),
            "torque_noise": rng.normal(0, 1e-4),
        }
        x = [rng.uniform(-1, 1) * peak, rng.uniform(-1, 1) * peak]
        ref = _reference(reference, u, x)  # [lagged+, axis+, axis_out, modelled_out] (outputs from x)
        _close(_fast(fast, u, x), np.r_[ref[:2], x[1], x[0]], f"drive {view}")


def test_magnetic_bearing():
    design = load_design(overrides=["bearing.type=magnetic"])
    params = magnetic_bearing_params(design, 2, 90.0, np.random.default_rng(2))
    reference, fast = MagneticBearing(params), FastMagneticBearing(params)
    rng = np.random.default_rng(4)
    for _ in range(SAMPLES):
        theta = rng.uniform(-10, 10)
        # inside and beyond the linear range of the play element
        x = [
            theta - rng.uniform(-3, 3) * params.linear_range,
            rng.normal(),
            rng.normal(0, 1e-7),
            rng.normal(0, 1e-6),
            0.0,
        ]
        u = {"true_angle": theta, "true_rate": rng.normal()}
        ref = _reference(reference, u, x)[:5]
        expected = np.r_[ref, x[1], 2.0 / params.span * x[2]]
        _close(_fast(fast, u, x), expected, "magnetic bearing")


def test_air_bearing():
    params = air_bearing_params(load_design(overrides=["bearing.type=air"]), 1)
    reference, fast = AirBearing(params), FastAirBearing(params)
    rng = np.random.default_rng(5)
    for _ in range(SAMPLES):
        u = {"true_angle": rng.uniform(-10, 10), "true_rate": rng.normal()}
        x = [rng.normal()]
        ref = _reference(reference, u, x)  # [drag+, drag_out, wobble]
        _close(_fast(fast, u, x), np.r_[ref[0], x[0], params.wobble], "air bearing")


@pytest.mark.parametrize("kind", ["slip_rings", "roll_rings"])
def test_rings(kind):
    params = ring_params(load_design(), kind, inertia=3.0)
    reference, fast = SignalTransmission(params), FastRings(params)
    rng = np.random.default_rng(6)
    for k in range(SAMPLES):
        previous = rng.uniform(-1e-3, 1e-3)
        angle = previous if k % 5 == 0 else rng.uniform(-1e-3, 1e-3)  # sticking: no displacement
        x = [rng.normal(0, 2e-5), 0.0, previous]
        ref = _reference(reference, {"true_angle": angle}, x)[:3]
        _close(_fast(fast, {"true_angle": angle}, x), np.r_[ref, x[1]], kind)


@pytest.mark.parametrize("kind", ["inductosyn", "encoder"])
def test_sensor(kind):
    rng = np.random.default_rng(7)
    if kind == "inductosyn":
        params = inductosyn_params(_components_design(), rng)
        reference = Inductosyn(params)
    else:
        params = encoder_params(load_design(overrides=["sensor.optical_encoder.heads=4"]), rng)
        reference = OpticalEncoder(params)
    fast = fast_sensor(params)
    step = params.resolution
    for _ in range(SAMPLES):
        u = {"true_angle": rng.uniform(-10, 10), "sensor_noise": rng.normal(0, 5e-8)}
        ref, out = _reference(reference, u, None), _fast(fast, u, None)
        # Rounding to a count: the sums' order may differ by an ulp; no sample sits that near
        # a rounding boundary at these random angles, so the counts agree exactly.
        assert out[0] == pytest.approx(ref[0], abs=4 * np.spacing(10.0))
        if step > 0:
            assert abs(out[0] / step - round(out[0] / step)) < 1e-6


@pytest.mark.parametrize("kind", ["two_state", "three_state"])
def test_estimator_and_servo(kind):
    design = load_design(overrides=[f"estimator.kind={kind}"])
    axis = table_model(design).axes[1]
    rng = np.random.default_rng(8)
    fast_estimator = FastEstimator(axis.estimator)
    servo, fast_servo = AxisServo(axis.servo), FastServo(axis.servo, axis.index)
    a, b, c, d = AxisEstimator.coefficients(axis.estimator)
    for _ in range(SAMPLES):
        y, lagged, comp = rng.normal(), rng.normal(), rng.normal()
        x = rng.normal(size=axis.estimator.size)
        ref_next = a @ x + b @ [y, lagged, comp]
        ref_out = c @ x + d @ [y, lagged, comp]
        inputs = {"measured_angle": y, "drive": [rng.normal(), lagged], "servo_hold": [rng.normal(), comp]}
        vector = [y, inputs["drive"][0], lagged, inputs["servo_hold"][0], comp]
        context = fast_estimator.system.CreateDefaultContext()
        fast_estimator.system.get_input_port().FixValue(context, vector)
        context.get_mutable_discrete_state(0).SetFromVector(x)
        out = np.r_[
            fast_estimator.system.EvalUniquePeriodicDiscreteUpdate(context).get_vector(0).CopyToVector(),
            fast_estimator.system.get_output_port().Eval(context),
        ]
        _close(out, np.r_[ref_next, ref_out], f"estimator {kind}")
        # servo: the loop's integral update, torque and compensation against the reference Diagram
        s = rng.normal(size=6)
        ff = rng.normal(size=3)
        s[5] = ff[axis.index]
        integral = rng.normal()
        root = servo.CreateDefaultContext()
        for i, name in enumerate(AxisServo.INPUTS):
            servo.GetInputPort(name).FixValue(root, [s[i]])
        servo.set_integral(root, integral, 0.0)
        torque = servo.GetOutputPort("torque_command").Eval(root)[0]
        update = servo.EvalUniquePeriodicDiscreteUpdate(root)
        groups = [update.get_vector(g).CopyToVector()[0] for g in range(update.num_groups())]
        loop_context = fast_servo.loop.CreateDefaultContext()
        fast_servo.loop.get_input_port().FixValue(loop_context, np.r_[s[:5], ff])
        loop_context.get_mutable_discrete_state(0).SetFromVector([integral])
        fast_out = fast_servo.loop.get_output_port().Eval(loop_context)
        fast_next = fast_servo.loop.EvalUniquePeriodicDiscreteUpdate(loop_context).get_vector(0).CopyToVector()[0]
        assert fast_next == pytest.approx(groups[0], rel=1e-14, abs=1e-14 * abs(integral))
        assert fast_out[0] == pytest.approx(torque, rel=1e-12, abs=1e-12)
        assert fast_out[1] == pytest.approx(groups[1], rel=1e-12, abs=1e-12)  # the next compensation


def test_command_generator():
    design = load_design()
    params = rate_command(design, 3.7 * units.DEG, 0.25)
    reference, fast = CommandGenerator(params), FastCommand(params)
    ref_context, fast_context = reference.CreateDefaultContext(), fast.system.CreateDefaultContext()
    reference.set_ramp(ref_context, 0.25)
    fast.set_ramp(fast_context, 0.25)
    rng = np.random.default_rng(9)
    for _ in range(SAMPLES):
        noise = rng.normal(0, 1e-7)
        reference.GetInputPort("command_noise").FixValue(ref_context, [noise])
        fast.system.get_input_port().FixValue(fast_context, [noise])
        ref_out = [reference.GetOutputPort(n).Eval(ref_context)[0] for n in ("commanded_angle", "commanded_rate")]
        assert list(fast.system.get_output_port().Eval(fast_context)) == ref_out
        ref_next = reference.EvalUniquePeriodicDiscreteUpdate(ref_context).get_vector(0).CopyToVector()
        fast_next = fast.system.EvalUniquePeriodicDiscreteUpdate(fast_context).get_vector(0).CopyToVector()
        assert list(fast_next) == list(ref_next)
        ref_context.get_mutable_discrete_state(0).SetFromVector(ref_next)
        fast_context.get_mutable_discrete_state(0).SetFromVector(fast_next)


def test_unbalance_feedforward():
    model = table_model(load_design())
    reference = UnbalanceCompensation(model.unbalance, model.plant)
    fast = FastUnbalance(model.unbalance, model.plant)
    rng = np.random.default_rng(10)
    for _ in range(SAMPLES):
        angles = rng.uniform(-math.pi, math.pi, 3)
        estimates = np.ravel([[q, rng.normal(), rng.normal()] for q in angles])
        context = fast.system.CreateDefaultContext()
        fast.system.get_input_port().FixValue(context, estimates)
        _close(fast.system.get_output_port().Eval(context), reference.feedforward(angles), "unbalance")


def test_noise_is_the_reference_samples_one_tick_late():
    """At tick k the consumers of the reference sampler read its held state, sample k - 1
    (zero at tick 0); the fast source gives exactly that at every tick, across windows."""
    params = NoiseParams(1 / 1024, 5, ("a", "b", "c"), (1.0, 2.0, 3.0), stream=2)
    noise = FastNoise(params, window=64)
    context = noise.source.CreateDefaultContext()
    expected = np.vstack([np.zeros((1, 3)), noise_samples(params, 0, 300)])
    for tick in range(0, 301, 7):
        noise.load(tick - tick % 64)
        context.SetTime(tick * params.period)
        assert list(noise.source.get_output_port().Eval(context)) == list(expected[tick])


@pytest.mark.parametrize(
    "overrides",
    [
        [],
        ["signal_transmission.type=slip_rings", "sensor.type=optical_encoder", "estimator.kind=three_state"],
        ["simulation.disturbances=components", "bearing.type=air"],
        ["simulation.disturbances=components", "motor.ripple_compensation_residual=0.25"],
    ],
    ids=["default", "slip-encoder-3state", "components-air", "components-ripple-table"],
)
def test_fast_diagram_is_the_reference_diagram(overrides):
    """0.5 s of all three axes moving, both Diagrams, same seed: the same trajectories."""
    design = load_design(overrides=overrides)
    rates = [10 * units.DEG, -3 * units.DEG, 0.01 * units.DEG]
    ref = simulate(design, rates, 0.5, fast=False)
    fast = simulate(design, rates, 0.5, fast=True)
    assert np.array_equal(ref.time, fast.time)
    for name, signal in ref.signals.items():
        scale = np.abs(signal).max(axis=0) + 1e-300
        bound = 1e-10 if name == "state" else 1e-8
        assert (np.abs(fast.signals[name] - signal) <= bound * scale).all(), name


def test_computed_torque_runs_on_the_reference_systems():
    """The fast forms have no inverse dynamics: with the computed-torque feedforward on, the
    simulation Diagram is the reference one (which has it), never a fast one without it."""
    design = load_design(overrides=["servo.computed_torque_feedforward=true"])
    table = simulation_table(table_model(design), rate_commands(design, [0.0] * 3))
    assert not table.fast
    assert "computed-torque feedforward" in subsystem_names(table.diagram)


def test_fast_diagram_names_every_component(design):
    table = simulation_table(table_model(design), rate_commands(design, [0.0] * 3))
    names = subsystem_names(table.diagram)
    for axis in ("outer", "middle", "inner"):
        for part in (
            "Inductosyn",
            "state estimator (l1, l2)",
            "servo G_p, G_R",
            "ac induction motor drive",
            "magnetic bearing",
            "roll rings",
            "command generator",
        ):
            assert f"{axis} {part}" in names
    for name in (
        "noise sources dc, N2, N3 (phi1, phi2, phi3)",
        "gimbals (MultibodyPlant, SDF)",
        "unbalance feedforward",
    ):
        assert name in names
