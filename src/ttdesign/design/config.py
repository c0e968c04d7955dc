"""The design's sections: every number the models use, typed, with its file key, unit and
range (:mod:`ttdesign.design.schema`), in SI; the component slots' sections are in
:mod:`ttdesign.design.components`, the cost models' in :mod:`ttdesign.design.costs`, reading
and writing the file in :mod:`ttdesign.design.files`.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from typing import Any, ClassVar

from ttdesign.design.components import (
    BEARINGS,
    MOTORS,
    RINGS,
    SENSORS,
    AirBearingSection,
    BearingSection,
    InductosynSection,
    MagneticBearingSection,
    MotorSection,
    MotorType,
    OpticalEncoderSection,
    RingSection,
    SensorSection,
    SignalTransmissionSection,
)
from ttdesign.design.costs import (
    CostSection,
    FractionTightening,
    NoiseTightening,
    PointingCost,
    ThicknessCost,
)
from ttdesign.design.schema import (
    DesignError,
    Rule,
    axes,
    choice,
    flag,
    integer,
    quantity,
    rule,
    subsection,
    text,
    values,
)

__all__ = [
    "BEARINGS",
    "MOTORS",
    "RINGS",
    "SENSORS",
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
    "filter_period_fits",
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


def filter_period_fits(period: float, servo_period: float) -> bool:
    """Whether Youla filters designed at ``period`` (s) may run at ``servo_period`` (s): the same
    period (a filter's poles and weights are per step), to the last digits a file may round.

    Parameters
    ----------
    period : float
        The period the filters were designed at (s).
    servo_period : float
        The design's servo period (s).

    Returns
    -------
    bool
        True when they are the same period.
    """
    return math.isclose(period, servo_period, rel_tol=1e-12)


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

    servo_period: float = quantity(
        "servo_period_s",
        "s",
        0.0,
        0.1,
        doc="The servo period the filters were designed at, s (0: no filter); must be simulation.servo_period_s.",
    )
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

    outer: YoulaAxis = subsection()
    middle: YoulaAxis = subsection()
    inner: YoulaAxis = subsection()

    def axis(self, index: int) -> YoulaAxis:
        """The ``[youla.<axis>]`` section of axis ``index``.

        Parameters
        ----------
        index : int
            Axis index (0 outer, 1 middle, 2 inner).

        Returns
        -------
        YoulaAxis
            That axis's section.
        """
        return (self.outer, self.middle, self.inner)[index]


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

    name: str = text("name", doc="Name of the design, shown in the outputs.")
    pointing: PointingSection = subsection()
    structure: StructureSection = subsection()
    materials: Materials = subsection()
    simulation: SimulationSection = subsection()
    rate_budget: RateBudget = subsection()
    rate_test: RateTest = subsection()
    servo: ServoSection = subsection()
    estimator: EstimatorSection = subsection()
    sensor: SensorSection = subsection()
    motor: MotorSection = subsection()
    bearing: BearingSection = subsection()
    signal_transmission: SignalTransmissionSection = subsection()
    budget: BudgetSection = subsection()
    tuning: TuningSection = subsection()
    youla: YoulaSection = subsection()
    cost: CostSection = subsection()

    #: Rules between sections (file keys, file units: rpm is 6 deg/s).
    __rules__: ClassVar[tuple[Rule, ...]] = (
        rule(
            "rate_test.rate_max_dps signal_transmission.{signal_transmission.type}.max_rpm",
            lambda top, rpm: top <= 6.0 * rpm,
            "rate_max_dps <= 6 x the chosen rings' max_rpm (deg/s): the rings turn with the axis at the top test"
            " rate; lower the rate or choose rings rated for it",
        ),
        rule(
            "servo.rate_command_word_bits rate_test.rate_max_dps servo.rate_resolution_dps rate_test.rate_min_dps",
            lambda bits, top, resolution, low: 2.0 * top / 2.0**bits <= (resolution if resolution > 0 else low),
            "2 rate_max_dps / 2^rate_command_word_bits (one count of the rate register) <= rate_resolution_dps"
            " (<= rate_min_dps where the resolution is 0): the register must resolve the rate commands",
        ),
        *(
            rule(
                f"youla.{axis}.servo_period_s simulation.servo_period_s youla.{axis}.model_states",
                lambda period, servo, states: not states or filter_period_fits(period, servo),
                f"youla.{axis}.servo_period_s = simulation.servo_period_s where the axis has filters: a filter is a"
                " discrete system of the period it was designed at (its poles and weights are per step); design it"
                f" again at this period (ttdesign tune --structure youla) or empty [youla.{axis}]",
            )
            for axis in ("outer", "middle", "inner")
        ),
    )

    @property
    def material(self) -> Material:
        """The material the structure section selects."""
        return getattr(self.materials, self.structure.gimbal_material)
