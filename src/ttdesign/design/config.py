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
import itertools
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
    "CostSection",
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
    "FractionTightening",
    "NoiseTightening",
    "ThicknessCost",
    "TuningSection",
    "YoulaAxis",
    "YoulaSection",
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

    encoder: tuple[float, float, float] = axes(
        "encoder_arcsec",
        "arcsec",
        0.0,
        3600.0,
        doc="Peak angle-encoder error per axis, arcsec; enters Eq. 1-4 with either sign (Table 10: 0.02).",
    )
    orthogonality: tuple[float, float, float] = axes(
        "orthogonality_arcsec",
        "arcsec",
        0.0,
        3600.0,
        doc="Peak non-orthogonality [K3, K1, K2], arcsec: K1 middle vs outer, K2 inner vs middle, K3 the third pair.",
    )
    wobble: tuple[float, float, float] = axes(
        "wobble_arcsec",
        "arcsec",
        0.0,
        3600.0,
        doc="Peak wobble of each rotating member, arcsec: a tilt square to its own rotation axis.",
    )
    orthogonality_convention: str = choice(
        "orthogonality_convention",
        ("table3", "k2_fixed", "k3_base"),
        doc="How K1-K3 enter: table3 reproduces Table 3; k2_fixed: K2 a fixed offset; k3_base: K3 tilts outer axis.",
    )
    wobble_convention: str = choice(
        "wobble_convention",
        ("table3", "alternate"),
        doc="Body axes of the wobble tilts (outer, middle, inner): table3 y, x, y; alternate x, z, z.",
    )
    goal: float = quantity("goal_arcsec", "arcsec", 0.0, 3600.0, doc="Pointing-accuracy goal, arcsec (Table 10: 0.1).")
    certificate_gap: float = quantity(
        "certificate_gap_arcsec",
        "arcsec",
        1e-9,
        1.0,
        doc="The certified search stops when its bound is within this of the best value, arcsec.",
    )


@dataclasses.dataclass(frozen=True)
class StructureSection:
    """Gimbal shells, base and test package (paper: Mechanical Structure; Table 9), SI.

    Shells are modelled as thin CFRP (or aluminum) skins: the outer and middle gimbals as two
    concentric spherical skins (o.d. and i.d.), the inner gimbal as one spherical skin with a
    square tube through it. ``skin_thickness`` is not in the paper; it is chosen so the inner
    axis carries about the 200 lb the magnetic-bearing text quotes.
    """

    gimbal_material: str = choice(
        "gimbal_material",
        ("cfrp", "aluminum"),
        doc="Material of the gimbal shells; its density and Table 5 rotations are under [materials].",
    )
    skin_thickness: float = quantity(
        "skin_thickness_in",
        "in",
        0.01,
        6.0,
        doc="Wall thickness of every shell skin, in; not in the paper (inner axis carries about 200 lb).",
    )
    outer_od: float = quantity(
        "outer_od_in", "in", 1.0, 400.0, doc="Outer gimbal: diameter of its outer spherical skin, in."
    )
    outer_id: float = quantity(
        "outer_id_in", "in", 1.0, 400.0, doc="Outer gimbal: diameter of its inner spherical skin, in."
    )
    middle_od: float = quantity(
        "middle_od_in",
        "in",
        1.0,
        400.0,
        doc="Middle gimbal: diameter of its outer spherical skin, in (its oval taken as a sphere).",
    )
    middle_id: float = quantity(
        "middle_id_in", "in", 1.0, 400.0, doc="Middle gimbal: diameter of its inner spherical skin, in."
    )
    inner_od: float = quantity("inner_od_in", "in", 1.0, 400.0, doc="Inner gimbal: diameter of its spherical skin, in.")
    inner_hole: float = quantity(
        "inner_square_hole_in",
        "in",
        1.0,
        400.0,
        doc="Inner gimbal: inside width of the square tube through it that holds the test package, in.",
    )
    center_height: float = quantity(
        "center_height_in", "in", 1.0, 1000.0, doc="Height of the axes intersection above the floor, in."
    )
    base_block: tuple[float, ...] = values(
        "base_block_in", "in", 3, 1.0, 1000.0, doc="Granite base block [x, y, z], in."
    )
    base_density: float = quantity(
        "base_density_kg_per_m3", "kg/m^3", 100.0, 30000.0, doc="Density of the base block, kg/m^3."
    )
    test_package_mass: float = quantity(
        "test_package_mass_lb", "lb", 0.0, 10000.0, doc="Mass of the test package, lb (Table 10: 100)."
    )
    test_package_cube: float = quantity(
        "test_package_cube_in", "in", 0.1, 100.0, doc="Edge of the cubic test package, in."
    )
    test_package_unbalance: float = quantity(
        "test_package_unbalance_inlb",
        "in-lb",
        0.0,
        1000.0,
        doc="Residual unbalance of the test package after counterbalancing, in-lb (1 lb at 1 in).",
    )
    deflection_reference_thickness: float = quantity(
        "deflection_reference_thickness_in",
        "in",
        0.01,
        6.0,
        doc="Skin thickness at which Table 5's finite-element rotations hold, in; other thicknesses scale"
        " them by the shells' bending section (the paper gives no thickness: ttdesign's default skin).",
    )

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

    The Table 5 rotations came from the paper's finite-element model; ttdesign takes them as
    holding at ``structure.deflection_reference_thickness_in`` and scales the gravity ones to
    another skin by the shells' bending compliance
    (:func:`ttdesign.models.structure.gimbal_deflection`).
    """

    density: float = quantity(
        "density_kg_per_m3", "kg/m^3", 100.0, 30000.0, doc="Density of the shell material, kg/m^3."
    )
    gravity_unbalance_rotation: float = quantity(
        "gravity_1inlb_unbalance_arcsec",
        "arcsec",
        0.0,
        100.0,
        doc="Table 5: test-package rotation under gravity, 1 in-lb unbalance, arcsec (paper's FE model).",
    )
    gravity_counterweighted_rotation: float = quantity(
        "gravity_100inlb_counterweighted_arcsec",
        "arcsec",
        0.0,
        100.0,
        doc="Table 5: test-package rotation under gravity with 100 in-lb counterweighted, arcsec.",
    )
    thermal_offaxis_rotation: float = quantity(
        "thermal_offaxis_1W_arcsec",
        "arcsec",
        0.0,
        100.0,
        doc="Table 5: test-package rotation from 1 W of off-axis heating, arcsec.",
    )


@dataclasses.dataclass(frozen=True)
class Materials:
    """The gimbal materials the structure trade (Table 5) compares."""

    cfrp: Material
    aluminum: Material


@dataclasses.dataclass(frozen=True)
class SimulationSection:
    """Time base and randomness of the servo Diagram."""

    servo_period: float = quantity(
        "servo_period_s",
        "s",
        1e-5,
        0.1,
        doc="Sample period of servo, sensor, estimator and drive, s (1/1024: the paper's 1 ms, exact in binary).",
    )
    seed: int = integer(
        "seed",
        0,
        2**31 - 1,
        doc="Seed of the broadband noise (Eq. 7-9) and of the component models' random phases (Eq. 10).",
    )
    disturbances: str = choice(
        "disturbances",
        ("budget", "components"),
        doc="Disturbances of the Diagram: budget (Table 4 residuals, Fig. 6) or components (component models).",
    )


@dataclasses.dataclass(frozen=True)
class RateBudget:
    """Table 4 error budgets, by the paper's symbols (Eq. 7-9); SI inside.

    B: peak torque ripple (N m) at the motor's ripple cycles per revolution; phi2: broadband
    torque noise (N m rms); A0, A1: peak coarse sensor error at 2 and 1 cycles/rev (rad); A2:
    16 cycles/rev; C1, C2, C3: 360, 720, 1440 cycles/rev (rad peak); phi3: broadband sensor
    noise (rad rms); phi1: broadband command noise (rad rms).
    """

    B: float = quantity(
        "B", "ft-lb", 0.0, 10.0, doc="Peak torque ripple at motor.ripple_cycles_per_rev cycles/rev (Eq. 8), ft-lb."
    )
    phi1: float = quantity("phi1", "arcsec", 0.0, 100.0, doc="Broadband command noise (Eq. 7), arcsec rms.")
    phi2: float = quantity("phi2", "ft-lb", 0.0, 10.0, doc="Broadband torque noise (Eq. 8), ft-lb rms.")
    phi3: float = quantity("phi3", "arcsec", 0.0, 100.0, doc="Broadband sensor noise (Eq. 9), arcsec rms.")
    A0: float = quantity("A0", "arcsec", 0.0, 100.0, doc="Coarse sensor harmonic at 2 cycles/rev (Eq. 9), arcsec peak.")
    A1: float = quantity("A1", "arcsec", 0.0, 100.0, doc="Coarse sensor harmonic at 1 cycle/rev (Eq. 9), arcsec peak.")
    A2: float = quantity(
        "A2", "arcsec", 0.0, 100.0, doc="Coarse sensor harmonic at 16 cycles/rev (Eq. 9), arcsec peak."
    )
    C1: float = quantity("C1", "arcsec", 0.0, 100.0, doc="Fine sensor harmonic at 360 cycles/rev (Eq. 9), arcsec peak.")
    C2: float = quantity("C2", "arcsec", 0.0, 100.0, doc="Fine sensor harmonic at 720 cycles/rev (Eq. 9), arcsec peak.")
    C3: float = quantity(
        "C3", "arcsec", 0.0, 100.0, doc="Fine sensor harmonic at 1440 cycles/rev (Eq. 9), arcsec peak."
    )
    phase_seed: int = integer(
        "phase_seed", 0, 2**31 - 1, doc="Seed of the harmonics' random phases psi1-psi3 (uniform on [0, 2 pi))."
    )


@dataclasses.dataclass(frozen=True)
class RateTest:
    """How a rate-stability operating point is run (Eq. 5-6, Fig. 6)."""

    hold_angles: tuple[float, float, float] = axes(
        "hold_angles_deg",
        "deg",
        -360.0,
        360.0,
        doc="Angles the axes not under test hold, deg; outer 90: inner axis horizontal, square to the outer.",
    )
    interval: float = quantity(
        "interval_deg",
        "deg",
        1e-6,
        360.0,
        doc="Observation interval theta0 of the average rate stability, deg (Tables 2 and 10: 1).",
    )
    rate_min: float = quantity("rate_min_dps", "deg/s", 1e-6, 1000.0, doc="Lowest rate of the Fig. 6 sweep, deg/s.")
    rate_max: float = quantity("rate_max_dps", "deg/s", 1e-6, 1000.0, doc="Highest rate of the Fig. 6 sweep, deg/s.")
    sweep_points: int = integer("sweep_points", 2, 1000, doc="Number of log-spaced rates in the sweep, per axis.")

    __rules__: ClassVar[tuple[Rule, ...]] = (
        rule("rate_min_dps rate_max_dps", lambda lo, hi: lo < hi, "rate_min_dps < rate_max_dps"),
    )


@dataclasses.dataclass(frozen=True)
class ServoSection:
    """Position loop G_p and rate loop G_R of Fig. 4, and the command system (Table 10).

    ``G_p = 2 pi f_p``; ``G_R = J 2 pi f_r (1 + 2 pi f_i / s)``; per axis (outer, middle, inner).
    """

    position_bandwidth: tuple[float, float, float] = axes(
        "position_bandwidth_hz", "Hz", 1e-3, 200.0, doc="Position-loop bandwidth f_p per axis, Hz: G_p = 2 pi f_p."
    )
    rate_bandwidth: tuple[float, float, float] = axes(
        "rate_bandwidth_hz",
        "Hz",
        1e-3,
        400.0,
        doc="Rate-loop bandwidth f_r per axis, Hz: G_R = J 2 pi f_r (1 + 2 pi f_i / s).",
    )
    integral_corner: tuple[float, float, float] = axes(
        "integral_hz", "Hz", 0.0, 200.0, doc="Integral corner f_i of the rate loop per axis, Hz."
    )
    rate_resolution: float = quantity(
        "rate_resolution_dps", "deg/s", 0.0, 1.0, doc="Resolution of the rate command, deg/s (Table 10: 0.001)."
    )
    position_resolution: float = quantity(
        "position_resolution_deg", "deg", 0.0, 1.0, doc="Resolution of the position command, deg (Table 10: 0.001)."
    )
    rate_command_bits: int = integer(
        "rate_command_word_bits", 8, 64, doc="Word length of the rate command register, bits."
    )
    unbalance_compensation: float = quantity(
        "unbalance_compensation_fraction",
        "1",
        0.0,
        1.0,
        doc="Share of the modelled gravity-unbalance torque the feedforward cancels, 0 (none) to 1.",
    )
    computed_torque: bool = flag(
        "computed_torque_feedforward",
        doc="If true the servo also feeds forward the torque of the commanded motion from Drake's inverse"
        " dynamics of the plant (M qdd + Coriolis, gyroscopic, centrifugal); gravity stays with the fraction above.",
    )


@dataclasses.dataclass(frozen=True)
class EstimatorSection:
    """The state estimator of Fig. 4; gains are steady-state Kalman gains (never typed in),
    designed for the estimator's own noise levels (``design_*_noise``, weighted by the scales),
    not for the disturbances under study: zeroing a disturbance leaves the loop as it is."""

    kind: str = choice(
        "kind",
        ("two_state", "three_state"),
        doc="two_state: angle and rate (Fig. 4); three_state: also a torque disturbance.",
    )
    design_torque_noise: tuple[float, float, float] = axes(
        "design_torque_noise_ftlb_rms",
        "ft-lb",
        1e-12,
        10.0,
        doc="Torque noise the Kalman filter is designed for, ft-lb rms per servo period (Table 4: 5e-5).",
    )
    design_sensor_noise: tuple[float, float, float] = axes(
        "design_sensor_noise_arcsec_rms",
        "arcsec",
        1e-9,
        100.0,
        doc="Sensor noise the Kalman filter is designed for, arcsec rms (Table 4: 0.01).",
    )
    process_noise_scale: tuple[float, float, float] = axes(
        "process_noise_scale",
        "1",
        1e-6,
        1e16,
        doc="Kalman weight per axis on the design torque-noise variance (ttdesign tune sets it; large: deadbeat).",
    )
    measurement_noise_scale: tuple[float, float, float] = axes(
        "measurement_noise_scale",
        "1",
        1e-6,
        1e6,
        doc="Kalman weight per axis on the design sensor-noise variance.",
    )
    disturbance_rate_noise: tuple[float, float, float] = axes(
        "disturbance_noise_ftlb_per_s",
        "ft-lb",
        0.0,
        100.0,
        doc="Three-state estimator only: random-walk rate of the disturbance torque, ft-lb per sqrt(s).",
    )


@dataclasses.dataclass(frozen=True)
class TuningSection:
    """Servo and estimator tuning (``ttdesign tune``): the goal and the constraints an engineer
    signs. The loop crossover must stay below the bearing's suspension (or radial) natural
    frequency divided by ``bandwidth_factor``; the peak torque at ``max_acceleration`` (rad/s^2,
    per axis) within the drive's peak torque."""

    goal_ppm: float = quantity(
        "goal_ppm", "1", 1e-6, 1e6, doc="Goal for the worst 1-deg rate stability over the sweep, ppm (Table 10: 1)."
    )
    gain_margin_db: float = quantity(
        "gain_margin_db",
        "1",
        0.0,
        60.0,
        doc="Least gain margin in both directions, dB, of the loop broken at the drive's torque command.",
    )
    phase_margin: float = quantity(
        "phase_margin_deg", "deg", 0.0, 90.0, doc="Least phase margin at every crossover, deg."
    )
    bandwidth_factor: float = quantity(
        "bandwidth_factor",
        "1",
        1.0,
        1000.0,
        doc="Crossover at most the bearing's suspension (or radial) natural frequency divided by this.",
    )
    max_acceleration: tuple[float, float, float] = axes(
        "max_acceleration_dps2",
        "deg/s^2",
        0.0,
        1e5,
        doc="Largest commanded acceleration per axis, deg/s^2; its peak torque must fit the drive's.",
    )
    max_iterations: int = integer(
        "max_iterations",
        1,
        1000,
        doc="Iteration limit of the solver (SNOPT major iterations, IPOPT max_iter) per start.",
    )


def _whole(counts, least: int) -> bool:
    return all(float(n).is_integer() and n >= least for n in counts)


def _basis_fits(sections, poles, weights) -> bool:
    """Whether each band's basis has two numbers per section (a pole's real and imaginary
    parts, |pole| < 1) and one weight per function (a real pole one, a pair two)."""
    if not _whole(sections, 0) or len(poles) != 2 * sum(int(n) for n in sections):
        return False
    pairs = list(zip(poles[::2], poles[1::2], strict=True))
    inside = all(re * re + im * im < 1.0 for re, im in pairs)
    return inside and len(weights) == sum(1 if im == 0.0 else 2 for _, im in pairs)


def _youla_fits(states, edges, a, b, c, q_sections, q_poles, q_weights, g_sections, g_poles, g_weights) -> bool:
    """Whether one axis's Youla bands fit together (all empty: no filter)."""
    if not states:
        return not (edges or a or b or c or q_sections or q_poles or q_weights or g_sections or g_poles or g_weights)
    if not _whole(states, 1):
        return False
    n = [int(k) for k in states]
    return (
        len(edges) == len(n) - 1
        and all(x < y for x, y in itertools.pairwise(edges))
        and (len(a), len(b), len(c)) == (sum(k * k for k in n), sum(n), sum(n))
        and len(q_sections) == len(n) == len(g_sections)
        and _basis_fits(q_sections, q_poles, q_weights)
        and _basis_fits(g_sections, g_poles, g_weights)
    )


def _numbers(key: str, unit: str, doc: str, lo: float | None = None) -> Any:
    return values(key, unit, None, lo, None, doc=doc, exact=True)


@dataclasses.dataclass(frozen=True)
class YoulaAxis:
    """One axis's Youla filters (``ttdesign tune --structure youla``, :mod:`ttdesign.analysis.youla`),
    one per band of the commanded rate, each adding a torque ``v`` to the servo's command from
    the measured angle ``y`` and the commanded angle ``r``: a model of the tuned loop's
    response from ``v`` to ``y - r`` (state ``m``, rad: ``m+ = A m + b v``, ``e = (y - r) - c .
    m``), the filter ``Q`` of ``e`` and ``G`` of ``r``'s second difference, each a weighted sum
    of orthonormal functions given by their poles. Band k holds the rates between
    ``band_edges_dps[k-1]`` and ``band_edges_dps[k]`` (the first from 0, the last to any rate):
    the servo computer knows its command and takes that band's filter. Lists run band after
    band; all empty: no filter, the servo and estimator alone."""

    band_edges: tuple[float, ...] = values(
        "band_edges_dps",
        "deg/s",
        None,
        0.0,
        1e6,
        doc="Rates between the bands, deg/s, increasing (one fewer).",
        exact=True,
    )
    model_states: tuple[float, ...] = values(
        "model_states", "count", None, 1.0, 1e4, doc="Each band's number of model states (whole numbers)."
    )
    model_a: tuple[float, ...] = _numbers("model_a", "1", "Each band's model state matrix A, row by row.")
    model_b: tuple[float, ...] = _numbers(
        "model_b_rad_per_nm", "rad/N m", "Each band's model input column b (from v), rad per N m."
    )
    model_c: tuple[float, ...] = _numbers("model_c", "1", "Each band's model output row c (to y - r).")
    q_sections: tuple[float, ...] = values(
        "q_sections", "count", None, 0.0, 1e5, doc="Each band's number of Q's basis sections (poles or pole pairs)."
    )
    q_poles: tuple[float, ...] = _numbers(
        "q_poles", "1", "Q's basis poles (z), real and imaginary part of each section (0: a real pole)."
    )
    q_weights: tuple[float, ...] = _numbers(
        "q_weights_nm_per_rad", "N m/rad", "Q's weight on each basis function, N m per rad of e."
    )
    g_sections: tuple[float, ...] = values(
        "g_sections", "count", None, 0.0, 1e5, doc="Each band's number of G's basis sections (0: no G)."
    )
    g_poles: tuple[float, ...] = _numbers("g_poles", "1", "G's basis poles, as q_poles.")
    g_weights: tuple[float, ...] = _numbers(
        "g_weights_nm_per_rad", "N m/rad", "G's weight on each basis function, N m per rad of r's second difference."
    )

    __rules__: ClassVar[tuple[Rule, ...]] = (
        rule(
            "model_states band_edges_dps model_a model_b_rad_per_nm model_c q_sections q_poles q_weights_nm_per_rad"
            " g_sections g_poles g_weights_nm_per_rad",
            _youla_fits,
            "whole numbers of states and sections per band, one edge fewer than bands, edges increasing, states^2,"
            " states and states numbers per band in model_a, model_b_rad_per_nm and model_c, a real and an"
            " imaginary part per section (|pole| < 1) and a weight per function (all empty: no filter)",
        ),
    )


@dataclasses.dataclass(frozen=True)
class YoulaSection:
    """The Youla filters of the three axes (:mod:`ttdesign.analysis.youla`): what the best
    loop with margins adds to each axis's tuned servo. Written by ``ttdesign tune --structure
    youla``; a filter belongs to the servo and estimator gains it was designed around."""

    outer: YoulaAxis = dataclasses.field(metadata={})
    middle: YoulaAxis = dataclasses.field(metadata={})
    inner: YoulaAxis = dataclasses.field(metadata={})

    def axis(self, index: int) -> YoulaAxis:
        return (self.outer, self.middle, self.inner)[index]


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


@dataclasses.dataclass(frozen=True)
class SensorSection:
    """Which angle transducer the axes use, and the two candidates (Table 7)."""

    type: str = choice("type", ("inductosyn", "optical_encoder"), doc="Angle transducer of every axis (Table 7).")
    inductosyn: InductosynSection = dataclasses.field(metadata={})
    optical_encoder: OpticalEncoderSection = dataclasses.field(metadata={})


@dataclasses.dataclass(frozen=True)
class MotorType:
    """One of Table 8's ac motors: cogging and ripple as fractions of the command."""

    cogging: float = quantity(
        "cogging_percent", "%", 0.0, 100.0, doc="Cogging torque, percent of the command (Table 8)."
    )
    ripple: float = quantity("ripple_percent", "%", 0.0, 100.0, doc="Torque ripple, percent of the command (Table 8).")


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
        doc="Table 8 motor of every axis; its cogging and ripple are under [motor.types].",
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
    types: MotorTypes = dataclasses.field(metadata={})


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


@dataclasses.dataclass(frozen=True)
class BearingSection:
    """Which bearing the axes use, and both candidates (Table 6)."""

    type: str = choice("type", ("magnetic", "air"), doc="Bearing of every axis (Table 6).")
    magnetic: MagneticBearingSection = dataclasses.field(metadata={})
    air: AirBearingSection = dataclasses.field(metadata={})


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


@dataclasses.dataclass(frozen=True)
class SignalTransmissionSection:
    """Signal transmission to the test package: slip rings or roll rings, on every axis."""

    type: str = choice("type", ("roll_rings", "slip_rings"), doc="Ring technology on every axis.")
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
    slip_rings: RingSection = dataclasses.field(metadata={})
    roll_rings: RingSection = dataclasses.field(metadata={})


@dataclasses.dataclass(frozen=True)
class PointingCost:
    """Cost model of one kind of pointing error: ``weight * reference / tolerance`` (halving a
    tolerance doubles its cost), never tighter than the technology ``floor`` (rad)."""

    weight: float = quantity("weight", "1", 0.0, 1e6, doc="Weight of this error in the cost model.")
    reference: float = quantity(
        "reference_arcsec", "arcsec", 1e-6, 3600.0, doc="Tolerance at which the cost equals the weight, arcsec."
    )
    floor: float = quantity(
        "floor_arcsec", "arcsec", 0.0, 3600.0, doc="Tightest tolerance the technology reaches, arcsec."
    )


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


def _cost(key: str, doc: str) -> Any:
    """A relative cost (cost units) of one discrete choice of the synthesis."""
    return quantity(key, "1", 0.0, 1e6, doc=doc)


@dataclasses.dataclass(frozen=True)
class NoiseTightening:
    """Cost of lowering a noise below its reference: ``weight * (reference / value - 1)``
    (nothing at the reference; each halving adds the weight times the previous ratio), never
    below ``floor``, which the technology cannot pass (rad rms)."""

    weight: float = quantity("weight", "1", 0.0, 1e6, doc="Cost at half the reference (cost units).")
    reference: float = quantity(
        "reference_arcsec_rms", "arcsec", 1e-9, 3600.0, doc="Noise that costs nothing, arcsec rms."
    )
    floor: float = quantity("floor_arcsec_rms", "arcsec", 1e-9, 3600.0, doc="Lowest noise reachable, arcsec rms.")

    __rules__: ClassVar[tuple[Rule, ...]] = (
        rule("floor_arcsec_rms reference_arcsec_rms", lambda f, r: f <= r, "floor_arcsec_rms <= reference_arcsec_rms"),
    )


@dataclasses.dataclass(frozen=True)
class FractionTightening:
    """Cost of a residual fraction below its reference, ``weight * (reference / value - 1)``,
    never below ``floor`` (both fractions, 0 to 1)."""

    weight: float = quantity("weight", "1", 0.0, 1e6, doc="Cost at half the reference (cost units).")
    reference: float = quantity("reference", "1", 1e-9, 1.0, doc="Residual that costs nothing.")
    floor: float = quantity("floor", "1", 1e-9, 1.0, doc="Smallest residual reachable.")

    __rules__: ClassVar[tuple[Rule, ...]] = (rule("floor reference", lambda f, r: f <= r, "floor <= reference"),)


@dataclasses.dataclass(frozen=True)
class ThicknessCost:
    """Cost of a thicker gimbal skin: ``weight * (thickness / reference - 1)`` above the
    reference (material and mass; doubling the skin costs the weight), at most ``max``."""

    weight: float = quantity("weight", "1", 0.0, 1e6, doc="Cost of doubling the skin (cost units).")
    reference: float = quantity("reference_in", "in", 1e-3, 100.0, doc="Skin that costs nothing, in.")
    max: float = quantity("max_in", "in", 1e-3, 100.0, doc="Thickest skin the shells can take, in.")

    __rules__: ClassVar[tuple[Rule, ...]] = (
        rule("reference_in max_in", lambda r, m: r <= m, "reference_in <= max_in"),
    )


@dataclasses.dataclass(frozen=True)
class CostSection:
    """The synthesis's cost model (``ttdesign synthesize``): relative costs, in cost units, of
    each discrete choice and of tightening each continuous value. Every default is an
    assumption, anchored where the paper ranks the options (Table 6, Table 7's "Low" and
    "High", the text on calibration effort); change them to your own quotes."""

    inductosyn: float = _cost("inductosyn", "Inductosyn transducers of the three axes (Table 7: cost Low).")
    inductosyn_calibration: float = _cost(
        "inductosyn_calibration", "A divided-circle calibration of the three Inductosyns (Eq. 10 coefficients)."
    )
    optical_encoder: float = _cost("optical_encoder", "25-bit optical encoders, one head (Table 7: cost High).")
    encoder_head: float = _cost("encoder_head", "Each optical-encoder readhead beyond the first, three axes.")
    encoder_bit: float = _cost("encoder_bit", "Each output bit beyond the 25 of the paper's encoder (interpolation).")
    magnetic_bearing: float = _cost("magnetic_bearing", "Active magnetic bearings (Table 6: complex support).")
    air_bearing: float = _cost("air_bearing", "Air bearings (Table 6: simple support).")
    synchronous_surface_wound: float = _cost("synchronous_surface_wound", "Table 8 motor and drive, three axes.")
    synchronous_ironless: float = _cost("synchronous_ironless", "Table 8 motor and drive, three axes.")
    induction_laminated_copper: float = _cost("induction_laminated_copper", "Table 8 motor and drive, three axes.")
    induction_ironless_drag_cup: float = _cost("induction_ironless_drag_cup", "Table 8 motor and drive, three axes.")
    roll_rings: float = _cost("roll_rings", "Roll rings, three axes.")
    slip_rings: float = _cost("slip_rings", "Slip rings, three axes.")
    cfrp: float = _cost("cfrp", "CFRP gimbal shells (Table 5).")
    aluminum: float = _cost("aluminum", "Aluminum gimbal shells (Table 5).")
    three_state_estimator: float = _cost("three_state_estimator", "The three-state estimator (software).")
    inductosyn_drive_noise: NoiseTightening = dataclasses.field(metadata={})
    unbalance_residual: FractionTightening = dataclasses.field(metadata={})
    ripple_residual: FractionTightening = dataclasses.field(metadata={})
    skin_thickness: ThicknessCost = dataclasses.field(metadata={})


@dataclasses.dataclass(frozen=True)
class Design:
    """A whole test-table design; each field is one top-level table of the design file."""

    name: str = text("name", doc="Name of the design, shown in the outputs.")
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
    youla: YoulaSection = dataclasses.field(metadata={})
    cost: CostSection = dataclasses.field(metadata={})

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
