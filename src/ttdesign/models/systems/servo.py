"""The axis servo compensation of Fig. 4 and the command system (Eq. 7, Table 10).

Position loop ``G_p(s) = w_p`` on the position estimate, rate loop
``G_R(s) = J w_r (1 + w_i / s)`` on the rate estimate:

    rate_reference = commanded_rate + w_p (commanded_angle - estimated_angle)
    torque_command = J w_r (e + w_i integral(e)) - estimated_disturbance + torque_feedforward,
    e = rate_reference - estimated_rate.

With the estimator exact, the closed loop's characteristic polynomial is
``s^3 + w_r s^2 + w_r (w_p + w_i) s + w_r w_i w_p``; the rate-loop integrator makes the
position loop type 2 (a ramp is followed without steady error) and rejects constant drag.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    DiscreteTimeIntegrator,
    LinearSystem,
    Multiplexer,
)

from ttdesign.models.systems.disturbance import Disturbance

__all__ = [
    "ServoParams",
    "CommandParams",
    "closed_loop_polynomial",
    "AxisServo",
    "CommandGenerator",
    "command_disturbances",
]


@dataclasses.dataclass(frozen=True)
class ServoParams:
    """Servo gains (rad/s) and the model inertia J (kg m^2); ``peak_torque`` limits the
    integrator (anti-windup). ``integral_compensates``: the integral term is reported as
    compensation (two-state estimator); with a three-state estimator the estimated disturbance
    carries the constant load and the compensation is the feedforward alone."""

    period: float
    inertia: float
    position_gain: float
    rate_gain: float
    integral_gain: float
    peak_torque: float
    integral_compensates: bool = True

    def gains(self) -> np.ndarray:
        """``[w_p, w_r, w_i, J]``, the servo's numeric parameter."""
        return np.array([self.position_gain, self.rate_gain, self.integral_gain, self.inertia])

    def steady_state(self, load: float, feedforward: float) -> tuple[float, float, float]:
        """The servo at rest on a steady operating point, holding ``load`` (N m: the torque the
        feedforward ``feedforward`` (N m) leaves to the loop): ``(integral, compensation,
        model_torque)``, the rate-error integral (rad) whose term ``J w_r w_i I`` carries the
        load, the last period's compensation torque (N m) and the model torque the estimator
        sees (applied less compensation, N m). With ``integral_compensates`` the integral
        carries the load and the estimator sees none of it; otherwise the integral rests at 0,
        the compensation is the feedforward alone and the estimator's disturbance state takes
        the load."""
        if self.integral_compensates:
            integral = load / (self.inertia * self.rate_gain * max(self.integral_gain, 1e-300))
            return integral, load + feedforward, 0.0
        return 0.0, feedforward, load


def closed_loop_polynomial(params: ServoParams) -> np.ndarray:
    """The continuous-time closed-loop characteristic polynomial (exact estimator), highest power
    first: ``s^3 + w_r s^2 + w_r (w_p + w_i) s + w_r w_i w_p``.

    Parameters
    ----------
    params : ServoParams
        The servo gains ``w_p``, ``w_r``, ``w_i`` (rad/s).

    Returns
    -------
    numpy.ndarray
        The four coefficients (1, 1/s, 1/s^2, 1/s^3).
    """
    wp, wr, wi = params.position_gain, params.rate_gain, params.integral_gain
    return np.array([1.0, wr, wr * (wp + wi), wr * wi * wp])


class AxisServo(Diagram):
    """Cascade position and rate loops with rate-loop integral action (Fig. 4), discrete at the
    servo period, from Drake primitives (a discrete ``LinearSystem``; no Python per step).

    Inputs (SI): ``commanded_angle``, ``commanded_rate``, ``estimated_angle``,
    ``estimated_rate``, ``estimated_disturbance`` (N m), ``torque_feedforward`` (N m). State:
    the integral of the rate error (rad) and the last period's compensation torque (N m).
    Outputs: ``torque_command`` (N m, direct feedthrough) and ``compensation_torque`` (N m,
    from state): the part of the last period's command that cancels what the estimator's model
    leaves out, the integral term ``J w_r w_i integral`` (constant drag, residual unbalance)
    plus the unbalance feedforward. The estimator takes it off the applied torque, so a constant
    drag does not bias its estimates. With a three-state estimator (``integral_compensates``
    false) the compensation is the feedforward alone: the estimator's disturbance state then
    takes the constant load (had it also been told the integral's torque, the two would cancel
    and leave the integral uncontrolled, an unstable loop). The drive limits the torque; the
    integral is not clamped.
    """

    INPUTS = (
        "commanded_angle",
        "commanded_rate",
        "estimated_angle",
        "estimated_rate",
        "estimated_disturbance",
        "torque_feedforward",
    )

    def __init__(self, params: ServoParams):
        super().__init__()
        self.params = params
        loop, hold = self.coefficients(params)
        builder = DiagramBuilder()
        inputs = builder.AddNamedSystem("inputs", Multiplexer(len(self.INPUTS)))
        self._loop = builder.AddNamedSystem("G_p, G_R", LinearSystem(*loop, params.period))
        # compensation+ = J w_r w_i I + feedforward = torque - J w_r e + disturbance, held one
        # period (state output, no feedthrough: it closes no algebraic loop with the estimator).
        hold_inputs = builder.AddNamedSystem("torque and inputs", Multiplexer(1 + len(self.INPUTS)))
        self._hold = builder.AddNamedSystem("compensation, last period", LinearSystem(*hold, params.period))
        builder.Connect(inputs.get_output_port(), self._loop.get_input_port())
        builder.Connect(self._loop.get_output_port(), hold_inputs.get_input_port(0))
        builder.Connect(hold_inputs.get_output_port(), self._hold.get_input_port())
        for i, name in enumerate(self.INPUTS):
            builder.ExportInput(inputs.get_input_port(i), name)
            builder.ConnectInput(name, hold_inputs.get_input_port(1 + i))
        builder.ExportOutput(self._loop.get_output_port(), "torque_command")
        builder.ExportOutput(self._hold.get_output_port(), "compensation_torque")
        builder.BuildInto(self)

    @classmethod
    def coefficients(cls, params: ServoParams) -> tuple[tuple, tuple]:
        """``(A, B, C, D)`` of the loop and of the compensation hold for ``params``."""
        wp, wr, wi, j = params.gains()
        # Rate error e = [w_p, 1, -w_p, -1, 0, 0] . inputs; I+ = I + T e;
        # torque = J w_r (e + w_i I) - disturbance + feedforward;
        # compensation+ = J w_r w_i I + feedforward (output one period later), or the
        # feedforward alone.
        e = np.array([[wp, 1.0, -wp, -1.0, 0.0, 0.0]])
        d = j * wr * e + np.array([[0.0, 0.0, 0.0, 0.0, -1.0, 1.0]])
        loop = (np.eye(1), params.period * e, np.array([[j * wr * wi]]), d)
        if params.integral_compensates:
            hold_b = np.hstack([[[1.0]], -j * wr * e + np.array([[0.0, 0.0, 0.0, 0.0, 1.0, 0.0]])])
        else:
            hold_b = np.array([[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]])
        hold = (np.zeros((1, 1)), hold_b, np.eye(1), np.zeros((1, 1 + len(cls.INPUTS))))
        return loop, hold

    def coefficient_targets(self, params: ServoParams) -> list[tuple[LinearSystem, tuple]]:
        """The servo's two ``LinearSystem`` primitives with their ``(A, B, C, D)`` for
        ``params`` (same period and sizes): what retuning a built Diagram replaces."""
        loop, hold = self.coefficients(params)
        return [(self._loop, loop), (self._hold, hold)]

    def set_integral(self, context, value: float, compensation: float) -> None:
        """Set the rate-error integral (rad) and the last period's compensation torque (N m)
        in the root ``context``."""
        self._loop.GetMyMutableContextFromRoot(context).get_mutable_discrete_state(0).SetFromVector([value])
        self._hold.GetMyMutableContextFromRoot(context).get_mutable_discrete_state(0).SetFromVector([compensation])

    def set_steady_integral(self, context, load: float, feedforward: float) -> float:
        """Put the servo in the root ``context`` on the steady state of
        :meth:`ServoParams.steady_state`; returns the model torque the estimator sees (N m)."""
        integral, compensation, model_torque = self.params.steady_state(load, feedforward)
        self.set_integral(context, integral, compensation)
        return model_torque

    def integral(self, context) -> float:
        """The rate-error integral (rad) held in the root ``context``."""
        return float(self._loop.GetMyContextFromRoot(context).get_discrete_state(0).GetAtIndex(0))


@dataclasses.dataclass(frozen=True)
class CommandParams:
    """Command of one axis (SI): rate mode (a ramp from ``start`` at ``rate``) or position mode
    (hold ``start``); the rate is quantized to the rate resolution and the register count, the
    held position to the position resolution."""

    period: float
    mode: str  # "rate" | "position"
    start: float
    rate: float


def command_disturbances(noise_rms: float) -> list[Disturbance]:
    """What the command generator adds to the commanded angle (``command_noise``): the broadband
    command noise delta_c (``phi1``, Eq. 7).

    Parameters
    ----------
    noise_rms : float
        Its rms (rad).

    Returns
    -------
    list of Disturbance
        The one broadband record.
    """
    return [
        Disturbance("phi1", "broadband", "command_noise", rms=noise_rms, description="broadband command noise (Eq. 7)")
    ]


class CommandGenerator(Diagram):
    """Axis command from Drake primitives: ``commanded_angle = ramp + command_noise`` (Eq. 7),
    the ramp a discrete integrator of the (quantized) rate; ``commanded_rate`` constant.

    Input ``command_noise`` (rad); outputs ``commanded_angle`` (rad), ``commanded_rate`` (rad/s)
    and, with ``reference``, ``reference_angle`` (rad, the ramp without the noise: the motion
    the command asks for, what a computed-torque feedforward follows).
    """

    def __init__(self, params: CommandParams, reference: bool = False):
        super().__init__()
        self.params = params
        builder = DiagramBuilder()
        rate = builder.AddNamedSystem("rate command", ConstantVectorSource([params.rate]))
        self._ramp = builder.AddNamedSystem("ramp", DiscreteTimeIntegrator(1, params.period))
        total = builder.AddNamedSystem("plus command noise", Adder(2, 1))
        builder.Connect(rate.get_output_port(), self._ramp.get_input_port())
        builder.Connect(self._ramp.get_output_port(), total.get_input_port(0))
        builder.ExportInput(total.get_input_port(1), "command_noise")
        builder.ExportOutput(total.get_output_port(), "commanded_angle")
        builder.ExportOutput(rate.get_output_port(), "commanded_rate")
        if reference:
            builder.ExportOutput(self._ramp.get_output_port(), "reference_angle")
        builder.BuildInto(self)

    def set_ramp(self, context, angle: float) -> None:
        """Set the ramp's present value (rad) in the root ``context``."""
        self._ramp.set_integral_value(self._ramp.GetMyMutableContextFromRoot(context), [angle])
