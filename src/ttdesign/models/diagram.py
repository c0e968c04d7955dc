"""The three-axis table as one Drake Diagram (Fig. 4 for each axis, over the gimbal plant).

:func:`build_table_diagram` is the only place the Diagram is wired, from the parameters
:func:`ttdesign.models.params.table_model` makes of a design:

- per axis, an *axis servo* sub-diagram: sensor (Inductosyn or optical encoder) -> state
  estimator -> servo (G_p, G_R) -> ac induction motor drive, and the joint friction of the
  bearing (magnetic or air) and the signal transmission (roll or slip rings);
- the gimbals: the SDF MultibodyPlant, made a discrete system by
  ``DiscreteTimeApproximation`` (one RK2 step per servo period, torques held), so the whole
  Diagram is a difference equation that Drake can differentiate (AutoDiffXd) exactly;
- in ``simulate`` mode: command generators, seeded noise sources (Eq. 7-9 broadband terms),
  gravity-unbalance feedforward and loggers; in ``analysis`` mode those inputs are exported
  instead, so the linear model sees each disturbance where it enters.

The builder returns typed handles (:class:`AxisHandles` per axis); retuning and operating
points go through them, never through display names. All signals SI. Axis order everywhere:
outer, middle, inner.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np
from pydrake.systems.analysis import DiscreteTimeApproximation, SimulatorConfig
from pydrake.systems.framework import Diagram, DiagramBuilder, System
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    Demultiplexer,
    LogVectorOutput,
    Multiplexer,
    VectorLogSink,
)

from ttdesign.models.kinematics import AXIS_NAMES
from ttdesign.models.params import AxisModel, TableModel
from ttdesign.models.systems.estimator import AxisEstimator
from ttdesign.models.systems.fast import FastServoComputer, FastUnbalance
from ttdesign.models.systems.feedforward import ComputedTorqueFeedforward
from ttdesign.models.systems.motor import InductionMotorDrive
from ttdesign.models.systems.noise import BroadbandNoise, NoiseParams
from ttdesign.models.systems.servo import AxisServo, CommandGenerator, CommandParams
from ttdesign.models.systems.transmission import SignalTransmission, steady_friction
from ttdesign.models.systems.unbalance import UnbalanceCompensation, feedforward_torque
from ttdesign.models.systems.youla import YoulaFilter
from ttdesign.models.variants import bearing_kind, ring_kind, sensor_kind

__all__ = [
    "ANALYSIS_INPUTS",
    "OPEN_AXIS_INPUTS",
    "OPEN_AXIS_OUTPUTS",
    "AXIS_INPUTS",
    "AXIS_NAMES",
    "AXIS_OUTPUTS",
    "AxisHandles",
    "TableDiagram",
    "analysis_input",
    "build_axis_servo",
    "build_table_diagram",
    "retune",
    "set_operating_point",
    "steady_joint_friction",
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
#: Ports of the open-loop axis (:func:`build_axis_servo` with ``open_loop``), in order.
OPEN_AXIS_INPUTS = ("true_angle", "true_rate", "sensor_noise", "torque_noise", "torque_command")
OPEN_AXIS_OUTPUTS = ("axis_torque", "joint_friction_torque", "measured_angle", "modelled_torque", "wobble")
#: The per-axis inputs the analysis Diagram exports as ``<axis>_<input>``.
ANALYSIS_INPUTS = (
    "commanded_angle",
    "commanded_rate",
    "sensor_noise",
    "torque_noise",
    "torque_feedforward",
    "torque_injection",
)
#: Where a component's disturbance enters the analysis Diagram: the input port a source adds
#: to (``Disturbance.port`` of the systems) -> the exported per-axis input carrying it.
_PORT_TO_INPUT = {
    "sensor_noise": "sensor_noise",  # sensor: added to the measured angle
    "torque_noise": "torque_noise",  # drive: added to the axis torque
    "command_noise": "commanded_angle",  # command generator: added to the commanded angle
}


def analysis_input(axis: int, port: str) -> str:
    """The analysis Diagram's exported input where a disturbance entering at ``port`` (a
    component's input: ``sensor_noise``, ``torque_noise``, ``command_noise``) of ``axis``
    enters.

    Parameters
    ----------
    axis : int
        The axis index (0 outer, 1 middle, 2 inner).
    port : str
        The component's input port the disturbance adds to.

    Returns
    -------
    str
        The exported input's name, ``<axis>_<input>`` (``"outer_commanded_angle"``).
    """
    return f"{AXIS_NAMES[axis]}_{_PORT_TO_INPUT[port]}"


@dataclasses.dataclass(frozen=True)
class AxisHandles:
    """The systems of one axis servo inside a built table Diagram (typed handles)."""

    name: str
    index: int
    diagram: Diagram | None  #: the axis servo sub-diagram, ports ``AXIS_INPUTS`` / ``AXIS_OUTPUTS`` (None: fast)
    # Each a reference system or its fast form (:mod:`ttdesign.models.systems.fast`), with the
    # same operating-point methods (``set_steady_state``, ...).
    sensor: Any
    estimator: Any  #: AxisEstimator, the fast form's FastServoComputer, or None on the open-loop axis
    servo: Any  #: AxisServo, the fast form's FastServoComputer, or None on the open-loop axis
    drive: Any
    bearing: Any
    rings: Any
    #: the Youla filter of the axis's band, if it has one (fast form: the servo computer)
    youla: Any = None


def build_axis_servo(
    axis: AxisModel, loop_break: bool = False, open_loop: bool = False, rate: float = 0.0
) -> AxisHandles:
    """One axis of Fig. 4 as a Diagram with the ports ``AXIS_INPUTS`` and ``AXIS_OUTPUTS``.

    Parameters
    ----------
    axis : AxisModel
        The axis's component parameters (SI).
    loop_break : bool, optional
        The drive's torque command is the servo's plus an extra input ``torque_injection``
        (N m), the point where the loop is broken for its stability margins.
    open_loop : bool, optional
        The axis without its controller (estimator and servo), the ports of
        ``OPEN_AXIS_INPUTS`` and ``OPEN_AXIS_OUTPUTS``: the drive's ``torque_command`` comes in,
        the controller's measurements (``measured_angle``, ``modelled_torque``) go out; the
        controller is then closed around it by matrix algebra (:mod:`ttdesign.analysis.closed_loop`).
    rate : float, optional
        The axis's commanded rate (rad/s), which picks the band of its Youla filter (if the axis
        has filters: then the torque command is the servo's plus the filter's).

    Returns
    -------
    AxisHandles
        The axis Diagram and its systems (``estimator`` and ``servo`` None when ``open_loop``).
    """
    if open_loop:
        return _build_open_axis(axis)
    builder = DiagramBuilder()
    n = axis.name
    sensor = _add_sensor(builder, axis)
    estimator = builder.AddNamedSystem(f"{n} state estimator (l1, l2)", AxisEstimator(axis.estimator))
    servo = builder.AddNamedSystem(f"{n} servo G_p, G_R", AxisServo(axis.servo))
    drive, bearing, rings, friction = _add_plant_side(builder, axis, sensor)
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
    command, youla = servo.GetOutputPort("torque_command"), None
    flown = axis.youla.flown(rate) if axis.youla is not None else None
    if flown is not None:
        youla = builder.AddNamedSystem(f"{n} Youla filter Q", YoulaFilter(flown))
        builder.Connect(sensor.GetOutputPort("measured_angle"), youla.GetInputPort("measured_angle"))
        builder.ConnectInput("commanded_angle", youla.GetInputPort("commanded_angle"))
        total = builder.AddNamedSystem(f"{n} servo and Youla torque", Adder(2, 1))
        builder.Connect(command, total.get_input_port(0))
        builder.Connect(youla.GetOutputPort("youla_torque"), total.get_input_port(1))
        command = total.get_output_port()
    if loop_break:
        injection = builder.AddNamedSystem(f"{n} loop break (margins)", Adder(2, 1))
        builder.Connect(command, injection.get_input_port(0))
        builder.ExportInput(injection.get_input_port(1), "torque_injection")
        builder.Connect(injection.get_output_port(), drive.GetInputPort("torque_command"))
    else:
        builder.Connect(command, drive.GetInputPort("torque_command"))

    _export_plant_side_outputs(builder, sensor, drive, friction)
    for signal in ("estimated_angle", "estimated_rate", "estimated_disturbance"):
        builder.ExportOutput(estimator.GetOutputPort(signal), signal)
    builder.ExportOutput(command, "torque_command")
    builder.ExportOutput(bearing.GetOutputPort("wobble"), "wobble")
    diagram = builder.Build()
    diagram.set_name(f"{n} axis servo")
    return AxisHandles(n, axis.index, diagram, sensor, estimator, servo, drive, bearing, rings, youla)


def _add_sensor(builder: DiagramBuilder, axis: AxisModel):
    """The axis's sensor (its kind's system), named."""
    kind = sensor_kind(axis.sensor_kind)
    return builder.AddNamedSystem(f"{axis.name} {kind.label}", kind.system(axis.sensor))


def _add_plant_side(builder: DiagramBuilder, axis: AxisModel, sensor):
    """The drive, bearing, rings and their friction sum of an axis servo (added in that order,
    after the sensor and any controller, so the systems' and the ports' order is the axis
    servo's): the inputs ``true_angle`` (sensor, drive, bearing, rings) and ``true_rate``
    exported, the friction summed. Returns ``(drive, bearing, rings, friction)``."""
    n = axis.name
    drive = builder.AddNamedSystem(f"{n} ac induction motor drive", InductionMotorDrive(axis.drive))
    bearing_kind_ = bearing_kind(axis.bearing_kind)
    bearing = builder.AddNamedSystem(f"{n} {bearing_kind_.label}", bearing_kind_.system(axis.bearing))
    rings = builder.AddNamedSystem(f"{n} {ring_kind(axis.rings.name).label}", SignalTransmission(axis.rings))
    friction = builder.AddNamedSystem(f"{n} joint friction sum", Adder(2, 1))
    builder.ExportInput(sensor.GetInputPort("true_angle"), "true_angle")
    for system in (drive, bearing, rings):
        builder.ConnectInput("true_angle", system.GetInputPort("true_angle"))
    builder.ExportInput(bearing.GetInputPort("true_rate"), "true_rate")
    builder.Connect(bearing.GetOutputPort("drag_torque"), friction.get_input_port(0))
    builder.Connect(rings.GetOutputPort("friction_torque"), friction.get_input_port(1))
    return drive, bearing, rings, friction


def _export_plant_side_outputs(builder: DiagramBuilder, sensor, drive, friction) -> None:
    """The first outputs of an axis servo: ``axis_torque``, ``joint_friction_torque``,
    ``measured_angle``."""
    builder.ExportOutput(drive.GetOutputPort("axis_torque"), "axis_torque")
    builder.ExportOutput(friction.get_output_port(), "joint_friction_torque")
    builder.ExportOutput(sensor.GetOutputPort("measured_angle"), "measured_angle")


def _build_open_axis(axis: AxisModel) -> AxisHandles:
    """The axis servo of :func:`build_axis_servo` without estimator and servo (open loop)."""
    builder = DiagramBuilder()
    n = axis.name
    sensor = _add_sensor(builder, axis)
    drive, bearing, rings, friction = _add_plant_side(builder, axis, sensor)
    builder.ExportInput(sensor.GetInputPort("sensor_noise"), "sensor_noise")
    builder.ExportInput(drive.GetInputPort("torque_noise"), "torque_noise")
    builder.ExportInput(drive.GetInputPort("torque_command"), "torque_command")
    _export_plant_side_outputs(builder, sensor, drive, friction)
    builder.ExportOutput(drive.GetOutputPort("modelled_torque"), "modelled_torque")
    builder.ExportOutput(bearing.GetOutputPort("wobble"), "wobble")
    diagram = builder.Build()
    diagram.set_name(f"{n} axis servo (open loop)")
    return AxisHandles(n, axis.index, diagram, sensor, None, None, drive, bearing, rings)


@dataclasses.dataclass
class TableDiagram:
    """The built Diagram and handles to what simulation and analysis need."""

    diagram: Diagram
    model: TableModel
    gimbals: System  #: the DiscreteTimeApproximation of the plant
    axes: tuple[AxisHandles, ...]  #: outer, middle, inner
    commands: tuple[CommandGenerator | FastServoComputer, ...] | None  #: what holds each axis's ramp
    compensation: UnbalanceCompensation | FastUnbalance | None
    loggers: dict[str, VectorLogSink]
    mode: str
    log_layout: tuple = ()  #: (signal, width) blocks of the one logger's vector, in order
    open_axis: int | None = None  #: the axis built without its controller (analysis only)
    #: Fast form: maps a raw logged sample to the ``log_layout`` vector (None: logged as laid out).
    log_matrix: np.ndarray | None = None
    noise: object = None  #: fast form: its :class:`~ttdesign.models.systems.fast.FastNoise`
    fast: bool = False  #: built from the fast forms (:mod:`ttdesign.models.fast_diagram`)
    #: Fast form: ``(system, period in s)`` of every periodic publisher, in the Diagram's order
    #: (what :class:`~ttdesign.analysis.stepping.TickSimulator` runs).
    publishers: tuple = ()


#: Axis signals logged by default: all held in state (no Python call to log them). The
#: measured angle and the torque command are computed by Python on demand; ask for them.
LOGGED = ("estimated_angle", "estimated_rate", "axis_torque", "joint_friction_torque", "wobble")


def _add_gimbals(builder: DiagramBuilder, model: TableModel, analysis: bool, actuation_only: bool = False, plant=None):
    """The discrete gimbals, the state split and the torque multiplexers; with ``analysis``
    a ``joint_torque`` input adds a torque at the gimbals themselves (what gravity does). With
    ``actuation_only`` no multiplexers (the caller feeds the actuation input itself). ``plant``:
    the continuous plant the gimbals own (default a clone of the design's)."""
    t = model.design.simulation.servo_period
    # Midpoint (RK2) per servo period: exact for the held torques' constant acceleration; the
    # slowly varying Coriolis and gravity terms leave errors of order (rate * T)^3.
    config = SimulatorConfig(integration_scheme="runge_kutta2", max_step_size=t, use_error_control=False)
    # The approximation owns its plant: a clone of the design's one plant.
    gimbals = builder.AddNamedSystem(
        "gimbals (MultibodyPlant, SDF)", DiscreteTimeApproximation(plant or model.plant.Clone(), t, config)
    )
    state_split = builder.AddNamedSystem("gimbal angles and rates", Demultiplexer(6, 1))
    builder.Connect(gimbals.GetOutputPort("state"), state_split.get_input_port())
    if actuation_only:
        return gimbals, state_split, None, None
    torque_mux = builder.AddNamedSystem("motor torques", Multiplexer(3))
    friction_mux = builder.AddNamedSystem("bearing and ring torques", Multiplexer(3))
    builder.Connect(torque_mux.get_output_port(), gimbals.GetInputPort("actuation"))
    if analysis:
        joint_torques = builder.AddNamedSystem("joint torques", Adder(2, 3))
        builder.Connect(friction_mux.get_output_port(), joint_torques.get_input_port(0))
        builder.ExportInput(joint_torques.get_input_port(1), "joint_torque")
        builder.Connect(joint_torques.get_output_port(), gimbals.GetInputPort("applied_generalized_force"))
    else:
        builder.Connect(friction_mux.get_output_port(), gimbals.GetInputPort("applied_generalized_force"))
    return gimbals, state_split, torque_mux, friction_mux


def _add_sources(builder: DiagramBuilder, model: TableModel, axes, commands, seed: int, stream: int = 0):
    """Simulate mode: command generators, one seeded noise source for the broadband terms of
    Eq. 7-9 of every axis, and the gravity-unbalance feedforward."""
    if commands is None or len(commands) != 3:
        raise ValueError("simulate mode needs one command per axis")
    generators = []
    for axis, handles, command in zip(model.axes, axes, commands, strict=True):
        generator = builder.AddNamedSystem(
            f"{axis.name} command generator", CommandGenerator(command, reference=model.computed_torque)
        )
        generators.append(generator)
        builder.Connect(generator.GetOutputPort("commanded_angle"), handles.diagram.GetInputPort("commanded_angle"))
        builder.Connect(generator.GetOutputPort("commanded_rate"), handles.diagram.GetInputPort("commanded_rate"))
    # One source for every axis (one Python call per period); each axis reads its channels.
    channels, rms = [], []
    for axis in model.axes:
        channels += [f"{axis.name}_command_noise", f"{axis.name}_torque_noise", f"{axis.name}_sensor_noise"]
        rms += [axis.command_noise_rms, axis.torque_noise_rms, axis.sensor_noise_rms]
    t = model.design.simulation.servo_period
    params = NoiseParams(t, seed, tuple(channels), tuple(rms), stream)
    noise = builder.AddNamedSystem("noise sources dc, N2, N3 (phi1, phi2, phi3)", BroadbandNoise(params))
    for axis, handles, generator in zip(model.axes, axes, generators, strict=True):
        n, servo = axis.name, handles.diagram
        builder.Connect(noise.GetOutputPort(f"{n}_command_noise"), generator.GetInputPort("command_noise"))
        builder.Connect(noise.GetOutputPort(f"{n}_torque_noise"), servo.GetInputPort("torque_noise"))
        builder.Connect(noise.GetOutputPort(f"{n}_sensor_noise"), servo.GetInputPort("sensor_noise"))
    compensation = builder.AddNamedSystem("unbalance feedforward", UnbalanceCompensation(model.unbalance, model.plant))
    estimates = builder.AddNamedSystem("estimated angles", Multiplexer(3))
    feedforward = builder.AddNamedSystem("feedforward torques", Demultiplexer(3, 1))
    for i, handles in enumerate(axes):
        builder.Connect(handles.diagram.GetOutputPort("estimated_angle"), estimates.get_input_port(i))
        builder.Connect(feedforward.get_output_port(i), handles.diagram.GetInputPort("torque_feedforward"))
    builder.Connect(estimates.get_output_port(), compensation.GetInputPort("estimated_angles"))
    if model.computed_torque:
        total = builder.AddNamedSystem("unbalance and computed torque", Adder(2, 3))
        builder.Connect(compensation.GetOutputPort("torque_feedforward"), total.get_input_port(0))
        builder.Connect(_add_computed_torque(builder, model, generators), total.get_input_port(1))
        builder.Connect(total.get_output_port(), feedforward.get_input_port())
    else:
        builder.Connect(compensation.GetOutputPort("torque_feedforward"), feedforward.get_input_port())
    return tuple(generators), compensation


def _add_computed_torque(builder: DiagramBuilder, model: TableModel, generators):
    """The computed-torque feedforward of the commanded motion (the generators' noise-free
    ramps and rates; their accelerations are zero), on the controller's model of the plant.
    Returns its output port (3 torques, N m)."""
    system = builder.AddNamedSystem("computed-torque feedforward", ComputedTorqueFeedforward(model.plant))
    angles = builder.AddNamedSystem("reference angles", Multiplexer(3))
    rates = builder.AddNamedSystem("commanded rates", Multiplexer(3))
    for i, generator in enumerate(generators):
        builder.Connect(generator.GetOutputPort("reference_angle"), angles.get_input_port(i))
        builder.Connect(generator.GetOutputPort("commanded_rate"), rates.get_input_port(i))
    # Rate and position commands are steps of the rate: between them the acceleration is zero.
    still = builder.AddNamedSystem("commanded accelerations", ConstantVectorSource(np.zeros(3)))
    builder.Connect(angles.get_output_port(), system.GetInputPort("commanded_angles"))
    builder.Connect(rates.get_output_port(), system.GetInputPort("commanded_rates"))
    builder.Connect(still.get_output_port(), system.GetInputPort("commanded_accelerations"))
    return system.GetOutputPort("torque_feedforward")


def _add_logger(builder: DiagramBuilder, gimbals, axes, generators, period: float, logged: Sequence[str]):
    """One logger for everything (one publish per period): the gimbal state, then each logged
    signal of the three axes, then the three commanded angles. Returns it and its layout."""
    layout = [("state", 6)] + [(signal, 3) for signal in logged] + [("commanded_angle", 3)]
    sizes = [6] + [1] * (3 * len(logged)) + [1, 1, 1]
    bus = builder.AddNamedSystem("logged signals", Multiplexer(sizes))
    builder.Connect(gimbals.GetOutputPort("state"), bus.get_input_port(0))
    port = 1
    for signal in logged:
        for handles in axes:
            builder.Connect(handles.diagram.GetOutputPort(signal), bus.get_input_port(port))
            port += 1
    for generator in generators:
        builder.Connect(generator.GetOutputPort("commanded_angle"), bus.get_input_port(port))
        port += 1
    logger = LogVectorOutput(bus.get_output_port(), builder, period)
    logger.set_name("log: signals")
    return logger, tuple(layout)


def _export_analysis(builder: DiagramBuilder, model: TableModel, gimbals, axes, open_axis: int | None) -> None:
    """Analysis mode: every per-axis input exported as ``<axis>_<input>``, the gimbal state
    and every axis output as ``<axis>_<output>`` (the open axis: its own ports)."""
    for axis, handles in zip(model.axes, axes, strict=True):
        names = OPEN_AXIS_INPUTS[2:] if axis.index == open_axis else ANALYSIS_INPUTS
        for name in names:
            builder.ExportInput(handles.diagram.GetInputPort(name), f"{axis.name}_{name}")
    builder.ExportOutput(gimbals.GetOutputPort("state"), "state")
    for axis, handles in zip(model.axes, axes, strict=True):
        for name in OPEN_AXIS_OUTPUTS if axis.index == open_axis else AXIS_OUTPUTS:
            builder.ExportOutput(handles.diagram.GetOutputPort(name), f"{axis.name}_{name}")


def build_table_diagram(
    model: TableModel,
    commands: Sequence[CommandParams] | None = None,
    mode: str = "simulate",
    log_period: float | None = None,
    seed: int | None = None,
    logged: Sequence[str] = LOGGED,
    open_axis: int | None = None,
    stream: int = 0,
    rates: Sequence[float] | None = None,
) -> TableDiagram:
    """Build the Diagram of the whole table; the one place it is wired.

    The same table from the components' fast forms (no Python call per servo period) is
    :func:`ttdesign.models.fast_diagram.build_fast_table`.

    Parameters
    ----------
    model : TableModel
        The table's parameters (SI).
    commands : sequence of CommandParams or None, optional
        ``mode="simulate"``: one per axis, driving the command generators.
    mode : str, optional
        ``"simulate"`` (default): command generators, the Eq. 7-9 broadband noises from seeded
        sources (sample and hold at the servo period, scaled by their rms), the unbalance
        feedforward and loggers are added. ``"analysis"``: the per-axis inputs ``<axis>_<input>``
        (commands, noises, feedforward, and the loop-break injection at the drive's torque
        command) are exported instead.
    log_period : float or None, optional
        The loggers' period (s; default the servo period).
    seed : int or None, optional
        Seed of the noise sources (default ``simulation.seed``).
    logged : sequence of str, optional
        The axis-servo outputs logged (default angle and rate estimates, axis torque, joint
        friction torque and wobble).
    open_axis : int or None, optional
        Analysis only: that axis without its controller, its drive's ``torque_command`` an input
        and ``measured_angle``, ``modelled_torque`` outputs.
    stream : int, optional
        Tells apart noise sources that share a seed (independent runs of one study).
    rates : sequence of float or None, optional
        One per axis (rad/s): each picks the band of the axis's Youla filter (default: the
        commands' rates; in the analysis mode, zero: the axes hold).

    Returns
    -------
    TableDiagram
        The Diagram with typed handles to its gimbals, axes, sources and loggers.

    Raises
    ------
    ValueError
        For an unknown ``mode``, or ``open_axis`` outside the analysis mode.
    """
    if mode not in ("simulate", "analysis"):
        raise ValueError(f"unknown mode {mode!r}")
    if open_axis is not None and mode != "analysis":
        raise ValueError("only the analysis Diagram has an open-loop axis")
    design = model.design
    seed = design.simulation.seed if seed is None else seed
    builder = DiagramBuilder()
    gimbals, state_split, torque_mux, friction_mux = _add_gimbals(builder, model, mode == "analysis")
    if rates is None:
        rates = [c.rate for c in commands] if commands is not None else [0.0, 0.0, 0.0]
    axes = []
    for i, axis in enumerate(model.axes):
        handles = build_axis_servo(axis, loop_break=mode == "analysis", open_loop=i == open_axis, rate=rates[i])
        servo = builder.AddSystem(handles.diagram)
        axes.append(handles)
        builder.Connect(state_split.get_output_port(i), servo.GetInputPort("true_angle"))
        builder.Connect(state_split.get_output_port(3 + i), servo.GetInputPort("true_rate"))
        builder.Connect(servo.GetOutputPort("axis_torque"), torque_mux.get_input_port(i))
        builder.Connect(servo.GetOutputPort("joint_friction_torque"), friction_mux.get_input_port(i))
    generators, compensation, loggers, layout = None, None, {}, ()
    if mode == "simulate":
        generators, compensation = _add_sources(builder, model, axes, commands, seed, stream)
        period = log_period or design.simulation.servo_period
        loggers["signals"], layout = _add_logger(builder, gimbals, axes, generators, period, logged)
    else:
        _export_analysis(builder, model, gimbals, axes, open_axis)
    diagram = builder.Build()
    diagram.set_name("three-axis test table")
    return TableDiagram(
        diagram, model, gimbals, tuple(axes), generators, compensation, loggers, mode, layout, open_axis
    )


# -- retuning a built Diagram --------------------------------------------------------------------


def _path(root: Diagram, target: System) -> tuple[int, ...] | None:
    """Indices leading from ``root`` through nested diagrams to ``target`` (pydrake hands out
    one Python object per system, so identity finds it)."""
    for i, system in enumerate(root.GetSystems()):
        if system is target:
            return (i,)
        if isinstance(system, Diagram):
            inner = _path(system, target)
            if inner is not None:
                return (i, *inner)
    return None


def _at(root: Diagram, path: tuple[int, ...]) -> System:
    """The system at ``path`` in ``root`` or in a scalar-converted copy of it (conversion keeps
    the order of every diagram's systems)."""
    system = root
    for i in path:
        system = system.GetSystems()[i]
    return system


def retune(table: TableDiagram, model: TableModel, converted: Sequence[Diagram] = ()) -> None:
    """Give the built ``table`` (and its scalar-converted copies ``converted``) the servo and
    estimator coefficients of ``model`` in place, without building a new Diagram (Python
    systems are not freed by pydrake, so rebuilding per candidate would leak).

    The estimator kinds (state sizes) must not change.

    Parameters
    ----------
    table : TableDiagram
        A reference (not fast) Diagram; its ``model`` becomes ``model``.
    model : TableModel
        The new parameters.
    converted : sequence of Diagram, optional
        Copies of ``table``'s Diagram converted to another scalar type (AutoDiffXd), retuned too.

    Raises
    ------
    ValueError
        For a fast Diagram or a changed estimator kind.
    """
    if table.fast:
        raise ValueError("retune a reference Diagram (the fast forms are built per simulation)")
    for axis, old, handles in zip(model.axes, table.model.axes, table.axes, strict=True):
        if axis.estimator.kind != old.estimator.kind:
            raise ValueError("retune cannot change the estimator kind; build a new Diagram")
        if handles.servo is None:
            continue  # the open-loop axis has no controller in the Diagram
        targets = handles.servo.coefficient_targets(axis.servo) + handles.estimator.coefficient_targets(axis.estimator)
        for system, (a, b, c, d) in targets:
            path = _path(table.diagram, system)
            assert path is not None, "a retuned system is in the Diagram"
            for root in (table.diagram, *converted):
                _at(root, path).UpdateCoefficients(A=a, B=b, f0=np.zeros(a.shape[0]), C=c, D=d, y0=np.zeros(c.shape[0]))
    table.model = model


# -- the steady operating point ------------------------------------------------------------------


def steady_joint_friction(axis: AxisModel, rate: float) -> float:
    """Joint friction torque (N m) at a steady rate (rad/s): bearing drag plus ring friction;
    zero at rest (the static friction is anywhere within the breakaway torque).

    Parameters
    ----------
    axis : AxisModel
        The axis (its bearing and rings).
    rate : float
        The steady rate (rad/s).

    Returns
    -------
    float
        The friction torque (N m).
    """
    if rate == 0.0:
        return 0.0
    return axis.bearing.steady_drag(rate) + float(steady_friction(rate, axis.rings))


def _set_axis(handles: AxisHandles, axis: AxisModel, context, angle: float, rate: float, gravity: float, unbalance):
    """One axis on its steady operating point (see :func:`set_operating_point`): each
    component sets its own steady state."""
    # The loop holds what the feedforward leaves: friction and the unbalance residual.
    residual = (1.0 - unbalance.fraction) * gravity
    load, feedforward = -steady_joint_friction(axis, rate) - residual, feedforward_torque(gravity, unbalance)
    if handles.servo is not None:  # open loop: the command is an input (set with the others)
        model_torque = handles.servo.set_steady_integral(context, load, feedforward)
        handles.estimator.set_steady_estimate(context, angle, rate, model_torque)
    if handles.youla is not None:  # its command delays on the ramp: no kick at the start
        handles.youla.set_steady(context, angle, rate)
    steady = ((handles.drive, (load + feedforward,)), (handles.bearing, (angle, rate)), (handles.rings, (angle, rate)))
    for system, values in steady:
        system.set_steady_state(system.GetMyMutableContextFromRoot(context), *values)


def set_operating_point(table: TableDiagram, context, angles: Sequence[float], rates: Sequence[float]) -> None:
    """Put ``context`` on the steady operating point of ``angles`` (rad) and ``rates`` (rad/s).

    Without periodic disturbances and noise this is a fixed point of the Diagram (up to the
    ramp): the servo's integral term holds the torque that balances the steady joint friction
    (the part the estimator's torque model leaves out, so the estimates are exact), the drive
    holds that torque, bearing and ring states are in steady sliding.

    Parameters
    ----------
    table : TableDiagram
        The built table.
    context : Context
        A Context of ``table.diagram``, changed in place.
    angles : sequence of float
        Gimbal angles, outer, middle, inner (rad).
    rates : sequence of float
        Gimbal rates (rad/s).
    """
    gimbal_angles = np.array(angles, dtype=float)
    plant = table.model.plant
    plant_context = plant.CreateDefaultContext()
    plant.SetPositions(plant_context, gimbal_angles)
    gravity = plant.CalcGravityGeneralizedForces(plant_context)
    unbalance = table.model.unbalance
    for axis, handles in zip(table.model.axes, table.axes, strict=True):
        i = axis.index
        _set_axis(handles, axis, context, float(angles[i]), float(rates[i]), float(gravity[i]), unbalance)
    gimbal_context = table.gimbals.GetMyMutableContextFromRoot(context)
    gimbal_context.get_mutable_discrete_state(0).SetFromVector(np.r_[gimbal_angles, rates])
    if table.commands is not None:
        for i, generator in enumerate(table.commands):
            generator.set_ramp(context, float(angles[i]))
    if table.compensation is not None:
        table.compensation.set_feedforward(context, table.compensation.feedforward(gimbal_angles))
    if table.mode == "analysis":  # the exported inputs sit at their operating values
        diagram = table.diagram
        diagram.GetInputPort("joint_torque").FixValue(context, np.zeros(3))
        for axis in table.model.axes:
            i = axis.index
            # The command the closed loop's servo gives there: the torque the drive holds.
            command = -steady_joint_friction(axis, float(rates[i])) - float(gravity[i])
            values = {
                "commanded_angle": float(angles[i]),
                "commanded_rate": float(rates[i]),
                "sensor_noise": 0.0,
                "torque_noise": 0.0,
                "torque_feedforward": feedforward_torque(float(gravity[i]), unbalance),
                "torque_injection": 0.0,
                "torque_command": command,
            }
            names = OPEN_AXIS_INPUTS[2:] if i == table.open_axis else ANALYSIS_INPUTS
            for name in names:
                diagram.GetInputPort(f"{axis.name}_{name}").FixValue(context, [values[name]])


def subsystem_names(diagram: Diagram, max_depth: int = 99) -> list[str]:
    """Names of every subsystem down to ``max_depth`` levels of nesting (1: the top level).

    Parameters
    ----------
    diagram : Diagram
        The Diagram.
    max_depth : int, optional
        Levels of nesting to descend (default 99).

    Returns
    -------
    list of str
        The names, depth first.
    """
    names = []
    for system in diagram.GetSystems():
        names.append(system.get_name())
        if isinstance(system, Diagram) and max_depth > 1:
            names.extend(subsystem_names(system, max_depth - 1))
    return names
