"""Signal-transmission friction: slip rings or roll rings on an axis (paper, signal transmission).

The 100 electrical lines to the test package pass every axis, which rotates continuously, so
each axis carries slip rings or roll rings. Slip rings (brushes on rings) have a starting
friction of 30-50 in-oz and a running friction of 15-25 in-oz per 100 lines; that drop from
starting to running friction makes a servoed axis stick-slip at very low rates (0.001 deg/s).
Roll rings (rolling flexures) run below 1 in-oz per 100 lines with no breakaway peak, but are
limited to 100 rpm (more than the 200 deg/s rate range).

The friction is a LuGre model without damping terms, discretised exactly for a rate held
constant over each servo period:

``dz/dt = v - sigma0 |v| z / g(v)``,  ``g(v) = T_run + (T_start - T_run) exp(-(v / v_s)^2)``,
``friction_torque = -sigma0 z``,

z the bristle (brush or flexure) deflection in rad, sigma0 = T_start / presliding displacement
(N m/rad). Neither the LuGre micro-damping ``sigma1 dz/dt`` nor a viscous ``sigma2 v`` term is
modelled: the torque is the bristle spring alone. Torques are in N m, rates in rad/s.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from ttdesign.models.systems._scalar import AUTODIFF, FLOAT, SCALARS, ScalarMath, math_for, value_of

__all__ = [
    "RingFrictionParams",
    "steady_friction",
    "steady_deflection",
    "bristle_step",
    "friction_torque",
    "SignalTransmission",
    "SignalTransmission_",
]


@dataclasses.dataclass(frozen=True)
class RingFrictionParams:
    """LuGre friction of one axis's rings, SI.

    ``period`` (s) is the update period; ``starting_torque`` and ``running_torque`` (N m) are
    totals for the configured number of lines (the paper's per-100-lines value times lines/100);
    ``stribeck_velocity`` (rad/s); ``stiffness`` sigma0 (N m/rad) = starting torque / presliding
    displacement; ``max_rate`` (rad/s) the rings' rated speed; ``name`` the ring type;
    ``damping`` sigma1 (N m s/rad), the bristles' micro-damping (0: none).
    """

    period: float
    starting_torque: float
    running_torque: float
    stribeck_velocity: float
    stiffness: float
    max_rate: float
    name: str
    damping: float = 0.0

    def __post_init__(self) -> None:
        if not self.period > 0.0:
            raise ValueError(f"{self.name}: period must be positive, got {self.period!r} s")
        if not (self.starting_torque >= 0.0 and self.running_torque >= 0.0):
            raise ValueError(f"{self.name}: friction torques must be >= 0 N m")
        if not self.stribeck_velocity > 0.0:
            raise ValueError(f"{self.name}: Stribeck velocity must be positive (rad/s)")
        if not self.stiffness >= 0.0:
            raise ValueError(f"{self.name}: stiffness must be >= 0 N m/rad")
        if not self.max_rate >= 0.0:
            raise ValueError(f"{self.name}: max_rate must be >= 0 rad/s")
        if self.stiffness == 0.0 and (self.starting_torque > 0.0 or self.running_torque > 0.0):
            raise ValueError(f"{self.name}: friction torque needs a positive stiffness (starting torque)")

    @property
    def label(self) -> str:
        """The ring type in words ("slip rings", "roll rings")."""
        return self.name.replace("_", " ")


def _magnitude(rate: Any, params: RingFrictionParams) -> Any:
    """Stribeck curve g(v) (N m) for a rate (rad/s; float, array or AutoDiffXd)."""
    w = rate / params.stribeck_velocity
    return params.running_torque + (params.starting_torque - params.running_torque) * np.exp(-(w * w))


def steady_friction(rate: Any, params: RingFrictionParams) -> Any:
    """LuGre steady sliding torque of the rings at a constant rate: ``-sign(v) g(v)``, ``g(v) =
    T_run + (T_start - T_run) exp(-(v / v_s)^2)``; zero at v = 0 (at rest the static torque is
    anywhere within the starting torque).

    Parameters
    ----------
    rate : float, numpy.ndarray or AutoDiffXd
        Axis rate (rad/s).
    params : RingFrictionParams
        The rings' friction.

    Returns
    -------
    float, numpy.ndarray or AutoDiffXd
        The friction torque (N m), as ``rate``.
    """
    if isinstance(rate, (np.ndarray, list, tuple)):
        r = np.asarray(rate, dtype=float)
        return -np.sign(r) * _magnitude(r, params)
    v = value_of(rate)
    if v == 0.0:
        return 0.0 * rate
    return _magnitude(rate, params) * (-1.0 if v > 0.0 else 1.0)


def bristle_step(z: Any, dx: Any, params: RingFrictionParams, m: ScalarMath | None = None) -> Any:
    """The bristle deflection after a period in which the axis moved by ``dx``: the LuGre equation
    ``dz/dt = v - sigma0 |v| z / g(v)`` integrated exactly with the rate ``v = dx / T`` constant
    over the period, ``z+ = z_ss + (z - z_ss) exp(-|dx| / z_ss)``, ``z_ss = sign(dx) g(v) /
    sigma0``; ``z+ = z`` without displacement (``angle - z`` stays constant while the bristles
    stick: a spring to a fixed point, no creep). Under AutoDiffXd the slope at ``dx = 0`` is 1,
    the mean of the two one-sided slopes ``1 -/+ z / z_ss``: the presliding spring linearization
    sees.

    Parameters
    ----------
    z : float, AutoDiffXd or Expression
        The bristle deflection at the last tick (rad).
    dx : float, AutoDiffXd or Expression
        The axis's displacement over the period (rad).
    params : RingFrictionParams
        The rings' friction (period, torques, Stribeck velocity, stiffness sigma0).
    m : ScalarMath, optional
        The scalar's operations (default from ``dx``).

    Returns
    -------
    float, AutoDiffXd or Expression
        The deflection at this tick (rad).
    """
    m = m or math_for(dx)
    sigma0 = params.stiffness
    if sigma0 == 0.0:
        return z
    # g(v) / sigma0 = a + b exp(-(v / v_s)^2): the bristle deflection in steady sliding (rad).
    a = params.running_torque / sigma0
    b = (params.starting_torque - params.running_torque) / sigma0
    w = dx / params.period * (1.0 / params.stribeck_velocity)
    zs = a + b * m.exp(-(w * w))

    def sliding():
        target = m.where(dx > 0.0, zs, -zs)
        # No running friction and far above v_s: the bristles carry nothing.
        return m.where(zs <= 0.0, lambda: 0.0 * z, lambda: target + (z - target) * m.exp(-abs(dx) / zs))

    return m.where(dx == 0.0, z + dx if m.differentiates else z, sliding)


def friction_torque(z: Any, previous_z: Any, params: RingFrictionParams) -> Any:
    """The rings' torque at a bristle deflection reached over the last period: ``-sigma0 z -
    (sigma1 / T) (z - previous_z)``, the bristle spring and its micro-damping on the bristle rate
    of the period (no viscous term).

    Parameters
    ----------
    z : float, AutoDiffXd or Expression
        The bristle deflection (rad).
    previous_z : float, AutoDiffXd or Expression
        The deflection one period before (rad).
    params : RingFrictionParams
        The rings' friction (stiffness sigma0, damping sigma1, period T).

    Returns
    -------
    float, AutoDiffXd or Expression
        The friction torque (N m).
    """
    return -params.stiffness * z - (params.damping / params.period) * (z - previous_z)


def steady_deflection(rate: float, params: RingFrictionParams) -> float:
    """The bristle deflection in steady sliding, the one whose torque ``-sigma0 z`` is
    :func:`steady_friction`; 0 at rest and without stiffness.

    Parameters
    ----------
    rate : float
        Axis rate (rad/s).
    params : RingFrictionParams
        The rings' friction.

    Returns
    -------
    float
        The deflection z (rad).
    """
    friction = float(steady_friction(rate, params)) if rate != 0.0 else 0.0
    return -friction / params.stiffness if params.stiffness > 0 else 0.0


@TemplateSystem.define("SignalTransmission_", T_list=SCALARS)
def SignalTransmission_(T):
    class Impl(LeafSystem_[T]):
        """Discrete LuGre friction of an axis's slip rings or roll rings (paper, signal
        transmission), updated every ``params.period`` (s) at offset 0.

        Port ``true_angle`` (1, rad) in, sampled at each tick. Discrete state
        ``[z, friction_torque, previous_angle]``: the bristle deflection z (rad), the torque
        ``-sigma0 z - sigma1 dz/T`` (N m) and the angle of the last tick. The LuGre equation
        ``dz/dt = v - sigma0 |v| z / g(v)`` is integrated exactly over the displacement of the
        last period, ``dx``, with the rate ``v = dx / T`` taken constant over it:
        ``z+ = z_ss + (z - z_ss) exp(-|dx| / z_ss)``, ``z_ss = sign(dx) g(v) / sigma0``; with no
        displacement ``z+ = z``. Driving z by the plant's own displacement keeps ``angle - z``
        exactly constant while the bristles stick (a spring to a fixed point, no creep). Port
        ``friction_torque`` (1, N m) out: the held torque, from state only (no direct
        feedthrough). The micro-damping sigma1 acts on the bristle rate ``dz / T`` of the last
        period; there is no viscous term.
        """

        def _construct(self, params: RingFrictionParams, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.params = params
            self._angle = self.DeclareVectorInputPort("true_angle", 1)
            self._state = self.DeclareDiscreteState(3)
            self.DeclarePeriodicDiscreteUpdateEvent(params.period, 0.0, self._update)
            # The held torque mirrored in a group of its own: a state output port, no Python call.
            self._torque_out = self.DeclareDiscreteState(1)
            self.DeclareStateOutputPort("friction_torque", self._torque_out)
            self._math = FLOAT if T is float else AUTODIFF

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.params, converter=converter)

        def set_deflection(self, context, z, angle) -> None:
            """Set the bristle deflection z (rad), the held torque and the last angle (rad)."""
            torque = friction_torque(z, z, self.params)  # at rest: the bristle spring alone
            context.get_mutable_discrete_state(self._state).SetFromVector([z, torque, angle])
            context.get_mutable_discrete_state(self._torque_out).SetAtIndex(0, torque)

        def set_steady_state(self, context, angle: float, rate: float) -> None:
            """Steady sliding at ``rate`` (rad/s) with the axis at ``angle`` (rad) now: the
            deflection of :func:`steady_deflection`, the last tick's angle one period back."""
            self.set_deflection(context, steady_deflection(rate, self.params), angle - rate * self.params.period)

        def _update(self, context, discrete_state):
            angle = self._angle.Eval(context)[0]
            state = context.get_discrete_state(self._state)
            z, previous = state.GetAtIndex(0), state.GetAtIndex(2)
            if T is float:
                angle = float(angle)
            z_next = bristle_step(z, angle - previous, self.params, self._math)
            torque = friction_torque(z_next, z, self.params)
            if T is float:
                out = discrete_state.get_mutable_value(self._state)
                out[0], out[1], out[2] = z_next, torque, angle
                discrete_state.get_mutable_value(self._torque_out)[0] = torque
            else:
                out = discrete_state.get_mutable_vector(self._state)
                out.SetAtIndex(0, z_next)
                out.SetAtIndex(1, torque)
                out.SetAtIndex(2, angle)
                discrete_state.get_mutable_vector(self._torque_out).SetAtIndex(0, torque)

    return Impl


SignalTransmission = SignalTransmission_[None]
