"""Sensor calibration as tables (Eq. 10, Table 7): the Inductosyn against a divided circle and
the optical encoder's multi-head averaging. The computation is :mod:`ttdesign.optimization.calibration`."""

from __future__ import annotations

import math

import numpy as np

from ttdesign.design import Design, units, with_overrides
from ttdesign.models.systems.encoder import peak_error_bound, point_by_point_memory_words
from ttdesign.models.systems.inductosyn import eq10_basis
from ttdesign.models.variants.inductosyn import INDUCTOSYN, inductosyn_params
from ttdesign.models.variants.optical_encoder import OPTICAL_ENCODER, encoder_params
from ttdesign.optimization.calibration import calibrate_inductosyn
from ttdesign.report.tables import Table

__all__ = ["encoder_table", "inductosyn_table"]

A = units.ARCSEC


def inductosyn_table(
    design: Design, points=(3000, 4096, 8192, 16384, 65536, 262144), readings: int = 16, seed: int = 0
) -> Table:
    """Residual of the Eq. 10 calibration against the number of reference points."""
    stability = INDUCTOSYN.section(design).long_term_stability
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
    raw = np.asarray(inductosyn_params(design, np.random.default_rng(design.simulation.seed)).coefficients)
    grid = np.linspace(0.0, 2 * math.pi, 23040, endpoint=False)
    raw_peak = float(np.abs(eq10_basis(grid, INDUCTOSYN.section(design).speed) @ raw).max()) / A
    need = next((r[0] for r in rows if r[-1]), None)
    notes = [
        f"Raw systematic error {raw_peak:.3g} arcsec peak (Eq. 10, the design's amplitudes). Each reference point"
        f" carries the divided circle's {INDUCTOSYN.section(design).calibration_reference_noise / A:g} arcsec rms"
        " and the Inductosyn's own noise averaged"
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
        d = with_overrides(design, [f"{OPTICAL_ENCODER.key('heads')}={n}"])
        params = encoder_params(d, np.random.default_rng(design.simulation.seed))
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
