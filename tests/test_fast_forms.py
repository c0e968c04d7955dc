"""Every component's fast form (C++ Drake systems, what simulation runs) against its reference
form (the TemplateSystem that linearization differentiates) at random states and inputs, and
the whole fast Diagram against the reference Diagram.

The two forms compute the same function; they may differ only in the order of floating-point
sums, so each update is compared to 1e-12 of its scale (a few ulps of the state's magnitude).
Whole trajectories drift apart by roundoff accumulated in the loop's integrators; they are
compared to 1e-10 of the range for the gimbal state and 1e-8 for the other signals: orders of
magnitude below the 1e-6 (ppm) scale of every statistic the simulation feeds."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from ttdesign.analysis.simulate import rate_commands, simulate
from ttdesign.design import load_design, units
from ttdesign.models.diagram import subsystem_names
from ttdesign.models.fast_diagram import computer_label, simulation_table
from ttdesign.models.params import drive_budget_params, drive_params, rate_command, ring_params, table_model
from ttdesign.models.plant import build_plant, build_simulation_plant
from ttdesign.models.systems import fast as fast_module
from ttdesign.models.systems.bearing import AirBearing, MagneticBearing
from ttdesign.models.systems.encoder import OpticalEncoder
from ttdesign.models.systems.estimator import AxisEstimator
from ttdesign.models.systems.fast import (
    FastAirBearing,
    FastDrive,
    FastMagneticBearing,
    FastNoise,
    FastRings,
    FastServoComputer,
    FastUnbalance,
    fast_sensor,
)
from ttdesign.models.systems.inductosyn import Inductosyn
from ttdesign.models.systems.motor import InductionMotorDrive
from ttdesign.models.systems.noise import NoiseParams, noise_samples
from ttdesign.models.systems.servo import AxisServo, CommandGenerator
from ttdesign.models.systems.transmission import SignalTransmission
from ttdesign.models.systems.unbalance import UnbalanceCompensation
from ttdesign.models.variants.bearings import air_bearing_params, magnetic_bearing_params
from ttdesign.models.variants.inductosyn import inductosyn_params
from ttdesign.models.variants.optical_encoder import encoder_params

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
        out = _fast(fast, u, [x[0], x[1] - x[0]])  # its state: [lagged, the ripple added to it]
        _close(np.r_[out[0], out[0] + out[1], out[2:]], np.r_[ref[:2], x[1], x[0]], f"drive {view}")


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
        ref = _reference(reference, u, x)[:5]  # [anchor+, drag+, suspension+]
        # the fast state holds the last angle, the drag formed from it
        last = x[0] - x[1] / params.hysteresis_slope
        out = _fast(fast, u, [x[0], last, *x[2:]])
        expected = np.r_[ref[0], theta, ref[2:], x[1], 2.0 / params.span * x[2]]
        _close(out, expected, "magnetic bearing")
        _close(_fast(fast, u, out[:5])[5:6], ref[1:2], "magnetic bearing: the next drag")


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
        z, previous_z = rng.normal(0, 2e-5), rng.normal(0, 2e-5)
        held = -params.stiffness * z - params.damping / params.period * (z - previous_z)
        ref = _reference(reference, {"true_angle": angle}, [z, held, previous])[:3]  # [z+, torque+, angle]
        out = _fast(fast, {"true_angle": angle}, [z, previous_z, previous])  # [z+, z, angle, held]
        _close(out, np.r_[ref[0], z, ref[2], held], kind)
        # the torque of this step, formed from the next state, is the one the reference holds
        _close(_fast(fast, {"true_angle": angle}, out[:3])[3:], ref[1:2], f"{kind}: next torque")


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


def _step(system, inputs: dict, state=None) -> tuple[dict, list[np.ndarray]]:
    """A reference Diagram's outputs (by name) and its next state (per group) at ``state``
    (per group) and fixed ``inputs`` (by name)."""
    context = system.CreateDefaultContext()
    for name, value in inputs.items():
        system.GetInputPort(name).FixValue(context, [value])
    for g, values in enumerate(state or []):
        context.get_mutable_discrete_state(g).SetFromVector(values)
    outputs = {
        system.get_output_port(i).get_name(): system.get_output_port(i).Eval(context)[0]
        for i in range(system.num_output_ports())
    }
    update = system.EvalUniquePeriodicDiscreteUpdate(context)
    return outputs, [update.get_vector(g).CopyToVector() for g in range(update.num_groups())]


@pytest.mark.parametrize("kind", ["two_state", "three_state"])
def test_servo_computer(kind):
    """The servo computer against the reference command generator, estimator and servo (the
    three Diagrams of the reference form, each stepped at the inputs the others give it)."""
    design = load_design(overrides=[f"estimator.kind={kind}"])
    axis = table_model(design).axes[1]
    command = rate_command(design, 3.7 * units.DEG, 0.25)
    generator, estimator, servo = CommandGenerator(command), AxisEstimator(axis.estimator), AxisServo(axis.servo)
    computer = FastServoComputer(command, axis.estimator, axis.servo, axis.index)
    rng = np.random.default_rng(8)
    for _ in range(SAMPLES):
        ramp, x, integral, held = rng.normal(), rng.normal(size=axis.estimator.size), rng.normal(), rng.normal()
        y, applied, modelled, noise, ff = (
            rng.normal(),
            rng.normal(),
            rng.normal(),
            rng.normal(0, 1e-7),
            rng.normal(size=3),
        )
        cmd, cmd_next = _step(generator, {"command_noise": noise}, [[ramp]])
        est, est_next = _step(
            estimator, {"measured_angle": y, "applied_torque": modelled, "compensation_torque": held}, [x]
        )
        servo_in = {**cmd, **est, "torque_feedforward": ff[axis.index]}
        out, servo_next = _step(servo, servo_in, [[integral], [held]])
        expected_next = np.r_[cmd_next[0], est_next[0], servo_next[0], servo_next[1]]
        expected_out = np.r_[
            out["torque_command"], [est[n] for n in ("estimated_angle", "estimated_rate", "estimated_disturbance")],
            cmd["commanded_angle"], cmd["commanded_rate"],
        ]  # fmt: skip
        state = np.r_[ramp, x, integral, held]
        inputs = {"measured_angle": y, "drive": [applied, modelled], "command_noise": noise, "torque_feedforward": ff}
        fast = _fast(computer, inputs, state)
        _close(fast[: state.size], expected_next, f"servo computer {kind}: state update")
        _close(fast[state.size :], expected_out, f"servo computer {kind}: outputs")


def test_unbalance_feedforward():
    """At phase 0 the held torques become the reference's feedforward at the input angles;
    at any other phase they stay; the phase counts the servo periods of the hold around; the
    output is what is held."""
    model = table_model(load_design())
    reference = UnbalanceCompensation(model.unbalance, model.plant)
    period = model.design.simulation.servo_period
    fast = FastUnbalance(model.unbalance, model.plant, period)
    assert fast.periods * period == model.unbalance.period
    rng = np.random.default_rng(10)
    context = fast.system.CreateDefaultContext()
    for _ in range(SAMPLES):
        angles, held = rng.uniform(-math.pi, math.pi, 3), rng.normal(size=3)
        fast.system.get_input_port().FixValue(context, angles)
        for phase in range(fast.periods):
            context.SetDiscreteState(np.r_[held, phase])
            update = fast.system.EvalUniquePeriodicDiscreteUpdate(context).get_vector(0).CopyToVector()
            _close(update[:3], reference.feedforward(angles) if phase == 0 else held, f"unbalance at phase {phase}")
            assert update[3] == (phase + 1) % fast.periods
            assert list(fast.system.get_output_port().Eval(context)) == list(held)


def test_simulation_plant_is_the_plant():
    """The simulation's gimbals (test package merged into the inner gimbal, one rigid body)
    have the dynamics of the design's plant: Drake's mass matrix, bias and gravity terms of
    the two agree at random states to roundoff."""
    design = load_design()
    full, merged = build_plant(design), build_simulation_plant(design)
    assert merged.num_bodies() == full.num_bodies() - 1
    contexts = full.CreateDefaultContext(), merged.CreateDefaultContext()
    rng = np.random.default_rng(11)
    for _ in range(SAMPLES):
        q, v = rng.uniform(-math.pi, math.pi, 3), rng.normal(size=3)
        terms = []
        for plant, context in zip((full, merged), contexts, strict=True):
            plant.SetPositions(context, q)
            plant.SetVelocities(context, v)
            terms.append(
                [
                    plant.CalcMassMatrix(context),
                    plant.CalcBiasTerm(context),
                    plant.CalcGravityGeneralizedForces(context),
                ]
            )
        for name, a, b in zip(("mass matrix", "bias", "gravity"), *terms, strict=True):
            _close(b, a, name)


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


def test_fast_diagram_names_every_component():
    """One named system per physical component; the command generator, estimator and servo
    are the software of one servo computer per axis, named after what runs on it."""
    for kind, gains in (("two_state", "l1, l2"), ("three_state", "l1, l2, l3")):
        model = table_model(load_design(overrides=[f"estimator.kind={kind}"]))
        table = simulation_table(model, rate_commands(model.design, [0.0] * 3))
        names = subsystem_names(table.diagram)
        for axis in model.axes:
            label = f"{axis.name} servo computer: command generator, state estimator ({gains}), servo G_p, G_R"
            assert computer_label(axis) == label
            assert label in names
            for part in ("Inductosyn", "ac induction motor drive", "magnetic bearing", "roll rings"):
                assert f"{axis.name} {part}" in names
        for name in (
            "noise sources dc, N2, N3 (phi1, phi2, phi3)",
            "gimbals (MultibodyPlant, SDF)",
            "unbalance feedforward",
        ):
            assert name in names


def test_the_fast_forms_write_no_equation_of_their_own():
    """Each component's equations are written once, in its own module, as functions of the
    scalar type; the fast forms evaluate them on symbolic variables. So the fast forms' module
    calls no function of the physics itself from pydrake.symbolic, numpy or math (sin, exp,
    sqrt, min, floor, ...; it keeps the hold logic of its state layout, ``if_then_else``)."""
    source = Path(fast_module.__file__).read_text()
    physics = {"sin", "cos", "exp", "sqrt", "min", "max", "abs", "floor", "atan2", "hypot", "pow", "log"}
    used = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.attr in physics:
            used.add(f"{node.value.id}.{node.attr}")
    assert not used, f"the fast forms compute {sorted(used)} themselves"
