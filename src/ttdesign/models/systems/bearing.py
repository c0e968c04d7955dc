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

import numpy as np
import scipy.linalg
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from ttdesign.models.systems._scalar import SCALARS, value_of

__all__ = [
    "MagneticBearingParams",
    "AirBearingParams",
    "dynamic_stiffness",
    "transmissibility",
    "hysteresis_step",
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


def _s(frequency_hz) -> np.ndarray:
    return 2j * math.pi * np.asarray(frequency_hz, dtype=float)


def dynamic_stiffness(frequency_hz, params: MagneticBearingParams) -> np.ndarray:
    """Fig. 14: ``K(j w) = -m w^2 + j c w + k + k_i / (j w)`` (N/m, complex), vectorised over
    ``frequency_hz`` (Hz); infinite at 0 Hz when the servo has integral action."""
    s = _s(frequency_hz)
    m, c, k, ki = params.rotor_mass, params.damping, params.stiffness, params.integral_gain
    safe = np.where(s == 0, 1.0, s)
    value = m * s**2 + c * s + k + ki / safe
    if ki > 0.0:
        value = np.where(s == 0, complex(math.inf, 0.0), value)
    return value[()] if value.ndim == 0 else value


def transmissibility(frequency_hz, params: MagneticBearingParams) -> np.ndarray:
    """Runout to rotor displacement, ``T(j w) = (c s + k + k_i / s) / K(s)`` (complex, 1 at 0 Hz),
    vectorised over ``frequency_hz`` (Hz)."""
    s = _s(frequency_hz)
    m, c, k, ki = params.rotor_mass, params.damping, params.stiffness, params.integral_gain
    if ki > 0.0:
        value = (c * s**2 + k * s + ki) / (m * s**3 + c * s**2 + k * s + ki)
    else:  # the common factor s cancelled, so 0 Hz is regular
        value = (c * s + k) / (m * s**2 + c * s + k)
    return value[()] if value.ndim == 0 else value


def wobble_amplitude(rate, params: MagneticBearingParams):
    """Steady-state peak wobble (rad) at a constant axis ``rate`` (rad/s): the once-per-rev
    runout r0 at frequency rate / (2 pi), opposite at the two ends, ``2 r0 |T| / span``."""
    f = np.abs(np.asarray(rate, dtype=float)) / (2.0 * math.pi)
    return 2.0 * params.runout * np.abs(transmissibility(f, params)) / params.span


def hysteresis_step(anchor, theta, params: MagneticBearingParams):
    """One play-operator step at axis angle ``theta`` (rad): ``(new_anchor, torque)``, torque in
    N m. The anchor (rad) follows ``theta`` at distance theta_lin only while the element is
    saturated, so the torque is ``-T_run`` (or ``+T_run``) beyond the linear range and
    ``-k_h (theta - anchor)`` inside it, whatever the rate. Works with AutoDiffXd."""
    lin = params.linear_range
    d = value_of(theta) - value_of(anchor)
    if d > lin:
        anchor = theta - lin
    elif d < -lin:
        anchor = theta + lin
    return anchor, -params.hysteresis_slope * (theta - anchor)


def suspension_matrices(params: MagneticBearingParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous suspension ``z' = A z + B r``, ``x = C z`` with ``z = [x, v, q]`` (SI).

    The gap sensor reads ``e = x - r``; the servo force is ``-(k e + c e' + k_i q)``, ``q`` the
    integral of e (m s). To keep the runout's derivative out of the input, the velocity state is
    ``v = x' - (c/m) r`` (m/s), so that ``C (sI - A)^-1 B = T(s)`` and a held runout sample
    discretises exactly.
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
            a, b, _ = suspension_matrices(params)
            self._ad, self._bd = _zoh(a, b, params.period)
            self._ad_rows = tuple(tuple(float(v) for v in row) for row in self._ad)
            self._bd_list = tuple(float(v) for v in self._bd)
            self._lin = params.linear_range
            self._slope = params.hysteresis_slope
            self._tilt = 2.0 / params.span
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
            p = self.params
            if T is not float:
                z = context.get_discrete_state(self._xd).CopyToVector()
                anchor, torque = hysteresis_step(z[ANCHOR], theta, p)
                r = p.runout * np.sin(theta + p.runout_phase)
                s = self._ad @ z[X:] + self._bd * r
                new = np.array([anchor, torque, s[0], s[1], s[2]], dtype=object)
            else:  # the hot path: plain Python floats (numpy scalars are several times slower)
                theta = float(theta)
                z = context.get_discrete_state(self._xd).get_value().tolist()
                anchor = z[ANCHOR]
                lin = self._lin
                d = theta - anchor
                if d > lin:
                    anchor = theta - lin
                elif d < -lin:
                    anchor = theta + lin
                r = p.runout * math.sin(theta + p.runout_phase)
                x, v, q = z[X], z[XDOT], z[X_INTEGRAL]
                (a0, a1, a2), (b0, b1, b2) = self._ad_rows, self._bd_list
                new = (
                    anchor,
                    -self._slope * (theta - anchor),
                    a0[0] * x + a0[1] * v + a0[2] * q + b0 * r,
                    a1[0] * x + a1[1] * v + a1[2] * q + b1 * r,
                    a2[0] * x + a2[1] * v + a2[2] * q + b2 * r,
                )
            if T is float:
                discrete_state.get_mutable_value(self._xd)[:] = new
                discrete_state.get_mutable_value(self._drag_out)[0] = new[DRAG]
                discrete_state.get_mutable_value(self._wobble_out)[0] = self._tilt * new[X]
            else:
                discrete_state.get_mutable_vector(self._xd).set_value(new)
                discrete_state.get_mutable_vector(self._drag_out).SetAtIndex(0, new[DRAG])
                discrete_state.get_mutable_vector(self._wobble_out).SetAtIndex(0, self._tilt * new[X])

        def set_state(self, context, state) -> None:
            """Set ``[anchor, drag_torque, x, xdot, x_integral]`` (and the held outputs)."""
            context.get_mutable_discrete_state(self._xd).SetFromVector(state)
            context.get_mutable_discrete_state(self._drag_out).SetAtIndex(0, state[DRAG])
            context.get_mutable_discrete_state(self._wobble_out).SetAtIndex(0, self._tilt * state[X])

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
            discrete_state.get_mutable_vector(self._xd).SetAtIndex(0, -self.params.viscous * rate)

        def _calc_wobble(self, context, output):
            output.SetAtIndex(0, self.params.wobble)

    return Impl


AirBearing = AirBearing_[None]
