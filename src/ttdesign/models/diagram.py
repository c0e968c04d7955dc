"""The three-axis table as one Drake Diagram (Fig. 4 for each axis, over the gimbal plant).

:func:`table_model` turns a design into the parameters of every component of every axis
(the Table 4 residuals in ``budget`` mode, the component models in ``components`` mode);
:func:`build_table_diagram` wires them, the only place where the Diagram is assembled:

- per axis, an *axis servo* sub-diagram: sensor (Inductosyn or optical encoder) -> state
  estimator -> servo (G_p, G_R) -> ac induction motor drive, and the joint friction of the
  bearing (magnetic or air) and the signal transmission (roll or slip rings);
- the gimbals: the SDF MultibodyPlant, made a discrete system by
  ``DiscreteTimeApproximation`` (one RK2 step per servo period, torques held), so the whole
  Diagram is a difference equation that Drake can differentiate (AutoDiffXd) exactly;
- in ``simulate`` mode: command generators, seeded noise sources (Eq. 7-9 broadband terms),
  gravity-unbalance feedforward and loggers; in ``analysis`` mode those inputs are exported
  instead, so the linear model sees each disturbance where it enters.

All signals SI. Axis order everywhere: outer, middle, inner.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import DiscreteTimeApproximation, SimulatorConfig
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    Adder,
    Demultiplexer,
    LogVectorOutput,
    Multiplexer,
    VectorLogSink,
)

from ttdesign.design import Design
from ttdesign.models.kinematics import AXIS_NAMES
from ttdesign.models.plant import build_plant, load_plant
from ttdesign.models.structure import mass_properties
from ttdesign.models.systems.bearing import AirBearing, AirBearingParams, MagneticBearing, MagneticBearingParams
from ttdesign.models.systems.encoder import OpticalEncoder, OpticalEncoderParams
from ttdesign.models.systems.estimator import AxisEstimator, EstimatorParams
from ttdesign.models.systems.inductosyn import Inductosyn, InductosynParams
from ttdesign.models.systems.motor import InductionMotorDrive, MotorDriveParams
from ttdesign.models.systems.noise import BroadbandNoise, NoiseParams
from ttdesign.models.systems.servo import AxisServo, CommandGenerator, CommandParams, ServoParams
from ttdesign.models.systems.transmission import RingFrictionParams, SignalTransmission, steady_friction
from ttdesign.models.systems.unbalance import UnbalanceCompensation, UnbalanceParams

__all__ = [
    "AXIS_INPUTS",
    "AXIS_OUTPUTS",
    "AxisModel",
    "TableModel",
    "TableDiagram",
    "table_model",
    "axis_inertias",
    "build_axis_servo",
    "retune",
    "steady_joint_friction",
    "supported_masses",
    "retuned_model",
    "build_table_diagram",
    "set_operating_point",
    "subsystem_names",
]

#: Exported ports of every axis servo sub-diagram (name, size), in order.
AXIS_INPUTS = (
    "true_angle",
    "true_rate",
    "commanded_angle",
    "commanded_rate",
    "sensor_noise",
    "torque_noise",
    "torque_feedforward",
)
AXIS_OUTPUTS = (
    "axis_torque",
    "joint_friction_torque",
    "measured_angle",
    "estimated_angle",
    "estimated_rate",
    "estimated_disturbance",
    "torque_command",
    "wobble",
)

SENSOR_LABEL = {"inductosyn": "Inductosyn", "optical_encoder": "optical encoder"}
BEARING_LABEL = {"magnetic": "magnetic bearing", "air": "air bearing"}
RING_LABEL = {"roll_rings": "roll rings", "slip_rings": "slip rings"}


@dataclasses.dataclass(frozen=True)
class AxisModel:
    """Every component parameter of one axis (SI)."""

    name: str
    index: int
    inertia: float
    sensor_kind: str
    sensor: InductosynParams | OpticalEncoderParams
    estimator: EstimatorParams
    servo: ServoParams
    drive: MotorDriveParams
    bearing_kind: str
    bearing: MagneticBearingParams | AirBearingParams
    rings: RingFrictionParams
    command_noise_rms: float

    @property
    def sensor_noise_rms(self) -> float:
        return self.sensor.noise_rms

    @property
    def torque_noise_rms(self) -> float:
        return self.drive.noise_rms


@dataclasses.dataclass(frozen=True)
class TableModel:
    """The parameters of the whole table: three axes and the unbalance feedforward."""

    design: Design
    axes: tuple[AxisModel, AxisModel, AxisModel]
    unbalance: UnbalanceParams
    phases: dict[str, float]
    hold_angles: tuple[float, float, float]


def axis_inertias(design: Design, angles: Sequence[float] | None = None) -> np.ndarray:
    """Diagonal of the gimbal mass matrix (kg m^2) at ``angles`` (default: the rate-test hold
    angles): the inertia J each axis's estimator and servo model."""
    plant = build_plant(design)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, np.asarray(angles if angles is not None else design.rate_test.hold_angles))
    return np.diag(plant.CalcMassMatrix(context)).copy()


def supported_masses(design: Design) -> list[float]:
    """Mass each axis's bearings carry (kg): its gimbal and everything inside it."""
    mp = mass_properties(design)
    chain = ["outer_gimbal", "middle_gimbal", "inner_gimbal", "test_package"]
    return [sum(mp[name].mass for name in chain[i:]) for i in range(3)]


def _estimator_params(design: Design, i: int, inertia: float, sensor, drive) -> EstimatorParams:
    """Kalman estimator of axis ``i`` from the noise budgets and the design's weights."""
    t = design.simulation.servo_period
    est = design.estimator
    sensor_variance = sensor.noise_rms**2 + sensor.resolution**2 / 12.0
    return EstimatorParams.design(
        t,
        inertia,
        est.kind,
        max(drive.noise_rms**2, 1e-30) * est.process_noise_scale[i],
        max(sensor_variance, 1e-30) * est.measurement_noise_scale[i],
        (est.disturbance_rate_noise[i] ** 2) * t,
    )


def retuned_model(model: TableModel, design: Design) -> TableModel:
    """``model`` with each axis's servo gains and estimator from ``design`` (its ``servo`` and
    ``estimator`` sections; every other section must be ``model``'s)."""
    axes = tuple(
        dataclasses.replace(
            ax,
            servo=ServoParams.from_design(design, ax.index, ax.inertia),
            estimator=_estimator_params(design, ax.index, ax.inertia, ax.sensor, ax.drive),
        )
        for ax in model.axes
    )
    return dataclasses.replace(model, design=design, axes=axes)


def retune(table: TableDiagram, model: TableModel, converted: Sequence[Diagram] = ()) -> None:
    """Give the built ``table`` (and its scalar-converted copies ``converted``) the servo and
    estimator coefficients of ``model`` in place, without building a new Diagram (Python
    systems are not freed by pydrake, so rebuilding per candidate would leak).

    The estimator kinds (state sizes) must not change."""
    for axis, old in zip(model.axes, table.model.axes, strict=True):
        if axis.estimator.kind != old.estimator.kind:
            raise ValueError("retune cannot change the estimator kind; build a new Diagram")
        n = axis.name
        for root in (table.diagram, *converted):
            servo = root.GetSubsystemByName(f"{n} axis servo")
            AxisServo.update_coefficients(servo.GetSubsystemByName(f"{n} servo G_p, G_R"), axis.servo)
            AxisEstimator.update_coefficients(servo.GetSubsystemByName(f"{n} state estimator (l1, l2)"), axis.estimator)
        double = table.axes[axis.index]
        double.GetSubsystemByName(f"{n} servo G_p, G_R").params = axis.servo
        double.GetSubsystemByName(f"{n} state estimator (l1, l2)").params = axis.estimator
    table.model = model


def table_model(design: Design) -> TableModel:
    """Component parameters of all three axes for ``design``.

    ``simulation.disturbances = "budget"``: the sensor error is Eq. 9 with the Table 4
    amplitudes (random phases psi2, psi3 from ``rate_budget.phase_seed``), torque ripple B at
    the motor's m cycles/rev (phase psi1), noises phi1-phi3. ``"components"``: the sensor's raw
    or calibrated Eq. 10 error, the motor type's ripple and cogging, the drive's noise.
    """
    t = design.simulation.servo_period
    budget_mode = design.simulation.disturbances == "budget"
    phase_rng = np.random.default_rng(design.rate_budget.phase_seed)
    psi1, psi2, psi3 = phase_rng.uniform(0.0, 2 * math.pi, 3)
    inertias = axis_inertias(design)
    masses = supported_masses(design)
    component_rng = np.random.default_rng(design.simulation.seed)
    axes = []
    for i, name in enumerate(AXIS_NAMES):
        kind = design.sensor.type
        if budget_mode:
            sensor = (
                InductosynParams.from_budget(design, psi2, psi3)
                if kind == "inductosyn"
                else dataclasses.replace(
                    OpticalEncoderParams.from_design(design, component_rng), noise_rms=design.rate_budget.phi3
                )
            )
            drive = MotorDriveParams.from_budget(design, psi1)
        else:
            sensor = (
                InductosynParams.from_design(design, component_rng)
                if kind == "inductosyn"
                else OpticalEncoderParams.from_design(design, component_rng)
            )
            drive = MotorDriveParams.from_design(design, component_rng)
        estimator = _estimator_params(design, i, float(inertias[i]), sensor, drive)
        bearing_kind = design.bearing.type
        bearing = (
            MagneticBearingParams.from_design(design, i, masses[i], component_rng)
            if bearing_kind == "magnetic"
            else AirBearingParams.from_design(design, i)
        )
        axes.append(
            AxisModel(
                name=name,
                index=i,
                inertia=float(inertias[i]),
                sensor_kind=kind,
                sensor=sensor,
                estimator=estimator,
                servo=ServoParams.from_design(design, i, float(inertias[i])),
                drive=drive,
                bearing_kind=bearing_kind,
                bearing=bearing,
                rings=RingFrictionParams.from_design(design, inertia=float(inertias[i])),
                command_noise_rms=design.rate_budget.phi1,
            )
        )
    return TableModel(
        design,
        tuple(axes),
        UnbalanceParams(8 * t, design.servo.unbalance_compensation),
        {"psi1": float(psi1), "psi2": float(psi2), "psi3": float(psi3)},
        tuple(design.rate_test.hold_angles),
    )


def build_axis_servo(axis: AxisModel, loop_break: bool = False) -> Diagram:
    """One axis of Fig. 4 as a Diagram with the ports ``AXIS_INPUTS`` and ``AXIS_OUTPUTS``.

    ``loop_break``: the drive's torque command is the servo's plus an extra input
    ``torque_injection`` (N m), the point where the loop is broken for its stability margins.
    """
    builder = DiagramBuilder()
    n = axis.name
    sensor_cls = Inductosyn if axis.sensor_kind == "inductosyn" else OpticalEncoder
    sensor = builder.AddNamedSystem(f"{n} {SENSOR_LABEL[axis.sensor_kind]}", sensor_cls(axis.sensor))
    estimator = builder.AddNamedSystem(f"{n} state estimator (l1, l2)", AxisEstimator(axis.estimator))
    servo = builder.AddNamedSystem(f"{n} servo G_p, G_R", AxisServo(axis.servo))
    drive = builder.AddNamedSystem(f"{n} ac induction motor drive", InductionMotorDrive(axis.drive))
    bearing_cls = MagneticBearing if axis.bearing_kind == "magnetic" else AirBearing
    bearing = builder.AddNamedSystem(f"{n} {BEARING_LABEL[axis.bearing_kind]}", bearing_cls(axis.bearing))
    rings = builder.AddNamedSystem(f"{n} {RING_LABEL[axis.rings.name]}", SignalTransmission(axis.rings))
    friction = builder.AddNamedSystem(f"{n} joint friction sum", Adder(2, 1))

    builder.ExportInput(sensor.GetInputPort("true_angle"), "true_angle")
    builder.ConnectInput("true_angle", drive.GetInputPort("true_angle"))
    builder.ConnectInput("true_angle", bearing.GetInputPort("true_angle"))
    builder.ConnectInput("true_angle", rings.GetInputPort("true_angle"))
    builder.ExportInput(bearing.GetInputPort("true_rate"), "true_rate")
    builder.ExportInput(servo.GetInputPort("commanded_angle"), "commanded_angle")
    builder.ExportInput(servo.GetInputPort("commanded_rate"), "commanded_rate")
    builder.ExportInput(sensor.GetInputPort("sensor_noise"), "sensor_noise")
    builder.ExportInput(drive.GetInputPort("torque_noise"), "torque_noise")
    builder.ExportInput(servo.GetInputPort("torque_feedforward"), "torque_feedforward")

    # The estimator's model torque: what the drive applied over the last period minus the part
    # of that period's command that cancels disturbances the model does not contain.
    builder.Connect(sensor.GetOutputPort("measured_angle"), estimator.GetInputPort("measured_angle"))
    builder.Connect(drive.GetOutputPort("modelled_torque"), estimator.GetInputPort("applied_torque"))
    builder.Connect(servo.GetOutputPort("compensation_torque"), estimator.GetInputPort("compensation_torque"))
    for signal in ("estimated_angle", "estimated_rate", "estimated_disturbance"):
        builder.Connect(estimator.GetOutputPort(signal), servo.GetInputPort(signal))
    if loop_break:
        injection = builder.AddNamedSystem(f"{n} loop break (margins)", Adder(2, 1))
        builder.Connect(servo.GetOutputPort("torque_command"), injection.get_input_port(0))
        builder.ExportInput(injection.get_input_port(1), "torque_injection")
        builder.Connect(injection.get_output_port(), drive.GetInputPort("torque_command"))
    else:
        builder.Connect(servo.GetOutputPort("torque_command"), drive.GetInputPort("torque_command"))
    builder.Connect(bearing.GetOutputPort("drag_torque"), friction.get_input_port(0))
    builder.Connect(rings.GetOutputPort("friction_torque"), friction.get_input_port(1))

    builder.ExportOutput(drive.GetOutputPort("axis_torque"), "axis_torque")
    builder.ExportOutput(friction.get_output_port(), "joint_friction_torque")
    builder.ExportOutput(sensor.GetOutputPort("measured_angle"), "measured_angle")
    for signal in ("estimated_angle", "estimated_rate", "estimated_disturbance"):
        builder.ExportOutput(estimator.GetOutputPort(signal), signal)
    builder.ExportOutput(servo.GetOutputPort("torque_command"), "torque_command")
    builder.ExportOutput(bearing.GetOutputPort("wobble"), "wobble")
    diagram = builder.Build()
    diagram.set_name(f"{n} axis servo")
    return diagram


@dataclasses.dataclass
class TableDiagram:
    """The built Diagram and handles to what simulation and analysis need."""

    diagram: Diagram
    model: TableModel
    plant: MultibodyPlant  # the continuous plant wrapped inside the discrete gimbals system
    gimbals: object  # the DiscreteTimeApproximation system
    axes: tuple[Diagram, Diagram, Diagram]
    commands: tuple | None
    compensation: UnbalanceCompensation | None
    loggers: dict[str, VectorLogSink]
    mode: str
    log_layout: tuple = ()  #: (signal, width) blocks of the one logger's vector, in order


#: Axis signals logged by default: all held in state (no Python call to log them). The
#: measured angle and the torque command are computed by Python on demand; ask for them.
LOGGED = ("estimated_angle", "estimated_rate", "axis_torque", "joint_friction_torque", "wobble")


def build_table_diagram(
    model: TableModel,
    commands: Sequence[CommandParams] | None = None,
    mode: str = "simulate",
    log_period: float | None = None,
    seed: int | None = None,
    logged: Sequence[str] = LOGGED,
) -> TableDiagram:
    """Build the Diagram of the whole table; the one place it is wired.

    ``mode="simulate"``: ``commands`` (one :class:`CommandParams` per axis) drive command
    generators; Eq. 7-9 broadband noises come from seeded ``RandomSource``s (sample and hold
    at the servo period, scaled by their rms, seeded by ``seed``, default ``simulation.seed``);
    the unbalance feedforward and loggers (every
    ``log_period``, default the servo period) are added. ``mode="analysis"``: the per-axis
    inputs ``<axis>_<input>`` (commands, noises, feedforward, and the loop-break injection at
    the drive's torque command) are exported instead.
    """
    design = model.design
    t = design.simulation.servo_period
    seed = design.simulation.seed if seed is None else seed
    builder = DiagramBuilder()
    continuous = MultibodyPlant(time_step=0.0)
    load_plant(continuous, design)
    continuous.Finalize()
    # Midpoint (RK2) per servo period: exact for the held torques' constant acceleration; the
    # slowly varying Coriolis and gravity terms leave errors of order (rate * T)^3.
    config = SimulatorConfig(integration_scheme="runge_kutta2", max_step_size=t, use_error_control=False)
    gimbals = builder.AddNamedSystem("gimbals (MultibodyPlant, SDF)", DiscreteTimeApproximation(continuous, t, config))
    state_split = builder.AddNamedSystem("gimbal angles and rates", Demultiplexer(6, 1))
    torque_mux = builder.AddNamedSystem("motor torques", Multiplexer(3))
    friction_mux = builder.AddNamedSystem("bearing and ring torques", Multiplexer(3))
    builder.Connect(gimbals.GetOutputPort("state"), state_split.get_input_port())
    builder.Connect(torque_mux.get_output_port(), gimbals.GetInputPort("actuation"))
    if mode == "analysis":
        # A joint torque applied at the gimbals themselves (what gravity does), for the analysis.
        joint_torques = builder.AddNamedSystem("joint torques", Adder(2, 3))
        builder.Connect(friction_mux.get_output_port(), joint_torques.get_input_port(0))
        builder.ExportInput(joint_torques.get_input_port(1), "joint_torque")
        builder.Connect(joint_torques.get_output_port(), gimbals.GetInputPort("applied_generalized_force"))
    else:
        builder.Connect(friction_mux.get_output_port(), gimbals.GetInputPort("applied_generalized_force"))

    axes = []
    for i, axis in enumerate(model.axes):
        servo = builder.AddSystem(build_axis_servo(axis, loop_break=mode == "analysis"))
        axes.append(servo)
        builder.Connect(state_split.get_output_port(i), servo.GetInputPort("true_angle"))
        builder.Connect(state_split.get_output_port(3 + i), servo.GetInputPort("true_rate"))
        builder.Connect(servo.GetOutputPort("axis_torque"), torque_mux.get_input_port(i))
        builder.Connect(servo.GetOutputPort("joint_friction_torque"), friction_mux.get_input_port(i))

    generators = None
    compensation = None
    loggers: dict[str, VectorLogSink] = {}
    log_layout: tuple = ()
    if mode == "simulate":
        if commands is None or len(commands) != 3:
            raise ValueError("simulate mode needs one command per axis")
        generators = []
        for axis, servo, command in zip(model.axes, axes, commands, strict=True):
            n = axis.name
            generator = builder.AddNamedSystem(f"{n} command generator", CommandGenerator(command))
            generators.append(generator)
            builder.Connect(generator.GetOutputPort("commanded_angle"), servo.GetInputPort("commanded_angle"))
            builder.Connect(generator.GetOutputPort("commanded_rate"), servo.GetInputPort("commanded_rate"))
        # One seeded source for the broadband terms of Eq. 7-9 of every axis (one Python call
        # per period); each axis reads its own three channels.
        channels, rms = [], []
        for axis in model.axes:
            channels += [
                f"{axis.name}_command_noise",
                f"{axis.name}_torque_noise",
                f"{axis.name}_sensor_noise",
            ]
            rms += [axis.command_noise_rms, axis.torque_noise_rms, axis.sensor_noise_rms]
        noise = builder.AddNamedSystem(
            "noise sources dc, N2, N3 (phi1, phi2, phi3)",
            BroadbandNoise(NoiseParams(t, seed, tuple(channels), tuple(rms))),
        )
        for axis, servo, generator in zip(model.axes, axes, generators, strict=True):
            n = axis.name
            builder.Connect(noise.GetOutputPort(f"{n}_command_noise"), generator.GetInputPort("command_noise"))
            builder.Connect(noise.GetOutputPort(f"{n}_torque_noise"), servo.GetInputPort("torque_noise"))
            builder.Connect(noise.GetOutputPort(f"{n}_sensor_noise"), servo.GetInputPort("sensor_noise"))
        plant_model = build_plant(design)
        compensation = builder.AddNamedSystem(
            "unbalance feedforward", UnbalanceCompensation(model.unbalance, plant_model)
        )
        estimates = builder.AddNamedSystem("estimated angles", Multiplexer(3))
        feedforward = builder.AddNamedSystem("feedforward torques", Demultiplexer(3, 1))
        for i, servo in enumerate(axes):
            builder.Connect(servo.GetOutputPort("estimated_angle"), estimates.get_input_port(i))
            builder.Connect(feedforward.get_output_port(i), servo.GetInputPort("torque_feedforward"))
        builder.Connect(estimates.get_output_port(), compensation.GetInputPort("estimated_angles"))
        builder.Connect(compensation.GetOutputPort("torque_feedforward"), feedforward.get_input_port())
        # One logger for everything (one publish per period): the gimbal state, then each
        # logged signal of the three axes, then the three commanded angles.
        period = log_period or t
        layout = [("state", 6)] + [(signal, 3) for signal in logged] + [("commanded_angle", 3)]
        sizes = [6] + [1] * (3 * len(logged)) + [1, 1, 1]
        bus = builder.AddNamedSystem("logged signals", Multiplexer(sizes))
        builder.Connect(gimbals.GetOutputPort("state"), bus.get_input_port(0))
        port = 1
        for signal in logged:
            for servo in axes:
                builder.Connect(servo.GetOutputPort(signal), bus.get_input_port(port))
                port += 1
        for generator in generators:
            builder.Connect(generator.GetOutputPort("commanded_angle"), bus.get_input_port(port))
            port += 1
        loggers["signals"] = LogVectorOutput(bus.get_output_port(), builder, period)
        loggers["signals"].set_name("log: signals")
        log_layout = tuple(layout)
    elif mode == "analysis":
        for axis, servo in zip(model.axes, axes, strict=True):
            for name in (
                "commanded_angle",
                "commanded_rate",
                "sensor_noise",
                "torque_noise",
                "torque_feedforward",
                "torque_injection",
            ):
                builder.ExportInput(servo.GetInputPort(name), f"{axis.name}_{name}")
        builder.ExportOutput(gimbals.GetOutputPort("state"), "state")
        for axis, servo in zip(model.axes, axes, strict=True):
            for name in AXIS_OUTPUTS:
                builder.ExportOutput(servo.GetOutputPort(name), f"{axis.name}_{name}")
    else:
        raise ValueError(f"unknown mode {mode!r}")
    diagram = builder.Build()
    diagram.set_name("three-axis test table")
    return TableDiagram(
        diagram,
        model,
        continuous,
        gimbals,
        tuple(axes),
        tuple(generators) if generators else None,
        compensation,
        loggers,
        mode,
        log_layout,
    )


def steady_joint_friction(axis: AxisModel, rate: float) -> float:
    """Joint friction torque (N m) at a steady rate: bearing drag plus ring friction."""
    rings = float(steady_friction(rate, axis.rings)) if rate != 0.0 else 0.0
    if axis.bearing_kind == "magnetic":
        bearing = -math.copysign(axis.bearing.running_torque, rate) if rate != 0.0 else 0.0
    else:
        bearing = -axis.bearing.viscous * rate
    return bearing + rings


def set_operating_point(table: TableDiagram, context, angles: Sequence[float], rates: Sequence[float]) -> None:
    """Put ``context`` on the steady operating point of ``angles`` (rad) and ``rates`` (rad/s).

    Without periodic disturbances and noise this is a fixed point of the Diagram (up to the
    ramp): the servo's integral term holds the torque that balances the steady joint friction
    (the part the estimator's torque model leaves out, so the estimates are exact), the drive
    holds that torque, bearing and ring states are in steady sliding.
    """
    gimbal_angles = np.array(angles, dtype=float)
    plant_context = table.plant.CreateDefaultContext()
    table.plant.SetPositions(plant_context, gimbal_angles)
    gravity = table.plant.CalcGravityGeneralizedForces(plant_context)
    fraction = table.model.unbalance.fraction
    for axis, servo in zip(table.model.axes, table.axes, strict=True):
        i, n = axis.index, axis.name
        angle, rate = float(angles[i]), float(rates[i])
        # The integral holds what the feedforward leaves: friction and the unbalance residual.
        torque = -steady_joint_friction(axis, rate) - (1.0 - fraction) * gravity[i]
        true_angle = angle
        p = axis.servo
        estimator = servo.GetSubsystemByName(f"{n} state estimator (l1, l2)")
        controller = servo.GetSubsystemByName(f"{n} servo G_p, G_R")
        if p.integral_compensates:
            estimator.set_estimate(context, np.r_[angle, rate, [0.0] * (axis.estimator.size - 2)])
            controller.set_integral(
                context,
                torque / (p.inertia * p.rate_gain * max(p.integral_gain, 1e-300)),
                torque - fraction * gravity[i],
            )
        else:
            # Three-state: the disturbance estimate carries the load, the integral rests at 0;
            # the model torque (applied less the feedforward) is ``torque``, balanced by it.
            estimator.set_estimate(context, [angle, rate, -torque], model_torque=torque)
            controller.set_integral(context, 0.0, -fraction * gravity[i])

        def system_and_context(label, servo=servo):
            system = servo.GetSubsystemByName(label)
            return system, system.GetMyMutableContextFromRoot(context)

        drive, c = system_and_context(f"{n} ac induction motor drive")
        applied = torque - fraction * gravity[i]
        drive.set_torque(c, applied, applied)
        bearing, c = system_and_context(f"{n} {BEARING_LABEL[axis.bearing_kind]}")
        if axis.bearing_kind == "magnetic":
            sign = math.copysign(1.0, rate) if rate != 0.0 else 0.0
            x = c.get_discrete_state(0).CopyToVector()
            # Sliding: the last tick moved the anchor to one linear range behind that tick's angle.
            x[0] = true_angle - rate * axis.bearing.period - sign * axis.bearing.linear_range
            x[1] = -sign * axis.bearing.running_torque
            bearing.set_state(c, x)
        else:
            c.get_mutable_discrete_state(0).SetFromVector([-axis.bearing.viscous * rate])
        rings, c = system_and_context(f"{n} {RING_LABEL[axis.rings.name]}")
        f = float(steady_friction(rate, axis.rings)) if rate != 0.0 else 0.0
        # The last tick's angle, one period of steady motion back.
        previous = true_angle - rate * axis.rings.period
        rings.set_deflection(c, -f / axis.rings.stiffness if axis.rings.stiffness > 0 else 0.0, previous)
    gimbal_context = table.gimbals.GetMyMutableContextFromRoot(context)
    gimbal_context.get_mutable_discrete_state(0).SetFromVector(np.r_[gimbal_angles, rates])
    if table.commands is not None:
        for i, generator in enumerate(table.commands):
            generator.set_ramp(context, float(angles[i]))
    if table.compensation is not None:
        c = table.compensation.GetMyMutableContextFromRoot(context)
        c.get_mutable_discrete_state(0).SetFromVector(table.compensation.feedforward(gimbal_angles))
    if table.mode == "analysis":  # the exported inputs sit at their operating values
        diagram = table.diagram
        diagram.GetInputPort("joint_torque").FixValue(context, np.zeros(3))
        for axis in table.model.axes:
            values = {
                "commanded_angle": float(angles[axis.index]),
                "commanded_rate": float(rates[axis.index]),
                "sensor_noise": 0.0,
                "torque_noise": 0.0,
                "torque_feedforward": -fraction * float(gravity[axis.index]),
                "torque_injection": 0.0,
            }
            for name, value in values.items():
                diagram.GetInputPort(f"{axis.name}_{name}").FixValue(context, [value])


def subsystem_names(diagram: Diagram, max_depth: int = 99) -> list[str]:
    """Names of every subsystem down to ``max_depth`` levels of nesting (1: the top level)."""
    names = []
    for system in diagram.GetSystems():
        names.append(system.get_name())
        if isinstance(system, Diagram) and max_depth > 1:
            names.extend(subsystem_names(system, max_depth - 1))
    return names
