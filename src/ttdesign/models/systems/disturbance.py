"""What a component injects into the loop (Eq. 7-10), described once by the component itself.

Each system that adds a broadband or a harmonic term to its signal says so through a
``disturbances()`` method of its parameters, returning :class:`Disturbance` records: the
closed-form rate stability consumes those records (it never restates a component's physics),
and the simulation runs the same terms inside the systems.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Sequence
from typing import Any

from ttdesign.models.systems._scalar import ScalarMath, math_for, value_of

__all__ = ["Disturbance", "harmonic_reading", "harmonic_sum", "measured_angle", "sine_phasor"]


@dataclasses.dataclass(frozen=True)
class Disturbance:
    """One disturbance term of a component, SI.

    ``kind="broadband"``: white noise sampled and held at the servo period with rms ``rms``
    (the noise sources feed it to ``port``). ``kind="harmonic"``: ``Re(phasor exp(j order
    angle))`` of the axis angle, ``order`` cycles per revolution. ``port`` names the
    component's input port whose signal the term adds to (``sensor_noise``: the measured
    angle; ``torque_noise``: the axis torque; ``command_noise``: the commanded angle).
    ``name`` is the paper's symbol where it has one (phi1-phi3, B, A0-A2, C1-C3)."""

    name: str
    kind: str
    port: str
    rms: float = 0.0
    order: float = 0.0
    phasor: complex = 0j
    description: str = ""

    @property
    def amplitude(self) -> float:
        """Peak amplitude of a harmonic (SI)."""
        return abs(self.phasor)


def sine_phasor(amplitude: float, phase: float) -> complex:
    """The phasor of ``amplitude sin(order angle + phase)``: ``Re(P exp(j order angle))``.

    Parameters
    ----------
    amplitude : float
        Peak amplitude (SI unit of the signal).
    phase : float
        Phase of the sine (rad).

    Returns
    -------
    complex
        ``P = amplitude (sin(phase) - j cos(phase))``.
    """
    return complex(amplitude * math.sin(phase), -amplitude * math.cos(phase))


def harmonic_sum(
    theta: Any, orders: Iterable[float], sin: Iterable[float], cos: Iterable[float], m: ScalarMath | None = None
) -> Any:
    """The harmonic error ``sum_k a_k sin(k theta) + b_k cos(k theta)`` (Eq. 9, Eq. 10) at angle
    ``theta``, evaluated as ``sum hypot(a_k, b_k) sin(k theta + atan2(b_k, a_k))``: one sine per
    order present (an order whose two coefficients are zero costs nothing).

    Parameters
    ----------
    theta : float, AutoDiffXd or Expression
        Angle (rad).
    orders : iterable of float
        The harmonic orders k (cycles per revolution).
    sin : iterable of float
        The sine coefficients a_k (SI, e.g. rad).
    cos : iterable of float
        The cosine coefficients b_k (same unit).
    m : ScalarMath, optional
        The scalar's operations (default :func:`~ttdesign.models.systems._scalar.math_for` of
        ``theta``).

    Returns
    -------
    float, AutoDiffXd or Expression
        The error (the coefficients' unit); 0.0 with no order present.
    """
    m = m or math_for(theta)
    total: Any = 0.0
    for order, a, b in zip(orders, sin, cos, strict=True):
        if a != 0.0 or b != 0.0:
            total = total + math.hypot(a, b) * m.sin(float(order) * theta + math.atan2(b, a))
    return total


def measured_angle(theta: Any, error: Any, noise: Any, resolution: float, m: ScalarMath | None = None) -> Any:
    """An angle transducer's reading: ``Q(theta + error + noise)``, the true angle plus its
    systematic error and broadband noise, rounded to the resolution by ``m``'s quantizer (unit
    slope under AutoDiffXd).

    Parameters
    ----------
    theta : float, AutoDiffXd or Expression
        True angle (rad).
    error : float, AutoDiffXd or Expression
        Systematic error at ``theta`` (rad).
    noise : float, AutoDiffXd or Expression
        Broadband noise sample (rad).
    resolution : float
        One count (rad); no rounding for ``resolution <= 0``.
    m : ScalarMath, optional
        The scalar's operations (default from ``theta``).

    Returns
    -------
    float, AutoDiffXd or Expression
        The measured angle (rad).
    """
    m = m or math_for(theta)
    return m.quantize(theta + error + noise, resolution)


def harmonic_reading(
    theta: Any, noise: Any, coefficients, orders: Sequence[float], resolution: float, m: ScalarMath
) -> Any:
    """The reading of a sensor whose error is harmonic: :func:`measured_angle` of the
    :func:`harmonic_sum` of its orders, with the coefficients read from a system's numeric
    parameter (their derivatives are not taken).

    Parameters
    ----------
    theta : float or AutoDiffXd
        True angle (rad).
    noise : float or AutoDiffXd
        Broadband noise sample (rad).
    coefficients : BasicVector
        The numeric parameter ``[sin..., cos...]`` (rad), one pair per order.
    orders : sequence of float
        The orders (cycles per revolution) of the coefficients.
    resolution : float
        One count (rad).
    m : ScalarMath
        The operations of ``theta``'s scalar.

    Returns
    -------
    float or AutoDiffXd
        The measured angle (rad).
    """
    n = len(orders)
    if m.differentiates:
        c = [value_of(v) for v in coefficients.CopyToVector()]
    else:  # plain Python floats (numpy scalars are several times slower)
        theta, noise, c = float(theta), float(noise), coefficients.get_value().tolist()
    return measured_angle(theta, harmonic_sum(theta, orders, c[:n], c[n:], m), noise, resolution, m)
