"""Table 10 compliance: one line per requirement, predictions from the component models."""

from __future__ import annotations

import math

import pytest

from ttdesign.analysis.pointing import closed_form_encoders_only, closed_form_wobble_only, worst_case
from ttdesign.analysis.table10 import compliance
from ttdesign.design import units
from ttdesign.models.kinematics import ErrorSet, from_section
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
    bearing = design.bearing.variants["magnetic"]
    peak = lines["encoder position accuracy"].predicted * A
    _, conv = from_section(design.pointing)
    orth = worst_case(ErrorSet((0.0,) * 3, bearing.orthogonality, (0.0,) * 3), conv).value
    parts = [closed_form_encoders_only((peak,) * 3), closed_form_wobble_only(bearing.wobble), orth]
    assert max(parts) / A <= lines["pointing accuracy"].predicted <= sum(parts) / A * (1 + 1e-6)


def test_closed_form_lines(design, lines):
    ind = design.sensor.variants["inductosyn"]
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


def test_rate_line_predicts_with_the_components_and_budgets_with_table_4(design, lines):
    """The prediction is the closed form with the component models' disturbances, the budget
    the same loop under Table 4's (each the worst over the sweep, checked at its three top
    rates, where the unbalance makes the design's untuned loop worst)."""
    from ttdesign.analysis.rate_stability import RateAnalyzer, sweep_rates
    from ttdesign.design import with_overrides

    line = lines["rate stability over 1 deg, all axes"]
    for view, value in (("components", line.predicted), ("budget", line.budget)):
        analyzer = RateAnalyzer(with_overrides(design, [f"simulation.disturbances={view}"]))
        worst = max(analyzer.analyze(a, float(r)).interval_ppm for a in range(3) for r in sweep_rates(design)[-3:])
        assert value == pytest.approx(worst, rel=1e-6), view
    assert "component models' disturbances" in line.model and "Table 4 budgets" in line.budget_model


def test_pointing_budget_is_table_10s_tolerances_through_eq_4(lines):
    """Wobble, orthogonality and encoder accuracy of 0.02 arcsec on every axis (Table 10) give
    6.444 x 0.02 = 0.1289 arcsec through Eq. 4 (the worst case scales with the errors, Table 3's
    fourth row): the paper's own allocations exceed its 0.1 arcsec goal, while the component
    models' prediction meets it."""
    line = lines["pointing accuracy"]
    assert line.budget == pytest.approx(6.444060 * 0.02, rel=1e-5)
    assert line.budget > line.required > line.predicted and line.passed


def test_a_line_at_its_limit_is_marked(lines):
    """Wobble 0.02 of 0.02 and the resolution 0.04 of 0.04 pass with nothing to spare; the
    orthogonality (0.01 of 0.02) passes with half left."""
    assert lines["axis wobble"].verdict == "pass (at limit)" and lines["encoder resolution"].at_limit
    assert lines["axes orthogonality"].verdict == "pass" and not lines["axes orthogonality"].at_limit


def test_each_line_names_its_inputs_and_their_origin(design, lines):
    """The default's values carry their origin (paper or assumption); a value the design file
    changed says so."""
    from ttdesign.design import with_overrides

    assert any("(paper, Table 6" in s for s in lines["axis wobble"].sources)
    assert any("skin_thickness_in = 0.5 (assumption" in s for s in lines["gimbal deflection"].sources)
    changed = compliance(with_overrides(design, ["structure.skin_thickness_in=0.6"]))
    deflection = next(ln for ln in changed if ln.line == "gimbal deflection")
    assert "structure.skin_thickness_in = 0.6 (design file)" in deflection.sources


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
