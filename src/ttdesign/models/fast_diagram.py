"""The simulation Diagram from the components' fast forms (:mod:`ttdesign.models.systems.fast`).

Same table, same components, same parameters and the same difference equation as the
reference Diagram of :func:`ttdesign.models.diagram.build_table_diagram`, wired flat and from
Drake's C++ systems only, so that a servo period costs no Python call (the noise window loader
runs once every :data:`~ttdesign.models.systems.fast.NOISE_WINDOW` periods). Each physical
component stays one named system: ``<axis> Inductosyn`` (or ``optical encoder``), ``<axis>
state estimator (l1, l2)``, ``<axis> servo G_p, G_R`` (with its one-period compensation hold),
``<axis> ac induction motor drive``, ``<axis> magnetic bearing`` (or ``air bearing``),
``<axis> roll rings`` (or ``slip rings``), ``<axis> command generator``, the gimbals
(``DiscreteTimeApproximation`` of the SDF MultibodyPlant, as in the reference), the noise
sources and the unbalance feedforward; the rest are multiplexers that gather each component's
input vector.

What differs from the reference Diagram, and why it is the same function:

- no per-axis sub-diagram and no one-wide demultiplexers: a component reads the output vector
  of its source whole (the estimator reads the drive's ``[axis_torque, modelled_torque]``, the
  drive the servo's ``[torque_command, compensation]``), with zero weights on what it ignores;
- the motor, bearing and ring torques reach the gimbals summed by one ``MatrixGain`` at the
  plant's actuation input (the reference splits them between actuation and applied force,
  which the plant adds);
- the servo's compensation hold takes ``J w_r w_i I + ff`` from the loop (the reference
  computes the same sum as ``torque - J w_r e + disturbance``);
- one logger of the raw signals; :attr:`TableDiagram.log_matrix` maps them to the layout of
  the reference logger.

It simulates only (double): the linearization keeps the reference Diagram.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.systems.framework import DiagramBuilder, OutputPort
from pydrake.systems.primitives import Demultiplexer, LogVectorOutput, MatrixGain, Multiplexer

from ttdesign.models.diagram import (
    BEARING_LABEL,
    LOGGED,
    RING_LABEL,
    SENSOR_LABEL,
    AxisHandles,
    TableDiagram,
    _add_gimbals,
    build_table_diagram,
)
from ttdesign.models.params import TableModel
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
from ttdesign.models.systems.noise import NoiseParams
from ttdesign.models.systems.servo import CommandParams

__all__ = ["build_fast_table", "simulation_table"]


def _mux(builder: DiagramBuilder, name: str, sources: Sequence[OutputPort]) -> OutputPort:
    """A named multiplexer of ``sources`` (their sizes) and its output."""
    mux = builder.AddNamedSystem(name, Multiplexer([s.size() for s in sources]))
    for i, source in enumerate(sources):
        builder.Connect(source, mux.get_input_port(i))
    return mux.get_output_port()


def _noise(builder: DiagramBuilder, model: TableModel, seed: int, stream: int) -> tuple[FastNoise, list[OutputPort]]:
    channels, rms = [], []
    for axis in model.axes:
        channels += [f"{axis.name}_command_noise", f"{axis.name}_torque_noise", f"{axis.name}_sensor_noise"]
        rms += [axis.command_noise_rms, axis.torque_noise_rms, axis.sensor_noise_rms]
    period = model.design.simulation.servo_period
    noise = FastNoise(NoiseParams(period, seed, tuple(channels), tuple(rms), stream))
    builder.AddNamedSystem("noise sources dc, N2, N3 (phi1, phi2, phi3)", noise.source)
    builder.AddNamedSystem("noise window loader (seeded samples)", noise.loader)
    split = builder.AddNamedSystem("noise channels", Demultiplexer(len(channels), 1))
    builder.Connect(noise.source.get_output_port(), split.get_input_port())
    return noise, [split.get_output_port(i) for i in range(len(channels))]


def _add_axis(builder, axis, command: CommandParams, angle, rate, noise) -> tuple[AxisHandles, FastCommand]:
    """One axis's components (their inputs from the axis's own sources wired later)."""
    n, i = axis.name, axis.index
    cmd = FastCommand(command)
    builder.AddNamedSystem(f"{n} command generator", cmd.system)
    builder.Connect(noise[3 * i], cmd.system.get_input_port())
    sensor = fast_sensor(axis.sensor)
    builder.AddNamedSystem(f"{n} {SENSOR_LABEL[axis.sensor_kind]}", sensor.system)
    builder.Connect(_mux(builder, f"{n} sensor inputs", [angle, noise[3 * i + 2]]), sensor.system.get_input_port())
    estimator = FastEstimator(axis.estimator)
    builder.AddNamedSystem(f"{n} state estimator (l1, l2)", estimator.system)
    servo = FastServo(axis.servo, i)
    builder.AddNamedSystem(f"{n} servo G_p, G_R", servo.loop)
    builder.AddNamedSystem(f"{n} servo compensation, last period", servo.hold)
    builder.Connect(servo.loop.get_output_port(), servo.hold.get_input_port())
    drive = FastDrive(axis.drive)
    builder.AddNamedSystem(f"{n} ac induction motor drive", drive.system)
    drive_in = [servo.loop.get_output_port(), angle, noise[3 * i + 1]]
    builder.Connect(_mux(builder, f"{n} drive inputs", drive_in), drive.system.get_input_port())
    if axis.bearing_kind == "magnetic":
        bearing = FastMagneticBearing(axis.bearing)
        builder.AddNamedSystem(f"{n} {BEARING_LABEL['magnetic']}", bearing.system)
        builder.Connect(angle, bearing.system.get_input_port())
    else:
        bearing = FastAirBearing(axis.bearing)
        builder.AddNamedSystem(f"{n} {BEARING_LABEL['air']}", bearing.system)
        builder.Connect(rate, bearing.system.get_input_port())
    rings = FastRings(axis.rings)
    builder.AddNamedSystem(f"{n} {RING_LABEL[axis.rings.name]}", rings.system)
    builder.Connect(angle, rings.system.get_input_port())
    estimator_in = [sensor.system.get_output_port(), drive.system.get_output_port(), servo.hold.get_output_port()]
    builder.Connect(_mux(builder, f"{n} estimator inputs", estimator_in), estimator.system.get_input_port())
    return AxisHandles(n, i, None, sensor, estimator, servo, drive, bearing, rings), cmd


#: Where each logged signal of an axis comes from in the fast Diagram: (component, output entry).
_SOURCES = {
    "axis_torque": (("drive", 0),),
    "joint_friction_torque": (("bearing", 0), ("rings", 0)),
    "measured_angle": (("sensor", 0),),
    "estimated_angle": (("estimator", 0),),
    "estimated_rate": (("estimator", 1),),
    "estimated_disturbance": (("estimator", 2),),
    "torque_command": (("servo", 0),),
    "wobble": (("bearing", 1),),
    # fast form only: the two parts of the joint friction apart
    "bearing_torque": (("bearing", 0),),
    "ring_torque": (("rings", 0),),
}


def _add_logger(builder, gimbals, axes, commands, period: float, logged: Sequence[str]):
    """One logger of the raw output vectors used, and the matrix that maps its samples to the
    reference layout ``[state (6), each logged signal (3), commanded_angle (3)]``."""
    ports: list[OutputPort] = [gimbals.GetOutputPort("state")]
    offsets: dict[tuple, int] = {("state",): 0}
    width = 6

    def column(key, port) -> int:
        nonlocal width
        if key not in offsets:
            offsets[key] = width
            ports.append(port)
            width += port.size()
        return offsets[key]

    rows: list[list[tuple[int, float]]] = [[(k, 1.0)] for k in range(6)]
    for signal in (*logged, "commanded_angle"):
        for i, handles in enumerate(axes):
            if signal == "commanded_angle":
                rows.append([(column(("command", i), commands[i].system.get_output_port()), 1.0)])
                continue
            row = []
            for part, entry in _SOURCES[signal]:
                component = getattr(handles, part)
                port = component.loop.get_output_port() if part == "servo" else component.system.get_output_port()
                row.append((column((part, i), port) + entry, 1.0))
            rows.append(row)
    matrix = np.zeros((len(rows), width))
    for r, row in enumerate(rows):
        for c, weight in row:
            matrix[r, c] += weight
    logger = LogVectorOutput(_mux(builder, "logged signals", ports), builder, period)
    logger.set_name("log: signals")
    layout = (("state", 6), *((signal, 3) for signal in logged), ("commanded_angle", 3))
    return logger, layout, matrix


def _torques(builder, gimbals, axes) -> None:
    """Motor, bearing and ring torques of every axis, summed per axis at the plant's actuation."""
    sources, gains = [], []
    for i, handles in enumerate(axes):
        for part in ("drive", "bearing", "rings"):
            port = getattr(handles, part).system.get_output_port()
            sources.append(port)
            row = np.zeros((3, port.size()))
            row[i, 0] = 1.0  # the first entry of each: axis torque, drag torque, ring friction
            gains.append(row)
    summed = builder.AddNamedSystem("joint torques (motor + bearing + rings)", MatrixGain(np.hstack(gains)))
    builder.Connect(_mux(builder, "motor, bearing and ring torques", sources), summed.get_input_port())
    builder.Connect(summed.get_output_port(), gimbals.GetInputPort("actuation"))


def build_fast_table(
    model: TableModel,
    commands: Sequence[CommandParams],
    log_period: float | None,
    seed: int,
    logged: Sequence[str],
    stream: int = 0,
) -> TableDiagram:
    """The simulate-mode table Diagram from the fast forms (see the module docstring); the
    arguments as :func:`ttdesign.models.diagram.build_table_diagram`'s."""
    if commands is None or len(commands) != 3:
        raise ValueError("simulate mode needs one command per axis")
    unknown = [s for s in logged if s not in _SOURCES]
    if unknown:
        raise ValueError(f"cannot log {unknown}; loggable: {', '.join(_SOURCES)}")
    builder = DiagramBuilder()
    gimbals, state_split, _, _ = _add_gimbals(builder, model, analysis=False, actuation_only=True)
    noise, channels = _noise(builder, model, seed, stream)
    axes, generators = [], []
    for axis, command in zip(model.axes, commands, strict=True):
        angle, rate = state_split.get_output_port(axis.index), state_split.get_output_port(3 + axis.index)
        handles, cmd = _add_axis(builder, axis, command, angle, rate, channels)
        axes.append(handles)
        generators.append(cmd)
    compensation = FastUnbalance(model.unbalance, model.plant)
    builder.AddNamedSystem("unbalance feedforward", compensation.system)
    builder.AddNamedSystem("unbalance feedforward, held 8 periods", compensation.hold)
    estimates = [h.estimator.system.get_output_port() for h in axes]
    builder.Connect(_mux(builder, "estimated angles", estimates), compensation.system.get_input_port())
    builder.Connect(compensation.system.get_output_port(), compensation.hold.get_input_port())
    for handles, cmd in zip(axes, generators, strict=True):
        servo_in = [cmd.system.get_output_port(), handles.estimator.system.get_output_port()]
        servo_in.append(compensation.hold.get_output_port())
        builder.Connect(_mux(builder, f"{handles.name} servo inputs", servo_in), handles.servo.loop.get_input_port())
    _torques(builder, gimbals, axes)
    period = log_period or model.design.simulation.servo_period
    logger, layout, matrix = _add_logger(builder, gimbals, axes, generators, period, logged)
    diagram = builder.Build()
    diagram.set_name("three-axis test table (fast forms)")
    loggers = {"signals": logger}
    return TableDiagram(
        diagram, model, gimbals, tuple(axes), tuple(generators), compensation, loggers, "simulate", layout,
        log_matrix=matrix, noise=noise, fast=True,
    )  # fmt: skip


def simulation_table(
    model: TableModel,
    commands: Sequence[CommandParams],
    log_period: float | None = None,
    seed: int | None = None,
    logged: Sequence[str] = LOGGED,
    stream: int = 0,
    fast: bool = True,
) -> TableDiagram:
    """The simulate-mode table Diagram: from the fast forms (:func:`build_fast_table`), or with
    ``fast=False`` the reference systems (:func:`ttdesign.models.diagram.build_table_diagram`).
    ``seed`` defaults to ``simulation.seed``. The fast forms have no computed-torque
    feedforward: with ``servo.computed_torque_feedforward`` on, the reference systems run."""
    seed = model.design.simulation.seed if seed is None else seed
    if fast and not model.computed_torque:
        return build_fast_table(model, commands, log_period, seed, logged, stream)
    return build_table_diagram(model, commands, "simulate", log_period, seed, logged, stream=stream)
