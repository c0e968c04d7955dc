"""Sensor calibration (paper: angle transducer; Table 7).

**Inductosyn**: a calibration run against a divided-circle reference: at N evenly spaced
angles the Inductosyn's reading is compared with the reference (noise ~0.008 arcsec rms,
``sensor.inductosyn.calibration_reference_noise_arcsec_rms``) after averaging ``readings``
Inductosyn samples (drive noise 0.01 arcsec rms each); the 40 Eq. 10 coefficients are fitted
by least squares. What is left is the fit's error, which the reference noise sets: its rms over
the circle is ``sigma sqrt(40 / N)`` for white point errors of rms sigma, against the
coefficients' 0.001 arcsec long-term stability. N must exceed twice the highest order
(4n = 1440 cycles/rev), or the speed harmonics alias. The design's own calibration
(``sensor.inductosyn.calibration_points``) enters the component model with that rms
(:func:`ttdesign.models.params.calibration_fit_error`); this run is its check by simulation.

**Optical encoder**: the reference track's systematic error left after averaging N evenly
spaced heads (only orders that are multiples of N survive), and the memory a point-by-point
correction needs instead.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ttdesign.design import Design, units
from ttdesign.models.systems.inductosyn import calibration_fit_rms, calibration_point_noise, eq10_basis, eq10_error
from ttdesign.models.variants.inductosyn import INDUCTOSYN, inductosyn_params

__all__ = ["CalibrationRun", "calibrate_inductosyn"]

A = units.ARCSEC


@dataclasses.dataclass(frozen=True)
class CalibrationRun:
    """One simulated calibration: N points, the fitted coefficients and what they leave (rad)."""

    points: int
    point_noise: float  #: rms error of one reference point (reference and averaged Inductosyn noise)
    residual_rms: float  #: rms over the circle of (true error - fitted error)
    residual_peak: float
    floor_rms: float  #: the least-squares noise floor sigma sqrt(40 / N)
    coefficients: np.ndarray


def calibrate_inductosyn(
    design: Design,
    points: int | None = None,
    readings: int | None = None,
    seed: int = 0,
    reference_noise: float | None = None,
) -> CalibrationRun:
    """Fit Eq. 10 to a simulated divided-circle calibration with ``points`` reference angles,
    ``readings`` Inductosyn readings averaged per point and the reference's noise
    ``reference_noise`` (rad rms); each defaults to the design's ``sensor.inductosyn``
    calibration keys (``calibration_points`` must then be set)."""
    s = INDUCTOSYN.section(design)
    points = s.calibration_points if points is None else points
    readings = s.calibration_readings if readings is None else readings
    reference_noise = s.calibration_reference_noise if reference_noise is None else reference_noise
    if not points:
        raise ValueError("no calibration points: give points or set sensor.inductosyn.calibration_points")
    rng = np.random.default_rng(seed)
    params = inductosyn_params(design, np.random.default_rng(design.simulation.seed))
    true = np.asarray(params.coefficients)  # the raw, uncalibrated error
    if points <= 2 * 4 * params.speed:
        raise ValueError(
            f"{points} reference points cannot resolve the {4 * params.speed}-cycle harmonic of Eq. 10:"
            f" use more than {2 * 4 * params.speed}"
        )
    theta = 2 * math.pi * (np.arange(points) + rng.uniform()) / points
    basis = eq10_basis(theta, params.speed)
    sigma = calibration_point_noise(reference_noise, params.noise_rms, readings)
    observed = basis @ true + sigma * rng.standard_normal(points)
    # Evenly spaced points make the 40 columns orthogonal (every order below N/2, no two
    # orders aliasing onto each other): the normal equations are as well conditioned as the
    # basis and cost one 40 x 40 solve instead of an SVD of the N x 40 basis.
    fitted = np.linalg.solve(basis.T @ basis, basis.T @ observed)
    grid = np.linspace(0.0, 2 * math.pi, 20 * 4 * params.speed * 8, endpoint=False)
    residual = eq10_error(grid, true - fitted, params.speed)
    return CalibrationRun(
        points,
        sigma,
        float(np.sqrt(np.mean(residual**2))),
        float(np.abs(residual).max()),
        calibration_fit_rms(sigma, points),
        fitted,
    )
