"""The design-file sections of the components that come in kinds: the angle transducer, the
motor, the bearing and the rings (each a tagged union: a registry of its kinds, a ``type``
choosing one, the kinds' own sections beside it). A new kind registers its section here (or
from its own module: :meth:`ttdesign.design.schema.Registry.add`)."""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar

from ttdesign.design.schema import (
    Registry,
    Rule,
    Variants,
    axes,
    choice,
    flag,
    integer,
    quantity,
    rule,
    values,
    variants,
)

__all__ = [
    "AirBearingSection",
    "BEARINGS",
    "BearingSection",
    "InductosynSection",
    "MOTORS",
    "MagneticBearingSection",
    "MotorSection",
    "MotorType",
    "OpticalEncoderSection",
    "RINGS",
    "RingSection",
    "SENSORS",
    "SensorSection",
    "SignalTransmissionSection",
]


@dataclasses.dataclass(frozen=True)
class InductosynSection:
    """Inductosyn angle transducer (Eq. 10), rad."""

    speed: int = integer("speed", 1, 4096, doc="Speed n: electrical cycles of the fine track per revolution.")
    low_harmonics: tuple[float, ...] = values(
        "low_harmonic_amplitudes_arcsec",
        "arcsec",
        16,
        0.0,
        100.0,
        doc="Raw Eq. 10 error at harmonics k = 1..16, arcsec peak (16 values; phases seeded by simulation.seed).",
    )
    speed_harmonics: tuple[float, ...] = values(
        "speed_harmonic_amplitudes_arcsec",
        "arcsec",
        4,
        0.0,
        100.0,
        doc="Raw Eq. 10 error at n, 2n, 3n, 4n cycles/rev, arcsec peak (4 values).",
    )
    drive_noise: float = quantity(
        "drive_noise_arcsec_rms", "arcsec", 0.0, 100.0, doc="Broadband noise of the drive electronics, arcsec rms."
    )
    thermal_noise: float = quantity("thermal_noise_arcsec_rms", "arcsec", 0.0, 100.0, doc="Thermal noise, arcsec rms.")
    resolution: float = quantity(
        "resolution_arcsec", "arcsec", 0.0, 3600.0, doc="Output resolution, arcsec (Table 10: 0.04)."
    )
    calibrated: bool = flag(
        "calibrated", doc="If true the Eq. 10 coefficients are subtracted; what is left is their long-term drift."
    )
    long_term_stability: float = quantity(
        "long_term_stability_arcsec",
        "arcsec",
        0.0,
        100.0,
        doc="Long-term stability of the calibrated coefficients, arcsec.",
    )
    calibration_points: int = integer(
        "calibration_points",
        0,
        10**8,
        doc="Calibrated only: divided-circle points the Eq. 10 fit used; its error (rms sigma sqrt(40/N)) adds"
        " to the drift. 0: an exact fit (drift alone); else more than 8 speed (the 4n harmonic).",
    )
    calibration_reference_noise: float = quantity(
        "calibration_reference_noise_arcsec_rms",
        "arcsec",
        0.0,
        100.0,
        doc="Noise of one divided-circle reference point, arcsec rms (paper: about 0.008).",
    )
    calibration_readings: int = integer(
        "calibration_readings",
        1,
        10**6,
        doc="Inductosyn readings averaged at each calibration point (their noise falls as 1 / sqrt(readings)).",
    )

    __rules__: ClassVar[tuple[Rule, ...]] = (
        rule(
            "calibration_points speed",
            lambda n, speed: n == 0 or n > 8 * speed,
            "calibration_points = 0 or calibration_points > 8 speed (the 4n-cycle harmonic of Eq. 10 resolved)",
        ),
    )


@dataclasses.dataclass(frozen=True)
class OpticalEncoderSection:
    """Absolute optical encoder with multi-head averaging, rad."""

    bits: int = integer("bits", 8, 40, doc="Word length of the absolute encoder, bits.")
    heads: int = integer(
        "heads", 1, 32, doc="Read heads averaged; only reference-track harmonics at multiples of this count survive."
    )
    systematic_error: float = quantity(
        "systematic_error_arcsec_peak",
        "arcsec",
        0.0,
        100.0,
        doc="Peak total systematic error of the reference track, arcsec.",
    )
    systematic_harmonics: int = integer(
        "systematic_harmonics", 1, 4096, doc="Number N of reference-track harmonics k = 1..N."
    )
    harmonic_decay: float = quantity("harmonic_decay", "1", 0.0, 10.0, doc="Harmonic amplitudes fall as k^-decay.")
    head_noise: float = quantity(
        "head_noise_arcsec_rms", "arcsec", 0.0, 100.0, doc="Broadband noise of one read head, arcsec rms."
    )


#: The angle transducers a design may use (Table 7), each with the section of its keys.
SENSORS = Registry("sensor")
SENSORS.add("inductosyn", InductosynSection)
SENSORS.add("optical_encoder", OpticalEncoderSection)


@dataclasses.dataclass(frozen=True)
class SensorSection:
    """Which angle transducer the axes use, and the candidates the design describes (Table 7):
    each under its kind's name (``[sensor.inductosyn]``, ``[sensor.optical_encoder]``)."""

    type: str = choice("type", SENSORS, doc="Angle transducer of every axis (Table 7).")
    variants: Variants = variants(SENSORS)

    @property
    def selected(self) -> Any:
        """The section of the transducer ``type`` names."""
        return self.variants[self.type]


@dataclasses.dataclass(frozen=True)
class MotorType:
    """One of Table 8's ac motors: cogging and ripple as fractions of the command."""

    cogging: float = quantity(
        "cogging_percent", "%", 0.0, 100.0, doc="Cogging torque, percent of the command (Table 8)."
    )
    ripple: float = quantity("ripple_percent", "%", 0.0, 100.0, doc="Torque ripple, percent of the command (Table 8).")


#: Table 8's four motors and drives, each described by a :class:`MotorType`.
MOTORS = Registry("motor.types")
for _name in (
    "synchronous_surface_wound",
    "synchronous_ironless",
    "induction_laminated_copper",
    "induction_ironless_drag_cup",
):
    MOTORS.add(_name, MotorType)


@dataclasses.dataclass(frozen=True)
class MotorSection:
    """Two-phase ac induction motor drive (Fig. 16 text), SI."""

    type: str = choice(
        "type", MOTORS, doc="Table 8 motor of every axis; its cogging and ripple are under [motor.types]."
    )
    peak_torque: float = quantity(
        "peak_torque_ftlb", "ft-lb", 1e-6, 1000.0, doc="Peak torque of the drive, ft-lb; larger commands saturate."
    )
    electrical_time_constant: float = quantity(
        "electrical_time_constant_s", "s", 0.0, 1.0, doc="Electrical lag of the drive, s."
    )
    ripple_cycles_per_rev: int = integer(
        "ripple_cycles_per_rev", 1, 10000, doc="Torque ripple cycles per revolution (Eq. 8's m)."
    )
    cogging_cycles_per_rev: int = integer(
        "cogging_cycles_per_rev", 1, 10000, doc="Cogging cycles per revolution (the slot count)."
    )
    linearizer_gain_error: float = quantity(
        "linearizer_gain_error",
        "1",
        -0.5,
        0.5,
        doc="Relative torque gain error of the drive chain, 0 for exact: torque (1 + error) times the command.",
    )
    noise: float = quantity(
        "noise_ftlb_rms",
        "ft-lb",
        0.0,
        10.0,
        doc="Broadband torque noise of the drive electronics, ft-lb rms (Table 10: below 5e-5).",
    )
    ripple_compensation_residual: float = quantity(
        "ripple_compensation_residual",
        "1",
        0.0,
        1.0,
        doc="Fraction of the Table 8 ripple and cogging an angle-indexed compensation table leaves, 1 (none)"
        " to 0 (exact); components view (the budget view's B is already a residual).",
    )
    types: Variants = variants(MOTORS, key="types")

    @property
    def selected(self) -> MotorType:
        """The Table 8 row of the motor ``type`` names."""
        return self.types[self.type]


@dataclasses.dataclass(frozen=True)
class MagneticBearingSection:
    """Active magnetic bearing (Fig. 12-14, Table 6), SI; per-axis lists are outer, middle, inner."""

    running_torque: tuple[float, float, float] = axes(
        "running_torque_inlb",
        "in-lb",
        0.0,
        1000.0,
        doc="Hysteresis drag per axis, rate independent, in-lb (paper: 0.8 outer; the others scaled).",
    )
    airgap: float = quantity("airgap_mm", "mm", 1e-3, 100.0, doc="Radial airgap, mm.")
    journal_radius: tuple[float, float, float] = axes(
        "journal_radius_in", "in", 0.01, 100.0, doc="Journal radius per axis, in."
    )
    bearing_span: tuple[float, float, float] = axes(
        "bearing_span_in", "in", 0.1, 1000.0, doc="Distance between the two bearings of each axis, in."
    )
    natural_frequency: float = quantity(
        "suspension_natural_frequency_hz",
        "Hz",
        0.1,
        10000.0,
        doc="Natural frequency of the radial suspension servo (type 3, Fig. 14), Hz.",
    )
    damping_ratio: float = quantity(
        "suspension_damping_ratio", "1", 0.01, 10.0, doc="Damping ratio of the suspension servo."
    )
    integral_corner: float = quantity(
        "suspension_integral_hz", "Hz", 0.0, 10000.0, doc="Integral corner of the suspension servo, Hz."
    )
    runout: float = quantity(
        "reference_ring_runout_um",
        "um",
        0.0,
        1000.0,
        doc="Reference-ring runout seen by the gap sensors (opposite phase at the two ends), um.",
    )
    wobble: tuple[float, float, float] = axes(
        "wobble_arcsec",
        "arcsec",
        0.0,
        3600.0,
        doc="Axis wobble the bearing leaves, arcsec (Table 6: 0.04 down to 0.02).",
    )
    orthogonality: tuple[float, float, float] = axes(
        "orthogonality_arcsec",
        "arcsec",
        0.0,
        3600.0,
        doc="Orthogonality the bearing regulates to, arcsec (Table 6: 0.01).",
    )


@dataclasses.dataclass(frozen=True)
class AirBearingSection:
    """Externally pressurised air bearing (Table 6), SI."""

    viscous: float = quantity(
        "viscous_inlb_per_rad_s", "in-lb/(rad/s)", 0.0, 1000.0, doc="Viscous drag, in-lb per rad/s."
    )
    stiffness: float = quantity("stiffness_lb_per_in", "lb/in", 1.0, 1e12, doc="Radial stiffness, lb/in.")
    wobble: tuple[float, float, float] = axes(
        "wobble_arcsec", "arcsec", 0.0, 3600.0, doc="Axis wobble, arcsec (Table 6)."
    )
    orthogonality: tuple[float, float, float] = axes(
        "orthogonality_arcsec", "arcsec", 0.0, 3600.0, doc="Axis orthogonality, arcsec (Table 6)."
    )


#: The bearings a design may use (Table 6), each with the section of its keys.
BEARINGS = Registry("bearing")
BEARINGS.add("magnetic", MagneticBearingSection)
BEARINGS.add("air", AirBearingSection)


@dataclasses.dataclass(frozen=True)
class BearingSection:
    """Which bearing the axes use, and the candidates the design describes (Table 6)."""

    type: str = choice("type", BEARINGS, doc="Bearing of every axis (Table 6).")
    variants: Variants = variants(BEARINGS)

    @property
    def selected(self) -> Any:
        """The section of the bearing ``type`` names."""
        return self.variants[self.type]


@dataclasses.dataclass(frozen=True)
class RingSection:
    """Friction of one ring technology per 100 lines (starting and running), SI."""

    starting_torque: float = quantity(
        "starting_torque_inoz_per_100_lines",
        "in-oz",
        0.0,
        1000.0,
        doc="Breakaway (starting) friction per 100 lines, in-oz.",
    )
    running_torque: float = quantity(
        "running_torque_inoz_per_100_lines", "in-oz", 0.0, 1000.0, doc="Running friction per 100 lines, in-oz."
    )
    stribeck_velocity: float = quantity(
        "stribeck_velocity_dps",
        "deg/s",
        1e-9,
        100.0,
        doc="Stribeck velocity of the LuGre model (friction falls from starting to running over it), deg/s.",
    )
    presliding_displacement: float = quantity(
        "presliding_displacement_arcsec",
        "arcsec",
        1e-6,
        3600.0,
        doc="Presliding displacement of the LuGre bristles, arcsec.",
    )
    max_rate: float = quantity("max_rpm", "rpm", 0.0, 1e6, doc="Rated speed of the rings, rpm.")


#: The ring technologies a design may use, each described by a :class:`RingSection`.
RINGS = Registry("signal_transmission")
RINGS.add("roll_rings", RingSection)
RINGS.add("slip_rings", RingSection)


@dataclasses.dataclass(frozen=True)
class SignalTransmissionSection:
    """Signal transmission to the test package: slip rings or roll rings, on every axis."""

    type: str = choice("type", RINGS, doc="Ring technology on every axis.")
    lines: int = integer(
        "lines", 0, 10000, doc="Electrical lines to the test package; the friction scales with lines / 100."
    )
    bristle_damping_ratio: float = quantity(
        "bristle_damping_ratio",
        "1",
        0.0,
        10.0,
        doc="Micro-damping of the brushes (LuGre sigma1 = 2 zeta sqrt(sigma0 J)); 1 is critical.",
    )
    variants: Variants = variants(RINGS)

    @property
    def selected(self) -> RingSection:
        """The rings ``type`` names."""
        return self.variants[self.type]
