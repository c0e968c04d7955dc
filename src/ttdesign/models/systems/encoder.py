"""25-bit absolute optical encoder with multi-head averaging (paper: Angle Transducer, Table 7).

The reference data track has 2^16 line pairs interpolated 256 times; the paper counts this as
2^25 counts per revolution (two lines per pair: 2^17 x 256), a resolution of 2 pi / 2^25 rad
(0.0386 arcsec). The word length is the design's ``bits``. The track's systematic error is a sum of
harmonics of the disk angle,

``e(theta) = sum_k a_k sin(k theta) + b_k cos(k theta)``  (rad),

about 1 arcsec peak in all. N read heads spaced evenly around the disk read
``e(theta + 2 pi j / N)``, j = 0..N-1; their known offsets are removed and the readings averaged.
Since ``sum_j exp(i 2 pi k j / N)`` is N when N divides k and 0 otherwise, every harmonic whose
order is not a multiple of N cancels and the others pass unchanged; with 32 heads the error left
is below 0.05 arcsec peak. Broadband head noise (0.005 arcsec rms per head) averages down by
sqrt(N). Correcting what remains would take a point-by-point table: 36 million words per axis at
1e-5 deg (:func:`point_by_point_memory_words`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from ttdesign.models.systems._scalar import AUTODIFF, FLOAT, SCALARS
from ttdesign.models.systems.disturbance import Disturbance, harmonic_reading

__all__ = [
    "OpticalEncoderParams",
    "track_error",
    "averaged_error",
    "residual_orders",
    "residual_coefficients",
    "peak_error_bound",
    "point_by_point_memory_words",
    "OpticalEncoder",
    "OpticalEncoder_",
]


@dataclasses.dataclass(frozen=True)
class OpticalEncoderParams:
    """Optical encoder parameters: word length ``bits``, number of read heads ``heads``, the
    reference-track harmonics (``orders`` and their ``sin_coefficients``, ``cos_coefficients``
    in rad) and ``noise_rms`` (rad rms) of the averaged reading (per-head noise / sqrt(heads))."""

    bits: int
    heads: int
    orders: tuple[int, ...]
    sin_coefficients: tuple[float, ...]
    cos_coefficients: tuple[float, ...]
    noise_rms: float

    def __post_init__(self) -> None:
        if self.heads < 1:
            raise ValueError(f"heads must be at least 1, got {self.heads}")
        if not len(self.orders) == len(self.sin_coefficients) == len(self.cos_coefficients):
            raise ValueError("orders, sin_coefficients and cos_coefficients must have one length")

    def disturbances(self) -> list[Disturbance]:
        """The averaged heads' broadband noise (``phi3``) and every harmonic the averaging
        leaves (``k<order>``), all added to the measured angle (``sensor_noise``)."""
        out = [
            Disturbance(
                "phi3", "broadband", "sensor_noise", rms=self.noise_rms, description="broadband sensor noise N3 (Eq. 9)"
            )
        ]
        orders, a, b = residual_coefficients(self)
        for order, x, y in zip(orders, a, b, strict=True):
            if x != 0.0 or y != 0.0:
                out.append(
                    Disturbance(
                        f"k{int(order)}",
                        "harmonic",
                        "sensor_noise",
                        order=float(order),
                        phasor=complex(y, -x),
                        description=f"sensor harmonic, {float(order):g} cycles/rev (Eq. 9/10)",
                    )
                )
        return out

    @property
    def resolution(self) -> float:
        """One count, ``2 pi / 2**bits`` (rad)."""
        return 2.0 * math.pi / 2**self.bits

    def without_harmonics(self) -> OpticalEncoderParams:
        """The same encoder with no track error (its noise and word alone)."""
        zero = (0.0,) * len(self.orders)
        return dataclasses.replace(self, sin_coefficients=zero, cos_coefficients=zero)

    def error_harmonics(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The error the heads leave as ``(orders, sin, cos)`` (rad; :func:`residual_coefficients`)."""
        orders, a, b = residual_coefficients(self)
        return orders.astype(float), a, b


def _is_double(theta) -> bool:
    return isinstance(theta, (float, int, np.floating, np.integer)) or (
        isinstance(theta, np.ndarray) and theta.dtype != object
    )


def _harmonic_sum(theta, orders: np.ndarray, a: np.ndarray, b: np.ndarray):
    """``sum a sin(k theta) + b cos(k theta)`` for float/array theta or AutoDiffXd (scalar or array)."""
    if _is_double(theta):
        arg = np.multiply.outer(np.asarray(theta, dtype=float), orders)
        return np.sin(arg) @ a + np.cos(arg) @ b
    if isinstance(theta, np.ndarray):  # an array of AutoDiffXd
        out = [_harmonic_sum(t, orders, a, b) for t in theta.flat]
        return np.array(out, dtype=object).reshape(theta.shape)
    if orders.size == 0:
        return 0.0 * theta
    arg = orders * theta
    return np.dot(np.sin(arg), a) + np.dot(np.cos(arg), b)


def _arrays(params: OpticalEncoderParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return (
        np.asarray(params.orders, dtype=float),
        np.asarray(params.sin_coefficients, dtype=float),
        np.asarray(params.cos_coefficients, dtype=float),
    )


def track_error(theta, params: OpticalEncoderParams):
    """Systematic error of one head reading the reference track (Table 7): ``sum a_k sin(k theta) +
    b_k cos(k theta)``.

    Parameters
    ----------
    theta : float, array_like or AutoDiffXd
        Disk angle (rad).
    params : OpticalEncoderParams
        The encoder (track harmonics).

    Returns
    -------
    float, numpy.ndarray or AutoDiffXd
        The error (rad), as ``theta``.
    """
    return _harmonic_sum(theta, *_arrays(params))


def averaged_error(theta, params: OpticalEncoderParams):
    """Error of the mean of the heads' readings at ``theta + 2 pi j / heads``, j = 0..N-1, with the
    known head offsets removed; evaluated head by head (not from the closed form).

    Parameters
    ----------
    theta : float, array_like or AutoDiffXd
        Disk angle (rad).
    params : OpticalEncoderParams
        The encoder (heads, track harmonics).

    Returns
    -------
    float, numpy.ndarray or AutoDiffXd
        The error (rad), as ``theta``.
    """
    n = params.heads
    total = track_error(theta, params)
    for j in range(1, n):
        total = total + track_error(theta + 2.0 * math.pi * j / n, params)
    return total / n


def residual_orders(params: OpticalEncoderParams) -> np.ndarray:
    """The harmonic orders that survive averaging over the heads: the multiples of ``heads``.

    Parameters
    ----------
    params : OpticalEncoderParams
        The encoder.

    Returns
    -------
    numpy.ndarray
        The orders (int).
    """
    orders = np.asarray(params.orders, dtype=int)
    return orders[orders % params.heads == 0]


def residual_coefficients(params: OpticalEncoderParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The orders left after averaging (multiples of ``heads``) and their coefficients, unchanged by
    the averaging.

    Parameters
    ----------
    params : OpticalEncoderParams
        The encoder.

    Returns
    -------
    orders : numpy.ndarray
        The orders (int).
    a : numpy.ndarray
        Their sine coefficients (rad).
    b : numpy.ndarray
        Their cosine coefficients (rad).
    """
    orders, a, b = _arrays(params)
    keep = np.asarray(params.orders, dtype=int) % params.heads == 0
    return orders[keep].astype(int), a[keep], b[keep]


def peak_error_bound(params: OpticalEncoderParams, averaged: bool = True) -> float:
    """Peak bound of the systematic error: the sum of the harmonic amplitudes ``hypot(a_k, b_k)``.

    Parameters
    ----------
    params : OpticalEncoderParams
        The encoder.
    averaged : bool, optional
        Over the orders left by averaging (True) or over all orders (one head).

    Returns
    -------
    float
        The bound (rad).
    """
    if averaged:
        _, a, b = residual_coefficients(params)
    else:
        _, a, b = _arrays(params)
    return float(np.hypot(a, b).sum())


def point_by_point_memory_words(resolution_rad: float) -> int:
    """Words of a point-by-point correction table for one revolution: ``2 pi / resolution``,
    rounded up to a whole word (36 million at 1e-5 deg).

    Parameters
    ----------
    resolution_rad : float
        The table's resolution (rad, > 0).

    Returns
    -------
    int
        The words.
    """
    if resolution_rad <= 0.0:
        raise ValueError(f"resolution must be positive, got {resolution_rad}")
    words = 2.0 * math.pi / resolution_rad
    nearest = round(words)
    return int(nearest) if abs(words - nearest) <= 1e-9 * words else math.ceil(words)


@TemplateSystem.define("OpticalEncoder_", T_list=SCALARS)
def OpticalEncoder_(T):
    class Impl(LeafSystem_[T]):
        """Optical encoder: ``measured_angle = Q(theta + e_avg(theta) + noise)``, Q rounding to
        the ``2 pi / 2**bits`` count (rad), e_avg the head-averaged track error
        (:func:`~ttdesign.models.systems.disturbance.measured_angle` of the
        :func:`~ttdesign.models.systems.disturbance.harmonic_sum` of the orders that survive).

        Ports: ``true_angle`` (1, rad) and ``sensor_noise`` (1, rad, the averaged-head broadband
        noise, fed by a noise source scaled by ``params.noise_rms``) in; ``measured_angle``
        (1, rad) out, direct feedthrough. The angle is not wrapped to one revolution (counts go on
        across turns). The residual coefficients ``[a..., b...]`` of the orders that survive the
        averaging are a numeric parameter (a sweep may change them); with AutoDiffXd they are
        taken as constants.
        """

        def _construct(self, params: OpticalEncoderParams, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.params = params
            orders, a, b = residual_coefficients(params)
            self._orders = orders.astype(float).tolist()
            self._resolution = params.resolution
            self._math = AUTODIFF if T is AutoDiffXd else FLOAT
            self._angle = self.DeclareVectorInputPort("true_angle", 1)
            self._noise = self.DeclareVectorInputPort("sensor_noise", 1)
            self._coeffs = self.DeclareNumericParameter(BasicVector_[T](np.r_[a, b]))
            self.DeclareVectorOutputPort("measured_angle", 1, self._calc)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.params, converter=converter)

        def _calc(self, context, output):
            theta, noise = self._angle.Eval(context)[0], self._noise.Eval(context)[0]
            parameter = context.get_numeric_parameter(self._coeffs)
            output.SetAtIndex(0, harmonic_reading(theta, noise, parameter, self._orders, self._resolution, self._math))

    return Impl


OpticalEncoder = OpticalEncoder_[None]
