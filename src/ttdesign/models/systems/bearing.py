"""Axis bearings (paper: Bearings; Fig. 12-14, Table 6): the active magnetic bearing and the
externally pressurised air bearing, each as a discrete Drake system with the same ports.

Magnetic bearing. At low speed its disturbance torque is the hysteresis iron loss: independent
of rate, linear for small displacements about zero (up to twice the airgap at the journal) and
constant at the running torque beyond. It is modelled as a play (Prandtl elastoplastic)
element on the axis angle, ``torque = -clip(k_h (theta - anchor), -T_run, T_run)``, the anchor
moving only while the clip is active; ``theta_lin = 2 airgap / journal_radius`` (rad) and
``k_h = T_run / theta_lin`` (N m/rad). The radial suspension is a type 3 servo on an inductive
gap sensor that reads the rotor against a reference ring; its dynamic stiffness (Fig. 14) is
``K(s) = m s^2 + c s + k + k_i / s`` (N/m) with ``k = m w_n^2``, ``c = 2 zeta m w_n``,
``k_i = k w_i``. The rotor follows the ring runout ``r(theta)`` through the complementary
sensitivity ``T(s) = (c s + k + k_i / s) / K(s)``; runout of opposite phase at the two bearing
ends tilts the axis by ``2 x / span`` (the wobble, rad).

Air bearing. Viscous drag only (no Coulomb friction), ``torque = -b rate``; wobble fixed by the
geometry (a constant, rad).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.linalg
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from ttdesign.models.systems._scalar import AUTODIFF, FLOAT, SCALARS, ScalarMath, math_for

__all__ = [
    "MagneticBearingParams",
    "AirBearingParams",
    "dynamic_stiffness",
    "transmissibility",
    "hysteresis_step",
    "play_anchor",
    "hysteresis_drag",
    "steady_hysteresis",
    "suspension_step",
    "suspension_discretization",
    "bearing_wobble",
    "viscous_drag",
    "wobble_amplitude",
    "suspension_matrices",
    "MagneticBearing",
    "MagneticBearing_",
    "AirBearing",
    "AirBearing_",
]

#: Layout of the magnetic bearing's discrete state.
ANCHOR, DRAG, X, XDOT, X_INTEGRAL = range(5)


@dataclasses.dataclass(frozen=True)
class MagneticBearingParams:
    """One axis's magnetic bearing, SI.

    ``period`` (s); ``running_torque`` T_run (N m); ``linear_range`` theta_lin (rad);
    ``rotor_mass`` m carried by the radial suspension (kg); ``natural_frequency`` w_n and
    ``integral_corner`` w_i (rad/s); ``damping_ratio`` zeta; ``runout`` r0, the reference-ring
    runout amplitude (m); ``span`` between the two bearing ends (m); ``runout_phase`` (rad).
    """

    period: float
    running_torque: float
    linear_range: float
    rotor_mass: float
    natural_frequency: float
    damping_ratio: float
    integral_corner: float
    runout: float
    span: float
    runout_phase: float

    @property
    def hysteresis_slope(self) -> float:
        """k_h = T_run / theta_lin (N m/rad)."""
        return self.running_torque / self.linear_range

    @property
    def stiffness(self) -> float:
        """k = m w_n^2 (N/m)."""
        return self.rotor_mass * self.natural_frequency**2

    @property
    def damping(self) -> float:
        """c = 2 zeta m w_n (N s/m)."""
        return 2.0 * self.damping_ratio * self.rotor_mass * self.natural_frequency

    @property
    def integral_gain(self) -> float:
        """k_i = k w_i (N/(m s))."""
        return self.stiffness * self.integral_corner

    def steady_drag(self, rate: float) -> float:
        """The drag torque (N m) in steady sliding at ``rate`` (rad/s): the hysteresis loss
        ``-sign(rate) T_run``, whatever the rate (:func:`steady_hysteresis`)."""
        return steady_hysteresis(0.0, rate, self)[1]


def _s(frequency_hz) -> np.ndarray:
    return 2j * math.pi * np.asarray(frequency_hz, dtype=float)


def dynamic_stiffness(frequency_hz, params: MagneticBearingParams) -> np.ndarray:
    """Fig. 14: the radial suspension's dynamic stiffness ``K(j w) = -m w^2 + j c w + k + k_i / (j w)``;
    infinite at 0 Hz when the servo has integral action.

    Parameters
    ----------
    frequency_hz : float or array_like
        Frequency (Hz).
    params : MagneticBearingParams
        The bearing (rotor mass, natural frequency, damping, integral corner).

    Returns
    -------
    complex or numpy.ndarray
        K (N/m, complex), as ``frequency_hz``.
    """
    s = _s(frequency_hz)
    m, c, k, ki = params.rotor_mass, params.damping, params.stiffness, params.integral_gain
    safe = np.where(s == 0, 1.0, s)
    value = m * s**2 + c * s + k + ki / safe
    if ki > 0.0:
        value = np.where(s == 0, complex(math.inf, 0.0), value)
    return value[()] if value.ndim == 0 else value


def transmissibility(frequency_hz, params: MagneticBearingParams) -> np.ndarray:
    """Runout to rotor displacement, ``T(j w) = (c s + k + k_i / s) / K(s)`` (1 at 0 Hz): how much of
    the reference ring's runout the rotor follows.

    Parameters
    ----------
    frequency_hz : float or array_like
        Frequency (Hz).
    params : MagneticBearingParams
        The bearing.

    Returns
    -------
    complex or numpy.ndarray
        T (dimensionless, complex), as ``frequency_hz``.
    """
    s = _s(frequency_hz)
    m, c, k, ki = params.rotor_mass, params.damping, params.stiffness, params.integral_gain
    if ki > 0.0:
        value = (c * s**2 + k * s + ki) / (m * s**3 + c * s**2 + k * s + ki)
    else:  # the common factor s cancelled, so 0 Hz is regular
        value = (c * s + k) / (m * s**2 + c * s + k)
    return value[()] if value.ndim == 0 else value


def wobble_amplitude(rate, params: MagneticBearingParams):
    """Steady-state peak wobble at a constant axis rate: the once-per-revolution runout r0 at
    frequency rate / (2 pi), opposite at the two ends, ``2 r0 |T| / span``.

    Parameters
    ----------
    rate : float or array_like
        Axis rate (rad/s).
    params : MagneticBearingParams
        The bearing (runout, span).

    Returns
    -------
    float or numpy.ndarray
        The wobble (rad peak), as ``rate``.
    """
    f = np.abs(np.asarray(rate, dtype=float)) / (2.0 * math.pi)
    return 2.0 * params.runout * np.abs(transmissibility(f, params)) / params.span


def play_anchor(anchor: Any, theta: Any, params: MagneticBearingParams, m: ScalarMath | None = None) -> Any:
    """The play element's anchor after a tick: it follows the axis angle at distance theta_lin only
    while the element is saturated (the hysteresis loss, rate independent).

    Parameters
    ----------
    anchor : float, AutoDiffXd or Expression
        The anchor of the last tick (rad).
    theta : float, AutoDiffXd or Expression
        Axis angle (rad).
    params : MagneticBearingParams
        The bearing (linear range theta_lin).
    m : ScalarMath, optional
        The scalar's operations (default from ``theta``).

    Returns
    -------
    float, AutoDiffXd or Expression
        The new anchor (rad).
    """
    m = m or math_for(theta)
    lin = params.linear_range
    d = theta - anchor
    return m.where(d > lin, lambda: theta - lin, lambda: m.where(d < -lin, lambda: theta + lin, anchor))


def hysteresis_drag(anchor: Any, theta: Any, params: MagneticBearingParams) -> Any:
    """The hysteresis drag torque about the play anchor: ``-k_h (theta - anchor)``, within ``+-T_run``
    for an anchor of :func:`play_anchor`.

    Parameters
    ----------
    anchor : float, AutoDiffXd or Expression
        Play anchor (rad).
    theta : float, AutoDiffXd or Expression
        Axis angle (rad).
    params : MagneticBearingParams
        The bearing (slope k_h = T_run / theta_lin).

    Returns
    -------
    float, AutoDiffXd or Expression
        The drag torque (N m).
    """
    return -params.hysteresis_slope * (theta - anchor)


def hysteresis_step(anchor: Any, theta: Any, params: MagneticBearingParams) -> tuple[Any, Any]:
    """One play-operator step: the anchor follows ``theta`` at distance theta_lin only while the
    element is saturated, so the torque is ``-T_run`` (or ``+T_run``) beyond the linear range and
    ``-k_h (theta - anchor)`` inside it, whatever the rate. Works with AutoDiffXd.

    Parameters
    ----------
    anchor : float or AutoDiffXd
        The anchor of the last tick (rad).
    theta : float or AutoDiffXd
        Axis angle (rad).
    params : MagneticBearingParams
        The bearing.

    Returns
    -------
    anchor : float or AutoDiffXd
        The new anchor (rad).
    torque : float or AutoDiffXd
        The drag torque (N m).
    """
    anchor = play_anchor(anchor, theta, params)
    return anchor, hysteresis_drag(anchor, theta, params)


def steady_hysteresis(angle: float, rate: float, params: MagneticBearingParams) -> tuple[float, float]:
    """The play element in steady sliding: the last tick (one period back) moved the anchor to one
    linear range behind its angle, and the drag is ``-sign(rate) T_run`` (0 at rest).

    Parameters
    ----------
    angle : float
        Axis angle now (rad).
    rate : float
        Axis rate (rad/s).
    params : MagneticBearingParams
        The bearing (period, linear range, running torque).

    Returns
    -------
    anchor : float
        The anchor (rad).
    drag : float
        The drag torque (N m).
    """
    sign = math.copysign(1.0, rate) if rate != 0.0 else 0.0
    anchor = angle - rate * params.period - sign * params.linear_range
    return anchor, -sign * params.running_torque


def suspension_step(suspension: Sequence[Any], theta: Any, params: MagneticBearingParams, discrete, m=None) -> list:
    """The radial suspension one period on, the runout ``r0 sin(theta + phase)`` sampled at the
    axis angle and held: ``z+ = Ad z + Bd r``, the exact zero-order hold of
    :func:`suspension_matrices`.

    Parameters
    ----------
    suspension : sequence of float, AutoDiffXd or Expression
        The state ``[x, v, q]`` (m, m/s, m s).
    theta : float, AutoDiffXd or Expression
        Axis angle (rad).
    params : MagneticBearingParams
        The bearing (runout amplitude and phase).
    discrete : tuple
        ``(Ad, Bd)`` of :func:`suspension_discretization`.
    m : ScalarMath, optional
        The scalar's operations (default from ``theta``).

    Returns
    -------
    list
        The next ``[x, v, q]``.
    """
    m = m or math_for(theta)
    ad, bd = discrete
    x, v, q = suspension
    r = params.runout * m.sin(theta + params.runout_phase)
    return [ad[i][0] * x + ad[i][1] * v + ad[i][2] * q + bd[i] * r for i in range(3)]


def bearing_wobble(x: Any, params: MagneticBearingParams) -> Any:
    """The axis tilt of a rotor displacement of opposite phase at the two bearing ends: ``2 x / span``.

    Parameters
    ----------
    x : float, AutoDiffXd or Expression
        Rotor displacement (m).
    params : MagneticBearingParams
        The bearing (span).

    Returns
    -------
    float, AutoDiffXd or Expression
        The wobble (rad).
    """
    return (2.0 / params.span) * x


def suspension_matrices(params: MagneticBearingParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The continuous suspension ``z' = A z + B r``, ``x = C z`` with ``z = [x, v, q]``. The gap
    sensor reads ``e = x - r``; the servo force is ``-(k e + c e' + k_i q)``, ``q`` the integral
    of e (m s). To keep the runout's derivative out of the input, the velocity state is ``v = x' -
    (c/m) r`` (m/s), so that ``C (sI - A)^-1 B = T(s)`` and a held runout sample discretises
    exactly.

    Parameters
    ----------
    params : MagneticBearingParams
        The bearing (rotor mass, natural frequency, damping, integral corner).

    Returns
    -------
    A : numpy.ndarray
        (3, 3), SI.
    B : numpy.ndarray
        (3,), SI.
    C : numpy.ndarray
        (3,): the displacement x.
    """
    m, c, k, ki = params.rotor_mass, params.damping, params.stiffness, params.integral_gain
    a = np.array([[0.0, 1.0, 0.0], [-k / m, -c / m, -ki / m], [1.0, 0.0, 0.0]])
    b = np.array([c / m, k / m - (c / m) ** 2, -1.0])
    return a, b, np.array([1.0, 0.0, 0.0])


def _zoh(a: np.ndarray, b: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    n = a.shape[0]
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = a
    aug[:n, n] = b
    e = scipy.linalg.expm(aug * period)
    return e[:n, :n], e[:n, n]


def suspension_discretization(params: MagneticBearingParams) -> tuple[tuple, tuple]:
    """The suspension's exact zero-order hold at the bearing's period.

    Parameters
    ----------
    params : MagneticBearingParams
        The bearing (period and suspension).

    Returns
    -------
    tuple
        ``(Ad, Bd)``: the rows of Ad and Bd, as Python floats.
    """
    a, b, _ = suspension_matrices(params)
    ad, bd = _zoh(a, b, params.period)
    return tuple(tuple(float(v) for v in row) for row in ad), tuple(float(v) for v in bd)


@TemplateSystem.define("MagneticBearing_", T_list=SCALARS)
def MagneticBearing_(T):
    class Impl(LeafSystem_[T]):
        """Magnetic bearing of one axis, discrete at ``params.period`` (s).

        Inputs ``true_angle`` (1, rad) and ``true_rate`` (1, rad/s; unused: the hysteresis drag
        is rate independent). State ``[anchor, drag_torque, x, xdot, x_integral]``: the play
        anchor (rad), the held drag torque (N m), and the suspension ``[x, v, q]`` of
        :func:`suspension_matrices` (m, m/s, m s), advanced by its exact zero-order-hold
        discretisation with the runout ``r0 sin(theta + phase)`` sampled at each tick. Outputs,
        from the state only: ``drag_torque`` (1, N m) and ``wobble`` (1, rad, ``2 x / span``).
        """

        def _construct(self, params: MagneticBearingParams, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.params = params
            self._angle = self.DeclareVectorInputPort("true_angle", 1)
            self._rate = self.DeclareVectorInputPort("true_rate", 1)
            self._xd = self.DeclareDiscreteState(BasicVector_[T](np.zeros(5)))
            self._discrete = suspension_discretization(params)
            self._math = FLOAT if T is float else AUTODIFF
            self.DeclarePeriodicDiscreteUpdateEvent(params.period, 0.0, self._update)
            # The outputs mirror the state in groups of their own: state output ports need
            # no Python call when the plant reads them.
            self._drag_out = self.DeclareDiscreteState(1)
            self._wobble_out = self.DeclareDiscreteState(1)
            self.DeclareStateOutputPort("drag_torque", self._drag_out)
            self.DeclareStateOutputPort("wobble", self._wobble_out)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.params, converter=converter)

        def _update(self, context, discrete_state):
            theta = self._angle.Eval(context)[0]
            p, m = self.params, self._math
            state = context.get_discrete_state(self._xd)
            if T is float:  # plain Python floats (numpy scalars are several times slower)
                theta, z = float(theta), state.get_value().tolist()
            else:
                z = state.CopyToVector()
            anchor = play_anchor(z[ANCHOR], theta, p, m)
            suspension = suspension_step(z[X:], theta, p, self._discrete, m)
            new = (anchor, hysteresis_drag(anchor, theta, p), *suspension)
            wobble = bearing_wobble(suspension[0], p)
            if T is float:
                discrete_state.get_mutable_value(self._xd)[:] = new
                discrete_state.get_mutable_value(self._drag_out)[0] = new[DRAG]
                discrete_state.get_mutable_value(self._wobble_out)[0] = wobble
            else:
                discrete_state.get_mutable_vector(self._xd).set_value(np.array(new, dtype=object))
                discrete_state.get_mutable_vector(self._drag_out).SetAtIndex(0, new[DRAG])
                discrete_state.get_mutable_vector(self._wobble_out).SetAtIndex(0, wobble)

        def set_state(self, context, state) -> None:
            """Set ``[anchor, drag_torque, x, xdot, x_integral]`` (and the held outputs)."""
            context.get_mutable_discrete_state(self._xd).SetFromVector(state)
            context.get_mutable_discrete_state(self._drag_out).SetAtIndex(0, state[DRAG])
            context.get_mutable_discrete_state(self._wobble_out).SetAtIndex(0, bearing_wobble(state[X], self.params))

        def set_steady_state(self, context, angle: float, rate: float) -> None:
            """Steady sliding at ``rate`` (rad/s), the axis at ``angle`` (rad) now
            (:func:`steady_hysteresis`); the suspension keeps its state."""
            x = context.get_discrete_state(self._xd).CopyToVector()
            x[ANCHOR], x[DRAG] = steady_hysteresis(angle, rate, self.params)
            self.set_state(context, x)

    return Impl


MagneticBearing = MagneticBearing_[None]


@dataclasses.dataclass(frozen=True)
class AirBearingParams:
    """One axis's air bearing, SI: ``period`` (s), ``viscous`` drag b (N m s/rad), static
    ``wobble`` (rad) and radial ``stiffness`` (N/m; carried for the structure, not simulated)."""

    period: float
    viscous: float
    wobble: float
    stiffness: float

    def steady_drag(self, rate: float) -> float:
        """The drag torque (N m) at a steady ``rate`` (rad/s): :func:`viscous_drag`."""
        return viscous_drag(rate, self)


def viscous_drag(rate: Any, params: AirBearingParams) -> Any:
    """The air bearing's drag torque: ``-b rate`` (no Coulomb friction).

    Parameters
    ----------
    rate : float, AutoDiffXd or Expression
        Axis rate (rad/s).
    params : AirBearingParams
        The bearing (viscous drag b).

    Returns
    -------
    float, AutoDiffXd or Expression
        The drag torque (N m).
    """
    return -params.viscous * rate


@TemplateSystem.define("AirBearing_", T_list=SCALARS)
def AirBearing_(T):
    class Impl(LeafSystem_[T]):
        """Air bearing of one axis, discrete at ``params.period`` (s); the ports of the magnetic
        bearing. Inputs ``true_angle`` (1, rad; unused) and ``true_rate`` (1, rad/s). State
        ``[drag_torque]``: ``-viscous * rate`` sampled at each tick (N m). Outputs
        ``drag_torque`` (1, N m, from the state) and ``wobble`` (1, rad, the constant design
        wobble of the fixed geometry)."""

        def _construct(self, params: AirBearingParams, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.params = params
            self._angle = self.DeclareVectorInputPort("true_angle", 1)
            self._rate = self.DeclareVectorInputPort("true_rate", 1)
            self._xd = self.DeclareDiscreteState(1)
            self.DeclarePeriodicDiscreteUpdateEvent(params.period, 0.0, self._update)
            self.DeclareStateOutputPort("drag_torque", self._xd)
            self.DeclareVectorOutputPort("wobble", 1, self._calc_wobble, prerequisites_of_calc={self.nothing_ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.params, converter=converter)

        def _update(self, context, discrete_state):
            rate = self._rate.Eval(context)[0]
            discrete_state.get_mutable_vector(self._xd).SetAtIndex(0, viscous_drag(rate, self.params))

        def set_steady_state(self, context, angle: float, rate: float) -> None:
            """The drag of a steady ``rate`` (rad/s) held in ``context`` (``angle``, rad, unused)."""
            context.get_mutable_discrete_state(self._xd).SetFromVector([viscous_drag(rate, self.params)])

        def _calc_wobble(self, context, output):
            output.SetAtIndex(0, self.params.wobble)

    return Impl


AirBearing = AirBearing_[None]
