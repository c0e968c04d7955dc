"""Compliance of a design against the required performance of Table 10 (the model side; the
report's table is :func:`ttdesign.report.compliance.compliance_table`).

Every line of Table 10 gets the required value, ttdesign's prediction for the design, the
margin, pass or fail, and the model that produced the prediction. Predictions come from the
component models (the bearing's wobble and orthogonality, the calibrated sensor's residual,
the motor type's ripple less what its compensation removes), from the closed-form rate
stability of the linearized Diagram, and for the gimbal deflection from Table 5's
finite-element numbers carried in the design file, scaled by the structural model to the
design's skin thickness (:func:`ttdesign.models.structure.gimbal_deflection`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable

from ttdesign.analysis.linearize import MarginalModeError
from ttdesign.analysis.performance import rate_summary, sensor_noise_and_resolution
from ttdesign.analysis.performance import sensor_peak_error as sensor_error
from ttdesign.analysis.pointing import WorstCase, worst_case_with
from ttdesign.analysis.rate_stability import RateAnalyzer, sweep_rates
from ttdesign.analysis.torque_demand import peak_torque
from ttdesign.design import Design, units
from ttdesign.design.paper import reference
from ttdesign.models.diagram import steady_joint_friction
from ttdesign.models.kinematics import ErrorSet
from ttdesign.models.params import rate_command_lsb, table_model, unbalance_phasor
from ttdesign.models.structure import gimbal_deflection

__all__ = ["ComplianceLine", "component_errors", "compliance", "loop_lines", "pointing_worst_case", "static_lines"]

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
    """Every Table 10 line for ``design``, in Table 10's order. ``rate_design`` (default
    ``design``): the design whose servo and estimator the rate-stability line uses (the report
    passes the tuned one)."""
    static = {ln.line: ln for ln in static_lines(design)}
    loop = {ln.line: ln for ln in loop_lines(design, rate_design)}
    return [static.get(name) or loop[name] for name in LINES]


#: The Table 10 lines, in the table's order.
LINES = (
    "pointing accuracy",
    "rate stability over 1 deg, all axes",
    "rate range (upper end)",
    "rate range (lower end)",
    "gimbal deflection",
    "axis wobble",
    "axes orthogonality",
    "encoder position accuracy",
    "encoder broadband noise",
    "encoder resolution",
    "actuator peak torque",
    "actuator torque ripple",
    "actuator broadband noise",
    "position mode resolution",
    "position mode command noise",
    "rate mode resolution",
    "rate mode command noise",
    "test package mass",
    "test package cube",
    "electrical lines",
)
#: The lines that need the closed loop (the rest follow from the components alone).
LOOP_LINES = ("rate stability over 1 deg, all axes", "actuator peak torque")


def static_lines(design: Design, only: Iterable[str] | None = None) -> list[ComplianceLine]:
    """The Table 10 lines that follow from the components alone (no loop): everything but
    :data:`LOOP_LINES`; fast (the certified pointing worst case is the slowest, ~0.1 s).
    ``only``: just the groups holding these lines (the synthesis asks for one at a time)."""
    wanted = set(LINES) if only is None else set(only)
    ref = reference()["table10"]
    out: list[ComplianceLine] = []
    sensor_peak = None
    for names, group in _STATIC_GROUPS:
        if wanted.isdisjoint(names):
            continue
        if group in (_overall_lines, _encoder_lines):
            sensor_peak = sensor_error(design) if sensor_peak is None else sensor_peak
            out += group(design, sensor_peak, ref)
        else:
            out += group(design, ref)
    return [ln for ln in out if ln.line in wanted]


def loop_lines(design: Design, rate_design: Design | None = None) -> list[ComplianceLine]:
    """The :data:`LOOP_LINES`: rate stability over 1 deg (closed form, every sweep rate and
    axis, for ``rate_design``'s loop) and the peak torque (``design``'s own loop)."""
    ref = reference()["table10"]
    rate_design = design if rate_design is None else rate_design
    analyzer = RateAnalyzer(rate_design)
    own = analyzer if rate_design is design else RateAnalyzer(design)
    return [_rate_line(design, rate_design, analyzer, ref), _peak_torque_line(design, own, ref)]


def component_errors(design: Design, sensor_peak: float | None = None) -> ErrorSet:
    """The peak pointing errors (rad) the components give: the calibrated sensor's residual as
    the encoder error, the bearing's wobble and orthogonality."""
    bearing = getattr(design.bearing, design.bearing.type)
    peak = sensor_error(design) if sensor_peak is None else sensor_peak
    return ErrorSet((peak,) * 3, tuple(bearing.orthogonality), tuple(bearing.wobble))


def pointing_worst_case(design: Design, sensor_peak: float | None = None) -> tuple[WorstCase, ErrorSet]:
    """The certified worst case (Eq. 1-4) of the component errors, and those errors: the
    pointing line, its worst-case gimbal angles and each error's share (rad)."""
    errors = component_errors(design, sensor_peak)
    return worst_case_with(design, errors), errors


def _lines(ref: dict, rows) -> list[ComplianceLine]:
    """ComplianceLines from ``(line, Table 10 key or (key, index), predicted, unit, sense,
    model)`` rows; the required value is read from the paper's Table 10."""
    out = []
    for line, key, predicted, unit, sense, model in rows:
        required = ref[key[0]][key[1]] if isinstance(key, tuple) else ref[key]
        out.append(ComplianceLine(line, required, predicted, unit, sense, model))
    return out


def _overall_lines(design: Design, sensor_peak: float, ref: dict) -> list[ComplianceLine]:
    """Overall performance without the loop: pointing (Eq. 1-4 of the component values) and
    the two ends of the rate range."""
    ring = getattr(design.signal_transmission, design.signal_transmission.type)
    pointing = pointing_worst_case(design, sensor_peak)[0].value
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
                "sweep lower end (the rate line covers it)",
            ),
        ],
    )


def _rate_line(design: Design, rate_design: Design, analyzer: RateAnalyzer, ref: dict) -> ComplianceLine:
    """Rate stability over 1 deg: the closed form at every sweep rate and axis."""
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
    return _lines(ref, [("rate stability over 1 deg, all axes", "rate_stability_ppm", worst, "ppm", "<=", rate_model)])[
        0
    ]


def _gimbal_lines(design: Design, ref: dict) -> list[ComplianceLine]:
    """Gimbal system: deflection (Table 5's finite-element values, scaled by the structural
    model to the design's skin and unbalance), wobble, orthogonality."""
    bearing = getattr(design.bearing, design.bearing.type)
    name = f"{design.bearing.type} bearing"
    s = design.structure
    material = s.gimbal_material
    deflection = gimbal_deflection(design)
    deflection_model = f"Table 5 finite-element input ({material}, 1 in-lb unbalance)"
    if deflection.thickness_factor != 1.0 or deflection.gravity_unbalance != design.material.gravity_unbalance_rotation:
        reference_skin = s.deflection_reference_thickness / units.INCH
        deflection_model = (
            f"Table 5 finite-element value ({material}, 1 in-lb at a {reference_skin:g} in skin) scaled to a"
            f" {s.skin_thickness / units.INCH:g} in skin by the shells' bending compliance"
            f" (x {deflection.thickness_factor:.4g}) and to {s.test_package_unbalance / units.IN_LB:g} in-lb"
        )
    return _lines(
        ref,
        [
            (
                "gimbal deflection",
                "gimbal_deflection_arcsec",
                deflection.gravity_unbalance / A,
                "arcsec",
                "<=",
                deflection_model,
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
    accuracy_model = f"{kind} model, peak over 2^18 angles (Eq. 10)"
    ind = design.sensor.inductosyn
    if kind == "inductosyn" and ind.calibrated and ind.calibration_points:
        accuracy_model += f"; drift and the fit of a {ind.calibration_points}-point divided-circle calibration"
    elif kind == "optical_encoder":
        heads = design.sensor.optical_encoder.heads
        accuracy_model = f"optical encoder model: sum of the track harmonics {heads} heads averaged leave (peak bound)"
    return _lines(
        ref,
        [
            (
                "encoder position accuracy",
                "encoder_accuracy_arcsec",
                sensor_peak / A,
                "arcsec",
                "<=",
                accuracy_model,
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


def _peak_torque_line(design: Design, own: RateAnalyzer, ref: dict) -> ComplianceLine:
    """The peak torque the design's own loop needs at the largest commanded accelerations."""
    try:
        needed = max(peak_torque(own, axis, design.tuning.max_acceleration[axis]) for axis in range(3))
    except MarginalModeError:  # the linear loop has no steady low rate to accelerate from
        needed = math.inf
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
            )
        ],
    )[0]


def _actuator_lines(design: Design, ref: dict) -> list[ComplianceLine]:
    """Actuator system without the loop: the ripple on the largest steady command, the drive's
    broadband noise."""
    # The drive's ripple is a fraction of the command; the largest steady command in a rate test
    # holds the whole gravity unbalance (feedforward included) and the joint drag.
    model = table_model(design)
    steady = max(
        abs(unbalance_phasor(model, i)) + abs(steady_joint_friction(model.axes[i], design.rate_test.rate_max))
        for i in range(3)
    )
    motor = getattr(design.motor.types, design.motor.type)
    residual = design.motor.ripple_compensation_residual
    ripple = residual * (motor.ripple * steady + motor.cogging * steady)
    ripple_model = f"Table 8 ripple and cogging of {design.motor.type} on the largest steady command"
    if residual != 1.0:
        ripple_model += f", {residual:g} of it left by the compensation table"
    return _lines(
        ref,
        [
            (
                "actuator torque ripple",
                "actuator_ripple_ftlb",
                ripple / units.FT_LB,
                "ft-lb peak",
                "<=",
                ripple_model,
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


#: The static lines by the function that predicts them, in Table 10's order.
_STATIC_GROUPS = (
    (("pointing accuracy", "rate range (upper end)", "rate range (lower end)"), _overall_lines),
    (("gimbal deflection", "axis wobble", "axes orthogonality"), _gimbal_lines),
    (("encoder position accuracy", "encoder broadband noise", "encoder resolution"), _encoder_lines),
    (("actuator torque ripple", "actuator broadband noise"), _actuator_lines),
    (
        ("position mode resolution", "position mode command noise", "rate mode resolution", "rate mode command noise"),
        _control_lines,
    ),
    (("test package mass", "test package cube", "electrical lines"), _package_lines),
)
