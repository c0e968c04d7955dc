"""Trade studies (Tables 1, 2, 5-8): each candidate through the same pointing (Eq. 1-4) and
rate-stability (Eq. 5-9) models, next to the paper's qualitative verdict.

Every trade starts from the design state (the design with its loop as the report tuned it)
and changes only the choice it is about (:func:`ttdesign.design.with_overrides`), keeping the
rest, the loop included. Every figure is a prediction, as the compliance's: the pointing is the
certified worst case of the candidate's component errors (its sensor's residual, its bearing's
wobble and orthogonality), the rate stability the closed form with the candidate's own
component models' disturbances (sensor error and noise, motor ripple and cogging, bearing
drag). Units: SI inside; the tables' columns carry their units in their names.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from ttdesign.analysis.linearize import MarginalModeError
from ttdesign.analysis.performance import rate_summary, sensor_noise_and_resolution, sensor_peak_error, stick_slip
from ttdesign.analysis.pointing import rss_figure_of_merit, worst_case_with
from ttdesign.analysis.rate_stability import RateAnalyzer, RateResult, eq6_average_ppm
from ttdesign.analysis.table10 import PREDICTION_VIEW, component_errors, in_view, pointing_worst_case
from ttdesign.design import Design, units, with_overrides
from ttdesign.design.paper import reference
from ttdesign.models.kinematics import ErrorSet
from ttdesign.models.params import axis_inertias, supported_masses
from ttdesign.models.structure import gimbal_deflection, mass_properties
from ttdesign.models.variants.bearings import AIR, MAGNETIC
from ttdesign.models.variants.inductosyn import INDUCTOSYN
from ttdesign.models.variants.optical_encoder import OPTICAL_ENCODER
from ttdesign.report.tables import Table

__all__ = [
    "TRADES",
    "actuator_trade",
    "bearing_trade",
    "structure_trade",
    "todays_tables_trade",
    "trade_tables",
    "transducer_trade",
    "transmission_trade",
]

A = units.ARCSEC


def _predicted(design: Design) -> Design:
    """``design`` with the component models' disturbances (a trade's figures are predictions)."""
    return in_view(design, PREDICTION_VIEW)


def _pointing(design: Design, encoder, orthogonality, wobble) -> float:
    """Certified worst-case pointing error (rad, Eq. 4) of the given peak errors (rad)."""
    return worst_case_with(design, ErrorSet(tuple(encoder), tuple(orthogonality), tuple(wobble))).value


def _arcsec3(values) -> str:
    return ", ".join(f"{v / A:.3g}" for v in values)


# -- Table 6: bearings ------------------------------------------------------------------------


def bearing_trade(design: Design) -> Table:
    """Table 6: air against magnetic bearings through the pointing and rate models."""
    rows: list[list[Any]] = []
    verdicts = {
        "air": "wobble about 0.5 arcsec, orthogonality about 1 arcsec and not adjustable; viscous drag;"
        " stiff (10e6 lb/in); reliable and simple",
        "magnetic": "wobble 0.02-0.04 arcsec, orthogonality servo-adjustable to 0.01 arcsec; constant hysteresis"
        " drag; soft at midband (0.1e6 lb/in); moderately complex (chosen, Table 9)",
    }
    masses = supported_masses(design)
    for kind in (AIR, MAGNETIC):
        section = kind.section(design)
        variant = _predicted(with_overrides(design, [f"bearing.type={kind.name}"]))
        pointing = pointing_worst_case(variant)[0].value
        rate = rate_summary(variant)
        stiffness = kind.radial_stiffness(design, masses[2])
        sag = masses[2] * units.G0 / stiffness
        rows.append(
            [
                kind.name,
                _arcsec3(section.wobble),
                _arcsec3(section.orthogonality),
                pointing / A,
                kind.drag_words(design),
                stiffness / units.LB_PER_IN,
                sag / units.INCH * 1e6,
                rate.text(),
                rate.dominant,
                verdicts[kind.name],
            ]
        )
    notes = [
        "Pointing: the certified worst case (Eq. 4) of the component errors (the design's sensor residual, the"
        " bearing's wobble and orthogonality), as the compliance's. Rate: worst 1-deg rate stability over the"
        " sweep, outer / middle / inner, with the components' own disturbances (calibrated sensor, the motor"
        " type's ripple, the bearing's drag) and the design's loop.",
        "Magnetic stiffness is the suspension's dynamic stiffness at 10 Hz on the inner axis; sag is the inner"
        " axis's supported weight over that stiffness.",
        "The paper chooses magnetic bearings for pointing: the air bearing's wobble and orthogonality alone break"
        " 0.1 arcsec by an order of magnitude. In the rate model the constant hysteresis drag is not free: its"
        " presliding stiffness couples the bearing into the loop, where the air bearing's viscous drag only damps.",
    ]
    return Table(
        "trade_bearings",
        "Table 6 trade: air against magnetic bearings",
        [
            "bearing",
            "wobble_arcsec",
            "orthogonality_arcsec",
            "pointing_worst_arcsec",
            "friction",
            "stiffness_lb_per_in",
            "inner_sag_uin",
            "worst_interval_ppm_o/m/i",
            "dominant_rate_source",
            "paper_verdict",
        ],
        rows,
        notes,
    )


# -- Table 7: transducers ---------------------------------------------------------------------


def transducer_trade(design: Design) -> Table:
    """Table 7: Inductosyn against the optical encoder, raw and calibrated, through pointing
    (the sensor's peak systematic error as the encoder term of Eq. 4), position jitter (its
    broadband noise) and rate stability (components mode)."""
    heads_now = OPTICAL_ENCODER.section(design).heads
    inductosyn = [f"sensor.type={INDUCTOSYN.name}"]
    encoder = [f"sensor.type={OPTICAL_ENCODER.name}"]
    candidates = [
        (
            "Inductosyn, raw",
            [*inductosyn, f"{INDUCTOSYN.key('calibrated')}=false"],
            "about 1 arcsec peak systematic error before calibration",
        ),
        (
            "Inductosyn, calibrated (Eq. 10 fit)",
            [*inductosyn, f"{INDUCTOSYN.key('calibrated')}=true"],
            "calibrated by the compact Eq. 10 formula to its 0.001 arcsec long-term stability; low cost;"
            " sensitive to translation and EMI (chosen, Table 9)",
        ),
        *(
            (
                f"optical encoder, {heads} head{'s' if heads > 1 else ''}",
                [*encoder, f"{OPTICAL_ENCODER.key('heads')}={heads}"],
                "1 arcsec peak systematic error; 0.05 arcsec peak with 32 heads, point-by-point calibration"
                " beyond that (36e6 words); insensitive to translation; high cost"
                if heads > 1
                else "one head: the whole 1 arcsec reference-track error",
            )
            for heads in (1, heads_now)
        ),
    ]
    rows: list[list[Any]] = []
    theta0 = design.rate_test.interval
    for name, overrides, verdict in candidates:
        variant = _predicted(with_overrides(design, overrides))
        peak = sensor_peak_error(variant)
        noise, _ = sensor_noise_and_resolution(variant)
        pointing = pointing_worst_case(variant, peak)[0].value
        rate = rate_summary(variant)
        rows.append(
            [
                name,
                peak / A,
                pointing / A,
                noise / A,
                eq6_average_ppm(noise, theta0),
                rate.text(),
                rate.dominant,
                verdict,
            ]
        )
    notes = [
        "Peak error: the Inductosyn's Eq. 10 error (raw) or what the coefficients' long-term drift leaves after"
        f" calibration, the largest over 2^18 angles of one draw of the phases (seed {design.simulation.seed});"
        " the optical encoder's harmonic bound after averaging over the heads.",
        "Pointing: the certified worst case with that peak error on every axis and the bearing's orthogonality and"
        " wobble, as the compliance's. Jitter: the broadband noise; Eq. 6 turns it into ppm over 1 deg.",
    ]
    return Table(
        "trade_transducers",
        "Table 7 trade: Inductosyn against optical encoder",
        [
            "transducer",
            "peak_error_arcsec",
            "pointing_worst_arcsec",
            "noise_arcsec_rms",
            "eq6_jitter_ppm",
            "worst_interval_ppm_o/m/i",
            "dominant_rate_source",
            "paper_verdict",
        ],
        rows,
        notes,
    )


# -- Table 8: actuators -----------------------------------------------------------------------

MOTOR_VERDICTS = {
    "synchronous_surface_wound": "high continuous torque, mature motor; ripple only with electronic commutation"
    " and error correction",
    "synchronous_ironless": "no cogging but low continuous torque; immature motor",
    "induction_laminated_copper": "high torque, mature; no commutation; performance set by calibration"
    " (chosen, Table 9)",
    "induction_ironless_drag_cup": "no cogging, low torque; immature drive",
}


def actuator_trade(design: Design) -> Table:
    """Table 8: the four ac motors, their cogging and ripple (as a fraction of the command) and
    the rate stability across the range with each (components mode)."""
    rows: list[list[Any]] = []
    for kind, verdict in MOTOR_VERDICTS.items():
        t = design.motor.types[kind]
        rate = rate_summary(_predicted(with_overrides(design, [f"motor.type={kind}"])))
        rows.append([kind, t.cogging * 100, t.ripple * 100, rate.text(), rate.dominant, verdict])
    return Table(
        "trade_actuators",
        "Table 8 trade: ac motors, rate stability across 0.001-200 deg/s",
        [
            "motor",
            "cogging_percent",
            "ripple_percent",
            "worst_interval_ppm_o/m/i",
            "dominant_rate_source",
            "paper_verdict",
        ],
        rows,
        [
            "Ripple and cogging are fractions of the torque command, so they scale with what the axis holds"
            " (drag, unbalance left by the feedforward); the worst 1-deg rate stability is over the sweep's rates.",
        ],
    )


# -- signal transmission ----------------------------------------------------------------------


def transmission_trade(design: Design, simulate_seconds: float = 12.0) -> Table:
    """Slip rings against roll rings at low rates: friction per the design's lines, the speed
    limit against Table 10's 200 deg/s, the linearized loop's stability and a simulation of the
    inner axis at the lowest rate (stick-slip)."""
    rows: list[list[Any]] = []
    low = design.rate_test.rate_min
    for kind, verdict in (
        ("slip_rings", "30-50 in-oz starting, 15-25 running per 100 lines: stick-slip at low rates"),
        ("roll_rings", "below 1 in-oz per 100 lines, no breakaway; limited to 100 rpm (chosen, Table 9)"),
    ):
        ring = design.signal_transmission.variants[kind]
        variant = _predicted(with_overrides(design, [f"signal_transmission.type={kind}"]))
        rate = rate_summary(variant)
        unstable = [a.unstable_below for a in rate.axes if a.unstable_below is not None]
        stuck, overshoot = stick_slip(variant, low, simulate_seconds)
        scale = design.signal_transmission.lines / 100
        rows.append(
            [
                kind,
                ring.starting_torque * scale / units.IN_OZ,
                ring.running_torque * scale / units.IN_OZ,
                ring.max_rate / units.RPM,
                ring.max_rate >= design.rate_test.rate_max,
                f"up to {max(unstable) / units.DEG:.3g} deg/s" if unstable else "no",
                stuck,
                overshoot,
                rate.text(),
                verdict,
            ]
        )
    return Table(
        "trade_transmission",
        "Signal transmission trade: slip rings against roll rings at low rates",
        [
            "rings",
            "starting_inoz",
            "running_inoz",
            "max_rpm",
            "reaches_max_rate",
            "linear_loop_unstable",
            f"stuck_fraction_at_{low / units.DEG:g}_dps",
            "peak_rate_over_command",
            "worst_interval_ppm_o/m/i_where_stable",
            "paper_verdict",
        ],
        rows,
        [
            f"Simulation: the inner axis at {low / units.DEG:g} deg/s for {simulate_seconds:g} s (first 2 s dropped),"
            f" seed {design.simulation.seed}. Stuck: moving at less than half the command. The linearized loop is"
            " unstable where the rings' friction falls with speed faster than the loop damps it.",
        ],
    )


# -- Table 5: structure -----------------------------------------------------------------------


def structure_trade(design: Design) -> Table:
    """Table 5: aluminum against CFRP gimbals: masses and inertias from the structure model,
    the finite-element test-package rotations of Table 5 (budget inputs, scaled to the design's
    skin by :func:`~ttdesign.models.structure.gimbal_deflection`) against Table 10's 0.001 arcsec
    gimbal deflection, and the rate stability with each."""
    rows: list[list[Any]] = []
    factor = 1.0
    for material in ("aluminum", "cfrp"):
        variant = _predicted(with_overrides(design, [f"structure.gimbal_material={material}"]))
        m = gimbal_deflection(variant)
        factor = m.thickness_factor
        props = mass_properties(variant)
        masses = [props[k].mass / units.LB for k in ("outer_gimbal", "middle_gimbal", "inner_gimbal")]
        inertias = axis_inertias(variant)
        rate = rate_summary(variant)
        rows.append(
            [
                material,
                ", ".join(f"{x:.0f}" for x in masses),
                ", ".join(f"{x:.3g}" for x in inertias),
                m.gravity_unbalance / A,
                m.gravity_counterweighted / A,
                m.thermal_offaxis / A,
                rate.text(),
            ]
        )
    return Table(
        "trade_structure",
        "Table 5 trade: aluminum against CFRP gimbals",
        [
            "material",
            "gimbal_mass_lb_o/m/i",
            "axis_inertia_kgm2_o/m/i",
            "gravity_1inlb_arcsec",
            "gravity_100inlb_counterweighted_arcsec",
            "thermal_1W_arcsec",
            "worst_interval_ppm_o/m/i",
        ],
        rows,
        [
            "The three rotations are the paper's finite-element results (upper bounds), carried as budget inputs"
            " against Table 10's gimbal deflection below 0.001 arcsec: under the design's"
            f" {design.structure.test_package_unbalance / units.IN_LB:g} in-lb unbalance "
            + ", ".join(f"{r[0]} {'meets' if r[3] <= 0.001 else 'does not meet'} it ({r[3]:.2g} arcsec)" for r in rows)
            + ".",
            "Rate: the component models' disturbances with each material's inertias (heavier gimbals are pushed"
            " less by the same torque noise) and the design's loop.",
        ]
        + (
            [
                f"Skin {design.structure.skin_thickness / units.INCH:g} in: the gravity rotations are Table 5's at"
                f" {design.structure.deflection_reference_thickness / units.INCH:g} in times {factor:.4g}, the shells'"
                " bending compliance ratio (docs: structural model)."
            ]
            if factor != 1.0
            else []
        ),
    )


# -- Tables 1 and 2: today's tables ----------------------------------------------------------


def todays_tables_trade(design: Design, today: Sequence[tuple[str, Design]]) -> Table:
    """Tables 1 and 2: present-day tables (design files) through the same models, next to the
    recommended ``design``: pointing (Table 1's root sum square and the certified worst case)
    and rate (jitter and 1-deg rate stability at the lowest rate)."""

    ref = reference()
    rows: list[list[Any]] = []
    low = design.rate_test.rate_min
    for i, (label, d) in enumerate([*today, ("recommended (this design)", design)]):
        # Today's tables by their Table 1 errors (their design files' pointing section); this design
        # by its components' (the compliance's prediction).
        p = d.pointing if i < len(today) else component_errors(d)
        rss = rss_figure_of_merit([*p.wobble, p.orthogonality[2], p.orthogonality[1], *p.encoder]) / A
        pointing = _pointing(d, p.encoder, p.orthogonality, p.wobble) / A
        analyzer = RateAnalyzer(_predicted(d))
        results: list[RateResult | None] = []
        for axis in range(3):
            try:
                results.append(analyzer.analyze(axis, low))
            except MarginalModeError:
                results.append(None)
        stable = [r for r in results if r is not None]
        unstable = "linear loop unstable (stick-slip)"
        jitter = max(r.position_jitter for r in stable) / units.DEG if stable else unstable
        interval = max(r.interval_ppm for r in stable) if stable else unstable
        paper_rss = ref["table1"]["pointing_error_rss_arcsec"][i] if i < len(today) else math.nan
        paper_ppm = ref["table2"]["average_rate_stability_0_001dps_1deg_ppm"][i] if i < len(today) else math.nan
        rows.append([label, paper_rss, rss, pointing, paper_ppm, jitter, interval])
    rec = rows[-1]
    ratios = [r[3] / rec[3] for r in rows[:-1]]
    return Table(
        "trade_todays_tables",
        "Tables 1-2: today's tables against the recommended design, through the same models",
        [
            "table",
            "paper_rss_arcsec",
            "rss_arcsec",
            "pointing_worst_arcsec",
            "paper_1deg_ppm_at_0.001dps",
            "jitter_deg_at_0.001dps",
            "interval_ppm_at_0.001dps",
        ],
        rows,
        [
            "Today's tables are design files (Table 1 values as peak errors, air or mechanical bearings, raw sensor,"
            " slip rings); the recommended table is this design, by its component errors (the compliance's"
            " prediction). Certified worst-case pointing of today's tables is "
            + ", ".join(f"{x:.0f}x" for x in ratios)
            + " the recommended one's: the order of magnitude the paper claims.",
        ],
    )


TRADES = ("bearings", "transducers", "actuators", "transmission", "structure", "todays_tables")


def trade_tables(design: Design, today: Sequence[tuple[str, Design]] = ()) -> list[Table]:
    """All trade tables for ``design``."""
    return [
        bearing_trade(design),
        transducer_trade(design),
        actuator_trade(design),
        transmission_trade(design),
        structure_trade(design),
        todays_tables_trade(design, today),
    ]
