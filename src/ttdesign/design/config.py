"""The design file: every number the models use, read once, validated, in SI.

The built-in default (``ttdesign/data/default_design.toml``) is the paper's recommended table
(Table 9 configuration, Table 10 budgets). A user's design file is a TOML file holding any part
of that structure; it is laid over the default. ``--set KEY=VALUE`` overrides come last. Keys
carry their unit (``wobble_arcsec``); a value may also be a string with its own unit of the same
dimension (``"0.1 urad"``). Anything unknown, out of range, NaN or of the wrong dimension raises
:class:`~ttdesign.design.schema.DesignError` naming the dotted key and the allowed range.
"""

from __future__ import annotations

import copy
import dataclasses
import importlib.resources
import math
import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, ClassVar

import tomli_w

from ttdesign.design.schema import (
    DesignError,
    Rule,
    axes,
    check_rules,
    choice,
    flag,
    integer,
    quantity,
    read_value,
    rule,
    section_from_dict,
    section_to_dict,
    text,
    values,
)

__all__ = [
    "AirBearingSection",
    "BearingSection",
    "BudgetSection",
    "Design",
    "DesignError",
    "EstimatorSection",
    "InductosynSection",
    "MagneticBearingSection",
    "Material",
    "Materials",
    "MotorSection",
    "MotorType",
    "MotorTypes",
    "OpticalEncoderSection",
    "PointingCost",
    "PointingSection",
    "RateBudget",
    "RateTest",
    "RingSection",
    "SensorSection",
    "ServoSection",
    "SignalTransmissionSection",
    "SimulationSection",
    "StructureSection",
    "TuningSection",
    "default_design_text",
    "builtin_design_path",
    "design_from_dict",
    "design_to_dict",
    "load_design",
    "parse_override",
    "to_toml",
    "with_overrides",
]


@dataclasses.dataclass(frozen=True)
class PointingSection:
    """Static pointing errors (Eq. 1-4), peak values per axis (outer, middle, inner), rad.

    ``orthogonality[1]`` is K1 (middle axis against the outer axis), ``orthogonality[2]`` is K2
    (inner against middle) and ``orthogonality[0]`` is K3 (the third pair: the inner axis against
    the outer axis in the ``table3`` convention, the outer axis against the base in
    ``k3_base``). ``wobble[i]`` tilts rotating member i about one body axis perpendicular to its
    own rotation axis (``wobble_convention``).
    """

    encoder: tuple[float, float, float] = axes("encoder_arcsec", "arcsec", 0.0, 3600.0)
    orthogonality: tuple[float, float, float] = axes("orthogonality_arcsec", "arcsec", 0.0, 3600.0)
    wobble: tuple[float, float, float] = axes("wobble_arcsec", "arcsec", 0.0, 3600.0)
    orthogonality_convention: str = choice("orthogonality_convention", ("table3", "k2_fixed", "k3_base"))
    wobble_convention: str = choice("wobble_convention", ("table3", "alternate"))
    goal: float = quantity("goal_arcsec", "arcsec", 0.0, 3600.0)
    certificate_gap: float = quantity("certificate_gap_arcsec", "arcsec", 1e-9, 1.0)


@dataclasses.dataclass(frozen=True)
class StructureSection:
    """Gimbal shells, base and test package (paper: Mechanical Structure; Table 9), SI.

    Shells are modelled as thin CFRP (or aluminum) skins: the outer and middle gimbals as two
    concentric spherical skins (o.d. and i.d.), the inner gimbal as one spherical skin with a
    square tube through it. ``skin_thickness`` is not in the paper; it is chosen so the inner
    axis carries about the 200 lb the magnetic-bearing text quotes.
    """

    gimbal_material: str = choice("gimbal_material", ("cfrp", "aluminum"))
    skin_thickness: float = quantity("skin_thickness_in", "in", 0.01, 6.0)
    outer_od: float = quantity("outer_od_in", "in", 1.0, 400.0)
    outer_id: float = quantity("outer_id_in", "in", 1.0, 400.0)
    middle_od: float = quantity("middle_od_in", "in", 1.0, 400.0)
    middle_id: float = quantity("middle_id_in", "in", 1.0, 400.0)
    inner_od: float = quantity("inner_od_in", "in", 1.0, 400.0)
    inner_hole: float = quantity("inner_square_hole_in", "in", 1.0, 400.0)
    center_height: float = quantity("center_height_in", "in", 1.0, 1000.0)
    base_block: tuple[float, ...] = values("base_block_in", "in", 3, 1.0, 1000.0)
    base_density: float = quantity("base_density_kg_per_m3", "kg/m^3", 100.0, 30000.0)
    test_package_mass: float = quantity("test_package_mass_lb", "lb", 0.0, 10000.0)
    test_package_cube: float = quantity("test_package_cube_in", "in", 0.1, 100.0)
    test_package_unbalance: float = quantity("test_package_unbalance_inlb", "in-lb", 0.0, 1000.0)

    # Each rule keeps every shell a solid of positive mass, inside the one around it.
    __rules__: ClassVar[tuple[Rule, ...]] = (
        rule(
            "outer_id_in skin_thickness_in outer_od_in",
            lambda i, t, o: i + 4 * t <= o,
            "outer_id_in + 4 skin_thickness_in <= outer_od_in (the outer gimbal's two skins apart)",
        ),
        rule(
            "middle_id_in skin_thickness_in middle_od_in",
            lambda i, t, o: i + 4 * t <= o,
            "middle_id_in + 4 skin_thickness_in <= middle_od_in (the middle gimbal's two skins apart)",
        ),
        rule(
            "middle_od_in outer_id_in",
            lambda m, o: m <= o,
            "middle_od_in <= outer_id_in (the middle gimbal inside the outer)",
        ),
        rule(
            "inner_od_in middle_id_in",
            lambda i, m: i <= m,
            "inner_od_in <= middle_id_in (the inner gimbal inside the middle)",
        ),
        rule(
            "inner_square_hole_in skin_thickness_in inner_od_in",
            lambda a, t, d: math.sqrt(2.0) * (a + 2 * t) <= d - 2 * t,
            "sqrt(2) (inner_square_hole_in + 2 skin_thickness_in) <= inner_od_in - 2 skin_thickness_in"
            " (the square tube inside the inner gimbal's skin)",
        ),
        rule(
            "test_package_cube_in inner_square_hole_in",
            lambda c, a: c <= a,
            "test_package_cube_in <= inner_square_hole_in (the test package in the square tube)",
        ),
    )


@dataclasses.dataclass(frozen=True)
class Material:
    """A gimbal material: density and the FEM test-package rotations of Table 5 (rad).

    The Table 5 rotations came from the paper's finite-element model; ttdesign carries them as
    budget inputs, it does not compute them.
    """

    density: float = quantity("density_kg_per_m3", "kg/m^3", 100.0, 30000.0)
    gravity_unbalance_rotation: float = quantity("gravity_1inlb_unbalance_arcsec", "arcsec", 0.0, 100.0)
    gravity_counterweighted_rotation: float = quantity("gravity_100inlb_counterweighted_arcsec", "arcsec", 0.0, 100.0)
    thermal_offaxis_rotation: float = quantity("thermal_offaxis_1W_arcsec", "arcsec", 0.0, 100.0)


@dataclasses.dataclass(frozen=True)
class Materials:
    """The gimbal materials the structure trade (Table 5) compares."""

    cfrp: Material
    aluminum: Material


@dataclasses.dataclass(frozen=True)
class SimulationSection:
    """Time base and randomness of the servo Diagram."""

    servo_period: float = quantity("servo_period_s", "s", 1e-5, 0.1)
    seed: int = integer("seed", 0, 2**31 - 1)
    disturbances: str = choice("disturbances", ("budget", "components"))


@dataclasses.dataclass(frozen=True)
class RateBudget:
    """Table 4 error budgets, by the paper's symbols (Eq. 7-9); SI inside.

    B: peak torque ripple (N m) at the motor's ripple cycles per revolution; phi2: broadband
    torque noise (N m rms); A0, A1: peak coarse sensor error at 2 and 1 cycles/rev (rad); A2:
    16 cycles/rev; C1, C2, C3: 360, 720, 1440 cycles/rev (rad peak); phi3: broadband sensor
    noise (rad rms); phi1: broadband command noise (rad rms).
    """

    B: float = quantity("B", "ft-lb", 0.0, 10.0)
    phi1: float = quantity("phi1", "arcsec", 0.0, 100.0)
    phi2: float = quantity("phi2", "ft-lb", 0.0, 10.0)
    phi3: float = quantity("phi3", "arcsec", 0.0, 100.0)
    A0: float = quantity("A0", "arcsec", 0.0, 100.0)
    A1: float = quantity("A1", "arcsec", 0.0, 100.0)
    A2: float = quantity("A2", "arcsec", 0.0, 100.0)
    C1: float = quantity("C1", "arcsec", 0.0, 100.0)
    C2: float = quantity("C2", "arcsec", 0.0, 100.0)
    C3: float = quantity("C3", "arcsec", 0.0, 100.0)
    phase_seed: int = integer("phase_seed", 0, 2**31 - 1)


@dataclasses.dataclass(frozen=True)
class RateTest:
    """How a rate-stability operating point is run (Eq. 5-6, Fig. 6)."""

    hold_angles: tuple[float, float, float] = axes("hold_angles_deg", "deg", -360.0, 360.0)
    interval: float = quantity("interval_deg", "deg", 1e-6, 360.0)
    rate_min: float = quantity("rate_min_dps", "deg/s", 1e-6, 1000.0)
    rate_max: float = quantity("rate_max_dps", "deg/s", 1e-6, 1000.0)
    sweep_points: int = integer("sweep_points", 2, 1000)

    __rules__: ClassVar[tuple[Rule, ...]] = (
        rule("rate_min_dps rate_max_dps", lambda lo, hi: lo < hi, "rate_min_dps < rate_max_dps"),
    )


@dataclasses.dataclass(frozen=True)
class ServoSection:
    """Position loop G_p and rate loop G_R of Fig. 4, and the command system (Table 10).

    ``G_p = 2 pi f_p``; ``G_R = J 2 pi f_r (1 + 2 pi f_i / s)``; per axis (outer, middle, inner).
    """

    position_bandwidth: tuple[float, float, float] = axes("position_bandwidth_hz", "Hz", 1e-3, 200.0)
    rate_bandwidth: tuple[float, float, float] = axes("rate_bandwidth_hz", "Hz", 1e-3, 400.0)
    integral_corner: tuple[float, float, float] = axes("integral_hz", "Hz", 0.0, 200.0)
    rate_resolution: float = quantity("rate_resolution_dps", "deg/s", 0.0, 1.0)
    position_resolution: float = quantity("position_resolution_deg", "deg", 0.0, 1.0)
    rate_command_bits: int = integer("rate_command_word_bits", 8, 64)
    unbalance_compensation: float = quantity("unbalance_compensation_fraction", "1", 0.0, 1.0)


@dataclasses.dataclass(frozen=True)
class EstimatorSection:
    """The state estimator of Fig. 4; gains are steady-state Kalman gains (never typed in)."""

    kind: str = choice("kind", ("two_state", "three_state"))
    process_noise_scale: tuple[float, float, float] = axes("process_noise_scale", "1", 1e-6, 1e6)
    measurement_noise_scale: tuple[float, float, float] = axes("measurement_noise_scale", "1", 1e-6, 1e6)
    disturbance_rate_noise: tuple[float, float, float] = axes("disturbance_noise_ftlb_per_s", "ft-lb", 0.0, 100.0)


@dataclasses.dataclass(frozen=True)
class TuningSection:
    """Servo and estimator tuning (``ttdesign tune``): the goal and the constraints an engineer
    signs. The loop crossover must stay below the bearing's suspension (or radial) natural
    frequency divided by ``bandwidth_factor``; the peak torque at ``max_acceleration`` (rad/s^2,
    per axis) within the drive's peak torque."""

    goal_ppm: float = quantity("goal_ppm", "1", 1e-6, 1e6)
    gain_margin_db: float = quantity("gain_margin_db", "1", 0.0, 60.0)
    phase_margin: float = quantity("phase_margin_deg", "deg", 0.0, 90.0)
    bandwidth_factor: float = quantity("bandwidth_factor", "1", 1.0, 1000.0)
    max_acceleration: tuple[float, float, float] = axes("max_acceleration_dps2", "deg/s^2", 0.0, 1e5)
    max_iterations: int = integer("max_iterations", 1, 1000)


@dataclasses.dataclass(frozen=True)
class InductosynSection:
    """Inductosyn angle transducer (Eq. 10), rad."""

    speed: int = integer("speed", 1, 4096)
    low_harmonics: tuple[float, ...] = values("low_harmonic_amplitudes_arcsec", "arcsec", 16, 0.0, 100.0)
    speed_harmonics: tuple[float, ...] = values("speed_harmonic_amplitudes_arcsec", "arcsec", 4, 0.0, 100.0)
    drive_noise: float = quantity("drive_noise_arcsec_rms", "arcsec", 0.0, 100.0)
    thermal_noise: float = quantity("thermal_noise_arcsec_rms", "arcsec", 0.0, 100.0)
    resolution: float = quantity("resolution_arcsec", "arcsec", 0.0, 3600.0)
    calibrated: bool = flag("calibrated")
    long_term_stability: float = quantity("long_term_stability_arcsec", "arcsec", 0.0, 100.0)


@dataclasses.dataclass(frozen=True)
class OpticalEncoderSection:
    """Absolute optical encoder with multi-head averaging, rad."""

    bits: int = integer("bits", 8, 40)
    heads: int = integer("heads", 1, 32)
    systematic_error: float = quantity("systematic_error_arcsec_peak", "arcsec", 0.0, 100.0)
    systematic_harmonics: int = integer("systematic_harmonics", 1, 4096)
    harmonic_decay: float = quantity("harmonic_decay", "1", 0.0, 10.0)
    head_noise: float = quantity("head_noise_arcsec_rms", "arcsec", 0.0, 100.0)


@dataclasses.dataclass(frozen=True)
class SensorSection:
    """Which angle transducer the axes use, and the two candidates (Table 7)."""

    type: str = choice("type", ("inductosyn", "optical_encoder"))
    inductosyn: InductosynSection = dataclasses.field(metadata={})
    optical_encoder: OpticalEncoderSection = dataclasses.field(metadata={})


@dataclasses.dataclass(frozen=True)
class MotorType:
    """One of Table 8's ac motors: cogging and ripple as fractions of the command."""

    cogging: float = quantity("cogging_percent", "%", 0.0, 100.0)
    ripple: float = quantity("ripple_percent", "%", 0.0, 100.0)


@dataclasses.dataclass(frozen=True)
class MotorTypes:
    """Table 8's four motors and drives."""

    synchronous_surface_wound: MotorType
    synchronous_ironless: MotorType
    induction_laminated_copper: MotorType
    induction_ironless_drag_cup: MotorType


@dataclasses.dataclass(frozen=True)
class MotorSection:
    """Two-phase ac induction motor drive (Fig. 16 text), SI."""

    type: str = choice(
        "type",
        (
            "synchronous_surface_wound",
            "synchronous_ironless",
            "induction_laminated_copper",
            "induction_ironless_drag_cup",
        ),
    )
    peak_torque: float = quantity("peak_torque_ftlb", "ft-lb", 1e-6, 1000.0)
    electrical_time_constant: float = quantity("electrical_time_constant_s", "s", 0.0, 1.0)
    ripple_cycles_per_rev: int = integer("ripple_cycles_per_rev", 1, 10000)
    cogging_cycles_per_rev: int = integer("cogging_cycles_per_rev", 1, 10000)
    linearizer_gain_error: float = quantity("linearizer_gain_error", "1", -0.5, 0.5)
    noise: float = quantity("noise_ftlb_rms", "ft-lb", 0.0, 10.0)
    types: MotorTypes = dataclasses.field(metadata={})


@dataclasses.dataclass(frozen=True)
class MagneticBearingSection:
    """Active magnetic bearing (Fig. 12-14, Table 6), SI; per-axis lists are outer, middle, inner."""

    running_torque: tuple[float, float, float] = axes("running_torque_inlb", "in-lb", 0.0, 1000.0)
    airgap: float = quantity("airgap_mm", "mm", 1e-3, 100.0)
    journal_radius: tuple[float, float, float] = axes("journal_radius_in", "in", 0.01, 100.0)
    bearing_span: tuple[float, float, float] = axes("bearing_span_in", "in", 0.1, 1000.0)
    natural_frequency: float = quantity("suspension_natural_frequency_hz", "Hz", 0.1, 10000.0)
    damping_ratio: float = quantity("suspension_damping_ratio", "1", 0.01, 10.0)
    integral_corner: float = quantity("suspension_integral_hz", "Hz", 0.0, 10000.0)
    runout: float = quantity("reference_ring_runout_um", "um", 0.0, 1000.0)
    wobble: tuple[float, float, float] = axes("wobble_arcsec", "arcsec", 0.0, 3600.0)
    orthogonality: tuple[float, float, float] = axes("orthogonality_arcsec", "arcsec", 0.0, 3600.0)


@dataclasses.dataclass(frozen=True)
class AirBearingSection:
    """Externally pressurised air bearing (Table 6), SI."""

    viscous: float = quantity("viscous_inlb_per_rad_s", "in-lb/(rad/s)", 0.0, 1000.0)
    stiffness: float = quantity("stiffness_lb_per_in", "lb/in", 1.0, 1e12)
    wobble: tuple[float, float, float] = axes("wobble_arcsec", "arcsec", 0.0, 3600.0)
    orthogonality: tuple[float, float, float] = axes("orthogonality_arcsec", "arcsec", 0.0, 3600.0)


@dataclasses.dataclass(frozen=True)
class BearingSection:
    """Which bearing the axes use, and both candidates (Table 6)."""

    type: str = choice("type", ("magnetic", "air"))
    magnetic: MagneticBearingSection = dataclasses.field(metadata={})
    air: AirBearingSection = dataclasses.field(metadata={})


@dataclasses.dataclass(frozen=True)
class RingSection:
    """Friction of one ring technology per 100 lines (starting and running), SI."""

    starting_torque: float = quantity("starting_torque_inoz_per_100_lines", "in-oz", 0.0, 1000.0)
    running_torque: float = quantity("running_torque_inoz_per_100_lines", "in-oz", 0.0, 1000.0)
    stribeck_velocity: float = quantity("stribeck_velocity_dps", "deg/s", 1e-9, 100.0)
    presliding_displacement: float = quantity("presliding_displacement_arcsec", "arcsec", 1e-6, 3600.0)
    max_rate: float = quantity("max_rpm", "rpm", 0.0, 1e6)


@dataclasses.dataclass(frozen=True)
class SignalTransmissionSection:
    """Signal transmission to the test package: slip rings or roll rings, on every axis."""

    type: str = choice("type", ("roll_rings", "slip_rings"))
    lines: int = integer("lines", 0, 10000)
    bristle_damping_ratio: float = quantity("bristle_damping_ratio", "1", 0.0, 10.0)
    slip_rings: RingSection = dataclasses.field(metadata={})
    roll_rings: RingSection = dataclasses.field(metadata={})


@dataclasses.dataclass(frozen=True)
class PointingCost:
    """Cost model of one kind of pointing error: ``weight * reference / tolerance`` (halving a
    tolerance doubles its cost), never tighter than the technology ``floor`` (rad)."""

    weight: float = quantity("weight", "1", 0.0, 1e6)
    reference: float = quantity("reference_arcsec", "arcsec", 1e-6, 3600.0)
    floor: float = quantity("floor_arcsec", "arcsec", 0.0, 3600.0)


@dataclasses.dataclass(frozen=True)
class BudgetSection:
    """Error-budget allocation: pointing cost model (Tables 6-7 floors) and rate-budget floors."""

    encoder: PointingCost
    orthogonality: PointingCost
    wobble: PointingCost
    rate_floors: RateBudget
    rate_caps: RateBudget

    __rules__: ClassVar[tuple[Rule, ...]] = tuple(
        rule(f"rate_floors.{k} rate_caps.{k}", lambda lo, hi: lo <= hi, f"rate_floors.{k} <= rate_caps.{k}")
        for k in ("B", "phi1", "phi2", "phi3", "A0", "A1", "A2", "C1", "C2", "C3")
    )


@dataclasses.dataclass(frozen=True)
class Design:
    """A whole test-table design; each field is one top-level table of the design file."""

    name: str = text("name")
    pointing: PointingSection = dataclasses.field(metadata={})
    structure: StructureSection = dataclasses.field(metadata={})
    materials: Materials = dataclasses.field(metadata={})
    simulation: SimulationSection = dataclasses.field(metadata={})
    rate_budget: RateBudget = dataclasses.field(metadata={})
    rate_test: RateTest = dataclasses.field(metadata={})
    servo: ServoSection = dataclasses.field(metadata={})
    estimator: EstimatorSection = dataclasses.field(metadata={})
    sensor: SensorSection = dataclasses.field(metadata={})
    motor: MotorSection = dataclasses.field(metadata={})
    bearing: BearingSection = dataclasses.field(metadata={})
    signal_transmission: SignalTransmissionSection = dataclasses.field(metadata={})
    budget: BudgetSection = dataclasses.field(metadata={})
    tuning: TuningSection = dataclasses.field(metadata={})

    @property
    def material(self) -> Material:
        """The material the structure section selects."""
        return getattr(self.materials, self.structure.gimbal_material)


def builtin_design_path(name: str) -> Path:
    """Path of the built-in design file ``name`` (``"air_bearing_table"``, ...) shipped in the
    package (``ttdesign/data/designs/<name>.toml``)."""
    path = Path(str(importlib.resources.files("ttdesign") / "data" / "designs" / f"{name}.toml"))
    if not path.is_file():
        raise DesignError(f"no built-in design {name!r}")
    return path


def default_design_text() -> str:
    """The built-in default design file (the paper's recommended table), as TOML text."""
    return (importlib.resources.files("ttdesign") / "data" / "default_design.toml").read_text()


def _merge(base: dict[str, Any], over: Mapping[str, Any], where: str = "") -> dict[str, Any]:
    out = copy.deepcopy(base)
    for key, value in over.items():
        dotted = f"{where}.{key}" if where else key
        if key not in out:
            allowed = ", ".join(sorted(out))
            raise DesignError(f"unknown key {dotted}; allowed keys here: {allowed}")
        if isinstance(out[key], dict):
            if not isinstance(value, Mapping):
                raise DesignError(f"{dotted}: expected a table of keys ({', '.join(sorted(out[key]))}), got {value!r}")
            out[key] = _merge(out[key], value, dotted)
        else:
            out[key] = value
    return out


def parse_override(item: str) -> tuple[list[str], Any]:
    """Split ``KEY=VALUE`` (dotted key) and read VALUE as TOML, a comma list, or a string."""
    if "=" not in item:
        raise DesignError(f"--set {item!r}: expected KEY=VALUE with a dotted KEY, e.g. pointing.wobble_arcsec=0.02")
    key, raw = item.split("=", 1)
    key = key.strip()
    raw = raw.strip()
    if not key or any(not part for part in key.split(".")):
        raise DesignError(f"--set {item!r}: empty key")
    return key.split("."), _read_value(raw)


def _read_value(raw: str) -> Any:
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        pass
    if raw.lower() in ("nan", "+nan", "-nan"):
        return math.nan
    if "," in raw:
        return [_read_value(part.strip()) for part in raw.split(",")]
    return raw


def _nest(path: list[str], value: Any) -> dict[str, Any]:
    out: dict[str, Any] = {path[-1]: value}
    for part in reversed(path[:-1]):
        out = {part: out}
    return out


def design_from_dict(data: Mapping[str, Any]) -> Design:
    """Build and validate a :class:`Design` from a complete design table (file units)."""
    return section_from_dict(Design, data, "")


def design_to_dict(design: Design) -> dict[str, Any]:
    """The design table (file units) of ``design``; ``design_from_dict`` inverts it."""
    return section_to_dict(design)


def load_design(path: str | Path | None = None, overrides: Iterable[str] = ()) -> Design:
    """Load the default design, lay ``path`` over it, then the ``--set`` ``overrides``.

    Raises :class:`DesignError` (one message naming the key and the allowed range) for any
    unreadable file, unknown key or invalid value.
    """
    data = tomllib.loads(default_design_text())
    if path is not None:
        path = Path(path)
        try:
            user = tomllib.loads(path.read_text())
        except FileNotFoundError:
            raise DesignError(f"design file {path} does not exist") from None
        except tomllib.TOMLDecodeError as exc:
            raise DesignError(f"design file {path} is not valid TOML: {exc}") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise DesignError(f"design file {path} cannot be read: {exc}") from None
        data = _merge(data, user)
    for item in overrides:
        keys, value = parse_override(item)
        data = _merge(data, _nest(keys, value))
    return design_from_dict(data)


def with_overrides(design: Design, overrides: Iterable[str]) -> Design:
    """``design`` with the ``KEY=VALUE`` overrides laid over it (the trade studies' variants).

    Each value is checked as in a design file (same ranges, same messages, the rules of its
    section) and put in place by :func:`dataclasses.replace` along its key, so the variant
    shares every untouched part with ``design`` (and reads nothing else of it)."""
    for item in overrides:
        keys, value = parse_override(item)
        design = _replace_key(design, keys, value, "")
    return design


def _replace_key(obj: Any, keys: list[str], raw: Any, where: str) -> Any:
    """``obj`` (a section) with the value at dotted ``keys`` read from ``raw`` (file units)."""
    by_key = {(f.metadata.get("spec").key if f.metadata.get("spec") else f.name): f for f in dataclasses.fields(obj)}
    dotted = f"{where}.{keys[0]}" if where else keys[0]
    field = by_key.get(keys[0])
    if field is None:
        raise DesignError(f"unknown key {dotted}; allowed keys here: {', '.join(sorted(by_key))}")
    current = getattr(obj, field.name)
    if dataclasses.is_dataclass(current):
        if len(keys) == 1:  # a whole table: laid over the section's, then read as a file's
            if not isinstance(raw, Mapping):
                table = section_to_dict(current)
                raise DesignError(f"{dotted}: expected a table of keys ({', '.join(sorted(table))}), got {raw!r}")
            value = section_from_dict(type(current), _merge(section_to_dict(current), raw, dotted), dotted)
        else:
            value = _replace_key(current, keys[1:], raw, dotted)
    else:
        if len(keys) > 1:
            raise DesignError(f"{dotted}: a value, not a table; got keys below it ({'.'.join(keys[1:])})")
        value = read_value(raw, dotted, field.metadata["spec"])
    new = dataclasses.replace(obj, **{field.name: value})
    check_rules(type(new), new, where)
    return new


def to_toml(data: Mapping[str, Any]) -> str:
    """Write a nested table (a design table in file units) as TOML, by tomli-w: every string
    (newlines, quotes, any Unicode) and every float reads back as the same value."""
    return tomli_w.dumps(_plain_table(data))


def _plain_table(value: Any) -> Any:
    """``value`` with tuples as lists and numpy scalars as Python numbers (what tomli-w takes)."""
    if isinstance(value, Mapping):
        return {str(k): _plain_table(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain_table(v) for v in value]
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, int) or (hasattr(value, "dtype") and value.dtype.kind in "iu"):
        return int(value)
    if isinstance(value, float) or hasattr(value, "dtype"):
        return float(value)
    return value
