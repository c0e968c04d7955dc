"""Calibration: the Eq. 10 fit reaches the floor the divided-circle reference allows."""

import itertools
import math

import numpy as np
import pytest
from scipy import stats

from ttdesign.design import units, with_overrides
from ttdesign.models.variants.inductosyn import inductosyn_params
from ttdesign.optimization.calibration import calibrate_inductosyn
from ttdesign.report.calibration_tables import encoder_table, inductosyn_table

A = units.ARCSEC


def test_fitted_residual_reaches_the_reference_noise_floor(design):
    """Least squares with p = 40 coefficients on N points of white error sigma leaves a fit error
    whose mean square over the circle is sigma^2 p / N; over 20 seeds the average is within the
    chi-square spread of that."""
    n, seeds = 8192, 20
    ratios = []
    for seed in range(seeds):
        run = calibrate_inductosyn(design, n, seed=seed)
        ratios.append((run.residual_rms / run.floor_rms) ** 2)
        assert run.point_noise == pytest.approx(math.hypot(0.008, math.hypot(0.01, 0.0003) / 4) * A)
    # Each ratio is chi^2_40 / 40 distributed: mean 1, sd sqrt(2/40); the mean of 20 within 4 sd.
    assert abs(np.mean(ratios) - 1.0) < 4 * math.sqrt(2 / 40) / math.sqrt(seeds)
    assert stats.chi2.ppf(0.001, 40) / 40 < min(ratios) and max(ratios) < stats.chi2.ppf(0.999, 40) / 40


def test_enough_points_reach_the_long_term_stability(design):
    table = inductosyn_table(design, points=(3000, 65536))
    rows = table.as_dicts()
    assert not rows[0]["peak_within_stability"]
    assert rows[1]["peak_within_stability"]  # 0.001 arcsec needs tens of thousands of points
    with pytest.raises(ValueError, match="cannot resolve the 1440-cycle harmonic"):
        calibrate_inductosyn(design, 2048)


def test_encoder_heads_and_memory(design):
    rows = encoder_table(design).as_dicts()
    assert [r["heads"] for r in rows] == [1, 2, 4, 8, 16, 32]
    peaks = [r["averaged_peak_arcsec"] for r in rows]
    assert all(a > b for a, b in itertools.pairwise(peaks))
    assert peaks[0] == pytest.approx(1.0) and peaks[-1] < 0.05
    assert any("36,000,000 words" in note for note in encoder_table(design).notes)


def test_the_design_calibration_run_is_the_component_models_floor(design):
    """``calibrate_inductosyn`` takes the design's calibration keys by default; its floor is
    the rms the component model gives the design's fit error, and over seeds the simulated
    fit reaches it (the mean of chi^2_40 / 40 ratios within 4 sd of 1, as above)."""
    variant = with_overrides(
        design, ["sensor.inductosyn.calibration_points=4096", "sensor.inductosyn.long_term_stability_arcsec=0"]
    )
    model_rms = float(np.sqrt(np.sum(inductosyn_params(variant, np.random.default_rng(0)).residual() ** 2) / 2))
    ratios = []
    seeds = 8
    for seed in range(seeds):
        run = calibrate_inductosyn(variant, seed=seed)
        assert run.points == 4096
        assert run.floor_rms == pytest.approx(model_rms, rel=1e-12)
        ratios.append((run.residual_rms / run.floor_rms) ** 2)
    assert abs(np.mean(ratios) - 1.0) < 4 * math.sqrt(2 / 40) / math.sqrt(seeds)
    quieter = with_overrides(variant, ["sensor.inductosyn.calibration_reference_noise_arcsec_rms=0.002"])
    assert calibrate_inductosyn(quieter).point_noise < calibrate_inductosyn(variant).point_noise
    with pytest.raises(ValueError, match="no calibration points"):
        calibrate_inductosyn(design)
