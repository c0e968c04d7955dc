"""Trade studies (Tables 1, 2, 5-8): the candidates through the pointing and rate models,
checked against closed forms, physical orderings and the paper's numbers."""

from __future__ import annotations

import math

import pytest

from ttdesign.analysis.pointing import closed_form_encoders_only, closed_form_wobble_only, worst_case
from ttdesign.analysis.table10 import pointing_worst_case
from ttdesign.design import units
from ttdesign.models.kinematics import ErrorSet, from_section
from ttdesign.models.structure import mass_properties
from ttdesign.report.sections import todays_tables
from ttdesign.report.trades import (
    actuator_trade,
    bearing_trade,
    structure_trade,
    todays_tables_trade,
    transducer_trade,
    transmission_trade,
)

A = units.ARCSEC


def _ppm(text: str) -> list[float]:
    return [float(v) for v in text.split(" / ")]


def _separate_bounds(design, encoder, orthogonality, wobble) -> tuple[float, float]:
    """Worst case of all errors together lies between the largest and the sum of the worst
    cases of each kind alone (the small-angle error is linear in the errors, so its maximum is
    subadditive); encoder- and wobble-only worst cases are closed forms."""
    _, conv = from_section(design.pointing)
    enc = closed_form_encoders_only(encoder)
    wob = closed_form_wobble_only(wobble)
    orth = worst_case(ErrorSet((0.0,) * 3, tuple(orthogonality), (0.0,) * 3), conv).value
    return max(enc, wob, orth), enc + wob + orth


def test_bearing_trade_pointing_within_closed_form_bounds_and_air_misses(design):
    table = bearing_trade(design)
    rows = {r["bearing"]: r for r in table.as_dicts()}
    for kind in ("air", "magnetic"):
        section = design.bearing.variants[kind]
        lo, hi = _separate_bounds(design, design.pointing.encoder, section.orthogonality, section.wobble)
        assert lo / A <= rows[kind]["pointing_worst_arcsec"] <= hi / A * (1 + 1e-6)
    # Table 6's verdict: the air bearing's wobble and orthogonality alone break 0.1 arcsec
    # tenfold; the magnetic bearing's are near the goal.
    assert rows["air"]["pointing_worst_arcsec"] > 10 * design.pointing.goal / A
    assert rows["magnetic"]["pointing_worst_arcsec"] < 1.1 * design.pointing.goal / A
    # Sag under the inner axis's load: m g / k, the air bearing 10e6 lb/in.
    assert rows["air"]["stiffness_lb_per_in"] == pytest.approx(10e6)


def test_transducer_trade_peaks_and_noise(design):
    rows = {r["transducer"]: r for r in transducer_trade(design).as_dicts()}
    ind = design.sensor.variants["inductosyn"]
    amplitudes = [*ind.low_harmonics, *ind.speed_harmonics]
    raw = rows["Inductosyn, raw"]["peak_error_arcsec"] * A
    # The peak of a sum of sines lies between its largest amplitude and the sum of amplitudes.
    assert max(amplitudes) <= raw <= sum(amplitudes)
    # Calibrated: only the coefficients' drift is left, at most its amplitudes summed.
    calibrated = rows["Inductosyn, calibrated (Eq. 10 fit)"]["peak_error_arcsec"] * A
    assert calibrated <= ind.long_term_stability * sum(1 for a in amplitudes if a > 0)
    assert calibrated < design.pointing.encoder[0]
    # 32 heads average the per-head noise by sqrt(32) and leave below the paper's 0.05 arcsec.
    enc = design.sensor.variants["optical_encoder"]
    heads = rows[f"optical encoder, {enc.heads} heads"]
    assert heads["noise_arcsec_rms"] * A == pytest.approx(enc.head_noise / math.sqrt(enc.heads), rel=1e-12)
    assert heads["peak_error_arcsec"] < 0.05
    assert rows["optical encoder, 1 head"]["peak_error_arcsec"] * A == pytest.approx(enc.systematic_error, rel=1e-9)
    # Eq. 6 column: jitter over the 1-deg interval.
    assert heads["eq6_jitter_ppm"] == pytest.approx(heads["noise_arcsec_rms"] / 3600 * 1e6, rel=1e-9)
    # Uncalibrated harmonics dominate the rate stability on every axis.
    assert min(_ppm(rows["Inductosyn, raw"]["worst_interval_ppm_o/m/i"])) > max(
        _ppm(rows["Inductosyn, calibrated (Eq. 10 fit)"]["worst_interval_ppm_o/m/i"])[:2]
    )


def test_actuator_trade_orders_by_disturbance(design):
    """Variances of independent disturbances add: a motor with the same ripple plus cogging
    is never better than one with the ripple alone; five times the ripple is worse where the
    ripple dominates (outer and middle axes)."""
    rows = {r["motor"]: _ppm(r["worst_interval_ppm_o/m/i"]) for r in actuator_trade(design).as_dicts()}
    for axis in range(3):
        assert rows["synchronous_surface_wound"][axis] >= rows["synchronous_ironless"][axis] * (1 - 1e-3)
    for axis in range(2):
        assert rows["induction_laminated_copper"][axis] > 2 * rows["induction_ironless_drag_cup"][axis]


@pytest.mark.slow
def test_transmission_trade_slip_rings_stick(design):
    rows = {r["rings"]: r for r in transmission_trade(design, simulate_seconds=6.0).as_dicts()}
    stuck = next(c for c in rows["slip_rings"] if c.startswith("stuck_fraction"))
    assert rows["slip_rings"][stuck] > 0.5 and rows["slip_rings"]["peak_rate_over_command"] > 20
    assert rows["roll_rings"][stuck] == 0.0 and rows["roll_rings"]["peak_rate_over_command"] < 1.5
    assert rows["slip_rings"]["linear_loop_unstable"] != "no" and rows["roll_rings"]["linear_loop_unstable"] == "no"
    # 100 rpm = 600 deg/s: roll rings reach Table 10's 200 deg/s.
    assert rows["roll_rings"]["max_rpm"] == pytest.approx(100.0) and rows["roll_rings"]["reaches_max_rate"]


def test_structure_trade_masses_scale_with_density(design):
    rows = {r["material"]: r for r in structure_trade(design).as_dicts()}
    ratio = design.materials.aluminum.density / design.materials.cfrp.density
    cfrp = [mass_properties(design)[k].mass / units.LB for k in ("outer_gimbal", "middle_gimbal", "inner_gimbal")]
    aluminum = [float(v) for v in rows["aluminum"]["gimbal_mass_lb_o/m/i"].split(", ")]
    for a, c in zip(aluminum, cfrp, strict=True):
        assert a == pytest.approx(c * ratio, abs=0.5)  # the table rounds to the pound
    assert rows["cfrp"]["gravity_1inlb_arcsec"] == pytest.approx(0.0013)  # Table 5
    assert rows["aluminum"]["gravity_100inlb_counterweighted_arcsec"] == pytest.approx(0.03)


def test_todays_tables_reproduce_table1_and_the_order_of_magnitude(design, paper):
    table = todays_tables_trade(design, todays_tables())
    rows = table.as_dicts()
    for row, printed in zip(rows[:2], paper["table1"]["pointing_error_rss_arcsec"], strict=True):
        assert abs(row["rss_arcsec"] - printed) <= 0.005  # printed to two decimals
        # the paper's claim: the recommended table is an order of magnitude better
        assert row["pointing_worst_arcsec"] > 10 * rows[2]["pointing_worst_arcsec"]
    # This design's row is its components' prediction, as the compliance's pointing line.
    assert rows[2]["pointing_worst_arcsec"] == pytest.approx(pointing_worst_case(design)[0].value / A, rel=1e-9)
