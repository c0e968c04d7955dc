"""The peak motor torque an axis's loop needs (Table 10: peak torque output 5 ft-lb): its
response to a command accelerating at ``tuning.max_acceleration`` plus what holds the axis at
the top rate. The tuner constrains it, the compliance reports it. SI units (N m, rad/s^2).
"""

from __future__ import annotations

import numpy as np

from ttdesign.analysis.linearize import LinearModel, simulate_linear
from ttdesign.analysis.rate_stability import RateAnalyzer
from ttdesign.models.diagram import steady_joint_friction

__all__ = ["TORQUE_SECONDS", "holding_torque", "parabolic_command", "peak_torque", "peak_torque_of", "torque_model"]

#: Seconds of the parabolic command behind the peak torque.
TORQUE_SECONDS = 12.0


def holding_torque(analyzer: RateAnalyzer, axis: int) -> float:
    """What holds ``axis`` at the top rate (N m): bearing drag, ring friction, the whole
    gravity unbalance."""
    design = analyzer.design
    steady = steady_joint_friction(analyzer.model.axes[axis], design.rate_test.rate_max)
    return abs(steady) + analyzer.unbalance_amplitude(axis)


def parabolic_command(acceleration: float, period: float, steps: int) -> np.ndarray:
    """A command accelerating at ``acceleration`` (rad/s^2) for ``steps`` periods: columns
    commanded angle (the command generator's sum of the rate) and commanded rate ``a k T``."""
    k = np.arange(steps)
    return np.column_stack([acceleration * period * period * k * (k - 1) / 2.0, acceleration * k * period])


def peak_torque_of(loop: LinearModel, acceleration: float, hold: float) -> float:
    """Peak motor torque (N m) of ``loop`` (a closed loop of
    :func:`~ttdesign.analysis.closed_loop.close_loop`) following a command accelerating at
    ``acceleration`` (rad/s^2) for :data:`TORQUE_SECONDS`, at its largest over the transient,
    plus ``hold`` (N m)."""
    steps = round(TORQUE_SECONDS / loop.period)
    response = simulate_linear(torque_model(loop), parabolic_command(acceleration, loop.period, steps))
    return float(np.abs(response[:, 0]).max()) + hold


def torque_model(loop: LinearModel) -> LinearModel:
    """The loop from the commanded angle and rate (inputs 0, 1 of
    :func:`~ttdesign.analysis.closed_loop.close_loop`) to the axis torque (output 3); of a
    derivative loop, the same selection of its derivative matrices."""
    return loop.select(loop.input_names[:2], [loop.output_names[3]])


def peak_torque(analyzer: RateAnalyzer, axis: int, acceleration: float) -> float:
    """Peak motor torque (N m) to follow a command accelerating at ``acceleration`` (rad/s^2):
    the drive's response to the parabolic command (``commanded_rate = a t``, ``commanded_angle
    = a t^2 / 2``) on the closed loop at the lowest sweep rate, at its largest over the
    transient, plus what holds the axis at the top rate (bearing drag, ring friction, the whole
    gravity unbalance)."""
    loop = analyzer.linear_model(axis, analyzer.design.rate_test.rate_min)
    return peak_torque_of(loop, acceleration, holding_torque(analyzer, axis))
