"""Time-domain simulation of the table Diagram (seeded, reproducible).

:func:`simulate` runs all three axes from a steady operating point and returns the logged
signals; :func:`run_chunks` yields them chunk by chunk and clears the loggers, so memory is
bounded by the chunk, not the run (what the on-line autocorrelator of the rate-stability model
consumes).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator, Sequence

import numpy as np
from pydrake.systems.analysis import Simulator

from ttdesign.analysis.stepping import TickSimulator
from ttdesign.design import Design
from ttdesign.models.diagram import TableDiagram, set_operating_point
from ttdesign.models.fast_diagram import simulation_table
from ttdesign.models.params import position_command, rate_command, table_model
from ttdesign.models.systems.servo import CommandParams

__all__ = ["SimulationResult", "make_simulator", "prepare", "run_chunks", "simulate", "rate_commands"]


@dataclasses.dataclass
class SimulationResult:
    """Logged signals (SI), each an array (samples, 3) or (samples, 6) for the gimbal state,
    sampled every servo period; ``time`` in s; ``commanded`` the command generators' angles."""

    time: np.ndarray
    signals: dict[str, np.ndarray]
    seed: int
    rates: tuple[float, ...]  #: commanded rates (rad/s): outer, middle, inner

    @property
    def angle(self) -> np.ndarray:
        return self.signals["state"][:, :3]

    @property
    def rate(self) -> np.ndarray:
        return self.signals["state"][:, 3:]


def rate_commands(design: Design, rates: Sequence[float], start: Sequence[float] | None = None) -> list[CommandParams]:
    """Rate-mode commands for the three axes (a zero rate holds position)."""
    start = start if start is not None else design.rate_test.hold_angles
    out = []
    for rate, angle in zip(rates, start, strict=True):
        if rate == 0.0:
            out.append(position_command(design, angle))
        else:
            out.append(rate_command(design, rate, angle))
    return out


def make_simulator(table: TableDiagram, tick: bool = True) -> Simulator | TickSimulator:
    """The simulator of ``table``: for the fast forms (every discrete update at the servo
    period, no continuous state) a :class:`~ttdesign.analysis.stepping.TickSimulator`, the
    same states and logs as Drake's ``Simulator`` at a fraction of its bookkeeping; else, or
    with ``tick=False``, Drake's ``Simulator``."""
    if table.fast and tick:
        try:
            return TickSimulator(table.diagram, table.publishers, handlers=(table.gimbals,))
        except ValueError:
            pass  # a log period that is not a power-of-two multiple of the servo period
    return Simulator(table.diagram)


def prepare(
    design: Design,
    commands: Sequence[CommandParams],
    seed: int | None = None,
    log_period: float | None = None,
    fast: bool = True,
    tick: bool = True,
) -> tuple[TableDiagram, Simulator | TickSimulator]:
    """Build the Diagram for ``commands``, put it on their steady operating point, seed the
    noise sources (``seed``, default ``simulation.seed``) and return it with its Simulator.
    ``fast``: the components' fast forms (:mod:`ttdesign.models.fast_diagram`), the same
    difference equation without a Python call per servo period; else the reference Diagram.
    ``tick``: as :func:`make_simulator`'s."""
    table = simulation_table(table_model(design), commands, log_period, seed, fast=fast)
    simulator = make_simulator(table, tick)
    context = simulator.get_mutable_context()
    angles = [c.start for c in commands]
    rates = [c.rate for c in commands]
    set_operating_point(table, context, angles, rates)
    simulator.Initialize()
    return table, simulator


def _drain(table: TableDiagram, context) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    log = table.loggers["signals"].FindMutableLog(context)
    time = log.sample_times().copy()
    data = log.data().T.copy()
    log.Clear()
    if table.log_matrix is not None:
        data = data @ table.log_matrix.T
    signals, column = {}, 0
    for name, width in table.log_layout:
        signals[name] = data[:, column : column + width]
        column += width
    return time, signals


def run_chunks(
    table: TableDiagram,
    simulator: Simulator | TickSimulator,
    duration: float,
    chunk: float = 1.0,
    progress: Callable[[float], None] | None = None,
) -> Iterator[tuple[np.ndarray, dict[str, np.ndarray]]]:
    """Advance by ``duration`` (s) in chunks, yielding each chunk's logged signals."""
    context = simulator.get_mutable_context()
    start = context.get_time()
    end = start + duration
    now = start
    while now < end - 1e-12:
        step = min(chunk, end - now)
        simulator.AdvanceTo(now + step)
        now = context.get_time()
        if progress is not None:
            progress(step)
        yield _drain(table, context)


def simulate(
    design: Design,
    rates: Sequence[float],
    duration: float,
    seed: int | None = None,
    start: Sequence[float] | None = None,
    progress: Callable[[float], None] | None = None,
    fast: bool = True,
) -> SimulationResult:
    """Simulate ``duration`` s with the axes commanded at ``rates`` (rad/s, 0 holds position)
    from ``start`` (default the rate-test hold angles); all signals logged every period.
    ``fast``: as :func:`prepare`."""
    commands = rate_commands(design, rates, start)
    table, simulator = prepare(design, commands, seed, fast=fast)
    times, parts = [], []
    for time, signals in run_chunks(table, simulator, duration, progress=progress):
        times.append(time)
        parts.append(signals)
    signals = {k: np.vstack([p[k] for p in parts]) for k in parts[0]}
    used_seed = design.simulation.seed if seed is None else seed
    return SimulationResult(np.concatenate(times), signals, used_seed, tuple(c.rate for c in commands))
