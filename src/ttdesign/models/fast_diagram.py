"""The simulation Diagram from the components' fast forms (:mod:`ttdesign.models.systems.fast`).

Same table, same components, same parameters and the same difference equation as the
reference Diagram of :func:`ttdesign.models.diagram.build_table_diagram`, wired flat and from
Drake's C++ systems only, so that a servo period costs no Python call (the noise window loader
runs once every :data:`~ttdesign.models.systems.fast.NOISE_WINDOW` periods). Each physical
component is one named system: ``<axis> Inductosyn`` (or ``optical encoder``), ``<axis> ac
induction motor drive``, ``<axis> magnetic bearing`` (or ``air bearing``), ``<axis> roll
rings`` (or ``slip rings``), ``<axis> servo computer: command generator, state estimator (l1,
l2), servo G_p, G_R`` (``(l1, l2, l3)`` with the three-state estimator), the gimbals
(``DiscreteTimeApproximation`` of the SDF MultibodyPlant, as in the reference, the test
package merged into the inner gimbal), the noise
sources and the unbalance feedforward; the rest are multiplexers that gather each component's
input vector.

The servo computer is one system because it is one physical component: the command
generator, the state estimator and the servo laws (with the compensation torque held over a
period) are software on the one computer of each axis servo, linear difference equations at
the same servo period, so their interconnection is one ``AffineSystem``
(:class:`~ttdesign.models.systems.fast.FastServoComputer`). The reference Diagram keeps them
as three systems, each what the design card names, for the SVG and the linearization. Merged,
the fast Diagram has 12 fewer leaf systems (four per axis: three of the software parts'
systems, the compensation hold and their multiplexers less one), and Drake's bookkeeping per
leaf and period is what the simulation's cost scales with (docs/measurements.md).

What differs from the reference Diagram, and why it is the same function:

- no per-axis sub-diagram and no one-wide demultiplexers: a component reads the output vector
  of its source whole (the servo computer reads the drive's ``[axis_torque, modelled_torque]``,
  the drive the servo computer's whole output vector, the unbalance feedforward the three
  servo computers'), with zero weights on what it ignores;
- the motor, bearing and ring torques reach the gimbals summed by one ``MatrixGain`` at the
  plant's actuation input (the reference splits them between actuation and applied force,
  which the plant adds);
- the servo computer's compensation torque for the next period is ``J w_r w_i I + ff`` (the
  reference computes the same sum as ``torque - J w_r e + disturbance``), and its matrices
  are the products of the reference primitives' (sums in another order: the last bits of
  roundoff differ);
- the gimbals' plant has the test package and the inner gimbal as one body
  (:func:`ttdesign.models.plant.build_simulation_plant`: they are welded, so the dynamics are
  the same, with one body fewer in each articulated-body pass);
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
    LOGGED,
    AxisHandles,
    TableDiagram,
    _add_gimbals,
    build_table_diagram,
)
from ttdesign.models.params import AxisModel, TableModel
from ttdesign.models.plant import build_simulation_plant
from ttdesign.models.systems.fast import (
    FastDrive,
    FastNoise,
    FastRings,
    FastServoComputer,
    FastUnbalance,
    fast_sensor,
)
from ttdesign.models.systems.noise import NoiseParams
from ttdesign.models.systems.servo import CommandParams
from ttdesign.models.variants import bearing_kind, ring_kind, sensor_kind

__all__ = ["STATE_LAYOUT", "build_fast_table", "computer_label", "noise_params", "simulation_table"]

#: Names the layout of the fast Diagram's discrete state (what a simulated sweep's checkpoints
#: hold): a checkpoint is resumed only into a Diagram of the same layout.
STATE_LAYOUT = "servo computers, drive ripple, bearing last angle, rings previous z, unbalance hold phase"


def _mux(builder: DiagramBuilder, name: str, sources: Sequence[OutputPort]) -> OutputPort:
    """A named multiplexer of ``sources`` (their sizes) and its output."""
    mux = builder.AddNamedSystem(name, Multiplexer([s.size() for s in sources]))
    for i, source in enumerate(sources):
        builder.Connect(source, mux.get_input_port(i))
    return mux.get_output_port()


def noise_params(model: TableModel, seed: int, stream: int = 0) -> NoiseParams:
    """The noise sources of the fast Diagram: channels ``<axis>_command_noise``,
    ``<axis>_torque_noise``, ``<axis>_sensor_noise`` per axis, outer first (rms in SI).

    Parameters
    ----------
    model : TableModel
        The table's parameters (each axis's noise rms).
    seed : int
        Seed of the sources.
    stream : int, optional
        Tells apart sources that share a seed.

    Returns
    -------
    NoiseParams
        Nine channels at the servo period.
    """
    channels, rms = [], []
    for axis in model.axes:
        channels += [f"{axis.name}_command_noise", f"{axis.name}_torque_noise", f"{axis.name}_sensor_noise"]
        rms += [axis.command_noise_rms, axis.torque_noise_rms, axis.sensor_noise_rms]
    return NoiseParams(model.design.simulation.servo_period, seed, tuple(channels), tuple(rms), stream)


def _noise(builder: DiagramBuilder, model: TableModel, seed: int, stream: int) -> tuple[FastNoise, list[OutputPort]]:
    params = noise_params(model, seed, stream)
    channels = params.channels
    noise = FastNoise(params)
    builder.AddNamedSystem("noise sources dc, N2, N3 (phi1, phi2, phi3)", noise.source)
    builder.AddNamedSystem("noise window loader (seeded samples)", noise.loader)
    split = builder.AddNamedSystem("noise channels", Demultiplexer(len(channels), 1))
    builder.Connect(noise.source.get_output_port(), split.get_input_port())
    return noise, [split.get_output_port(i) for i in range(len(channels))]


def computer_label(axis: AxisModel) -> str:
    """The display name of ``axis``'s servo computer: what runs on it, named as the
    reference Diagram names each part.

    Parameters
    ----------
    axis : AxisModel
        The axis (its name and estimator kind).

    Returns
    -------
    str
        The name, ``"<axis> servo computer: ..."``.
    """
    gains = "l1, l2" if axis.estimator.kind == "two_state" else "l1, l2, l3"
    youla = ", Youla filter Q" if axis.youla is not None else ""
    return f"{axis.name} servo computer: command generator, state estimator ({gains}), servo G_p, G_R{youla}"


def _add_axis(builder, axis, command: CommandParams, angle, rate, noise) -> AxisHandles:
    """One axis's components (the servo computer's inputs wired later)."""
    n, i = axis.name, axis.index
    youla = axis.youla.flown(command.rate) if axis.youla is not None else None
    computer = FastServoComputer(command, axis.estimator, axis.servo, i, youla)
    builder.AddNamedSystem(computer_label(axis), computer.system)
    sensor = fast_sensor(axis.sensor)
    builder.AddNamedSystem(f"{n} {sensor_kind(axis.sensor_kind).label}", sensor.system)
    builder.Connect(_mux(builder, f"{n} sensor inputs", [angle, noise[3 * i + 2]]), sensor.system.get_input_port())
    drive = FastDrive(axis.drive)
    builder.AddNamedSystem(f"{n} ac induction motor drive", drive.system)
    drive_in = [computer.system.get_output_port(), angle, noise[3 * i + 1]]
    builder.Connect(_mux(builder, f"{n} drive inputs", drive_in), drive.system.get_input_port())
    kind = bearing_kind(axis.bearing_kind)
    bearing = kind.fast_system(axis.bearing)
    builder.AddNamedSystem(f"{n} {kind.label}", bearing.system)
    builder.Connect({"true_angle": angle, "true_rate": rate}[kind.fast_input], bearing.system.get_input_port())
    rings = FastRings(axis.rings)
    builder.AddNamedSystem(f"{n} {ring_kind(axis.rings.name).label}", rings.system)
    builder.Connect(angle, rings.system.get_input_port())
    return AxisHandles(n, i, None, sensor, computer, computer, drive, bearing, rings, computer if youla else None)


#: Where each logged signal of an axis comes from in the fast Diagram: (component, output entry).
_SOURCES = {
    "axis_torque": (("drive", 0),),
    "joint_friction_torque": (("bearing", 0), ("rings", 0)),
    "measured_angle": (("sensor", 0),),
    "estimated_angle": (("servo", 1),),
    "estimated_rate": (("servo", 2),),
    "estimated_disturbance": (("servo", 3),),
    "torque_command": (("servo", 0),),
    "commanded_angle": (("servo", 4),),
    "wobble": (("bearing", 1),),
    # fast form only: the two parts of the joint friction apart
    "bearing_torque": (("bearing", 0),),
    "ring_torque": (("rings", 0),),
}


def _add_logger(builder, gimbals, axes, period: float, logged: Sequence[str], bundles: dict):
    """One logger of the raw output vectors used, and the matrix that maps its samples to the
    reference layout ``[state (6), each logged signal (3), commanded_angle (3)]``.

    ``bundles`` maps ``(part, axis index)`` to ``(port, offset)``: a multiplexer's output that
    already carries that component's output vector at ``offset``, which the logger reads in
    its place (fewer input ports to evaluate each tick); other parts are read at their own
    output port."""
    ports: list[OutputPort] = [gimbals.GetOutputPort("state")]
    columns: dict[int, int] = {id(ports[0]): 0}
    width = 6

    def column(port) -> int:
        nonlocal width
        if id(port) not in columns:
            columns[id(port)] = width
            ports.append(port)
            width += port.size()
        return columns[id(port)]

    rows: list[list[tuple[int, float]]] = [[(k, 1.0)] for k in range(6)]
    for signal in (*logged, "commanded_angle"):
        for i, handles in enumerate(axes):
            row = []
            for part, entry in _SOURCES[signal]:
                port, offset = bundles.get((part, i), (getattr(handles, part).system.get_output_port(), 0))
                row.append((column(port) + offset + entry, 1.0))
            rows.append(row)
    matrix = np.zeros((len(rows), width))
    for r, row in enumerate(rows):
        for c, weight in row:
            matrix[r, c] += weight
    logger = LogVectorOutput(_mux(builder, "logged signals", ports), builder, period)
    logger.set_name("log: signals")
    layout = (("state", 6), *((signal, 3) for signal in logged), ("commanded_angle", 3))
    return logger, layout, matrix


def _bundle(builder: DiagramBuilder, name: str, sources: dict) -> tuple[OutputPort, dict]:
    """A named multiplexer of the ports ``sources`` (keyed, in order) and where it holds each:
    ``{key: (its output, offset)}`` (``_add_logger``'s bundles)."""
    port = _mux(builder, name, list(sources.values()))
    offsets = np.cumsum([0] + [source.size() for source in sources.values()])
    return port, {key: (port, int(at)) for key, at in zip(sources, offsets, strict=False)}


def _torques(builder, gimbals, axes) -> dict:
    """Motor, bearing and ring torques of every axis, summed per axis at the plant's actuation.
    Returns where the multiplexer of their output vectors holds each (``_bundle``)."""
    sources, gains = {}, []
    for i, handles in enumerate(axes):
        for part in ("drive", "bearing", "rings"):
            port = sources[(part, i)] = getattr(handles, part).system.get_output_port()
            row = np.zeros((3, port.size()))
            row[i, 0] = 1.0  # the first entry of each: axis torque, drag torque, ring friction
            gains.append(row)
    summed = builder.AddNamedSystem("joint torques (motor + bearing + rings)", MatrixGain(np.hstack(gains)))
    mux, bundles = _bundle(builder, "motor, bearing and ring torques", sources)
    builder.Connect(mux, summed.get_input_port())
    builder.Connect(summed.get_output_port(), gimbals.GetInputPort("actuation"))
    return bundles


def build_fast_table(
    model: TableModel,
    commands: Sequence[CommandParams],
    log_period: float | None,
    seed: int,
    logged: Sequence[str],
    stream: int = 0,
) -> TableDiagram:
    """The simulate-mode table Diagram from the fast forms (see the module docstring); the
    arguments as :func:`ttdesign.models.diagram.build_table_diagram`'s.

    Parameters
    ----------
    model : TableModel
        The table's parameters (SI).
    commands : sequence of CommandParams
        One per axis, outer first.
    log_period : float or None
        The logger's period (s; None: the servo period).
    seed : int
        Seed of the noise sources.
    logged : sequence of str
        The signals logged besides the commanded angle (each a name the fast Diagram can log).
    stream : int, optional
        Tells apart noise sources that share a seed.

    Returns
    -------
    TableDiagram
        The Diagram (``fast`` true) with its handles, logger and noise loader.

    Raises
    ------
    ValueError
        Without one command per axis, or for a signal it cannot log.
    """
    if commands is None or len(commands) != 3:
        raise ValueError("simulate mode needs one command per axis")
    loggable = [s for s in _SOURCES if s != "commanded_angle"]  # always logged, last
    unknown = [s for s in logged if s not in loggable]
    if unknown:
        raise ValueError(f"cannot log {unknown}; loggable: {', '.join(loggable)}")
    builder = DiagramBuilder()
    plant = build_simulation_plant(model.design)
    gimbals, state_split, _, _ = _add_gimbals(builder, model, analysis=False, actuation_only=True, plant=plant)
    noise, channels = _noise(builder, model, seed, stream)
    axes = []
    for axis, command in zip(model.axes, commands, strict=True):
        angle, rate = state_split.get_output_port(axis.index), state_split.get_output_port(3 + axis.index)
        axes.append(_add_axis(builder, axis, command, angle, rate, channels))
    compensation = FastUnbalance(model.unbalance, model.plant, model.design.simulation.servo_period)
    builder.AddNamedSystem("unbalance feedforward", compensation.system)
    computers = {("servo", h.index): h.servo.system.get_output_port() for h in axes}
    computer_outputs, bundles = _bundle(builder, "servo computer outputs", computers)
    # The feedforward reads the three estimated angles alone: a symbolic system copies every
    # input variable at each evaluation, and a selection costs less than 15 more variables.
    estimated = np.zeros((3, computer_outputs.size()))
    for handles in axes:
        at = bundles[("servo", handles.index)][1] + handles.servo.output_index("estimates")  # the angle first
        estimated[handles.index, at] = 1.0
    selection = builder.AddNamedSystem("estimated angles", MatrixGain(estimated))
    builder.Connect(computer_outputs, selection.get_input_port())
    builder.Connect(selection.get_output_port(), compensation.system.get_input_port())
    for handles in axes:
        i = handles.index
        computer_in = [handles.sensor.system.get_output_port(), handles.drive.system.get_output_port(), channels[3 * i]]
        computer_in.append(compensation.system.get_output_port())
        mux = _mux(builder, f"{handles.name} servo computer inputs", computer_in)
        builder.Connect(mux, handles.servo.system.get_input_port())
    bundles.update(_torques(builder, gimbals, axes))
    period = log_period or model.design.simulation.servo_period
    logger, layout, matrix = _add_logger(builder, gimbals, axes, period, logged, bundles)
    diagram = builder.Build()
    diagram.set_name("three-axis test table (fast forms)")
    loggers = {"signals": logger}
    publishers = ((noise.loader, noise.window * noise.params.period), (logger, period))
    return TableDiagram(
        diagram, model, gimbals, tuple(axes), tuple(h.servo for h in axes), compensation, loggers, "simulate", layout,
        log_matrix=matrix, noise=noise, fast=True, publishers=publishers,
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
    The fast forms have no computed-torque feedforward: with
    ``servo.computed_torque_feedforward`` on, the reference systems run.

    Parameters
    ----------
    model : TableModel
        The table's parameters (SI).
    commands : sequence of CommandParams
        One per axis, outer first.
    log_period : float or None, optional
        The logger's period (s; default the servo period).
    seed : int or None, optional
        Seed of the noise sources (default ``simulation.seed``).
    logged : sequence of str, optional
        The signals logged (default angle and rate estimates, axis torque, joint friction torque
        and wobble).
    stream : int, optional
        Tells apart noise sources that share a seed.
    fast : bool, optional
        The fast forms (default) or the reference systems.

    Returns
    -------
    TableDiagram
        The simulate-mode Diagram.
    """
    seed = model.design.simulation.seed if seed is None else seed
    if fast and not model.computed_torque:
        return build_fast_table(model, commands, log_period, seed, logged, stream)
    return build_table_diagram(model, commands, "simulate", log_period, seed, logged, stream=stream)
