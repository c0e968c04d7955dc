"""The tick simulator against Drake's own ``Simulator``: the same Diagram, the same calls, the
same states and logs to the bit; and the Diagrams it refuses, each with one clear reason."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, Integrator, LogVectorOutput, ZeroOrderHold

from ttdesign.analysis.simulate import make_simulator, prepare, rate_commands
from ttdesign.analysis.stepping import TickSimulator, tick_period
from ttdesign.design import load_design, units
from ttdesign.models.diagram import set_operating_point
from ttdesign.models.fast_diagram import simulation_table
from ttdesign.models.params import table_model

#: Three axes moving; boundaries on ticks and between them, one repeated, across the noise
#: window's reloads (every 1024 ticks) and the unbalance hold's resampling (every 8).
RATES = [10 * units.DEG, -3 * units.DEG, 0.01 * units.DEG]
BOUNDARIES = (0.25, 0.5, 0.5 + 1e-4, 1.0, 1.0, 2.2)


def _state(context) -> np.ndarray:
    groups = range(context.num_discrete_state_groups())
    return np.concatenate([context.get_discrete_state(i).CopyToVector() for i in groups])


def _run(design, kind: str, start_tick: int = 0, state=None, boundaries=BOUNDARIES):
    commands = rate_commands(design, RATES)
    table = simulation_table(table_model(design), commands)
    if kind == "drake":
        simulator = Simulator(table.diagram)
    else:
        simulator = TickSimulator(table.diagram, table.publishers, handlers=(table.gimbals,))
    context = simulator.get_mutable_context()
    if state is None:
        set_operating_point(table, context, [c.start for c in commands], [c.rate for c in commands])
    else:
        context.SetTime(start_tick * design.simulation.servo_period)
        offset = 0
        for i in range(context.num_discrete_state_groups()):
            size = context.get_discrete_state(i).size()
            context.SetDiscreteState(i, state[offset : offset + size])
            offset += size
    simulator.Initialize()
    offset = context.get_time()
    for boundary in boundaries:
        simulator.AdvanceTo(offset + boundary)
    log = table.loggers["signals"].FindLog(context)
    return log.sample_times().copy(), log.data().copy(), _state(context), context.get_time()


@pytest.mark.parametrize(
    "overrides", [[], ["estimator.kind=three_state", "bearing.type=air"]], ids=["default", "three-state-air"]
)
def test_tick_simulator_is_drakes_simulator(overrides):
    design = load_design(overrides=overrides)
    drake, tick = _run(design, "drake"), _run(design, "tick")
    assert drake[0].size == 2253  # a sample at every tick to 2.2 s (ticks 0 .. 2252); none off the grid
    for name, a, b in zip(("sample times", "logged samples", "final state", "final time"), drake, tick, strict=True):
        assert np.array_equal(a, b), name


def test_tick_simulator_resumes_as_drakes():
    """From a saved state at a tick that is neither a noise window's start nor an unbalance
    resampling (what a checkpoint of the simulated sweep does), over another window."""
    design = load_design()
    state = _run(design, "tick", boundaries=(1027 / 1024,))[2]
    drake, tick = (_run(design, kind, 1027, state, boundaries=(0.75, 1.3)) for kind in ("drake", "tick"))
    for name, a, b in zip(("sample times", "logged samples", "final state", "final time"), drake, tick, strict=True):
        assert np.array_equal(a, b), name


def test_simulation_runs_the_fast_forms_on_the_tick_simulator():
    design = load_design()
    commands = rate_commands(design, [0.0] * 3)
    assert isinstance(prepare(design, commands)[1], TickSimulator)
    assert isinstance(prepare(design, commands, fast=False)[1], Simulator)
    assert isinstance(prepare(design, commands, tick=False)[1], Simulator)  # the fast forms on Drake's
    # a log period that is not a power-of-two multiple of the servo period: Drake's Simulator
    table = simulation_table(table_model(design), commands, log_period=3 * design.simulation.servo_period)
    assert isinstance(make_simulator(table), Simulator)


def _diagram(*systems, source_size: int = 1):
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource(np.ones(source_size)))
    for system in systems:
        builder.AddSystem(system)
        builder.Connect(source.get_output_port(), system.get_input_port())
    logger = LogVectorOutput(source.get_output_port(), builder, 0.01)
    return builder.Build(), logger


def test_refusals():
    with pytest.raises(ValueError, match="one period at offset zero"):  # continuous state
        TickSimulator(_diagram(Integrator(1))[0])
    with pytest.raises(ValueError, match="one period at offset zero"):  # two periods
        TickSimulator(_diagram(ZeroOrderHold(0.01, 1), ZeroOrderHold(0.02, 1))[0])
    diagram, logger = _diagram(ZeroOrderHold(0.01, 1))
    assert tick_period(diagram) == 0.01
    with pytest.raises(ValueError, match="may not be its forced one"):  # a leaf of unknown updates
        TickSimulator(diagram)
    simulator = TickSimulator(diagram, handlers=[s for s in diagram.GetSystems() if isinstance(s, ZeroOrderHold)])
    simulator.Initialize()
    simulator.AdvanceTo(0.05)
    with pytest.raises(ValueError, match=r"cannot advance to 0\.01 s"):
        simulator.AdvanceTo(0.01)
    with pytest.raises(ValueError, match="not a power-of-two multiple of the tick"):
        TickSimulator(diagram, [(logger, 0.03)], handlers=list(diagram.GetSystems())[1:2])
