"""Table 10, the required system performance, as data: one :class:`Requirement` per line.

Each record names its line and Table 10 group, the paper's required value and unit (the
project's copy of the table, :mod:`ttdesign.design.paper`), the sense of the comparison, and:

- its **prediction**: what the models say this design does (the component models: the bearing's
  wobble, the calibrated sensor's residual, the motor type's ripple, the closed form of the
  linearized Diagram with the component models' disturbances, ...);
- its **budget**: what the error budget allocates to it (Table 4's items where one stands
  behind the line, Table 10's subsystem tolerances through Eq. 4 for the pointing, the Table 4
  budgets through the design's loop for the rate stability, else the line's own tolerance);
- the design **keys** that set the prediction, and the continuous **knobs** a fix may move.

The compliance table, the summary, ``ttdesign check``, the fixes and the synthesis all read
these records: a line is added here and nowhere else. Everything is evaluated for one design
state: the design as given, its loop included (the report and ``check`` pass the tuned one).
Units: the records' edge units (arcsec, ppm, ft-lb, deg/s), as Table 10 writes them.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Iterable, Sequence
from typing import Any

from ttdesign.analysis.linearize import MarginalModeError
from ttdesign.analysis.performance import RateSummary, rate_summary, sensor_noise_and_resolution
from ttdesign.analysis.performance import sensor_peak_error as sensor_error
from ttdesign.analysis.pointing import WorstCase, worst_case, worst_case_with
from ttdesign.analysis.rate_stability import RateAnalyzer, sweep_rates
from ttdesign.analysis.torque_demand import peak_torque
from ttdesign.design import Design, design_to_dict, load_design, units
from ttdesign.design.paper import reference
from ttdesign.design.schema import file_value
from ttdesign.models.diagram import steady_joint_friction
from ttdesign.models.kinematics import ErrorSet, convention
from ttdesign.models.params import drive_params, rate_command_lsb, table_model, unbalance_phasor
from ttdesign.models.structure import gimbal_deflection
from ttdesign.models.variants import (
    BearingKind,
    MotorKind,
    RingKind,
    SensorKind,
    bearing_kind,
    kinds,
    ring_kind,
    sensor_kind,
)

__all__ = [
    "AT_LIMIT",
    "BUDGET_VIEW",
    "POINTING_LINE",
    "PREDICTION_VIEW",
    "RATE_LINE",
    "REQUIREMENTS",
    "Assessment",
    "ComplianceLine",
    "Evaluator",
    "Knob",
    "Requirement",
    "component_errors",
    "in_view",
    "compliance",
    "loop_lines",
    "pointing_worst_case",
    "requirement",
    "sources",
    "static_lines",
]

A = units.ARCSEC
#: The disturbances a prediction uses (the component models) and those a budget uses (Table 4).
PREDICTION_VIEW = "components"
BUDGET_VIEW = "budget"
#: A line that passes with a margin below this fraction of its requirement passes at its limit
#: (it is marked: nothing is left for what the models leave out).
AT_LIMIT = 0.01


@dataclasses.dataclass(frozen=True)
class Knob:
    """A continuous design key a fix may move: ``key`` (dotted file key; a per-axis list is
    capped on every axis), which direction helps (``better``: ``"lower"`` or ``"higher"``),
    and the end of the search in that direction (file units; the value reached there is the
    best the knob can do)."""

    key: str
    better: str
    limit: float


@dataclasses.dataclass(frozen=True)
class Assessment:
    """What a record finds for a design: the prediction and how it was made, and the budget
    (None: the line's own tolerance is its allocation) and where it comes from."""

    predicted: float
    model: str
    budget: float | None = None
    budget_model: str = ""


@dataclasses.dataclass(frozen=True)
class ComplianceLine:
    """One Table 10 line for one design state. ``sense`` is ``"<="`` (predicted at most the
    requirement) or ``">="``; ``required``, ``predicted`` and ``budget`` are in ``unit`` (the
    table's edge unit). ``sources``: each input with where its value comes from (paper, model,
    assumption, design file)."""

    line: str
    required: float
    predicted: float
    unit: str
    sense: str
    model: str
    budget: float | None = None
    budget_model: str = ""
    group: str = ""
    sources: tuple[str, ...] = ()

    @property
    def margin(self) -> float:
        """Required minus predicted for ``<=``, predicted minus required for ``>=`` (``unit``)."""
        return self.required - self.predicted if self.sense == "<=" else self.predicted - self.required

    @property
    def passed(self) -> bool:
        return bool(self.margin >= -1e-12 * max(abs(self.required), 1e-300))

    @property
    def at_limit(self) -> bool:
        """Passes with less than :data:`AT_LIMIT` of the requirement to spare."""
        return self.passed and self.margin < AT_LIMIT * abs(self.required)

    @property
    def verdict(self) -> str:
        """``pass``, ``pass (at limit)`` or ``FAIL``."""
        return "FAIL" if not self.passed else "pass (at limit)" if self.at_limit else "pass"


def _none(design: Design) -> tuple:
    return ()


@dataclasses.dataclass(frozen=True)
class Requirement:
    """One line of Table 10 (see the module docstring). ``key``: its entry in the paper's
    Table 10 (``(key, index)`` for one end of a range); ``loop``: the line needs the closed
    loop; ``modelled``: a model of the hardware predicts it (the synthesis's margin applies),
    else it restates the specification (resolutions, command noises, range, package)."""

    name: str
    key: str | tuple[str, int]
    unit: str
    sense: str
    group: str
    assess: Callable[[Evaluator], Assessment]
    keys: Callable[[Design], tuple[str, ...]]
    knobs: Callable[[Design], tuple[Knob, ...]] = _none
    loop: bool = False
    modelled: bool = False

    @property
    def required(self) -> float:
        table = reference()["table10"]
        return float(table[self.key[0]][self.key[1]] if isinstance(self.key, tuple) else table[self.key])

    def evaluate(self, evaluator: Evaluator) -> ComplianceLine:
        found = self.assess(evaluator)
        design = evaluator.design
        return ComplianceLine(
            self.name,
            self.required,
            found.predicted,
            self.unit,
            self.sense,
            found.model,
            found.budget,
            found.budget_model,
            self.group,
            sources(design, self.keys(design)),
        )


class Evaluator:
    """What the lines of one design state share, computed once when first asked for: the
    sensor's peak residual, the pointing worst case, the rate analyzers of the prediction and
    the budget view, and the rate summaries over the sweep."""

    def __init__(self, design: Design, plants_of: Evaluator | None = None):
        """``plants_of``: the evaluator of a design that differs from ``design`` only in what
        the disturbances are (:func:`~ttdesign.analysis.rate_stability.sources_only`): its
        linearized plants serve this one too."""
        self.design = design
        self._plants_of = plants_of

    @functools.cached_property
    def sensor_peak(self) -> float:
        return sensor_error(self.design)

    @functools.cached_property
    def pointing(self) -> tuple[WorstCase, ErrorSet]:
        return pointing_worst_case(self.design, self.sensor_peak)

    @functools.cache  # noqa: B019 (one evaluator per design state, short-lived)
    def analyzer(self, view: str) -> RateAnalyzer:
        """The closed form of the design's loop with the disturbances of ``view``; the views
        share one linearization (the view changes the sources only)."""
        base = self._plants_of.analyzer(view) if self._plants_of is not None else None
        if base is None and view != PREDICTION_VIEW:
            base = self.analyzer(PREDICTION_VIEW)
        return RateAnalyzer(in_view(self.design, view), plants_of=base)

    @functools.cache  # noqa: B019
    def rates(self, view: str) -> RateSummary:
        """The worst 1-deg rate stability of each axis over the sweep, in ``view``."""
        design = in_view(self.design, view)
        return rate_summary(design, sweep_rates(design), self.analyzer(view))


def in_view(design: Design, view: str) -> Design:
    """``design`` with the disturbances of ``view`` (``components`` or ``budget``)."""
    if design.simulation.disturbances == view:
        return design
    return dataclasses.replace(design, simulation=dataclasses.replace(design.simulation, disturbances=view))


# -- where each input's value comes from ---------------------------------------------------------

#: The origin of the built-in default design's values the lines read (a value the design file
#: changed is the design file's). Prefixes of dotted keys, the longest that matches wins.
PROVENANCE = {
    "bearing.type": "paper, Table 9",
    "sensor.type": "paper, Table 9",
    "materials.cfrp.": "paper, Table 5 (finite-element input)",
    "materials.aluminum.": "paper, Table 5 (finite-element input)",
    "structure.gimbal_material": "paper, Table 9",
    "structure.skin_thickness_in": "assumption (the paper gives no skin)",
    "structure.test_package_unbalance_inlb": "paper (counterbalanced to 1 in-lb)",
    "structure.": "paper (test package and gimbal dimensions)",
    "motor.type": "paper, Table 9",
    "motor.noise_ftlb_rms": "assumption (within Table 10's 5e-5)",
    "motor.ripple_compensation_residual": "assumption (no compensation)",
    "motor.peak_torque_ftlb": "paper, Table 10",
    "servo.unbalance_compensation_fraction": "assumption",
    "servo.rate_command_word_bits": "assumption",
    "servo.": "paper, Table 10",
    "rate_budget.": "paper, Table 4",
    "rate_test.": "paper, Table 10",
    "signal_transmission.": "paper (roll rings, 100 lines, 100 rpm)",
    "tuning.max_acceleration_dps2": "assumption",
}


def provenance() -> dict[str, str]:
    """:data:`PROVENANCE` with every registered kind's own (its keys' origins, by prefix)."""
    out = dict(PROVENANCE)
    for base in (SensorKind, BearingKind, MotorKind, RingKind):
        for kind in kinds(base):
            out.update((kind.key(k) if k else kind.prefix, text) for k, text in kind.provenance.items())
    return out


@functools.cache
def _default_data() -> dict[str, Any]:
    return design_to_dict(load_design())


def _value(data: Any, key: str) -> Any:
    for part in key.split("."):
        if not isinstance(data, dict) or part not in data:
            return None
        data = data[part]
    return data


def _shown(value: Any) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(_shown(v) for v in value) + "]"
    return f"{value:g}" if isinstance(value, float) else str(value)


def sources(design: Design, keys: Iterable[str]) -> tuple[str, ...]:
    """``key = value (origin)`` for each of ``keys``: ``design file`` where the design changed
    the built-in default's value, else the default's origin (:data:`PROVENANCE`)."""
    default = _default_data()
    origins = provenance()
    out = []
    for key in keys:
        try:
            value = file_value(design, key)  # this key alone (a report section's reads stay exact)
        except KeyError:  # no such key in this design (a kind whose section it does not have)
            continue
        if isinstance(value, tuple):
            value = list(value)
        if value != _value(default, key):
            origin = "design file"
        else:
            prefixes = [p for p in origins if key == p or (p.endswith(".") and key.startswith(p))]
            origin = origins[max(prefixes, key=len)] if prefixes else "model default"
        out.append(f"{key} = {_shown(value)} ({origin})")
    return tuple(out)


# -- the records' evaluators ----------------------------------------------------------------------


def component_errors(design: Design, sensor_peak: float | None = None) -> ErrorSet:
    """The peak pointing errors (rad) the components give: the calibrated sensor's residual as
    the encoder error, the bearing's wobble and orthogonality."""
    bearing = bearing_kind(design)
    peak = sensor_error(design) if sensor_peak is None else sensor_peak
    return ErrorSet((peak,) * 3, bearing.orthogonality(design), bearing.wobble(design))


def pointing_worst_case(design: Design, sensor_peak: float | None = None) -> tuple[WorstCase, ErrorSet]:
    """The certified worst case (Eq. 1-4) of the component errors, and those errors: the
    pointing line, its worst-case gimbal angles and each error's share (rad)."""
    errors = component_errors(design, sensor_peak)
    return worst_case_with(design, errors), errors


@functools.cache
def _budget_pointing(orthogonality: str, wobble: str, gap: float) -> float:
    """Eq. 4's worst case of Table 10's own subsystem tolerances (wobble, orthogonality and
    encoder accuracy on every axis) under the design's conventions and certificate gap, arcsec:
    what the paper's allocations add up to."""
    t = reference()["table10"]
    encoder, orthogonality_errors, wobble_errors = (
        (t[key] * A,) * 3 for key in ("encoder_accuracy_arcsec", "axes_orthogonality_arcsec", "axis_wobble_arcsec")
    )
    conv = convention(orthogonality, wobble)
    return worst_case(ErrorSet(encoder, orthogonality_errors, wobble_errors), conv, gap=gap).value / A


def _pointing(ev: Evaluator) -> Assessment:
    design = ev.design
    bearing = f"{design.bearing.type} bearing"
    return Assessment(
        ev.pointing[0].value / A,
        f"Eq. 1-4 certified worst case: {design.sensor.type} residual, {bearing} wobble and orthogonality",
        _budget_pointing(
            design.pointing.orthogonality_convention, design.pointing.wobble_convention, design.pointing.certificate_gap
        ),
        "Table 10's wobble, orthogonality and encoder accuracy (0.02 arcsec each, every axis) through Eq. 4",
    )


def _rate_text(summary: RateSummary, rates: int) -> tuple[float, str]:
    unstable = [r for axis in summary.axes for r in axis.unstable]
    worst = math.inf if unstable else summary.worst_ppm
    text = f"worst over {rates} rates x 3 axes"
    if unstable:
        text += (
            f"; the loop is unstable (stick-slip) at {len(unstable)} points up to {max(unstable) / units.DEG:.3g} deg/s"
        )
    return worst, text


def _rate(ev: Evaluator) -> Assessment:
    count = len(sweep_rates(ev.design))
    predicted, text = _rate_text(ev.rates(PREDICTION_VIEW), count)
    budget, budget_text = _rate_text(ev.rates(BUDGET_VIEW), count)
    return Assessment(
        predicted,
        f"Eq. 5-9 closed form of the linearized Diagram with the component models' disturbances, {text}",
        budget,
        f"the Table 4 budgets through the same loop, {budget_text}",
    )


def _rate_range_upper(ev: Evaluator) -> Assessment:
    design = ev.design
    ring = design.signal_transmission.selected
    top = min(design.rate_test.rate_max, ring.max_rate) / units.DEG
    return Assessment(top, f"sweep upper end and the {ring_kind(design).label}' speed limit")


def _rate_range_lower(ev: Evaluator) -> Assessment:
    return Assessment(ev.design.rate_test.rate_min / units.DEG, "sweep lower end (the rate line covers it)")


def _deflection(ev: Evaluator) -> Assessment:
    design = ev.design
    s = design.structure
    material = s.gimbal_material
    deflection = gimbal_deflection(design)
    model = f"Table 5 finite-element input ({material}, 1 in-lb unbalance)"
    if deflection.thickness_factor != 1.0 or deflection.gravity_unbalance != design.material.gravity_unbalance_rotation:
        reference_skin = s.deflection_reference_thickness / units.INCH
        model = (
            f"Table 5 finite-element value ({material}, 1 in-lb at a {reference_skin:g} in skin) scaled to a"
            f" {s.skin_thickness / units.INCH:g} in skin by the shells' bending compliance"
            f" (x {deflection.thickness_factor:.4g}) and to {s.test_package_unbalance / units.IN_LB:g} in-lb"
        )
    return Assessment(deflection.gravity_unbalance / A, model)


def _bearing(attr: str) -> Callable[[Evaluator], Assessment]:
    def assess(ev: Evaluator) -> Assessment:
        design = ev.design
        kind = bearing_kind(design)
        return Assessment(max(getattr(kind, attr)(design)) / A, f"{kind.label} (Table 6)")

    return assess


def _encoder_accuracy(ev: Evaluator) -> Assessment:
    design = ev.design
    model = sensor_kind(design).accuracy_model(design)
    budget = design.rate_budget
    harmonics = (budget.A0 + budget.A1 + budget.A2 + budget.C1 + budget.C2 + budget.C3) / A
    return Assessment(
        ev.sensor_peak / A,
        model,
        harmonics,
        "Table 4's sensor harmonics A0, A1, A2, C1-C3 together, at their peaks in phase",
    )


def _encoder_noise(ev: Evaluator) -> Assessment:
    noise, _ = sensor_noise_and_resolution(ev.design)
    kind = ev.design.sensor.type
    return Assessment(
        noise / A,
        f"{kind} noise (drive and thermal, or heads averaged)",
        ev.design.rate_budget.phi3 / A,
        "Table 4's broadband sensor noise phi3",
    )


def _encoder_resolution(ev: Evaluator) -> Assessment:
    _, resolution = sensor_noise_and_resolution(ev.design)
    return Assessment(resolution / A, f"{ev.design.sensor.type} output word")


def _peak_torque(ev: Evaluator) -> Assessment:
    design = ev.design
    own = ev.analyzer(PREDICTION_VIEW)
    try:
        needed = max(peak_torque(own, axis, design.tuning.max_acceleration[axis]) for axis in range(3))
    except MarginalModeError:  # the linear loop has no steady low rate to accelerate from
        needed = math.inf
    return Assessment(
        needed / units.FT_LB, "torque needed at tuning.max_acceleration on the linearized loop plus the holding torque"
    )


def _ripple(ev: Evaluator) -> Assessment:
    design = ev.design
    # The drive's ripple is a fraction of the command; the largest steady command in a rate test
    # holds the whole gravity unbalance (feedforward included) and the joint drag.
    model = table_model(design)
    steady = max(
        abs(unbalance_phasor(model, i)) + abs(steady_joint_friction(model.axes[i], design.rate_test.rate_max))
        for i in range(3)
    )
    residual = design.motor.ripple_compensation_residual
    ripple = drive_params(design).peak_ripple(steady)  # the drive's own model (the components view)
    text = f"Table 8 ripple and cogging of {design.motor.type} on the largest steady command"
    if residual != 1.0:
        text += f", {residual:g} of it left by the compensation table"
    return Assessment(ripple / units.FT_LB, text, design.rate_budget.B / units.FT_LB, "Table 4's peak torque ripple B")


def _torque_noise(ev: Evaluator) -> Assessment:
    design = ev.design
    return Assessment(
        design.motor.noise / units.FT_LB,
        "drive electronics (motor section)",
        design.rate_budget.phi2 / units.FT_LB,
        "Table 4's broadband torque noise phi2",
    )


def _position_resolution(ev: Evaluator) -> Assessment:
    return Assessment(ev.design.servo.position_resolution / units.DEG, "command quantizer (servo section)")


def _position_noise(ev: Evaluator) -> Assessment:
    phi1 = ev.design.rate_budget.phi1 / A
    return Assessment(phi1, "command noise phi1 (Table 4)", phi1, "Table 4's broadband command noise phi1")


def _rate_resolution(ev: Evaluator) -> Assessment:
    return Assessment(ev.design.servo.rate_resolution / units.DEG, "command quantizer (servo section)")


def _rate_noise(ev: Evaluator) -> Assessment:
    design = ev.design
    register = f"quantization of the {design.servo.rate_command_bits}-bit rate register (LSB/sqrt 12)"
    return Assessment(rate_command_lsb(design) / math.sqrt(12.0) / units.DEG, register)


def _package_mass(ev: Evaluator) -> Assessment:
    return Assessment(ev.design.structure.test_package_mass / units.LB, "structure section (the SDF's package)")


def _package_cube(ev: Evaluator) -> Assessment:
    s = ev.design.structure
    return Assessment(
        min(s.test_package_cube, s.inner_hole) / units.INCH, "package cube and the inner gimbal's square hole"
    )


def _lines(ev: Evaluator) -> Assessment:
    return Assessment(float(ev.design.signal_transmission.lines), "signal transmission section")


# -- the keys each line reads, and the knobs a fix may move ---------------------------------------


def _sensor_keys(design: Design) -> tuple[str, ...]:
    kind = sensor_kind(design)
    return tuple(map(kind.key, kind.accuracy_keys))


def _noise_keys(design: Design) -> tuple[str, ...]:
    kind = sensor_kind(design)
    return tuple(map(kind.key, kind.noise_keys))


def _noise_knobs(design: Design) -> tuple[Knob, ...]:
    kind = sensor_kind(design)
    return tuple(Knob(kind.key(k.key), k.better, k.limit) for k in kind.noise_knobs)


def _bearing_keys(attr: str) -> Callable[[Design], tuple[str, ...]]:
    return lambda design: (f"bearing.{design.bearing.type}.{attr}",)


def _bearing_knobs(attr: str) -> Callable[[Design], tuple[Knob, ...]]:
    return lambda design: (Knob(f"bearing.{design.bearing.type}.{attr}", "lower", 0.0),)


def _pointing_keys(design: Design) -> tuple[str, ...]:
    return (
        *_bearing_keys("wobble_arcsec")(design),
        *_bearing_keys("orthogonality_arcsec")(design),
        *_sensor_keys(design),
    )


def _pointing_knobs(design: Design) -> tuple[Knob, ...]:
    return (*_bearing_knobs("wobble_arcsec")(design), *_bearing_knobs("orthogonality_arcsec")(design))


def _deflection_keys(design: Design) -> tuple[str, ...]:
    material = design.structure.gimbal_material
    return (
        f"materials.{material}.gravity_1inlb_unbalance_arcsec",
        "structure.skin_thickness_in",
        "structure.test_package_unbalance_inlb",
    )


def _deflection_knobs(design: Design) -> tuple[Knob, ...]:
    return (
        Knob("structure.test_package_unbalance_inlb", "lower", 0.0),
        Knob("structure.skin_thickness_in", "higher", design.cost.skin_thickness.max / units.INCH),
    )


def _rate_keys(design: Design) -> tuple[str, ...]:
    return (
        *_noise_keys(design),
        "motor.noise_ftlb_rms",
        "rate_budget.phi1",
        "structure.test_package_unbalance_inlb",
        "servo.unbalance_compensation_fraction",
        "motor.ripple_compensation_residual",
        f"motor.types.{design.motor.type}.ripple_percent",
        f"motor.types.{design.motor.type}.cogging_percent",
    )


def _rate_knobs(design: Design) -> tuple[Knob, ...]:
    return (
        *_noise_knobs(design),
        Knob("motor.noise_ftlb_rms", "lower", 0.0),
        Knob("rate_budget.phi1", "lower", 0.0),
        Knob("structure.test_package_unbalance_inlb", "lower", 0.0),
        Knob("servo.unbalance_compensation_fraction", "higher", 1.0),
        Knob("motor.ripple_compensation_residual", "lower", 0.0),
    )


def _resolution_keys(design: Design) -> tuple[str, ...]:
    kind = sensor_kind(design)
    return tuple(map(kind.key, kind.resolution_keys))


def _ripple_keys(design: Design) -> tuple[str, ...]:
    return (
        f"motor.types.{design.motor.type}.ripple_percent",
        f"motor.types.{design.motor.type}.cogging_percent",
        "motor.ripple_compensation_residual",
    )


def _keys(*keys: str) -> Callable[[Design], tuple[str, ...]]:
    return lambda design: keys


def _knob(key: str, better: str, limit: float) -> Callable[[Design], tuple[Knob, ...]]:
    return lambda design: (Knob(key, better, limit),)


#: The two headline lines of Table 10, by name (the others are named once, in their records).
POINTING_LINE = "pointing accuracy"
RATE_LINE = "rate stability over 1 deg, all axes"

OVERALL, GIMBAL, ENCODING, ACTUATOR, CONTROL, PACKAGE = (
    "Overall performance",
    "Gimbal system",
    "Encoding system",
    "Actuator system",
    "Control system",
    "Test package",
)

#: The lines of Table 10, in its order (the rate range counts twice: its two ends).
REQUIREMENTS: tuple[Requirement, ...] = (
    Requirement(
        POINTING_LINE, "pointing_accuracy_arcsec", "arcsec", "<=", OVERALL, _pointing, _pointing_keys,
        _pointing_knobs, modelled=True,
    ),
    Requirement(
        RATE_LINE, "rate_stability_ppm", "ppm", "<=", OVERALL, _rate, _rate_keys,
        _rate_knobs, loop=True, modelled=True,
    ),
    Requirement(
        "rate range (upper end)", ("rate_range_dps", 1), "deg/s", ">=", OVERALL, _rate_range_upper,
        lambda d: ("rate_test.rate_max_dps", f"signal_transmission.{d.signal_transmission.type}.max_rpm"),
    ),
    Requirement(
        "rate range (lower end)", ("rate_range_dps", 0), "deg/s", "<=", OVERALL, _rate_range_lower,
        _keys("rate_test.rate_min_dps"), _knob("rate_test.rate_min_dps", "lower", 1e-6),
    ),
    Requirement(
        "gimbal deflection", "gimbal_deflection_arcsec", "arcsec", "<=", GIMBAL, _deflection, _deflection_keys,
        _deflection_knobs, modelled=True,
    ),
    Requirement(
        "axis wobble", "axis_wobble_arcsec", "arcsec", "<=", GIMBAL, _bearing("wobble"),
        _bearing_keys("wobble_arcsec"), _bearing_knobs("wobble_arcsec"), modelled=True,
    ),
    Requirement(
        "axes orthogonality", "axes_orthogonality_arcsec", "arcsec", "<=", GIMBAL, _bearing("orthogonality"),
        _bearing_keys("orthogonality_arcsec"), _bearing_knobs("orthogonality_arcsec"), modelled=True,
    ),
    Requirement(
        "encoder position accuracy", "encoder_accuracy_arcsec", "arcsec", "<=", ENCODING, _encoder_accuracy,
        _sensor_keys, modelled=True,
    ),
    Requirement(
        "encoder broadband noise", "encoder_noise_arcsec_rms", "arcsec rms", "<=", ENCODING, _encoder_noise,
        _noise_keys, _noise_knobs, modelled=True,
    ),
    Requirement(
        "encoder resolution", "encoder_resolution_arcsec", "arcsec", "<=", ENCODING, _encoder_resolution,
        _resolution_keys,
    ),
    Requirement(
        "actuator peak torque", "actuator_peak_torque_ftlb", "ft-lb", "<=", ACTUATOR, _peak_torque,
        _keys("tuning.max_acceleration_dps2"), _knob("tuning.max_acceleration_dps2", "lower", 0.0), loop=True,
        modelled=True,
    ),
    Requirement(
        "actuator torque ripple", "actuator_ripple_ftlb", "ft-lb peak", "<=", ACTUATOR, _ripple, _ripple_keys,
        _knob("motor.ripple_compensation_residual", "lower", 0.0), modelled=True,
    ),
    Requirement(
        "actuator broadband noise", "actuator_noise_ftlb_rms", "ft-lb rms", "<=", ACTUATOR, _torque_noise,
        _keys("motor.noise_ftlb_rms"), _knob("motor.noise_ftlb_rms", "lower", 0.0), modelled=True,
    ),
    Requirement(
        "position mode resolution", "position_resolution_deg", "deg", "<=", CONTROL, _position_resolution,
        _keys("servo.position_resolution_deg"), _knob("servo.position_resolution_deg", "lower", 0.0),
    ),
    Requirement(
        "position mode command noise", "position_command_noise_arcsec_rms", "arcsec rms", "<=", CONTROL,
        _position_noise, _keys("rate_budget.phi1"), _knob("rate_budget.phi1", "lower", 0.0),
    ),
    Requirement(
        "rate mode resolution", "rate_resolution_dps", "deg/s", "<=", CONTROL, _rate_resolution,
        _keys("servo.rate_resolution_dps"), _knob("servo.rate_resolution_dps", "lower", 0.0),
    ),
    Requirement(
        "rate mode command noise", "rate_command_noise_dps_rms", "deg/s rms", "<=", CONTROL, _rate_noise,
        _keys("servo.rate_command_word_bits"),
    ),
    Requirement(
        "test package mass", "test_package_mass_lb", "lb", ">=", PACKAGE, _package_mass,
        _keys("structure.test_package_mass_lb"),
    ),
    Requirement(
        "test package cube", "test_package_cube_in", "in", ">=", PACKAGE, _package_cube,
        _keys("structure.test_package_cube_in", "structure.inner_square_hole_in"),
    ),
    Requirement(
        "electrical lines", "electrical_lines", "lines", ">=", PACKAGE, _lines, _keys("signal_transmission.lines"),
    ),
)  # fmt: skip
_BY_NAME = {r.name: r for r in REQUIREMENTS}


def requirement(name: str) -> Requirement:
    """The record of Table 10 line ``name``."""
    return _BY_NAME[name]


def _evaluate(design: Design, wanted: Sequence[Requirement], evaluator: Evaluator | None) -> list[ComplianceLine]:
    if evaluator is not None and evaluator.design is not design:
        raise ValueError("the evaluator is of another design")
    ev = evaluator or Evaluator(design)
    return [r.evaluate(ev) for r in wanted]


def compliance(design: Design, evaluator: Evaluator | None = None) -> list[ComplianceLine]:
    """Every Table 10 line for the design state ``design`` (its loop as it is), in Table 10's
    order."""
    return _evaluate(design, REQUIREMENTS, evaluator)


def static_lines(design: Design, only: Iterable[str] | None = None) -> list[ComplianceLine]:
    """The lines that follow from the components alone (no loop), fast (the certified pointing
    worst case is the slowest, ~0.1 s); ``only``: just these lines."""
    wanted = None if only is None else set(only)
    return _evaluate(design, [r for r in REQUIREMENTS if not r.loop and (wanted is None or r.name in wanted)], None)


def loop_lines(design: Design) -> list[ComplianceLine]:
    """The lines that need the closed loop (rate stability over 1 deg, the peak torque)."""
    return _evaluate(design, [r for r in REQUIREMENTS if r.loop], None)
