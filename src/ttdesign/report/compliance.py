"""Compliance of a design against the required performance of Table 10.

Every line of Table 10 gets the required value, ttdesign's prediction for the design, the
margin, pass or fail, and the model that produced the prediction. Predictions come from the
component models (the bearing's wobble and orthogonality, the calibrated sensor's residual,
the motor type's ripple), from the closed-form rate stability of the linearized Diagram, and
for the gimbal deflection from Table 5's finite-element numbers carried in the design file.
"""

from __future__ import annotations

import dataclasses
import math

from ttdesign.analysis.linearize import MarginalModeError
from ttdesign.analysis.rate_stability import RateAnalyzer
from ttdesign.design import Design, units
from ttdesign.design.paper import reference
from ttdesign.models.diagram import AXIS_NAMES, steady_joint_friction
from ttdesign.models.systems.servo import rate_command_lsb
from ttdesign.report.tables import Table

__all__ = ["ComplianceLine", "compliance", "compliance_table"]

A = units.ARCSEC


@dataclasses.dataclass(frozen=True)
class ComplianceLine:
    """One Table 10 line. ``sense`` is ``"<="`` (predicted at most the requirement) or ``">="``;
    ``required`` and ``predicted`` are in ``unit`` (the table's edge unit)."""

    line: str
    required: float
    predicted: float
    unit: str
    sense: str
    model: str

    @property
    def margin(self) -> float:
        """Required minus predicted for ``<=``, predicted minus required for ``>=`` (``unit``)."""
        return self.required - self.predicted if self.sense == "<=" else self.predicted - self.required

    @property
    def passed(self) -> bool:
        return bool(self.margin >= -1e-12 * max(abs(self.required), 1e-300))


def compliance(design: Design, rate_design: Design | None = None) -> list[ComplianceLine]:
    """Every Table 10 line for ``design``. ``rate_design`` (default ``design``): the design whose
    servo and estimator the rate-stability line uses (the report passes the tuned one)."""
    from ttdesign.analysis.performance import rate_summary, sensor_noise_and_resolution, sensor_peak_error
    from ttdesign.analysis.pointing import worst_case_with
    from ttdesign.analysis.rate_stability import sweep_rates
    from ttdesign.models.kinematics import ErrorSet
    from ttdesign.optimization.tuning import peak_torque

    ref = reference()["table10"]
    bearing = getattr(design.bearing, design.bearing.type)
    ring = getattr(design.signal_transmission, design.signal_transmission.type)
    material = design.material
    sensor_peak = sensor_peak_error(design)
    noise, resolution = sensor_noise_and_resolution(design)

    errors = ErrorSet((sensor_peak,) * 3, tuple(bearing.orthogonality), tuple(bearing.wobble))
    pointing = worst_case_with(design, errors).value

    rate_design = design if rate_design is None else rate_design
    analyzer = RateAnalyzer(rate_design)
    rates = sweep_rates(rate_design)
    summary = rate_summary(rate_design, rates, analyzer)
    # An unstable point has no steady rate (stick-slip): unbounded in the linear model.
    unstable = [r for axis in summary.axes for r in axis.unstable]
    worst = math.inf if unstable else summary.worst_ppm

    own = analyzer if rate_design is design else RateAnalyzer(design)
    model = own.table.model
    try:
        needed = max(peak_torque(own.linearizer, own, axis, design.tuning.max_acceleration[axis]) for axis in range(3))
    except MarginalModeError:  # the linear loop has no steady low rate to accelerate from
        needed = math.inf
    # The drive's ripple is a fraction of the command; the largest steady command in a rate test
    # holds the whole gravity unbalance (feedforward included) and the joint drag.
    steady = max(
        analyzer.unbalance_amplitude(i) + abs(steady_joint_friction(model.axes[i], design.rate_test.rate_max))
        for i in range(3)
    )
    motor = getattr(design.motor.types, design.motor.type)
    ripple = motor.ripple * steady + motor.cogging * steady

    bearing_name = f"{design.bearing.type} bearing"
    s = design.structure
    lines = [
        ComplianceLine(
            "pointing accuracy",
            ref["pointing_accuracy_arcsec"],
            pointing / A,
            "arcsec",
            "<=",
            f"Eq. 1-4 certified worst case: {design.sensor.type} residual, {bearing_name} wobble and orthogonality",
        ),
        ComplianceLine(
            "rate stability over 1 deg, all axes",
            ref["rate_stability_ppm"],
            worst,
            "ppm",
            "<=",
            f"Eq. 5-9 closed form of the linearized Diagram, worst over {len(rates)} rates x 3 axes"
            + (" (tuned loop)" if rate_design is not design else " (design's loop)")
            + (
                f"; the loop is unstable (stick-slip) at {len(unstable)} points up to"
                f" {max(unstable) / units.DEG:.3g} deg/s"
                if unstable
                else ""
            ),
        ),
        ComplianceLine(
            "rate range (upper end)",
            ref["rate_range_dps"][1],
            min(design.rate_test.rate_max, ring.max_rate) / units.DEG,
            "deg/s",
            ">=",
            f"sweep upper end and the {design.signal_transmission.type.replace('_', ' ')}' speed limit",
        ),
        ComplianceLine(
            "rate range (lower end)",
            ref["rate_range_dps"][0],
            design.rate_test.rate_min / units.DEG,
            "deg/s",
            "<=",
            "sweep lower end (the rate line above covers it)",
        ),
        ComplianceLine(
            "gimbal deflection",
            ref["gimbal_deflection_arcsec"],
            material.gravity_unbalance_rotation / A,
            "arcsec",
            "<=",
            f"Table 5 finite-element input ({s.gimbal_material}, 1 in-lb unbalance)",
        ),
        ComplianceLine(
            "axis wobble",
            ref["axis_wobble_arcsec"],
            max(bearing.wobble) / A,
            "arcsec",
            "<=",
            f"{bearing_name} (Table 6)",
        ),
        ComplianceLine(
            "axes orthogonality",
            ref["axes_orthogonality_arcsec"],
            max(bearing.orthogonality) / A,
            "arcsec",
            "<=",
            f"{bearing_name} (Table 6)",
        ),
        ComplianceLine(
            "encoder position accuracy",
            ref["encoder_accuracy_arcsec"],
            sensor_peak / A,
            "arcsec",
            "<=",
            f"{design.sensor.type} model, peak over 2^18 angles (Eq. 10)",
        ),
        ComplianceLine(
            "encoder broadband noise",
            ref["encoder_noise_arcsec_rms"],
            noise / A,
            "arcsec rms",
            "<=",
            f"{design.sensor.type} noise (drive and thermal, or heads averaged)",
        ),
        ComplianceLine(
            "encoder resolution",
            ref["encoder_resolution_arcsec"],
            resolution / A,
            "arcsec",
            "<=",
            f"{design.sensor.type} output word",
        ),
        ComplianceLine(
            "actuator peak torque",
            ref["actuator_peak_torque_ftlb"],
            needed / units.FT_LB,
            "ft-lb",
            "<=",
            "torque needed at tuning.max_acceleration on the linearized loop plus the holding torque",
        ),
        ComplianceLine(
            "actuator torque ripple",
            ref["actuator_ripple_ftlb"],
            ripple / units.FT_LB,
            "ft-lb peak",
            "<=",
            f"Table 8 ripple and cogging of {design.motor.type} on the largest steady command",
        ),
        ComplianceLine(
            "actuator broadband noise",
            ref["actuator_noise_ftlb_rms"],
            design.motor.noise / units.FT_LB,
            "ft-lb rms",
            "<=",
            "drive electronics (motor section)",
        ),
        ComplianceLine(
            "position mode resolution",
            ref["position_resolution_deg"],
            design.servo.position_resolution / units.DEG,
            "deg",
            "<=",
            "command quantizer (servo section)",
        ),
        ComplianceLine(
            "position mode command noise",
            ref["position_command_noise_arcsec_rms"],
            design.rate_budget.phi1 / A,
            "arcsec rms",
            "<=",
            "command noise phi1 (Table 4)",
        ),
        ComplianceLine(
            "rate mode resolution",
            ref["rate_resolution_dps"],
            design.servo.rate_resolution / units.DEG,
            "deg/s",
            "<=",
            "command quantizer (servo section)",
        ),
        ComplianceLine(
            "rate mode command noise",
            ref["rate_command_noise_dps_rms"],
            rate_command_lsb(design) / math.sqrt(12.0) / units.DEG,
            "deg/s rms",
            "<=",
            f"quantization of the {design.servo.rate_command_bits}-bit rate register (LSB/sqrt 12)",
        ),
        ComplianceLine(
            "test package mass",
            ref["test_package_mass_lb"],
            s.test_package_mass / units.LB,
            "lb",
            ">=",
            "structure section (the SDF's package)",
        ),
        ComplianceLine(
            "test package cube",
            ref["test_package_cube_in"],
            min(s.test_package_cube, s.inner_hole) / units.INCH,
            "in",
            ">=",
            "package cube and the inner gimbal's square hole",
        ),
        ComplianceLine(
            "electrical lines",
            ref["electrical_lines"],
            float(design.signal_transmission.lines),
            "lines",
            ">=",
            "signal transmission section",
        ),
    ]
    return lines


def compliance_table(lines: list[ComplianceLine], design: Design) -> Table:
    """The compliance lines as a table (Table 10)."""
    rows = [
        [
            ln.line,
            f"{ln.sense} {ln.required:g}",
            ln.predicted,
            ln.unit,
            ln.margin,
            "pass" if ln.passed else "FAIL",
            ln.model,
        ]
        for ln in lines
    ]
    failed = [ln.line for ln in lines if not ln.passed]
    notes = [
        f"{design.name}: {len(lines) - len(failed)} of {len(lines)} lines pass"
        + (f"; fails: {', '.join(failed)}." if failed else "."),
        "Continuous rotation is met by the rings (no cable wrap); the axes are " + ", ".join(AXIS_NAMES) + ".",
    ]
    return Table(
        "compliance",
        "Table 10 compliance: required, predicted, margin",
        ["requirement", "required", "predicted", "unit", "margin", "verdict", "model"],
        rows,
        notes,
    )
