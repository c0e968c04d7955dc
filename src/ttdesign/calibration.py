"""Sensor calibration (paper: angle transducer; Table 7).

**Inductosyn**: a calibration run against a divided-circle reference: at N evenly spaced
angles the Inductosyn's reading is compared with the reference (noise ~0.008 arcsec rms) after
averaging ``readings`` Inductosyn samples (drive noise 0.01 arcsec rms each); the 40 Eq. 10
coefficients are fitted by least squares. What is left is the fit's error, which the
reference noise sets: its rms over the circle is ``sigma sqrt(40 / N)`` for white point
errors of rms sigma, against the coefficients' 0.001 arcsec long-term stability. N must
exceed twice the highest order (4n = 1440 cycles/rev), or the speed harmonics alias.

**Optical encoder**: the reference track's systematic error left after averaging N evenly
spaced heads (only orders that are multiples of N survive), and the memory a point-by-point
correction needs instead.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ttdesign import units
from ttdesign.design import Design
from ttdesign.systems.encoder import OpticalEncoderParams, peak_error_bound, point_by_point_memory_words
from ttdesign.systems.inductosyn import InductosynParams, eq10_basis
from ttdesign.tables import Table

__all__ = ["CalibrationRun", "calibrate_inductosyn", "inductosyn_table", "encoder_table"]

A = units.ARCSEC
#: Divided-circle reference noise (paper: about 0.008 arcsec rms).
REFERENCE_NOISE = 0.008 * A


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
    design: Design, points: int, readings: int = 16, seed: int = 0, reference_noise: float = REFERENCE_NOISE
) -> CalibrationRun:
    """Fit Eq. 10 to a simulated divided-circle calibration with ``points`` reference angles."""
    rng = np.random.default_rng(seed)
    params = InductosynParams.from_design(design, np.random.default_rng(design.simulation.seed))
    true = np.asarray(params.coefficients)  # the raw, uncalibrated error
    if points <= 2 * 4 * params.speed:
        raise ValueError(
            f"{points} reference points cannot resolve the {4 * params.speed}-cycle harmonic of Eq. 10:"
            f" use more than {2 * 4 * params.speed}"
        )
    theta = 2 * math.pi * (np.arange(points) + rng.uniform()) / points
    basis = eq10_basis(theta, params.speed)
    sensor_noise = params.noise_rms / math.sqrt(readings)
    sigma = math.hypot(reference_noise, sensor_noise)
    observed = basis @ true + sigma * rng.standard_normal(points)
    fitted, *_ = np.linalg.lstsq(basis, observed, rcond=None)
    grid = np.linspace(0.0, 2 * math.pi, 20 * 4 * params.speed * 8, endpoint=False)
    residual = eq10_basis(grid, params.speed) @ (true - fitted)
    return CalibrationRun(
        points,
        sigma,
        float(np.sqrt(np.mean(residual**2))),
        float(np.abs(residual).max()),
        sigma * math.sqrt(true.size / points),
        fitted,
    )


def inductosyn_table(
    design: Design, points=(3000, 4096, 8192, 16384, 65536, 262144), readings: int = 16, seed: int = 0
) -> Table:
    """Residual of the Eq. 10 calibration against the number of reference points."""
    stability = design.sensor.inductosyn.long_term_stability
    rows = []
    for n in points:
        run = calibrate_inductosyn(design, n, readings, seed)
        rows.append(
            [
                n,
                run.point_noise / A,
                run.residual_rms / A,
                run.floor_rms / A,
                run.residual_peak / A,
                stability / A,
                bool(run.residual_peak <= stability),
            ]
        )
    raw = np.asarray(InductosynParams.from_design(design, np.random.default_rng(design.simulation.seed)).coefficients)
    grid = np.linspace(0.0, 2 * math.pi, 23040, endpoint=False)
    raw_peak = float(np.abs(eq10_basis(grid, design.sensor.inductosyn.speed) @ raw).max()) / A
    need = next((r[0] for r in rows if r[-1]), None)
    notes = [
        f"Raw systematic error {raw_peak:.3g} arcsec peak (Eq. 10, the design's amplitudes). Each reference point"
        f" carries the divided circle's {REFERENCE_NOISE / A:g} arcsec rms and the Inductosyn's own noise averaged"
        f" over {readings} readings; seed {seed}.",
        "The fitted residual follows the least-squares floor sigma sqrt(40/N) (40 coefficients): the reference"
        " sets how far calibration goes, not the model.",
        (
            f"The peak residual falls below the {stability / A:g} arcsec long-term stability from {need} points on."
            if need
            else f"No tabulated N brings the peak residual below the {stability / A:g} arcsec stability."
        ),
    ]
    return Table(
        "inductosyn_calibration",
        "Inductosyn calibration against a divided circle (Eq. 10 fit)",
        [
            "reference_points",
            "point_noise_arcsec",
            "residual_rms_arcsec",
            "floor_rms_arcsec",
            "residual_peak_arcsec",
            "long_term_stability_arcsec",
            "peak_within_stability",
        ],
        rows,
        notes,
    )


def encoder_table(design: Design, heads=(1, 2, 4, 8, 16, 32)) -> Table:
    """Optical encoder: systematic error left against the number of heads; correction memory."""
    rows = []
    for n in heads:
        d = dataclasses.replace(
            design,
            sensor=dataclasses.replace(
                design.sensor, optical_encoder=dataclasses.replace(design.sensor.optical_encoder, heads=n)
            ),
        )
        params = OpticalEncoderParams.from_design(d, np.random.default_rng(design.simulation.seed))
        rows.append(
            [
                n,
                peak_error_bound(params, averaged=False) / A,
                peak_error_bound(params) / A,
                params.noise_rms / A,
            ]
        )
    words = point_by_point_memory_words(1e-5 * units.DEG)
    notes = [
        "Averaging N evenly spaced heads cancels every harmonic of the reference track that is not a"
        " multiple of N; with 32 heads the bound on what is left is below the paper's 0.05 arcsec peak.",
        f"A point-by-point correction at 1e-5 deg resolution needs {words:,} words per axis (the paper: 36 million).",
    ]
    return Table(
        "encoder_heads",
        "Optical encoder: systematic error against the number of read heads",
        ["heads", "single_head_peak_arcsec", "averaged_peak_arcsec", "noise_rms_arcsec"],
        rows,
        notes,
    )
