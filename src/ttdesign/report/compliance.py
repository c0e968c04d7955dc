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
from ttdesign.analysis.performance import rate_summary, sensor_noise_and_resolution, sensor_peak_error
from ttdesign.analysis.pointing import WorstCase, worst_case_with
from ttdesign.analysis.rate_stability import RateAnalyzer, sweep_rates
from ttdesign.design import Design, units
from ttdesign.design.paper import reference
from ttdesign.models.diagram import AXIS_NAMES, steady_joint_friction
from ttdesign.models.kinematics import ErrorSet
from ttdesign.models.params import rate_command_lsb
from ttdesign.optimization.tuning import peak_torque
from ttdesign.report.tables import Table

__all__ = ["ComplianceLine", "component_errors", "compliance", "compliance_table", "pointing_worst_case"]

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


def component_errors(design: Design, sensor_peak: float | None = None) -> ErrorSet:
    """The peak pointing errors (rad) the components give: the calibrated sensor's residual as
    the encoder error, the bearing's wobble and orthogonality."""
    bearing = getattr(design.bearing, design.bearing.type)
    peak = sensor_peak_error(design) if sensor_peak is None else sensor_peak
    return ErrorSet((peak,) * 3, tuple(bearing.orthogonality), tuple(bearing.wobble))


def pointing_worst_case(design: Design, sensor_peak: float | None = None) -> tuple[WorstCase, ErrorSet]:
    """The certified worst case (Eq. 1-4) of the component errors, and those errors: the
    compliance's pointing line, its worst-case gimbal angles and each error's share."""
    errors = component_errors(design, sensor_peak)
    return worst_case_with(design, errors), errors


def compliance(
    design: Design, rate_design: Design | None = None, pointing: WorstCase | None = None
) -> list[ComplianceLine]:
    """Every Table 10 line for ``design``. ``rate_design`` (default ``design``): the design whose
    servo and estimator the rate-stability line uses (the report passes the tuned one).
    ``pointing``: the :func:`pointing_worst_case` of ``design``, when already computed."""
    ref = reference()["table10"]
    rate_design = design if rate_design is None else rate_design
    analyzer = RateAnalyzer(rate_design)
    own = analyzer if rate_design is design else RateAnalyzer(design)
    sensor_peak = sensor_peak_error(design)
    if pointing is None:
        pointing = pointing_worst_case(design, sensor_peak)[0]
    return [
        *_overall_lines(design, rate_design, analyzer, pointing.value, ref),
        *_gimbal_lines(design, ref),
        *_encoder_lines(design, sensor_peak, ref),
        *_actuator_lines(design, own, analyzer, ref),
        *_control_lines(design, ref),
        *_package_lines(design, ref),
    ]


def _lines(ref: dict, rows) -> list[ComplianceLine]:
    """ComplianceLines from ``(line, Table 10 key or (key, index), predicted, unit, sense,
    model)`` rows; the required value is read from the paper's Table 10."""
    out = []
    for line, key, predicted, unit, sense, model in rows:
        required = ref[key[0]][key[1]] if isinstance(key, tuple) else ref[key]
        out.append(ComplianceLine(line, required, predicted, unit, sense, model))
    return out


def _overall_lines(design: Design, rate_design: Design, analyzer: RateAnalyzer, pointing: float, ref: dict):
    """Overall performance: pointing (Eq. 1-4 of the component values, ``pointing`` rad),
    rate stability over 1 deg (closed form, every sweep rate and axis) and the two ends of the
    rate range."""
    ring = getattr(design.signal_transmission, design.signal_transmission.type)
    rates = sweep_rates(rate_design)
    summary = rate_summary(rate_design, rates, analyzer)
    # An unstable point has no steady rate (stick-slip): unbounded in the linear model.
    unstable = [r for axis in summary.axes for r in axis.unstable]
    worst = math.inf if unstable else summary.worst_ppm
    rate_model = (
        f"Eq. 5-9 closed form of the linearized Diagram, worst over {len(rates)} rates x 3 axes"
        + (" (tuned loop)" if rate_design is not design else " (design's loop)")
        + (
            f"; the loop is unstable (stick-slip) at {len(unstable)} points up to {max(unstable) / units.DEG:.3g} deg/s"
            if unstable
            else ""
        )
    )
    rings = design.signal_transmission.type.replace("_", " ")
    bearing_name = f"{design.bearing.type} bearing"
    return _lines(
        ref,
        [
            (
                "pointing accuracy",
                "pointing_accuracy_arcsec",
                pointing / A,
                "arcsec",
                "<=",
                f"Eq. 1-4 certified worst case: {design.sensor.type} residual, {bearing_name} wobble and orthogonality",
            ),
            ("rate stability over 1 deg, all axes", "rate_stability_ppm", worst, "ppm", "<=", rate_model),
            (
                "rate range (upper end)",
                ("rate_range_dps", 1),
                min(design.rate_test.rate_max, ring.max_rate) / units.DEG,
                "deg/s",
                ">=",
                f"sweep upper end and the {rings}' speed limit",
            ),
            (
                "rate range (lower end)",
                ("rate_range_dps", 0),
                design.rate_test.rate_min / units.DEG,
                "deg/s",
                "<=",
                "sweep lower end (the rate line above covers it)",
            ),
        ],
    )


def _gimbal_lines(design: Design, ref: dict) -> list[ComplianceLine]:
    """Gimbal system: deflection (Table 5's finite-element input), wobble, orthogonality."""
    bearing = getattr(design.bearing, design.bearing.type)
    name = f"{design.bearing.type} bearing"
    material = design.structure.gimbal_material
    return _lines(
        ref,
        [
            (
                "gimbal deflection",
                "gimbal_deflection_arcsec",
                design.material.gravity_unbalance_rotation / A,
                "arcsec",
                "<=",
                f"Table 5 finite-element input ({material}, 1 in-lb unbalance)",
            ),
            ("axis wobble", "axis_wobble_arcsec", max(bearing.wobble) / A, "arcsec", "<=", f"{name} (Table 6)"),
            (
                "axes orthogonality",
                "axes_orthogonality_arcsec",
                max(bearing.orthogonality) / A,
                "arcsec",
                "<=",
                f"{name} (Table 6)",
            ),
        ],
    )


def _encoder_lines(design: Design, sensor_peak: float, ref: dict) -> list[ComplianceLine]:
    """Encoding system: position accuracy (the sensor's residual), noise, resolution."""
    noise, resolution = sensor_noise_and_resolution(design)
    kind = design.sensor.type
    return _lines(
        ref,
        [
            (
                "encoder position accuracy",
                "encoder_accuracy_arcsec",
                sensor_peak / A,
                "arcsec",
                "<=",
                f"{kind} model, peak over 2^18 angles (Eq. 10)",
            ),
            (
                "encoder broadband noise",
                "encoder_noise_arcsec_rms",
                noise / A,
                "arcsec rms",
                "<=",
                f"{kind} noise (drive and thermal, or heads averaged)",
            ),
            ("encoder resolution", "encoder_resolution_arcsec", resolution / A, "arcsec", "<=", f"{kind} output word"),
        ],
    )


def _actuator_lines(design: Design, own: RateAnalyzer, analyzer: RateAnalyzer, ref: dict) -> list[ComplianceLine]:
    """Actuator system: the peak torque the loop needs, the ripple on the largest steady
    command, the drive's broadband noise."""
    try:
        needed = max(peak_torque(own, axis, design.tuning.max_acceleration[axis]) for axis in range(3))
    except MarginalModeError:  # the linear loop has no steady low rate to accelerate from
        needed = math.inf
    # The drive's ripple is a fraction of the command; the largest steady command in a rate test
    # holds the whole gravity unbalance (feedforward included) and the joint drag.
    model = own.model
    steady = max(
        analyzer.unbalance_amplitude(i) + abs(steady_joint_friction(model.axes[i], design.rate_test.rate_max))
        for i in range(3)
    )
    motor = getattr(design.motor.types, design.motor.type)
    ripple = motor.ripple * steady + motor.cogging * steady
    return _lines(
        ref,
        [
            (
                "actuator peak torque",
                "actuator_peak_torque_ftlb",
                needed / units.FT_LB,
                "ft-lb",
                "<=",
                "torque needed at tuning.max_acceleration on the linearized loop plus the holding torque",
            ),
            (
                "actuator torque ripple",
                "actuator_ripple_ftlb",
                ripple / units.FT_LB,
                "ft-lb peak",
                "<=",
                f"Table 8 ripple and cogging of {design.motor.type} on the largest steady command",
            ),
            (
                "actuator broadband noise",
                "actuator_noise_ftlb_rms",
                design.motor.noise / units.FT_LB,
                "ft-lb rms",
                "<=",
                "drive electronics (motor section)",
            ),
        ],
    )


def _control_lines(design: Design, ref: dict) -> list[ComplianceLine]:
    """Control system: position and rate mode resolution and command noise."""
    servo = design.servo
    quantizer = "command quantizer (servo section)"
    register = f"quantization of the {servo.rate_command_bits}-bit rate register (LSB/sqrt 12)"
    return _lines(
        ref,
        [
            (
                "position mode resolution",
                "position_resolution_deg",
                servo.position_resolution / units.DEG,
                "deg",
                "<=",
                quantizer,
            ),
            (
                "position mode command noise",
                "position_command_noise_arcsec_rms",
                design.rate_budget.phi1 / A,
                "arcsec rms",
                "<=",
                "command noise phi1 (Table 4)",
            ),
            (
                "rate mode resolution",
                "rate_resolution_dps",
                servo.rate_resolution / units.DEG,
                "deg/s",
                "<=",
                quantizer,
            ),
            (
                "rate mode command noise",
                "rate_command_noise_dps_rms",
                rate_command_lsb(design) / math.sqrt(12.0) / units.DEG,
                "deg/s rms",
                "<=",
                register,
            ),
        ],
    )


def _package_lines(design: Design, ref: dict) -> list[ComplianceLine]:
    """Test package: mass, cube (and the inner gimbal's hole), electrical lines."""
    s = design.structure
    return _lines(
        ref,
        [
            (
                "test package mass",
                "test_package_mass_lb",
                s.test_package_mass / units.LB,
                "lb",
                ">=",
                "structure section (the SDF's package)",
            ),
            (
                "test package cube",
                "test_package_cube_in",
                min(s.test_package_cube, s.inner_hole) / units.INCH,
                "in",
                ">=",
                "package cube and the inner gimbal's square hole",
            ),
            (
                "electrical lines",
                "electrical_lines",
                float(design.signal_transmission.lines),
                "lines",
                ">=",
                "signal transmission section",
            ),
        ],
    )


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
        formats={"required": "requirement", "predicted": "against:required", "margin": "margin:required"},
    )
