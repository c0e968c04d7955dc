"""Fast forms of the components: the same update as the reference systems, in Drake's C++.

Every component of an axis servo (sensor, estimator, servo, drive, bearing, rings) and the
table-wide sources (command generators, broadband noise, unbalance feedforward) has a *fast
form* here: one Drake leaf system (``SymbolicVectorSystem`` for the nonlinear models,
``LinearSystem`` / ``AffineSystem`` for the linear ones), built from the very parameters of
the reference system and computing the same function of state and inputs, so simulation runs
without a Python call per servo period. ``tests/test_fast_forms.py`` checks each fast form
against its reference form at random states and inputs.

The reference forms (the ``TemplateSystem`` classes beside this module) stay the ones the
linearization differentiates: a quantizer there has unit slope under AutoDiffXd (the
small-signal model of a quantizer), which a symbolic ``floor`` (slope zero) cannot give. So
the analysis Diagram keeps the reference forms and the simulation Diagram uses these; both are
the same function of state and inputs (up to the last bit of roundoff: the order of a sum).

A fast form exposes its Drake leaf as ``system`` and the layout of its one input and one
output vector (``inputs``, ``outputs``: ``(name, size)`` blocks, in order), and the methods the
operating-point code calls on the reference form (``set_torque``, ``set_state``,
``set_deflection``, ``set_estimate``, ``set_integral``, ``set_ramp``) with the same meaning.
Everything is SI. Double only: these forms are for simulation.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pydrake.symbolic as sym
from pydrake.multibody.plant import MultibodyPlant
from pydrake.symbolic import Expression, Variable
from pydrake.systems.framework import LeafSystem
from pydrake.systems.primitives import (
    AffineSystem,
    LinearSystem,
    SymbolicVectorSystem,
    TrajectorySource,
    ZeroOrderHold,
)
from pydrake.trajectories import DiscreteTimeTrajectory

from ttdesign.models.systems.bearing import AirBearingParams, MagneticBearingParams, _zoh, suspension_matrices
from ttdesign.models.systems.encoder import OpticalEncoderParams, residual_coefficients
from ttdesign.models.systems.estimator import AxisEstimator, EstimatorParams, model_matrices
from ttdesign.models.systems.inductosyn import _COS, _SIN, InductosynParams, _orders
from ttdesign.models.systems.motor import MotorDriveParams
from ttdesign.models.systems.noise import NoiseParams, noise_samples
from ttdesign.models.systems.servo import AxisServo, CommandParams, ServoParams
from ttdesign.models.systems.transmission import RingFrictionParams
from ttdesign.models.systems.unbalance import UnbalanceParams

__all__ = [
    "FastAirBearing",
    "FastCommand",
    "FastComponent",
    "FastDrive",
    "FastEstimator",
    "FastMagneticBearing",
    "FastNoise",
    "FastRings",
    "FastSensor",
    "FastServo",
    "FastUnbalance",
    "NOISE_WINDOW",
    "fast_sensor",
]

#: Samples per noise window (the noise source is reloaded every ``NOISE_WINDOW`` periods).
NOISE_WINDOW = 1024


def _variables(prefix: str, names: Sequence[str]) -> list[Variable]:
    return [Variable(f"{prefix}.{n}") for n in names]


def _quantized(x: Expression, step: float) -> Expression:
    """``step * floor(x / step + 0.5)``: the reference ``quantize`` in value (no rounding for
    ``step <= 0``)."""
    if step <= 0.0:
        return x
    return step * sym.floor(x / step + 0.5)


class FastComponent:
    """A component's fast form: one Drake leaf ``system`` and its vector ports' layout."""

    system: LeafSystem
    inputs: tuple[tuple[str, int], ...] = ()
    outputs: tuple[tuple[str, int], ...] = ()

    def GetMyMutableContextFromRoot(self, root_context):
        """The leaf's own context inside ``root_context`` (what the reference forms return)."""
        return self.system.GetMyMutableContextFromRoot(root_context)

    def GetMyContextFromRoot(self, root_context):
        return self.system.GetMyContextFromRoot(root_context)

    def output_index(self, name: str) -> int:
        """Offset of output block ``name`` in the output vector."""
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

    def __init__(self, orders: Sequence[float], sin: Sequence[float], cos: Sequence[float], resolution: float):
        theta, noise = _variables("sensor", ("theta", "noise"))
        error: Expression = Expression(0.0)
        for order, a, b in zip(orders, sin, cos, strict=True):
            if a != 0.0 or b != 0.0:
                error = error + float(a) * sym.sin(float(order) * theta) + float(b) * sym.cos(float(order) * theta)
        measured = _quantized(theta + error + noise, resolution)
        self.system = _svs([], [theta, noise], [], [measured], 0.0)


def fast_sensor(params: InductosynParams | OpticalEncoderParams) -> FastSensor:
    """The fast form of the reference sensor with ``params``."""
    if isinstance(params, InductosynParams):
        c = params.residual()
        orders = _orders(params.speed)
        return FastSensor(orders, c[_SIN], c[_COS], params.resolution)
    orders, a, b = residual_coefficients(params)
    return FastSensor(orders.astype(float), a, b, params.resolution)


# -- drive ---------------------------------------------------------------------------------------


class FastDrive(FastComponent):
    """The ac induction motor drive of :class:`~ttdesign.models.systems.motor.InductionMotorDrive`.

    Input ``[torque_command, servo_compensation, true_angle, torque_noise]``: the servo's
    output vector (its torque command and its compensation torque, which the drive ignores),
    the axis angle (rad) and the broadband torque noise N2 (N m). State ``[lagged, axis]``
    (N m); output ``[axis_torque, modelled_torque]`` from the state. Each tick: the command
    limited at the peak torque, its sign (absolute-value circuit), the square-root linearizer
    and the product of the two phase currents, the electrical lag, then the ripple, cogging
    and noise."""

    inputs = (("torque_command", 1), ("servo_compensation", 1), ("true_angle", 1), ("torque_noise", 1))
    outputs = (("axis_torque", 1), ("modelled_torque", 1))

    def __init__(self, params: MotorDriveParams):
        self.params = p = params
        command, _unused, theta, noise = _variables("drive", ("command", "compensation", "theta", "noise"))
        lagged, axis = _variables("drive", ("lagged", "axis"))
        magnitude = sym.min(abs(command), p.peak_torque)
        current = sym.sqrt(magnitude / p.peak_torque)
        phase_a = sym.if_then_else(command < 0.0, -current, current)
        target = (1.0 + p.gain_error) * p.peak_torque * phase_a * current
        a = p.lag_factor
        new_lagged = a * lagged + (1.0 - a) * target
        size = abs(new_lagged)
        # What the compensation table leaves (``ripple_residual`` of each harmonic), as the reference.
        peak, fraction, cogging = p.residual_ripple_peak, p.residual_ripple_fraction, p.residual_cogging_fraction
        ripple = (peak + fraction * size) * sym.sin(float(p.ripple_cycles) * theta + p.ripple_phase)
        if cogging != 0.0:
            ripple = ripple + cogging * size * sym.sin(float(p.cogging_cycles) * theta + p.cogging_phase)
        new_axis = new_lagged + ripple + noise
        self.system = _svs(
            [lagged, axis], [command, _unused, theta, noise], [new_lagged, new_axis], [axis, lagged], p.period
        )

    def set_torque(self, context, lagged: float, axis: float) -> None:
        """Set the lagged and applied torques (N m) in the leaf ``context``."""
        context.get_mutable_discrete_state(0).SetFromVector([lagged, axis])


# -- bearings and rings --------------------------------------------------------------------------


class FastMagneticBearing(FastComponent):
    """The magnetic bearing of :class:`~ttdesign.models.systems.bearing.MagneticBearing`: the
    play operator (rate-independent hysteresis drag) and the type-3 suspension driven by the
    ring runout. Input ``[true_angle]`` (rad); state ``[anchor, drag_torque, x, xdot,
    x_integral]``; output ``[drag_torque, wobble]`` (N m, rad) from the state."""

    inputs = (("true_angle", 1),)
    outputs = (("drag_torque", 1), ("wobble", 1))

    def __init__(self, params: MagneticBearingParams):
        self.params = p = params
        (theta,) = _variables("bearing", ("theta",))
        anchor, drag, x, v, q = _variables("bearing", ("anchor", "drag", "x", "v", "q"))
        lin = p.linear_range
        d = theta - anchor
        new_anchor = sym.if_then_else(d > lin, theta - lin, sym.if_then_else(d < -lin, theta + lin, anchor))
        new_drag = -p.hysteresis_slope * (theta - new_anchor)
        a, b, _ = suspension_matrices(p)
        ad, bd = _zoh(a, b, p.period)
        runout = p.runout * sym.sin(theta + p.runout_phase)
        z = (x, v, q)
        suspension = [sum(float(ad[i, j]) * z[j] for j in range(3)) + float(bd[i]) * runout for i in range(3)]
        self._tilt = 2.0 / p.span
        self.system = _svs(
            [anchor, drag, x, v, q], [theta], [new_anchor, new_drag, *suspension], [drag, self._tilt * x], p.period
        )

    def set_state(self, context, state) -> None:
        """Set ``[anchor, drag_torque, x, xdot, x_integral]`` in the leaf ``context``."""
        context.get_mutable_discrete_state(0).SetFromVector(state)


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
        self.system = _svs([drag], [rate], [-p.viscous * rate], [drag, Expression(p.wobble) + 0.0 * drag], p.period)


class FastRings(FastComponent):
    """The LuGre ring friction of :class:`~ttdesign.models.systems.transmission.SignalTransmission`,
    integrated exactly over each period's displacement. Input ``[true_angle]`` (rad); state
    ``[z, friction_torque, previous_angle]``; output ``[friction_torque]`` (N m) from the state."""

    inputs = (("true_angle", 1),)
    outputs = (("friction_torque", 1),)

    def __init__(self, params: RingFrictionParams):
        self.params = p = params
        (theta,) = _variables("rings", ("theta",))
        z, torque, previous = _variables("rings", ("z", "torque", "previous"))
        sigma0 = p.stiffness
        self._sigma0 = sigma0
        if sigma0 == 0.0:
            new_z = z
        else:
            dx = theta - previous
            a = p.running_torque / sigma0
            b = (p.starting_torque - p.running_torque) / sigma0
            w = dx / p.period * (1.0 / p.stribeck_velocity)
            zs = a + b * sym.exp(-(w * w))
            target = sym.if_then_else(dx > 0.0, zs, -zs)
            sliding = sym.if_then_else(zs <= 0.0, Expression(0.0), target + (z - target) * sym.exp(-abs(dx) / zs))
            new_z = sym.if_then_else(dx == 0.0, z, sliding)
        new_torque = -sigma0 * new_z - (p.damping / p.period) * (new_z - z)
        self.system = _svs([z, torque, previous], [theta], [new_z, new_torque, theta], [torque], p.period)

    def set_deflection(self, context, z: float, angle: float) -> None:
        """Set the bristle deflection z (rad), the held torque and the last angle (rad)."""
        context.get_mutable_discrete_state(0).SetFromVector([z, -self._sigma0 * z, angle])


# -- estimator, servo and commands ---------------------------------------------------------------


class FastEstimator(FastComponent):
    """The Kalman filter of :class:`~ttdesign.models.systems.estimator.AxisEstimator` as one
    ``LinearSystem`` whose input vector is ``[measured_angle, axis_torque, modelled_torque,
    last_torque_command, compensation_torque]``: the drive's output vector and the servo hold's
    enter whole, the entries the filter does not use with zero columns. Output
    ``[estimated_angle, estimated_rate, estimated_disturbance]``."""

    inputs = (("measured_angle", 1), ("drive", 2), ("servo_hold", 2))
    outputs = (("estimated_angle", 1), ("estimated_rate", 1), ("estimated_disturbance", 1))

    def __init__(self, params: EstimatorParams):
        self.params = params
        a, b, c, d = AxisEstimator.coefficients(params)
        self._a = model_matrices(params.period, params.inertia, params.kind)[0]
        zb, zd = np.zeros(b.shape[0]), np.zeros(d.shape[0])
        b5 = np.column_stack([b[:, 0], zb, b[:, 1], zb, b[:, 2]])
        d5 = np.column_stack([d[:, 0], zd, d[:, 1], zd, d[:, 2]])
        self.system = LinearSystem(a, b5, c, d5, params.period)

    def set_estimate(self, context, estimate, model_torque: float = 0.0) -> None:
        """As :meth:`AxisEstimator.set_estimate` (``context`` the root context)."""
        x = np.asarray(estimate, dtype=float)[: self.params.size]
        _, b, _ = model_matrices(self.params.period, self.params.inertia, self.params.kind)
        sub = self.system.GetMyMutableContextFromRoot(context)
        sub.get_mutable_discrete_state(0).SetFromVector(np.linalg.solve(self._a, x - b * model_torque))

    def posterior(self, context) -> np.ndarray:
        """The posterior estimate of the previous tick, held in the root ``context``."""
        return self.system.GetMyContextFromRoot(context).get_discrete_state(0).CopyToVector()


class FastServo(FastComponent):
    """The position and rate loops of :class:`~ttdesign.models.systems.servo.AxisServo` as two
    ``LinearSystem`` leaves: ``loop`` (the rate-error integral) and ``hold`` (last period's
    compensation torque).

    The loop's input vector is ``[commanded_angle, commanded_rate, estimated_angle,
    estimated_rate, estimated_disturbance, feedforward (one per axis)]`` and its output
    ``[torque_command, compensation_torque_now]`` with ``compensation_now = J w_r w_i I + ff``
    (the feedforward alone with a three-state estimator); the hold (a ``ZeroOrderHold``)
    delays that vector by one period: its second entry is ``compensation_torque``, what the
    reference servo's hold gives (the first, last period's command, is not used).
    """

    inputs = (("command", 2), ("estimates", 3), ("torque_feedforward", 3))
    outputs = (("torque_command", 1), ("compensation_now", 1))

    def __init__(self, params: ServoParams, axis: int):
        self.params = params
        (a, b, c, d), _ = AxisServo.coefficients(params)
        _, wr, wi, j = params.gains()
        columns = [0, 1, 2, 3, 4, 5 + axis]  # the reference loop's six inputs in this vector
        b8 = np.zeros((1, 8))
        d8 = np.zeros((2, 8))
        b8[0, columns] = b[0]
        d8[0, columns] = d[0]
        d8[1, 5 + axis] = 1.0
        gain = j * wr * wi if params.integral_compensates else 0.0
        self.system = self.loop = LinearSystem(a, b8, np.array([[c[0, 0]], [gain]]), d8, params.period)
        self.hold = ZeroOrderHold(params.period, 2)

    def set_integral(self, context, value: float, compensation: float) -> None:
        """Set the rate-error integral (rad) and the last period's compensation torque (N m)
        in the root ``context``."""
        self.loop.GetMyMutableContextFromRoot(context).get_mutable_discrete_state(0).SetFromVector([value])
        hold = self.hold.GetMyMutableContextFromRoot(context).get_mutable_discrete_state(0)
        hold.SetAtIndex(1, compensation)

    def integral(self, context) -> float:
        return float(self.loop.GetMyContextFromRoot(context).get_discrete_state(0).GetAtIndex(0))


class FastCommand(FastComponent):
    """The command generator of :class:`~ttdesign.models.systems.servo.CommandGenerator` as one
    ``AffineSystem``: state the ramp (rad), ``ramp+ = ramp + T rate``; input
    ``[command_noise]`` (rad); output ``[commanded_angle, commanded_rate] = [ramp + noise, rate]``."""

    inputs = (("command_noise", 1),)
    outputs = (("commanded_angle", 1), ("commanded_rate", 1))

    def __init__(self, params: CommandParams):
        self.params = params
        t, rate = params.period, params.rate
        self.system = AffineSystem(
            np.eye(1),
            np.zeros((1, 1)),
            np.array([t * rate]),
            np.array([[1.0], [0.0]]),
            np.array([[1.0], [0.0]]),
            np.array([0.0, rate]),
            t,
        )

    def set_ramp(self, context, angle: float) -> None:
        """Set the ramp's present value (rad) in the root ``context``."""
        self.system.GetMyMutableContextFromRoot(context).get_mutable_discrete_state(0).SetFromVector([angle])


# -- noise and feedforward -----------------------------------------------------------------------


class _NoiseLoader(LeafSystem):
    """Loads the noise source's window of samples every ``window`` periods (and at
    initialization): one Python call per window, none per period."""

    def __init__(self, noise: FastNoise, window: int):
        super().__init__()
        self._noise = noise
        self.DeclareInitializationPublishEvent(self._load)
        self.DeclarePeriodicPublishEvent(window * noise.params.period, 0.0, self._load)

    def _load(self, context):
        self._noise.load(round(context.get_time() / self._noise.params.period))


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
        """The outputs at ticks ``first .. first + count - 1``, shape (count, channels)."""
        out = np.zeros((count, len(self.params.channels)))
        lo = max(first, 1)
        if lo < first + count:
            out[lo - first :] = noise_samples(self.params, lo - 1, first + count - lo)
        return out

    def _trajectory(self, first: int) -> DiscreteTimeTrajectory:
        count = self.window + 1
        values = self.samples_at_ticks(first, count).reshape(count, -1, 1)  # one column per tick
        times = ((first + np.arange(count)) * self.params.period).tolist()
        return DiscreteTimeTrajectory(times, list(values))

    def load(self, tick: int) -> None:
        """Load the window that starts at ``tick``."""
        if tick != self.first_tick:
            self.source.UpdateTrajectory(self._trajectory(tick))
            self.first_tick = tick


class FastUnbalance:
    """The gravity-unbalance feedforward of :class:`~ttdesign.models.systems.unbalance.UnbalanceCompensation`:
    ``-fraction * tau_gravity(angles)`` as a stateless ``SymbolicVectorSystem`` (``system``:
    gravity written symbolically from ``model``, the nominal plant, at the estimated angles)
    sampled and held every ``params.period`` by a ``ZeroOrderHold`` (``hold``).

    Input of ``system``: the three estimators' output vectors ``[angle, rate, disturbance] x 3``
    (only the angles enter); output of ``hold``: the three feedforward torques (N m)."""

    def __init__(self, params: UnbalanceParams, model: MultibodyPlant):
        self.params = params
        self._model = model
        self._model_context = model.CreateDefaultContext()
        estimates = _variables("unbalance", [f"e{i}" for i in range(9)])
        symbolic = model.ToSymbolic()
        context = symbolic.CreateDefaultContext()
        symbolic.SetPositions(context, np.array([estimates[0], estimates[3], estimates[6]], dtype=object))
        gravity = symbolic.CalcGravityGeneralizedForces(context)
        self.system = _svs([], estimates, [], [-params.fraction * g for g in gravity], 0.0)
        self.hold = ZeroOrderHold(params.period, 3)

    def feedforward(self, angles: np.ndarray) -> np.ndarray:
        """The feedforward torque (N m) at gimbal angles (rad), from the numeric plant."""
        self._model.SetPositions(self._model_context, angles)
        return -self.params.fraction * self._model.CalcGravityGeneralizedForces(self._model_context)

    def GetMyMutableContextFromRoot(self, root_context):
        """The hold's context: its discrete state is the held feedforward."""
        return self.hold.GetMyMutableContextFromRoot(root_context)
