"""Two-phase ac induction motor drive: torque command in, axis torque out (paper: torque actuators).

The drive chain is an input differential amplifier (isolation, unit gain), an absolute-value
circuit that senses the sign of the command (only one phase reverses to reverse the field), a
square-root torque linearizer (torque is the product of the two phase currents, so each is driven
as the square root of the commanded magnitude), analog multipliers that modulate the two-phase
carrier, and linear power amplifiers. Averaged over the carrier the torque is proportional to the
command up to the peak torque (Table 10: 5 ft-lb), where it limits.

Imperfections: a first-order electrical lag (time constant tau), torque ripple at m cycles per
revolution (Eq. 8: ``dT = B sin(m theta + psi1) + N2(t)``), cogging at the slot count, the
Table 8 ripple and cogging as fractions of the command, broadband torque noise N2 (fed in by a
noise source) and a linearizer gain error. Everything is SI: N m, rad, s.

Ripple compensation (optional): an angle-indexed table of the drive's ripple and cogging,
measured in a calibration run and scaled by the torque, subtracted from the torque. The table
holds each harmonic's amplitude and phase to the fraction ``1 - residual``: what is left is
``residual`` times the ripple, in phase (1: no table, 0: exact). Like Table 8's footnote
("electronic commutation with systematic error correction"), it removes what repeats with angle
and torque; the broadband noise N2 stays.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from ttdesign.models.systems._scalar import AUTODIFF, FLOAT, SCALARS, ScalarMath, is_autodiff, math_for, value_of
from ttdesign.models.systems.disturbance import Disturbance, sine_phasor

__all__ = [
    "COMPENSATED",
    "MotorDriveParams",
    "absolute_value_circuit",
    "square_root_linearizer",
    "phase_currents",
    "torque_from_currents",
    "saturate",
    "static_torque",
    "lagged_torque",
    "ripple_torque",
    "InductionMotorDrive",
    "InductionMotorDrive_",
]

#: The drive's disturbances the ripple-compensation table scales by its residual (their names
#: in :meth:`MotorDriveParams.disturbances`): the ripple B and the cogging.
RIPPLE, COGGING = "B", "cogging"
COMPENSATED = (RIPPLE, COGGING)


def absolute_value_circuit(u: Any, m: ScalarMath | None = None) -> tuple[Any, Any]:
    """The absolute-value circuit: the magnitude of a torque command and whether it is negative
    (the sign selects the polarity of the one phase that reverses).

    Parameters
    ----------
    u : float, AutoDiffXd or Expression
        Torque command (N m).
    m : ScalarMath, optional
        The scalar's operations (default from ``u``).

    Returns
    -------
    magnitude : float, AutoDiffXd or Expression
        ``|u|`` (N m).
    negative : bool or Formula
        ``u < 0``: a bool for numbers, a ``Formula`` for an expression.
    """
    return abs(u), u < 0.0


def square_root_linearizer(magnitude: Any, peak_torque: float, m: ScalarMath | None = None) -> Any:
    """The square-root torque linearizer: the normalised phase current ``sqrt(magnitude /
    peak_torque)`` (1 at peak torque), so that the product of two such currents is proportional
    to the commanded magnitude.

    Parameters
    ----------
    magnitude : float, AutoDiffXd or Expression
        Commanded magnitude (N m, >= 0: the absolute-value circuit's output).
    peak_torque : float
        The drive's peak torque (N m; Table 10: 5 ft-lb).
    m : ScalarMath, optional
        The scalar's operations (default from ``magnitude``).

    Returns
    -------
    float, AutoDiffXd or Expression
        The normalised current (dimensionless).

    Raises
    ------
    ValueError
        For a negative magnitude (numbers only).
    """
    m = m or math_for(magnitude)
    x = magnitude / peak_torque
    if not m.symbolic and value_of(x) < 0.0:
        raise ValueError(f"the linearizer takes a magnitude >= 0, got {value_of(magnitude)!r} N m")
    return m.sqrt(x)


def phase_currents(u: Any, peak_torque: float, m: ScalarMath | None = None) -> tuple[Any, Any]:
    """The normalised currents of the two phases for a command: the input amplifier limits the
    command at the peak torque, so both have magnitude ``sqrt(min(|u|, peak_torque) /
    peak_torque)``; phase a carries the sign of ``u``.

    Parameters
    ----------
    u : float, AutoDiffXd or Expression
        Torque command (N m).
    peak_torque : float
        The drive's peak torque (N m).
    m : ScalarMath, optional
        The scalar's operations (default from ``u``).

    Returns
    -------
    i_a, i_b : float, AutoDiffXd or Expression
        The currents of phase a (signed) and phase b (dimensionless).
    """
    m = m or math_for(u)
    magnitude, negative = absolute_value_circuit(u, m)
    current = square_root_linearizer(m.minimum(magnitude, peak_torque), peak_torque, m)
    return m.where(negative, -current, current), current


def torque_from_currents(i_a: Any, i_b: Any, peak_torque: float, gain_error: float = 0.0) -> Any:
    """Carrier-averaged torque of two phase currents: ``(1 + gain_error) peak i_a i_b``. The
    multipliers modulate a two-phase carrier; averaged over the carrier the torque is the product
    of the two current amplitudes (unit currents give the peak torque).

    Parameters
    ----------
    i_a : float, AutoDiffXd or Expression
        Normalised current of phase a.
    i_b : float, AutoDiffXd or Expression
        Normalised current of phase b.
    peak_torque : float
        The drive's peak torque (N m).
    gain_error : float, optional
        The linearizer's gain error (fraction).

    Returns
    -------
    float, AutoDiffXd or Expression
        The torque (N m).
    """
    return (1.0 + gain_error) * peak_torque * i_a * i_b


def saturate(u: Any, limit: float) -> Any:
    """``u`` clipped to ``[-limit, limit]``; a clipped AutoDiffXd has zero derivative.

    Parameters
    ----------
    u : float or AutoDiffXd
        The value (N m).
    limit : float
        The limit (N m, > 0).

    Returns
    -------
    float or AutoDiffXd
        The clipped value, ``u``'s type.
    """
    v = value_of(u)
    if v > limit:
        return 0.0 * u + limit if is_autodiff(u) else limit
    if v < -limit:
        return 0.0 * u - limit if is_autodiff(u) else -limit
    return u


def static_torque(u: Any, params: MotorDriveParams, m: ScalarMath | None = None) -> Any:
    """Steady-state torque of the drive chain for a command, no lag or ripple: unit-gain input
    amplifier, command limited at the peak torque, absolute value, square-root linearizer,
    multipliers (carrier average) and power amplifiers, ``(1 + gain_error) sat(u)``. For
    AutoDiffXd the value comes from the chain and the derivative from the chain's identity
    ``i_a i_b = u / peak`` (the square root alone has an infinite slope at zero command).

    Parameters
    ----------
    u : float, AutoDiffXd or Expression
        Torque command (N m).
    params : MotorDriveParams
        The drive (peak torque, gain error).
    m : ScalarMath, optional
        The scalar's operations (default from ``u``).

    Returns
    -------
    float, AutoDiffXd or Expression
        The torque (N m).
    """
    m = m or math_for(u)
    peak, gain = params.peak_torque, params.gain_error
    if m.differentiates:
        command = saturate(u, peak)
        v = value_of(command)
        return torque_from_currents(*phase_currents(v, peak, FLOAT), peak, gain) + (1.0 + gain) * (command - v)
    return torque_from_currents(*phase_currents(u, peak, m), peak, gain)


def lagged_torque(lagged: Any, target: Any, params: MotorDriveParams) -> Any:
    """One servo period of the drive's first-order electrical lag: ``a lagged + (1 - a) target``,
    ``a = exp(-period / tau)`` (:attr:`MotorDriveParams.lag_factor`).

    Parameters
    ----------
    lagged : float, AutoDiffXd or Expression
        The lagged torque of the last period (N m).
    target : float, AutoDiffXd or Expression
        The static torque of this period's command (N m, :func:`static_torque`).
    params : MotorDriveParams
        The drive (period, time constant).

    Returns
    -------
    float, AutoDiffXd or Expression
        The lagged torque of this period (N m).
    """
    a = params.lag_factor
    return a * lagged + (1.0 - a) * target


def ripple_torque(torque: Any, theta: Any, params: MotorDriveParams, m: ScalarMath | None = None) -> Any:
    """The torque ripple and cogging the compensation table leaves (Eq. 8's ``B sin(m theta +
    psi1)``, with ``B`` from :meth:`MotorDriveParams.ripple_amplitudes`, plus the cogging at its
    cycles per revolution) while the drive holds a torque.

    Parameters
    ----------
    torque : float, AutoDiffXd or Expression
        The torque the drive holds (N m; the ripple fractions scale with its magnitude).
    theta : float, AutoDiffXd or Expression
        Axis angle (rad).
    params : MotorDriveParams
        The drive (ripple and cogging orders, amplitudes, phases, compensation residual).
    m : ScalarMath, optional
        The scalar's operations (default from ``theta``).

    Returns
    -------
    float, AutoDiffXd or Expression
        The ripple torque (N m).
    """
    m = m or math_for(theta)
    ripple, cogging = params.ripple_amplitudes(abs(torque))
    out = ripple * m.sin(float(params.ripple_cycles) * theta + params.ripple_phase)
    if params.residual_cogging_fraction != 0.0:
        out = out + cogging * m.sin(float(params.cogging_cycles) * theta + params.cogging_phase)
    return out


@dataclasses.dataclass(frozen=True)
class MotorDriveParams:
    """Motor drive parameters, SI.

    ``period`` (s): update period; ``peak_torque`` (N m); ``time_constant`` (s): electrical lag
    tau; ``ripple_cycles`` (m of Eq. 8) with ``ripple_peak`` (N m, B of Eq. 8, independent of the
    command), ``ripple_fraction`` (of the command, Table 8) and ``ripple_phase`` (rad, psi1);
    ``cogging_cycles`` with ``cogging_fraction`` (of the command) and ``cogging_phase`` (rad);
    ``gain_error`` (fraction) of the linearizer; ``noise_rms`` (N m): the broadband torque noise
    N2 the noise source feeding ``torque_noise`` should have (the system adds its input as is);
    ``ripple_residual``: the fraction of all of the ripple and cogging (B and the Table 8
    fractions) that the compensation table leaves (1: no compensation).
    """

    period: float
    peak_torque: float
    time_constant: float
    ripple_cycles: int
    ripple_peak: float
    ripple_fraction: float
    ripple_phase: float
    cogging_cycles: int
    cogging_fraction: float
    cogging_phase: float
    gain_error: float
    noise_rms: float
    ripple_residual: float = 1.0

    def __post_init__(self) -> None:
        if not self.period > 0.0:
            raise ValueError(f"period must be > 0 s, got {self.period!r}")
        if not self.peak_torque > 0.0:
            raise ValueError(f"peak_torque must be > 0 N m, got {self.peak_torque!r}")
        if not self.time_constant >= 0.0:
            raise ValueError(f"time_constant must be >= 0 s, got {self.time_constant!r}")
        if not 0.0 <= self.ripple_residual <= 1.0:
            raise ValueError(f"ripple_residual must be in [0, 1], got {self.ripple_residual!r}")

    @property
    def residual_ripple_peak(self) -> float:
        """``B`` left by the compensation table (N m)."""
        return self.ripple_residual * self.ripple_peak

    @property
    def residual_ripple_fraction(self) -> float:
        """Table 8 ripple fraction of the command left by the compensation table."""
        return self.ripple_residual * self.ripple_fraction

    @property
    def residual_cogging_fraction(self) -> float:
        """Table 8 cogging fraction of the command left by the compensation table."""
        return self.ripple_residual * self.cogging_fraction

    def ripple_amplitudes(self, magnitude: Any) -> tuple[Any, Any]:
        """Peak amplitudes (N m) of the ripple B (Eq. 8: the absolute B plus the Table 8
        fraction of the command) and of the cogging (a fraction of the command) that the
        compensation table leaves, while the drive holds a torque of ``magnitude`` (N m, >= 0;
        any scalar)."""
        ripple = self.residual_ripple_peak + self.residual_ripple_fraction * magnitude
        return ripple, self.residual_cogging_fraction * magnitude

    def peak_ripple(self, torque: float) -> float:
        """Peak of the ripple and cogging together (N m, the sum of their amplitudes) that the
        compensation table leaves while the drive holds a steady ``torque`` (N m)."""
        ripple, cogging = self.ripple_amplitudes(abs(torque))
        return ripple + cogging

    def disturbances(self, torque: float) -> list[Disturbance]:
        """What the drive adds to the axis torque (``torque_noise``) while it holds a steady
        ``torque`` (N m): the broadband noise N2 (``phi2``, Eq. 8), the ripple ``B`` at
        ``ripple_cycles`` and the cogging at ``cogging_cycles``, of the amplitudes
        :meth:`ripple_amplitudes` gives (none at 0)."""
        out = [
            Disturbance(
                "phi2", "broadband", "torque_noise", rms=self.noise_rms, description="broadband torque noise N2 (Eq. 8)"
            )
        ]
        ripple, cogging = self.ripple_amplitudes(abs(torque))
        if ripple > 0:
            text = f"torque ripple, {self.ripple_cycles} cycles/rev (Eq. 8)"
            phasor = sine_phasor(ripple, self.ripple_phase)
            out.append(
                Disturbance(
                    RIPPLE, "harmonic", "torque_noise", order=self.ripple_cycles, phasor=phasor, description=text
                )
            )
        if cogging > 0:
            text = f"cogging, {self.cogging_cycles} cycles/rev"
            phasor = sine_phasor(cogging, self.cogging_phase)
            out.append(
                Disturbance(
                    COGGING, "harmonic", "torque_noise", order=self.cogging_cycles, phasor=phasor, description=text
                )
            )
        return out

    @property
    def lag_factor(self) -> float:
        """Discrete pole ``a = exp(-period / tau)`` of the electrical lag (0 when tau = 0)."""
        if self.time_constant == 0.0:
            return 0.0
        return math.exp(-self.period / self.time_constant)


@TemplateSystem.define("InductionMotorDrive_", T_list=SCALARS)
def InductionMotorDrive_(T):
    class Impl(LeafSystem_[T]):
        """Two-phase ac induction motor drive, discrete at ``params.period`` (s).

        Inputs: ``torque_command`` (N m), ``true_angle`` (rad, axis angle theta) and
        ``torque_noise`` (N m, broadband N2, already scaled). Discrete state
        ``[lagged_torque, axis_torque]`` (N m). Each tick::

            lagged <- a lagged + (1 - a) static_torque(command),   a = exp(-period / tau)
            ripple  = (B + r |lagged|) sin(m theta + psi1) + c |lagged| sin(m_c theta + psi_c)
            axis   <- lagged + residual ripple + noise

        (``residual`` = ``params.ripple_residual``: the compensation table subtracts the rest.)

        Outputs (held, discrete state only): ``axis_torque`` (N m, applied to the axis until the
        next tick) and ``modelled_torque`` (N m, the lagged torque without ripple and noise: what
        the controller knows it applied).
        """

        def _construct(self, params: MotorDriveParams, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.params = params
            self._command = self.DeclareVectorInputPort("torque_command", 1)
            self._angle = self.DeclareVectorInputPort("true_angle", 1)
            self._noise = self.DeclareVectorInputPort("torque_noise", 1)
            self._state = self.DeclareDiscreteState(2)
            self.DeclarePeriodicDiscreteUpdateEvent(params.period, 0.0, self._update)
            # Outputs mirror the state in groups of their own: state output ports, no Python call.
            self._axis_out = self.DeclareDiscreteState(1)
            self._modelled_out = self.DeclareDiscreteState(1)
            self.DeclareStateOutputPort("axis_torque", self._axis_out)
            self.DeclareStateOutputPort("modelled_torque", self._modelled_out)
            self._fast = T is float
            self._math = FLOAT if T is float else AUTODIFF

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.params, converter=converter)

        def _update(self, context, discrete_state):
            p, m = self.params, self._math
            x = context.get_discrete_state(self._state)
            command, theta, noise = (port.Eval(context)[0] for port in (self._command, self._angle, self._noise))
            if self._fast:
                command, theta, noise = float(command), float(theta), float(noise)
            lagged = lagged_torque(x.GetAtIndex(0), static_torque(command, p, m), p)
            axis = lagged + ripple_torque(lagged, theta, p, m) + noise
            if self._fast:
                state = discrete_state.get_mutable_value(self._state)
                state[0], state[1] = lagged, axis
                discrete_state.get_mutable_value(self._axis_out)[0] = axis
                discrete_state.get_mutable_value(self._modelled_out)[0] = lagged
            else:
                out = discrete_state.get_mutable_vector(self._state)
                out.SetAtIndex(0, lagged)
                out.SetAtIndex(1, axis)
                discrete_state.get_mutable_vector(self._axis_out).SetAtIndex(0, axis)
                discrete_state.get_mutable_vector(self._modelled_out).SetAtIndex(0, lagged)

        def set_torque(self, context, lagged, axis) -> None:
            """Set the lagged and applied torques (N m) in ``context``."""
            context.get_mutable_discrete_state(self._state).SetFromVector([lagged, axis])
            context.get_mutable_discrete_state(self._axis_out).SetAtIndex(0, axis)
            context.get_mutable_discrete_state(self._modelled_out).SetAtIndex(0, lagged)

        def set_steady_state(self, context, torque) -> None:
            """Hold a steady ``torque`` (N m), lagged and applied, in ``context`` (the ripple
            and noise left out: the operating point's)."""
            self.set_torque(context, torque, torque)

    return Impl


InductionMotorDrive = InductionMotorDrive_[None]
