"""Table 10 compliance: one line per requirement, predictions from the component models."""

from __future__ import annotations

import math

import pytest

from ttdesign.analysis.pointing import closed_form_encoders_only, closed_form_wobble_only, worst_case
from ttdesign.design import units
from ttdesign.models.kinematics import ErrorSet, from_section
from ttdesign.optimization.compliance import compliance
from ttdesign.report.compliance import compliance_table

A = units.ARCSEC


@pytest.fixture(scope="module")
def lines(design):
    return {ln.line: ln for ln in compliance(design)}


def test_every_table10_line_has_a_numeric_prediction(lines, paper):
    # Table 10 has 19 numeric entries (the rate range counts twice: its two ends).
    assert len(paper["table10"]) + 1 == len(lines)
    required = sorted(v for k, v in paper["table10"].items() if k != "rate_range_dps")
    required += paper["table10"]["rate_range_dps"]
    assert sorted(ln.required for ln in lines.values()) == sorted(required)
    assert all(math.isfinite(ln.predicted) and ln.model for ln in lines.values())


def test_pointing_line_within_closed_form_bounds(design, lines):
    bearing = design.bearing.magnetic
    peak = lines["encoder position accuracy"].predicted * A
    _, conv = from_section(design.pointing)
    orth = worst_case(ErrorSet((0.0,) * 3, bearing.orthogonality, (0.0,) * 3), conv).value
    parts = [closed_form_encoders_only((peak,) * 3), closed_form_wobble_only(bearing.wobble), orth]
    assert max(parts) / A <= lines["pointing accuracy"].predicted <= sum(parts) / A * (1 + 1e-6)


def test_closed_form_lines(design, lines):
    ind = design.sensor.inductosyn
    noise = lines["encoder broadband noise"]
    # The Inductosyn's drive noise alone equals the requirement; thermal noise adds in quadrature,
    # so the line fails by 4.5e-6 arcsec: the model keeps that visible.
    assert noise.predicted * A == pytest.approx(math.hypot(ind.drive_noise, ind.thermal_noise), rel=1e-12)
    assert not noise.passed and noise.margin == pytest.approx(0.01 - math.hypot(0.01, 0.0003), rel=1e-9)
    # 32-bit rate register over +-200 deg/s: LSB / sqrt(12).
    assert lines["rate mode command noise"].predicted == pytest.approx(400 / 2**32 / math.sqrt(12), rel=1e-12)
    # Table 5 input, CFRP: 0.0013 arcsec against 0.001 fails.
    assert lines["gimbal deflection"].predicted == pytest.approx(0.0013) and not lines["gimbal deflection"].passed
    assert lines["axis wobble"].passed and lines["axes orthogonality"].predicted == pytest.approx(0.01)


def test_rate_line_is_the_sweep_worst(design, lines):
    from ttdesign.analysis.rate_stability import RateAnalyzer, sweep_rates

    analyzer = RateAnalyzer(design)
    worst = max(analyzer.analyze(axis, float(r)).interval_ppm for axis in range(3) for r in sweep_rates(design)[-3:])
    assert lines["rate stability over 1 deg, all axes"].predicted == pytest.approx(worst, rel=1e-6)


def test_table_verdicts(design, lines):
    table = compliance_table(list(lines.values()), design)
    verdicts = dict(zip(table.column("requirement"), table.column("verdict"), strict=True))
    assert verdicts["rate stability over 1 deg, all axes"] == "FAIL"
    assert verdicts["actuator peak torque"] == "pass"
    assert "17 of 20 lines pass" in table.notes[0]


def test_a_weakly_reached_unstable_mode_still_counts_as_unstable():
    """The air-bearing table's slip rings make the inner loop unstable at the lowest rate
    (|lambda| = 1.004); the commanded acceleration reaches that mode only weakly (2.8e-6 of
    the input), yet the linear model has no steady rate to accelerate from: no finite torque."""

    from ttdesign.design import builtin_design_path, load_design

    air = load_design(builtin_design_path("air_bearing_table"))
    lines = {ln.line: ln for ln in compliance(air)}
    assert lines["actuator peak torque"].predicted == math.inf
    assert lines["rate stability over 1 deg, all axes"].predicted == math.inf


@pytest.fixture(scope="module")
def options_lines():
    """The default design with the options on: optical encoder (32 heads), 0.75 in skins,
    ripple compensation leaving 20 %."""
    from ttdesign.design import load_design

    overrides = [
        "sensor.type=optical_encoder",
        "structure.skin_thickness_in=0.75",
        "motor.ripple_compensation_residual=0.2",
    ]
    return {ln.line: ln for ln in compliance(load_design(overrides=overrides))}


def test_the_options_reach_their_lines(lines, options_lines):
    """Each option moves its own Table 10 line: the ripple is 0.2 of the default's (same
    steady command: the unbalance and drag do not depend on the skin); the optical encoder's
    lines are Table 7's (0.005 arcsec rms per head, averaged over 32: / sqrt(32); 2^25 counts a
    revolution, 0.0386 arcsec; 32 heads leave under 0.05 arcsec peak); the deflection is Table
    5's scaled by the bending compliance, now inside 0.001 arcsec, while the heavier shells
    need more torque to accelerate."""
    from ttdesign.design import load_design
    from ttdesign.models.structure import gimbal_deflection

    ripple = options_lines["actuator torque ripple"]
    assert ripple.predicted == pytest.approx(0.2 * lines["actuator torque ripple"].predicted, rel=1e-12)
    assert "0.2 of it left by the compensation table" in ripple.model
    assert options_lines["encoder broadband noise"].predicted == pytest.approx(0.005 / math.sqrt(32), rel=1e-12)
    assert options_lines["encoder resolution"].predicted == pytest.approx(360 * 3600 / 2**25, rel=1e-12)
    assert options_lines["encoder position accuracy"].predicted < 0.05
    assert all(options_lines[k].passed for k in ("encoder broadband noise", "encoder resolution"))
    thick = load_design(overrides=["structure.skin_thickness_in=0.75"])
    deflection = options_lines["gimbal deflection"]
    assert deflection.predicted == pytest.approx(gimbal_deflection(thick).gravity_unbalance / A, rel=1e-12)
    assert deflection.predicted < 0.0013 * 0.75 and deflection.passed
    assert options_lines["actuator peak torque"].predicted > lines["actuator peak torque"].predicted
