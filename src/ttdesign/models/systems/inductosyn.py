"""Inductosyn angle transducer with the Eq. 10 systematic error.

::

    error(theta) = sum_{k=1..16} (A_k sin k theta + B_k cos k theta)
                 + sum_{m=1..4} (C_m sin n m theta + D_m cos n m theta)

n the speed (360).
Coefficients are stored as a 40-vector ``[A_1..A_16, B_1..B_16, C_1..C_4, D_1..D_4]`` (rad).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from ttdesign.models.systems._scalar import AUTODIFF, FLOAT, SCALARS
from ttdesign.models.systems.disturbance import Disturbance, harmonic_reading

__all__ = [
    "N_COEFFICIENTS",
    "InductosynParams",
    "eq10_error",
    "eq10_basis",
    "coefficients_from_amplitudes",
    "eq9_coefficients",
    "calibration_fit_rms",
    "calibration_point_noise",
    "Inductosyn",
    "Inductosyn_",
]

N_LOW, N_SPEED = 16, 4
N_COEFFICIENTS = 2 * (N_LOW + N_SPEED)


def eq10_basis(theta: np.ndarray, speed: int) -> np.ndarray:
    """The 40 Eq. 10 basis functions ``[sin k theta, cos k theta, sin n m theta, cos n m theta]``.

    Parameters
    ----------
    theta : array_like
        Angles (rad).
    speed : int
        The Inductosyn's speed n (360).

    Returns
    -------
    numpy.ndarray
        Shape (len(theta), 40), in the coefficients' order.
    """
    theta = np.atleast_1d(np.asarray(theta, dtype=float))
    k = np.arange(1, N_LOW + 1)
    m = speed * np.arange(1, N_SPEED + 1)
    low = np.outer(theta, k)
    high = np.outer(theta, m)
    return np.hstack([np.sin(low), np.cos(low), np.sin(high), np.cos(high)])


def _orders(speed: int) -> np.ndarray:
    return np.r_[np.arange(1, N_LOW + 1), speed * np.arange(1, N_SPEED + 1)].astype(float)


#: Index of the sine and cosine coefficient of each of the 20 orders in the 40-vector.
_SIN = np.r_[np.arange(N_LOW), 2 * N_LOW + np.arange(N_SPEED)]
_COS = np.r_[N_LOW + np.arange(N_LOW), 2 * N_LOW + N_SPEED + np.arange(N_SPEED)]


def eq10_error(theta, coefficients: np.ndarray, speed: int):
    """Eq. 10 error at an angle: ``sum_k (A_k sin k theta + B_k cos k theta) + sum_m (C_m sin n m
    theta + D_m cos n m theta)``.

    Parameters
    ----------
    theta : float, array_like or AutoDiffXd
        Angle (rad).
    coefficients : array_like
        The 40 coefficients ``[A_1..A_16, B_1..B_16, C_1..C_4, D_1..D_4]`` (rad).
    speed : int
        The speed n.

    Returns
    -------
    float, numpy.ndarray or AutoDiffXd
        The error (rad), as ``theta``.
    """
    c = np.asarray(coefficients, dtype=float)
    orders = _orders(speed)
    if isinstance(theta, (float, int, np.floating)) or (isinstance(theta, np.ndarray) and theta.dtype != object):
        arg = np.multiply.outer(np.asarray(theta, dtype=float), orders)
        return np.sin(arg) @ c[_SIN] + np.cos(arg) @ c[_COS]
    total = 0.0
    for order, a, b in zip(orders, c[_SIN], c[_COS], strict=True):
        if a != 0.0 or b != 0.0:
            total = total + a * np.sin(order * theta) + b * np.cos(order * theta)
    return total


def coefficients_from_amplitudes(low: np.ndarray, speed: np.ndarray, phases: np.ndarray) -> np.ndarray:
    """Eq. 10 coefficients of harmonics given by peak amplitude and phase, ``a sin(k theta + psi)``.

    Parameters
    ----------
    low : array_like
        The 16 low-order amplitudes (rad).
    speed : array_like
        The 4 speed-harmonic amplitudes (rad).
    phases : array_like
        The 20 phases psi (rad), low orders first.

    Returns
    -------
    numpy.ndarray
        The 40 coefficients (rad).
    """
    low, speed, phases = (np.asarray(v, dtype=float) for v in (low, speed, phases))
    c = np.zeros(N_COEFFICIENTS)
    c[:N_LOW] = low * np.cos(phases[:N_LOW])
    c[N_LOW : 2 * N_LOW] = low * np.sin(phases[:N_LOW])
    c[2 * N_LOW : 2 * N_LOW + N_SPEED] = speed * np.cos(phases[N_LOW:])
    c[2 * N_LOW + N_SPEED :] = speed * np.sin(phases[N_LOW:])
    return c


def eq9_coefficients(amplitudes: Mapping[str, float], psi2: float, psi3: float) -> np.ndarray:
    """Eq. 9's sensor harmonics as Eq. 10 coefficients (n = 360): A0 at 2, A1 at 1 and A2 at 16
    cycles/rev, C1, C2, C3 at n, 2n and 4n; A0 and the C's share phase psi2, A1 and A2 psi3.

    Parameters
    ----------
    amplitudes : mapping of str to float
        Peak amplitudes (rad) by the paper's names A0, A1, A2, C1, C2, C3 (Table 4).
    psi2 : float
        Phase of A0 and the C's (rad).
    psi3 : float
        Phase of A1 and A2 (rad).

    Returns
    -------
    numpy.ndarray
        The 40 coefficients (rad).
    """
    a = amplitudes
    low = np.zeros(N_LOW)
    speed = np.zeros(N_SPEED)
    phases = np.zeros(N_LOW + N_SPEED)
    low[1], low[0], low[15] = a["A0"], a["A1"], a["A2"]
    phases[1], phases[0], phases[15] = psi2, psi3, psi3
    speed[0], speed[1], speed[3] = a["C1"], a["C2"], a["C3"]
    phases[N_LOW:] = psi2
    return coefficients_from_amplitudes(low, speed, phases)


def calibration_point_noise(reference_noise: float, sensor_noise: float, readings: int) -> float:
    """rms error of one calibration point: the divided circle's reference noise and the Inductosyn's
    noise averaged over the readings, in quadrature.

    Parameters
    ----------
    reference_noise : float
        One reference point's noise (rad rms).
    sensor_noise : float
        One Inductosyn reading's noise (rad rms).
    readings : int
        Readings averaged per point.

    Returns
    -------
    float
        The point's error (rad rms).
    """
    return math.hypot(reference_noise, sensor_noise / math.sqrt(readings))


def calibration_fit_rms(point_noise: float, points: int) -> float:
    """rms over the circle of the error a least-squares fit of Eq. 10's 40 coefficients to evenly
    spaced points of white error leaves: ``point_noise sqrt(40 / points)``. Each coefficient's
    error has variance ``2 point_noise^2 / points`` (the sine and cosine columns are orthogonal,
    ``points / 2`` each), and each of the 20 harmonics adds half its two coefficients' squares.

    Parameters
    ----------
    point_noise : float
        One point's error (rad rms).
    points : int
        Calibration points (> 0).

    Returns
    -------
    float
        The fit's error (rad rms).
    """
    if points <= 0:
        raise ValueError(f"points must be positive, got {points!r}")
    return point_noise * math.sqrt(N_COEFFICIENTS / points)


#: Eq. 9's names of the low harmonics (cycles/rev -> symbol).
_BUDGET_NAMES = {1: "A1", 2: "A0", 16: "A2"}
NOISE_TEXT = "broadband sensor noise N3 (Eq. 9)"


def _harmonic(name: str, phasor: complex, order: float) -> Disturbance:
    text = f"sensor harmonic, {order:g} cycles/rev (Eq. 9/10)"
    return Disturbance(name, "harmonic", "sensor_noise", order=order, phasor=phasor, description=text)


@dataclasses.dataclass(frozen=True)
class InductosynParams:
    """Inductosyn parameters (rad): speed n, as-built Eq. 10 coefficients, the calibration
    subtracted from them (or none), broadband noise and output resolution."""

    speed: int
    coefficients: tuple[float, ...]
    calibration: tuple[float, ...] | None
    noise_rms: float
    resolution: float

    def disturbances(self) -> list[Disturbance]:
        """The broadband noise N3 (``phi3``, Eq. 9) and every residual Eq. 10 harmonic, each
        named by Eq. 9's symbol where it has one (A1, A0, A2 at 1, 2, 16 cycles/rev; C1, C2, C3
        at n, 2n, 4n) or ``k<order>``; all added to the measured angle (``sensor_noise``)."""
        out = [Disturbance("phi3", "broadband", "sensor_noise", rms=self.noise_rms, description=NOISE_TEXT)]
        c = self.residual()
        speed_names = {self.speed: "C1", 2 * self.speed: "C2", 4 * self.speed: "C3"}
        for order, a, b in zip(_orders(self.speed), c[_SIN], c[_COS], strict=True):
            if a != 0.0 or b != 0.0:
                name = _BUDGET_NAMES.get(int(order)) or speed_names.get(int(order)) or f"k{int(order)}"
                # a sin + b cos = Re((b - j a) exp(j order angle))
                out.append(_harmonic(name, complex(b, -a), float(order)))
        return out

    def residual(self) -> np.ndarray:
        """The Eq. 10 coefficients of the error left after calibration (rad)."""
        c = np.asarray(self.coefficients, dtype=float)
        return c - np.asarray(self.calibration, dtype=float) if self.calibration is not None else c

    def without_harmonics(self) -> InductosynParams:
        """The same Inductosyn with no Eq. 10 error (its noise and quantizer alone)."""
        return dataclasses.replace(self, coefficients=(0.0,) * len(self.coefficients), calibration=None)

    def error_harmonics(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The residual error as ``(orders, sin, cos)``: ``sum sin_k sin(k theta) + cos_k cos(k theta)`` (rad)."""
        c = self.residual()
        return _orders(self.speed), c[_SIN], c[_COS]


@TemplateSystem.define("Inductosyn_", T_list=SCALARS)
def Inductosyn_(T):
    class Impl(LeafSystem_[T]):
        """Inductosyn: ``measured_angle = Q(theta + error(theta) - calibration(theta) + noise)``
        (:func:`~ttdesign.models.systems.disturbance.measured_angle` of the residual's
        :func:`~ttdesign.models.systems.disturbance.harmonic_sum`).

        Ports: ``true_angle`` (rad) and ``sensor_noise`` (rad, broadband drive and thermal noise,
        fed by a noise source) in; ``measured_angle`` (rad) out, direct feedthrough. The
        numeric parameter holds the residual Eq. 10 coefficients of the orders present at
        construction, ``[sin..., cos...]`` (a sweep may change their amplitudes and phases;
        orders that are exactly zero cost nothing per step).
        """

        def _construct(self, params: InductosynParams, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.params = params
            self._angle = self.DeclareVectorInputPort("true_angle", 1)
            self._noise = self.DeclareVectorInputPort("sensor_noise", 1)
            c = params.residual()
            orders = _orders(params.speed)
            active = np.flatnonzero((c[_SIN] != 0.0) | (c[_COS] != 0.0))
            self._active_orders = tuple(float(orders[i]) for i in active)
            self._coeffs = self.DeclareNumericParameter(BasicVector_[T](np.r_[c[_SIN][active], c[_COS][active]]))
            self._math = FLOAT if T is float else AUTODIFF
            self.DeclareVectorOutputPort("measured_angle", 1, self._calc)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.params, converter=converter)

        def _calc(self, context, output):
            theta, noise = self._angle.Eval(context)[0], self._noise.Eval(context)[0]
            parameter = context.get_numeric_parameter(self._coeffs)
            reading = harmonic_reading(theta, noise, parameter, self._active_orders, self.params.resolution, self._math)
            output.SetAtIndex(0, reading)

    return Impl


Inductosyn = Inductosyn_[None]
