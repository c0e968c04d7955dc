"""Fast forms of the components: the same equations as the reference systems, in Drake's C++.

Every component of an axis servo (sensor, servo computer, drive, bearing, rings) and the
table-wide sources (broadband noise, unbalance feedforward) has a *fast form* here: one Drake
leaf system (``SymbolicVectorSystem`` for the nonlinear models, ``AffineSystem`` for the
linear servo computer: command generator, estimator and servo, software on one computer, as
one system), so simulation runs without a Python call per servo period. Nothing here writes
an equation: each component's module describes its update and output once, as functions of
the scalar type (:mod:`ttdesign.models.systems._scalar`), and the fast form evaluates them on
symbolic variables (:data:`~ttdesign.models.systems._scalar.SYMBOLIC`) where the reference
system evaluates them on floats and AutoDiffXd; the servo computer composes the coefficient
matrices of the reference primitives. What a fast form adds is its state layout (a held
value formed from the state instead, where that evaluates an expression once per tick).
``tests/test_fast_forms.py`` checks each fast form against its reference form (the servo
computer against the reference command generator, estimator and servo) at random states and
inputs.

The reference forms (the ``TemplateSystem`` classes beside this module) stay the ones the
linearization differentiates: a quantizer there has unit slope under AutoDiffXd (the
small-signal model of a quantizer), which a symbolic ``floor`` (slope zero) cannot give. So
the analysis Diagram keeps the reference forms and the simulation Diagram uses these; both are
the same function of state and inputs (up to the last bit of roundoff: the order of a sum).

A fast form exposes its Drake leaf as ``system`` and the layout of its one input and one
output vector (``inputs``, ``outputs``: ``(name, size)`` blocks, in order), and the methods the
operating-point code calls on the reference form (``set_steady_state``, ``set_steady_estimate``,
``set_steady_integral``, ``set_torque``, ``set_state``, ``set_deflection``, ``set_estimate``,
``set_integral``, ``set_ramp``) with the same meaning. Everything is SI. Double only: these
forms are for simulation.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pydrake.symbolic as sym
from pydrake.multibody.plant import MultibodyPlant
from pydrake.symbolic import Expression, Variable
from pydrake.systems.framework import LeafSystem
from pydrake.systems.primitives import (
    AffineSystem,
    SymbolicVectorSystem,
    TrajectorySource,
)
from pydrake.trajectories import DiscreteTimeTrajectory

from ttdesign.models.systems._scalar import SYMBOLIC
from ttdesign.models.systems.bearing import (
    AirBearingParams,
    MagneticBearingParams,
    bearing_wobble,
    hysteresis_drag,
    play_anchor,
    steady_hysteresis,
    suspension_discretization,
    suspension_step,
    viscous_drag,
)
from ttdesign.models.systems.disturbance import harmonic_sum, measured_angle
from ttdesign.models.systems.estimator import AxisEstimator, EstimatorParams, model_matrices
from ttdesign.models.systems.motor import MotorDriveParams, lagged_torque, ripple_torque, static_torque
from ttdesign.models.systems.noise import NoiseParams, noise_samples
from ttdesign.models.systems.servo import AxisServo, CommandParams, ServoParams
from ttdesign.models.systems.transmission import RingFrictionParams, bristle_step, friction_torque, steady_deflection
from ttdesign.models.systems.unbalance import UnbalanceParams, feedforward_torque
from ttdesign.models.systems.youla import YoulaFilterParams

__all__ = [
    "FastAirBearing",
    "FastComponent",
    "FastDrive",
    "FastMagneticBearing",
    "FastNoise",
    "FastRings",
    "FastSensor",
    "FastServoComputer",
    "FastUnbalance",
    "NOISE_WINDOW",
    "fast_sensor",
    "held_samples",
]

#: Samples per noise window (the noise source is reloaded every ``NOISE_WINDOW`` periods).
NOISE_WINDOW = 1024


def _variables(prefix: str, names: Sequence[str]) -> list[Variable]:
    return [Variable(f"{prefix}.{n}") for n in names]


class FastComponent:
    """A component's fast form: one Drake leaf ``system`` and its vector ports' layout."""

    system: LeafSystem
    inputs: tuple[tuple[str, int], ...] = ()
    outputs: tuple[tuple[str, int], ...] = ()

    def GetMyMutableContextFromRoot(self, root_context):
        """The leaf's own context inside ``root_context`` (what the reference forms return).

        Parameters
        ----------
        root_context : pydrake.systems.framework.Context
            The root context.

        Returns
        -------
        pydrake.systems.framework.Context
            The leaf's mutable context.
        """
        return self.system.GetMyMutableContextFromRoot(root_context)

    def GetMyContextFromRoot(self, root_context):
        """The leaf's own context inside ``root_context`` (read only).

        Parameters
        ----------
        root_context : pydrake.systems.framework.Context
            The root context.

        Returns
        -------
        pydrake.systems.framework.Context
            The leaf's context.
        """
        return self.system.GetMyContextFromRoot(root_context)

    def output_index(self, name: str) -> int:
        """Offset of output block ``name`` in the output vector.

        Parameters
        ----------
        name : str
            An output block's name.

        Returns
        -------
        int
            Its offset.
        """
        offset = 0
        for block, size in self.outputs:
            if block == name:
                return offset
            offset += size
        raise KeyError(name)


def _svs(state, inputs, dynamics, output, period: float) -> SymbolicVectorSystem:
    return SymbolicVectorSystem(
        state=np.array(state, dtype=object),
        input=np.array(inputs, dtype=object),
        dynamics=np.array(dynamics, dtype=object),
        output=np.array(output, dtype=object),
        time_period=period if len(state) else 0.0,
    )


# -- sensors -------------------------------------------------------------------------------------


class FastSensor(FastComponent):
    """Inductosyn or optical encoder: ``measured = Q(theta + error(theta) + noise)``, stateless.

    Input ``[true_angle, sensor_noise]`` (rad); output ``[measured_angle]`` (rad). The error is
    the sum of the harmonics present (Eq. 10 residual of the Inductosyn, or the encoder's
    orders that survive the head averaging), with the coefficients as constants."""

    inputs = (("true_angle", 1), ("sensor_noise", 1))
    outputs = (("measured_angle", 1),)

    def __init__(
        self,
        orders: Sequence[float] | np.ndarray,
        sin: Sequence[float] | np.ndarray,
        cos: Sequence[float] | np.ndarray,
        resolution: float,
    ):
        theta, noise = _variables("sensor", ("theta", "noise"))
        error = harmonic_sum(theta, orders, sin, cos, SYMBOLIC)
        measured = measured_angle(theta, error, noise, resolution, SYMBOLIC)
        self.system = _svs([], [theta, noise], [], [measured], 0.0)


def fast_sensor(params: Any) -> FastSensor:
    """The fast form of a reference sensor with ``params``.

    Parameters
    ----------
    params : InductosynParams or OpticalEncoderParams
        The sensor's parameters (the reference system's): any with ``error_harmonics()``
        and ``resolution``.

    Returns
    -------
    FastSensor
        Its fast form: the residual harmonics (Eq. 10, or the orders the heads leave) and the
        quantizer as one ``SymbolicVectorSystem``.
    """
    orders, sin, cos = params.error_harmonics()
    return FastSensor(orders, sin, cos, params.resolution)


# -- drive ---------------------------------------------------------------------------------------


class FastDrive(FastComponent):
    """The ac induction motor drive of :class:`~ttdesign.models.systems.motor.InductionMotorDrive`.

    Input ``[torque_command, (the servo computer's other outputs), true_angle, torque_noise]``:
    the servo computer's output vector whole (the drive reads its first entry, the torque
    command), the axis angle (rad) and the broadband torque noise N2 (N m). State ``[lagged,
    ripple]`` (N m: the lagged torque, and the ripple, cogging and noise added to it); output
    ``[axis_torque, modelled_torque] = [lagged + ripple, lagged]`` from the state. Each tick:
    the command limited at the peak torque, its sign (absolute-value circuit), the square-root
    linearizer and the product of the two phase currents, the electrical lag, then the ripple,
    cogging and noise. (The ripple is held apart so that the lag's expression tree, which a
    symbolic evaluation does not share, is not evaluated a second time in the sum.)"""

    inputs = (("torque_command", 1), ("servo_computer", 5), ("true_angle", 1), ("torque_noise", 1))
    outputs = (("axis_torque", 1), ("modelled_torque", 1))

    def __init__(self, params: MotorDriveParams):
        self.params = p = params
        command, theta, noise = _variables("drive", ("command", "theta", "noise"))
        _unused = _variables("drive", [f"servo_computer_{k}" for k in range(5)])
        lagged, held_ripple = _variables("drive", ("lagged", "ripple"))
        new_lagged = lagged_torque(lagged, static_torque(command, p, SYMBOLIC), p)
        ripple = ripple_torque(new_lagged, theta, p, SYMBOLIC)
        state, inputs = [lagged, held_ripple], [command, *_unused, theta, noise]
        self.system = _svs(state, inputs, [new_lagged, ripple + noise], [lagged + held_ripple, lagged], p.period)

    def set_torque(self, context, lagged: float, axis: float) -> None:
        """Set the lagged and applied torques (N m) in the leaf ``context``.

        Parameters
        ----------
        context : pydrake.systems.framework.Context
            The leaf's context.
        lagged : float
            Lagged torque (N m).
        axis : float
            Applied torque (N m).
        """
        context.get_mutable_discrete_state(0).SetFromVector([lagged, axis - lagged])

    def set_steady_state(self, context, torque: float) -> None:
        """As :meth:`InductionMotorDrive.set_steady_state` (``context`` the leaf's).

        Parameters
        ----------
        context : pydrake.systems.framework.Context
            The leaf's context.
        torque : float
            Steady torque (N m).
        """
        self.set_torque(context, torque, torque)


# -- bearings and rings --------------------------------------------------------------------------


class FastMagneticBearing(FastComponent):
    """The magnetic bearing of :class:`~ttdesign.models.systems.bearing.MagneticBearing`: the
    play operator (rate-independent hysteresis drag) and the type-3 suspension driven by the
    ring runout. Input ``[true_angle]`` (rad); state ``[anchor, last_angle, x, xdot,
    x_integral]`` (rad, and the suspension's); output ``[drag_torque, wobble]`` (N m, rad) from
    the state, the drag ``-k_h (last_angle - anchor)`` of the last tick's angle (formed from
    the state rather than held in it, so that the play operator's expression is evaluated
    once per tick)."""

    inputs = (("true_angle", 1),)
    outputs = (("drag_torque", 1), ("wobble", 1))

    def __init__(self, params: MagneticBearingParams):
        self.params = p = params
        (theta,) = _variables("bearing", ("theta",))
        anchor, last, x, v, q = _variables("bearing", ("anchor", "last_angle", "x", "v", "q"))
        new_anchor = play_anchor(anchor, theta, p, SYMBOLIC)
        drag = hysteresis_drag(anchor, last, p)
        suspension = suspension_step((x, v, q), theta, p, suspension_discretization(p), SYMBOLIC)
        self.system = _svs(
            [anchor, last, x, v, q], [theta], [new_anchor, theta, *suspension], [drag, bearing_wobble(x, p)], p.period
        )

    def set_state(self, context, state) -> None:
        """Set the reference form's state ``[anchor, drag_torque, x, xdot, x_integral]`` in the
        leaf ``context`` (the last angle the one that gives that drag).

        Parameters
        ----------
        context : pydrake.systems.framework.Context
            The leaf's context.
        state : numpy.ndarray
            The reference form's state (rad, N m, m, m/s, m s).
        """
        anchor, drag = float(state[0]), float(state[1])
        last = anchor - drag / self.params.hysteresis_slope
        context.get_mutable_discrete_state(0).SetFromVector(np.r_[anchor, last, state[2:]])

    def set_steady_state(self, context, angle: float, rate: float) -> None:
        """As :meth:`MagneticBearing.set_steady_state` (``context`` the leaf's).

        Parameters
        ----------
        context : pydrake.systems.framework.Context
            The leaf's context.
        angle : float
            Angle (rad).
        rate : float
            Rate (rad/s).
        """
        x = context.get_discrete_state(0).CopyToVector()
        x[0], x[1] = steady_hysteresis(angle, rate, self.params)
        self.set_state(context, x)


class FastAirBearing(FastComponent):
    """The air bearing of :class:`~ttdesign.models.systems.bearing.AirBearing`: viscous drag
    held from each tick. Input ``[true_rate]`` (rad/s); state ``[drag_torque]``; output
    ``[drag_torque, wobble]`` (N m, and the constant design wobble in rad)."""

    inputs = (("true_rate", 1),)
    outputs = (("drag_torque", 1), ("wobble", 1))

    def __init__(self, params: AirBearingParams):
        self.params = p = params
        (rate,) = _variables("bearing", ("rate",))
        (drag,) = _variables("bearing", ("drag",))
        self.system = _svs([drag], [rate], [viscous_drag(rate, p)], [drag, Expression(p.wobble) + 0.0 * drag], p.period)

    def set_steady_state(self, context, angle: float, rate: float) -> None:
        """As :meth:`AirBearing.set_steady_state` (``context`` the leaf's).

        Parameters
        ----------
        context : pydrake.systems.framework.Context
            The leaf's context.
        angle : float
            Angle (rad).
        rate : float
            Rate (rad/s).
        """
        context.get_mutable_discrete_state(0).SetFromVector([viscous_drag(rate, self.params)])


class FastRings(FastComponent):
    """The LuGre ring friction of :class:`~ttdesign.models.systems.transmission.SignalTransmission`,
    integrated exactly over each period's displacement. Input ``[true_angle]`` (rad); state
    ``[z, previous_z, previous_angle]`` (rad); output ``[friction_torque]`` (N m) from the state,
    ``-sigma0 z - (damping / T) (z - previous_z)``: the torque of the last tick's step, formed
    from the state rather than held in it so that the step's expression is evaluated once."""

    inputs = (("true_angle", 1),)
    outputs = (("friction_torque", 1),)

    def __init__(self, params: RingFrictionParams):
        self.params = p = params
        (theta,) = _variables("rings", ("theta",))
        z, previous_z, previous = _variables("rings", ("z", "previous_z", "previous"))
        new_z = bristle_step(z, theta - previous, p, SYMBOLIC)
        torque = friction_torque(z, previous_z, p)
        self.system = _svs([z, previous_z, previous], [theta], [new_z, z, theta], [torque], p.period)

    def set_deflection(self, context, z: float, angle: float) -> None:
        """Set the bristle deflection z (rad), steady (torque ``-sigma0 z``), and the last angle (rad).

        Parameters
        ----------
        context : pydrake.systems.framework.Context
            The leaf's context.
        z : float
            Bristle deflection (rad).
        angle : float
            Last angle (rad).
        """
        context.get_mutable_discrete_state(0).SetFromVector([z, z, angle])

    def set_steady_state(self, context, angle: float, rate: float) -> None:
        """As :meth:`SignalTransmission.set_steady_state` (``context`` the leaf's).

        Parameters
        ----------
        context : pydrake.systems.framework.Context
            The leaf's context.
        angle : float
            Angle (rad).
        rate : float
            Rate (rad/s).
        """
        self.set_deflection(context, steady_deflection(rate, self.params), angle - rate * self.params.period)


# -- the servo computer: command generator, estimator and servo -----------------------------------


class FastServoComputer(FastComponent):
    """One axis's servo computer: the command generator of
    :class:`~ttdesign.models.systems.servo.CommandGenerator`, the Kalman filter of
    :class:`~ttdesign.models.systems.estimator.AxisEstimator` and the position and rate loops
    of :class:`~ttdesign.models.systems.servo.AxisServo` (with its one-period compensation
    hold), interconnected as the reference Diagram wires them, as one ``AffineSystem``.

    With a Youla filter (the band of the command's rate) its states come last and its torque
    adds to the command: more software on the same computer.

    The three are software on the one servo computer of each axis (Fig. 4): linear difference
    equations at the servo period, so their interconnection is one affine system, and one
    leaf instead of four (and their multiplexers) is what the simulation's cost per period
    scales with. State ``[ramp, estimator posterior (2 or 3), rate-error integral,
    compensation_torque]`` (rad, the posterior's units, rad, N m). Input ``[measured_angle,
    axis_torque, modelled_torque, command_noise, torque_feedforward (one per axis)]`` (the
    sensor's and the drive's output vectors whole; the filter ignores ``axis_torque``). Output
    ``[torque_command, estimated_angle, estimated_rate, estimated_disturbance,
    commanded_angle, commanded_rate]``.

    It plays the parts of the reference estimator, servo and command generator for the
    operating-point code (``set_estimate``, ``set_integral``, ``set_ramp``).
    """

    inputs = (("measured_angle", 1), ("drive", 2), ("command_noise", 1), ("torque_feedforward", 3))
    outputs = (("torque_command", 1), ("estimates", 3), ("command", 2))

    def __init__(
        self,
        command: CommandParams,
        estimator: EstimatorParams,
        servo: ServoParams,
        axis: int,
        youla: YoulaFilterParams | None = None,
    ):
        self.params = (command, estimator, servo, youla)
        self._estimator = estimator
        self._a = model_matrices(estimator.period, estimator.inertia, estimator.kind)[0]
        ne = estimator.size
        self._ne = ne
        a, b, c, d, f0, y0 = self.matrices(command, estimator, servo, axis, youla)
        self.system = AffineSystem(a, b, f0, c, d, y0, servo.period)

    @staticmethod
    def matrices(
        command: CommandParams,
        estimator: EstimatorParams,
        servo: ServoParams,
        axis: int,
        youla: YoulaFilterParams | None = None,
    ):
        """``(A, B, C, D, f0, y0)`` of the interconnection (the reference primitives' own
        coefficients, composed as rows over ``[state, input, 1]``); with ``youla``, the Youla
        filter's states last, its torque added to the command.

        Parameters
        ----------
        command : CommandParams
            The command's parameters.
        estimator : EstimatorParams
            The estimator's parameters.
        servo : ServoParams
            The servo's parameters.
        axis : int
            Axis index (0 outer, 1 middle, 2 inner).
        youla : YoulaFilterParams or None
            The axis's Youla filter at this band, or None.

        Returns
        -------
        tuple of numpy.ndarray
            A, B, C, D, f0, y0.
        """
        (la, lb, lc, ld), _ = AxisServo.coefficients(servo)
        ea, eb, ec, ed = AxisEstimator.coefficients(estimator)
        _, wr, wi, j = servo.gains()
        ne = ea.shape[0]
        nf = youla.size if youla is not None else 0
        ns, nw = ne + 3 + nf, 7
        rows = np.eye(ns + nw + 1)  # every signal as a row over z = [state, input, 1]
        ramp, x_e, integral, held = rows[0:1], rows[1 : 1 + ne], rows[1 + ne : 2 + ne], rows[2 + ne : 3 + ne]
        y, _axis_torque, modelled, noise = (rows[ns + k : ns + k + 1] for k in range(4))
        ff = rows[ns + 4 + axis : ns + 5 + axis]
        one = rows[ns + nw :]
        commanded = np.vstack([ramp + noise, command.rate * one])
        estimator_in = np.vstack([y, modelled, held])  # measured angle, applied torque, compensation
        estimates = ec @ x_e + ed @ estimator_in
        servo_in = np.vstack([commanded, estimates, ff])
        torque = lc @ integral + ld @ servo_in
        gain = j * wr * wi if servo.integral_compensates else 0.0
        parts = [
            ramp + command.period * command.rate * one,
            ea @ x_e + eb @ estimator_in,
            la @ integral + lb @ servo_in,
            gain * integral + ff,  # the compensation of this period, output the next
        ]
        if youla is not None:  # software on the same computer: f+ = A f + B [y, r], torque + C f
            fa, fb, fc = youla.matrices()
            f = rows[3 + ne : ns]
            parts.append(fa @ f + fb @ np.vstack([y, commanded[:1]]))
            torque = torque + fc @ f
        nxt = np.vstack(parts)
        out = np.vstack([torque, estimates, commanded])
        return (
            nxt[:, :ns], nxt[:, ns : ns + nw], out[:, :ns], out[:, ns : ns + nw], nxt[:, -1], out[:, -1]
        )  # fmt: skip

    def _state(self, context):
        return self.system.GetMyMutableContextFromRoot(context).get_mutable_discrete_state(0)

    def set_estimate(self, context, estimate, model_torque: float = 0.0) -> None:
        """As :meth:`AxisEstimator.set_estimate` (``context`` the root context).

        Parameters
        ----------
        context : pydrake.systems.framework.Context
            The root context.
        estimate : numpy.ndarray
            Angle (rad), rate (rad/s) and, three-state, disturbance (N m).
        model_torque : float
            Model torque over the last period (N m).
        """
        x = np.asarray(estimate, dtype=float)[: self._ne]
        _, b, _ = model_matrices(self._estimator.period, self._estimator.inertia, self._estimator.kind)
        state = self._state(context)
        for k, value in enumerate(np.linalg.solve(self._a, x - b * model_torque)):
            state.SetAtIndex(1 + k, value)

    def set_steady_estimate(self, context, angle: float, rate: float, model_torque: float) -> None:
        """As :meth:`AxisEstimator.set_steady_estimate` (``context`` the root context).

        Parameters
        ----------
        context : pydrake.systems.framework.Context
            The root context.
        angle : float
            Angle (rad).
        rate : float
            Rate (rad/s).
        model_torque : float
            Model torque (N m).
        """
        self.set_estimate(context, self._estimator.steady_estimate(angle, rate, model_torque), model_torque)

    def set_steady_integral(self, context, load: float, feedforward: float) -> float:
        """As :meth:`AxisServo.set_steady_integral` (``context`` the root context).

        Parameters
        ----------
        context : pydrake.systems.framework.Context
            The root context.
        load : float
            Torque left to the loop (N m).
        feedforward : float
            Feedforward torque (N m).

        Returns
        -------
        float
            Model torque the estimator sees (N m).
        """
        integral, compensation, model_torque = self.params[2].steady_state(load, feedforward)
        self.set_integral(context, integral, compensation)
        return model_torque

    def posterior(self, context) -> np.ndarray:
        """The estimator's posterior of the previous tick, held in the root ``context``.

        Parameters
        ----------
        context : pydrake.systems.framework.Context
            The root context.

        Returns
        -------
        np.ndarray
            Angle (rad), rate (rad/s)[, disturbance (N m)].
        """
        state = self.system.GetMyContextFromRoot(context).get_discrete_state(0).CopyToVector()
        return state[1 : 1 + self._ne]

    def set_integral(self, context, value: float, compensation: float) -> None:
        """Set the rate-error integral (rad) and the last period's compensation torque (N m)
        in the root ``context``.

        Parameters
        ----------
        context : pydrake.systems.framework.Context
            The root context.
        value : float
            Rate-error integral (rad).
        compensation : float
            Last period's compensation torque (N m).
        """
        state = self._state(context)
        state.SetAtIndex(1 + self._ne, value)
        state.SetAtIndex(2 + self._ne, compensation)

    def integral(self, context) -> float:
        """The rate-error integral (rad) held in the root ``context``.

        Parameters
        ----------
        context : pydrake.systems.framework.Context
            The root context.

        Returns
        -------
        float
            Rate-error integral (rad).
        """
        return float(self.system.GetMyContextFromRoot(context).get_discrete_state(0).GetAtIndex(1 + self._ne))

    def set_ramp(self, context, angle: float) -> None:
        """Set the command ramp's present value (rad) in the root ``context``.

        Parameters
        ----------
        context : pydrake.systems.framework.Context
            The root context.
        angle : float
            Ramp value (rad).
        """
        self._state(context).SetAtIndex(0, angle)

    def set_steady(self, context, angle: float, rate: float) -> None:
        """Put the Youla filter's states on a steady ramp (as
        :meth:`~ttdesign.models.systems.youla.YoulaFilter.set_steady`).

        Parameters
        ----------
        context : Context
            The root context.
        angle : float
            The commanded angle now (rad).
        rate : float
            The commanded rate (rad/s).
        """
        youla = self.params[3]
        if youla is None:
            raise ValueError("this servo computer has no Youla filter")
        state = self._state(context)
        for k, value in enumerate(youla.steady_state(angle, rate)):
            state.SetAtIndex(3 + self._ne + k, value)


# -- noise and feedforward -----------------------------------------------------------------------


class _NoiseLoader(LeafSystem):
    """Loads the noise source's window of samples every ``window`` periods (and at
    initialization; forced, the window of the context's tick): one Python call per window,
    none per period."""

    def __init__(self, noise: FastNoise, window: int):
        super().__init__()
        self._noise = noise
        self.DeclareInitializationPublishEvent(self._load)
        self.DeclarePeriodicPublishEvent(window * noise.params.period, 0.0, self._load)
        self.DeclareForcedPublishEvent(self._load)  # what a tick simulator runs in its place

    def _load(self, context):
        self._noise.load(round(context.get_time() / self._noise.params.period))


def held_samples(params: NoiseParams, first: int, count: int) -> np.ndarray:
    """What :class:`FastNoise` outputs at ticks ``first .. first + count - 1``: sample ``k - 1``
    of :func:`~ttdesign.models.systems.noise.noise_samples` at tick k, zero at tick 0.

    Parameters
    ----------
    params : NoiseParams
        The noise sources (seed, channels, rms).
    first : int
        The first tick.
    count : int
        How many ticks.

    Returns
    -------
    numpy.ndarray
        The held samples, (count, channels), SI.
    """
    out = np.zeros((count, len(params.channels)))
    lo = max(first, 1)
    if lo < first + count:
        out[lo - first :] = noise_samples(params, lo - 1, first + count - lo)
    return out


class FastNoise:
    """The broadband noise sources (Eq. 7-9) of :class:`~ttdesign.models.systems.noise.BroadbandNoise`
    as a C++ ``TrajectorySource`` over a window of the seeded samples.

    At tick k the output is sample ``k - 1`` of :func:`~ttdesign.models.systems.noise.noise_samples`
    (zero at tick 0): what the reference sampler's held state gives its consumers at that tick
    (they read it before its own update). The samples stay a pure function of (seed, stream,
    sample index). ``loader`` (a Python leaf with a publish event every ``window`` periods and
    at initialization) replaces the window by the next ``window + 1`` ticks; a window always
    includes the tick it is loaded at, so an output already evaluated there stays valid, and a
    tick outside the loaded window raises instead of holding a stale sample. The source is a
    system-level buffer, so one Diagram serves one simulation at a time."""

    def __init__(self, params: NoiseParams, window: int = NOISE_WINDOW):
        self.params = params
        self.window = int(window)
        self.system = self.source = TrajectorySource(self._trajectory(0))
        self.loader = _NoiseLoader(self, self.window)
        self.first_tick = 0

    def samples_at_ticks(self, first: int, count: int) -> np.ndarray:
        """The outputs at ticks ``first .. first + count - 1``, shape (count, channels).

        Parameters
        ----------
        first : int
            First tick.
        count : int
            Number of ticks.

        Returns
        -------
        np.ndarray
            Shape (count, channels), in each channel's unit.
        """
        return held_samples(self.params, first, count)

    def _trajectory(self, first: int) -> DiscreteTimeTrajectory:
        count = self.window + 1
        values = self.samples_at_ticks(first, count).reshape(count, -1, 1)  # one column per tick
        times = ((first + np.arange(count)) * self.params.period).tolist()
        return DiscreteTimeTrajectory(times, list(values))

    def load(self, tick: int) -> None:
        """Load the window that starts at ``tick``.

        Parameters
        ----------
        tick : int
            First tick of the window.
        """
        if tick != self.first_tick:
            self.source.UpdateTrajectory(self._trajectory(tick))
            self.first_tick = tick


class FastUnbalance:
    """The gravity-unbalance feedforward of :class:`~ttdesign.models.systems.unbalance.UnbalanceCompensation`:
    ``-fraction * tau_gravity(angles)`` (gravity written symbolically from ``model``, the
    nominal plant, at the estimated angles), resampled every ``params.period`` and held in
    between, as one discrete ``SymbolicVectorSystem`` ticking at ``servo_period``.

    Input: the three estimated angles (rad: outer, middle, inner). State
    ``[feedforward (3), phase]``: the held torques (N m) and the tick's place in the hold
    (0 .. periods - 1); at phase 0 the torques are resampled from the input, as the
    reference's update every ``params.period`` does at the ticks that are multiples of it.
    Output: the held torques (N m). The hold lives in the state rather than in an update
    event of the longer period so that every discrete update of the fast Diagram shares the
    servo period (what :class:`~ttdesign.analysis.stepping.TickSimulator` steps)."""

    def __init__(self, params: UnbalanceParams, model: MultibodyPlant, servo_period: float):
        self.params = params
        self._model = model
        self._model_context = model.CreateDefaultContext()
        periods = params.period / servo_period
        if periods < 1.0 or abs(periods - round(periods)) > 1e-9 * periods:
            raise ValueError(
                f"the unbalance feedforward's period {params.period} s is not a whole number of servo periods"
            )
        self.periods = round(periods)
        self.servo_period = servo_period
        angles = _variables("unbalance", ("outer", "middle", "inner"))
        held = _variables("unbalance", ("torque_0", "torque_1", "torque_2"))
        (phase,) = _variables("unbalance", ("phase",))
        symbolic = model.ToSymbolic()
        context = symbolic.CreateDefaultContext()
        symbolic.SetPositions(context, np.array(angles, dtype=object))
        gravity = symbolic.CalcGravityGeneralizedForces(context)
        sample = phase == 0.0
        torque = [feedforward_torque(g, params) for g in gravity]
        update = [sym.if_then_else(sample, t, h) for t, h in zip(torque, held, strict=True)]
        update.append(sym.if_then_else(phase < self.periods - 1, phase + 1.0, Expression(0.0)))
        self.system = _svs([*held, phase], angles, update, list(held), servo_period)

    def feedforward(self, angles: np.ndarray) -> np.ndarray:
        """The feedforward torque (N m) at gimbal angles (rad), from the numeric plant.

        Parameters
        ----------
        angles : np.ndarray
            Gimbal angles (rad), outer to inner.

        Returns
        -------
        np.ndarray
            Feedforward torque per axis (N m).
        """
        self._model.SetPositions(self._model_context, angles)
        return feedforward_torque(self._model.CalcGravityGeneralizedForces(self._model_context), self.params)

    def set_feedforward(self, root_context, torque: np.ndarray) -> None:
        """Hold ``torque`` (N m) in the root ``context``, at the phase of its time.

        Parameters
        ----------
        root_context : pydrake.systems.framework.Context
            The root context.
        torque : np.ndarray
            Torque per axis (N m).
        """
        tick = round(root_context.get_time() / self.servo_period)
        state = self.system.GetMyMutableContextFromRoot(root_context).get_mutable_discrete_state(0)
        state.SetFromVector(np.r_[torque, tick % self.periods])
