"""The one adapter from a design to the components: each system's frozen ``Params`` (SI).

The systems under :mod:`ttdesign.models.systems` know only their own parameter dataclasses;
this module reads the :class:`~ttdesign.design.Design` and makes them, designs the estimator's
Kalman gains, and assembles the whole table's :class:`TableModel` (every axis's components,
the unbalance feedforward, the harmonic phases and the gimbal plant, built once per design).
Nothing else turns design sections into component parameters.

Two views of the disturbances (``simulation.disturbances``): ``budget``, the Table 4
residuals of Eq. 7-9 (the paper's Fig. 6); ``components``, the component models' own errors
(the raw or calibrated Inductosyn's Eq. 10 error, the motor type's Table 8 ripple and
cogging, the drive's noise).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from pydrake.multibody.plant import MultibodyPlant

from ttdesign.design import Design, DesignError, MotorTypes, units
from ttdesign.models.kinematics import AXIS_NAMES
from ttdesign.models.plant import build_plant
from ttdesign.models.structure import mass_properties
from ttdesign.models.systems._scalar import quantize, value_of
from ttdesign.models.systems.bearing import (
    AirBearing,
    AirBearingParams,
    MagneticBearing,
    MagneticBearingParams,
)
from ttdesign.models.systems.encoder import OpticalEncoderParams
from ttdesign.models.systems.estimator import EstimatorDesignError, EstimatorParams
from ttdesign.models.systems.inductosyn import (
    N_LOW,
    N_SPEED,
    InductosynParams,
    calibration_fit_rms,
    calibration_point_noise,
    coefficients_from_amplitudes,
    eq9_coefficients,
)
from ttdesign.models.systems.motor import MotorDriveParams
from ttdesign.models.systems.servo import CommandParams, ServoParams
from ttdesign.models.systems.transmission import RING_KINDS, RingFrictionParams
from ttdesign.models.systems.unbalance import UnbalanceParams
from ttdesign.models.systems.youla import OrthonormalBasis, YoulaFilterParams, YoulaSchedule, sections_of

__all__ = [
    "MOTOR_TYPE_NAMES",
    "AxisModel",
    "TableModel",
    "air_bearing_params",
    "axis_inertias",
    "bearing_system",
    "calibration_fit_error",
    "check_ring_rate",
    "drive_budget_params",
    "drive_params",
    "encoder_params",
    "estimator_params",
    "inductosyn_budget_params",
    "inductosyn_params",
    "magnetic_bearing_params",
    "position_command",
    "rate_command",
    "rate_command_lsb",
    "retuned_model",
    "ring_params",
    "servo_params",
    "supported_masses",
    "table_model",
    "unbalance_phasor",
    "youla_schedule",
]

#: The four motors and drives of Table 8, as the design file names them.
MOTOR_TYPE_NAMES: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(MotorTypes))


def _check_axis(axis: int) -> None:
    if axis not in (0, 1, 2):
        raise ValueError(f"axis must be 0 (outer), 1 (middle) or 2 (inner), got {axis!r}")


# -- sensors -------------------------------------------------------------------------------------


def inductosyn_params(design: Design, rng: np.random.Generator) -> InductosynParams:
    """Components view of the Inductosyn (Eq. 10): the raw error with random phases (uniform on
    [0, 2 pi) from ``rng``); if ``sensor.inductosyn.calibrated``, a calibration equal to it up
    to the coefficients' long-term drift (random, of the stated peak size) and, with
    ``calibration_points`` N > 0, the fit's error (:func:`calibration_fit_error`)."""
    s = design.sensor.inductosyn
    phases = rng.uniform(0.0, 2 * math.pi, N_LOW + N_SPEED)
    raw = coefficients_from_amplitudes(np.array(s.low_harmonics), np.array(s.speed_harmonics), phases)
    noise = math.hypot(s.drive_noise, s.thermal_noise)
    calibration = None
    if s.calibrated:
        drift_phase = rng.uniform(0.0, 2 * math.pi, N_LOW + N_SPEED)
        amps = np.where(np.r_[s.low_harmonics, s.speed_harmonics] > 0, s.long_term_stability, 0.0)
        drift = coefficients_from_amplitudes(amps[:N_LOW], amps[N_LOW:], drift_phase)
        if s.calibration_points:
            # A generator of its own (spawned: the stream of ``rng`` is left as it was), so the
            # number of points changes the fit error alone, not the other components' phases.
            drift = drift + calibration_fit_error(design, noise, rng.spawn(1)[0])
        calibration = tuple(raw - drift)
    return InductosynParams(s.speed, tuple(raw), calibration, noise, s.resolution)


def calibration_fit_error(design: Design, sensor_noise: float, rng: np.random.Generator) -> np.ndarray:
    """The Eq. 10 coefficients (rad) of what the divided-circle calibration's fit gets wrong
    with ``sensor.inductosyn.calibration_points`` N points: every one of the 20 harmonics with
    the fit's rms amplitude ``2 sigma / sqrt(N)`` (sigma: one point's error, the reference noise
    and the Inductosyn's ``sensor_noise`` (rad rms) averaged over ``calibration_readings``) and a
    random phase from ``rng``; their rms over the circle is ``sigma sqrt(40 / N)``."""
    s = design.sensor.inductosyn
    sigma = calibration_point_noise(s.calibration_reference_noise, sensor_noise, s.calibration_readings)
    # 20 harmonics of amplitude a: mean square 20 a^2 / 2 = the fit's sigma^2 40 / N.
    amplitude = calibration_fit_rms(sigma, s.calibration_points) / math.sqrt((N_LOW + N_SPEED) / 2)
    phase = rng.uniform(0.0, 2 * math.pi, N_LOW + N_SPEED)
    return coefficients_from_amplitudes(np.full(N_LOW, amplitude), np.full(N_SPEED, amplitude), phase)


def inductosyn_budget_params(design: Design, psi2: float, psi3: float) -> InductosynParams:
    """Budget view of the Inductosyn (Table 4): the residual harmonics of Eq. 9 with phases
    psi2, psi3 (rad), broadband noise phi3; the quantization is part of phi3 (no quantizer)."""
    b = design.rate_budget
    amplitudes = {"A0": b.A0, "A1": b.A1, "A2": b.A2, "C1": b.C1, "C2": b.C2, "C3": b.C3}
    c = eq9_coefficients(amplitudes, psi2, psi3)
    return InductosynParams(design.sensor.inductosyn.speed, tuple(c), None, design.rate_budget.phi3, 0.0)


def encoder_params(design: Design, rng: np.random.Generator) -> OpticalEncoderParams:
    """The optical encoder (Table 7): track harmonics k = 1..``systematic_harmonics`` with
    amplitude proportional to ``k**-harmonic_decay``, scaled so the amplitudes sum to
    ``systematic_error`` (the peak bound, rad), each with a random phase uniform on [0, 2 pi)
    from ``rng``; the head noise averaged over the heads (``/ sqrt(heads)``)."""
    s = design.sensor.optical_encoder
    k = np.arange(1, s.systematic_harmonics + 1, dtype=float)
    shape = k**-s.harmonic_decay
    amplitude = s.systematic_error * shape / shape.sum()
    phase = rng.uniform(0.0, 2.0 * math.pi, k.size)
    # amplitude sin(k theta + phase) = a sin(k theta) + b cos(k theta)
    a = amplitude * np.cos(phase)
    b = amplitude * np.sin(phase)
    orders = tuple(range(1, s.systematic_harmonics + 1))
    noise = s.head_noise / math.sqrt(s.heads)
    return OpticalEncoderParams(s.bits, s.heads, orders, tuple(a.tolist()), tuple(b.tolist()), noise)


# -- drive ---------------------------------------------------------------------------------------


def drive_params(design: Design, rng: np.random.Generator) -> MotorDriveParams:
    """Components view of the motor drive: Table 8 ripple and cogging of ``motor.type`` as
    fractions of the command with random phases (uniform on [0, 2 pi) from ``rng``), no
    absolute ripple, the drive electronics' broadband noise ``motor.noise``; the compensation
    table leaves ``motor.ripple_compensation_residual`` of the ripple and cogging."""
    m = design.motor
    kind = getattr(m.types, m.type)
    ripple_phase, cogging_phase = rng.uniform(0.0, 2.0 * math.pi, 2)
    return MotorDriveParams(
        period=design.simulation.servo_period,
        peak_torque=m.peak_torque,
        time_constant=m.electrical_time_constant,
        ripple_cycles=m.ripple_cycles_per_rev,
        ripple_peak=0.0,
        ripple_fraction=kind.ripple,
        ripple_phase=float(ripple_phase),
        cogging_cycles=m.cogging_cycles_per_rev,
        cogging_fraction=kind.cogging,
        cogging_phase=float(cogging_phase),
        gain_error=m.linearizer_gain_error,
        noise_rms=m.noise,
        ripple_residual=m.ripple_compensation_residual,
    )


def drive_budget_params(design: Design, psi1: float) -> MotorDriveParams:
    """Budget view of the motor drive (Table 4, Eq. 8): ripple ``B sin(m theta + psi1)``
    independent of the command, no Table 8 fractions or cogging, broadband noise phi2. The
    drive's own transfer (peak torque, lag, linearizer gain error) stays that of ``motor``. B is
    already the residual the budget allows: the compensation table's residual does not apply."""
    m, budget = design.motor, design.rate_budget
    return MotorDriveParams(
        period=design.simulation.servo_period,
        peak_torque=m.peak_torque,
        time_constant=m.electrical_time_constant,
        ripple_cycles=m.ripple_cycles_per_rev,
        ripple_peak=budget.B,
        ripple_fraction=0.0,
        ripple_phase=float(psi1),
        cogging_cycles=m.cogging_cycles_per_rev,
        cogging_fraction=0.0,
        cogging_phase=0.0,
        gain_error=m.linearizer_gain_error,
        noise_rms=budget.phi2,
    )


# -- bearings and rings --------------------------------------------------------------------------


def magnetic_bearing_params(
    design: Design, axis: int, rotor_mass: float, rng: np.random.Generator
) -> MagneticBearingParams:
    """Axis 0 (outer), 1 (middle) or 2 (inner) of ``bearing.magnetic``; ``rotor_mass`` (kg) is
    what the suspension carries; the runout phase is uniform on [0, 2 pi) from ``rng``."""
    _check_axis(axis)
    if not rotor_mass > 0.0:
        raise ValueError(f"rotor_mass must be positive (kg), got {rotor_mass!r}")
    mb = design.bearing.magnetic
    return MagneticBearingParams(
        period=design.simulation.servo_period,
        running_torque=mb.running_torque[axis],
        linear_range=2.0 * mb.airgap / mb.journal_radius[axis],
        rotor_mass=float(rotor_mass),
        natural_frequency=2.0 * math.pi * mb.natural_frequency,
        damping_ratio=mb.damping_ratio,
        integral_corner=2.0 * math.pi * mb.integral_corner,
        runout=mb.runout,
        span=mb.bearing_span[axis],
        runout_phase=float(rng.uniform(0.0, 2.0 * math.pi)),
    )


def air_bearing_params(design: Design, axis: int) -> AirBearingParams:
    """Axis 0 (outer), 1 (middle) or 2 (inner) of ``bearing.air``."""
    _check_axis(axis)
    ab = design.bearing.air
    return AirBearingParams(design.simulation.servo_period, ab.viscous, ab.wobble[axis], ab.stiffness)


def bearing_system(design: Design, axis: int, rotor_mass: float, rng: np.random.Generator):
    """The bearing system ``bearing.type`` selects for ``axis``; ``rotor_mass`` (kg) and
    ``rng`` are used by the magnetic bearing only."""
    if design.bearing.type == "magnetic":
        return MagneticBearing(magnetic_bearing_params(design, axis, rotor_mass, rng))
    return AirBearing(air_bearing_params(design, axis))


def ring_params(design: Design, kind: str | None = None, inertia: float | None = None) -> RingFrictionParams:
    """The rings of ``kind`` ("roll_rings" or "slip_rings"; default ``signal_transmission.type``)
    for the design's number of lines (the per-100-lines torques scaled), at the servo period.

    With the axis ``inertia`` (kg m^2) the micro-damping is ``sigma1 = 2 zeta sqrt(sigma0 J)``
    for ``signal_transmission.bristle_damping_ratio`` zeta; without it, none."""
    section = design.signal_transmission
    kind = section.type if kind is None else kind
    if kind not in RING_KINDS:
        raise ValueError(f"unknown ring type {kind!r} (use one of: {', '.join(RING_KINDS)})")
    ring = getattr(section, kind)
    scale = section.lines / 100.0
    starting = ring.starting_torque * scale
    stiffness = starting / ring.presliding_displacement
    damping = 0.0 if inertia is None else 2.0 * section.bristle_damping_ratio * math.sqrt(stiffness * inertia)
    return RingFrictionParams(
        period=design.simulation.servo_period,
        starting_torque=starting,
        running_torque=ring.running_torque * scale,
        stribeck_velocity=ring.stribeck_velocity,
        stiffness=stiffness,
        max_rate=ring.max_rate,
        name=kind,
        damping=damping,
    )


def check_ring_rate(rate: float, params: RingFrictionParams) -> None:
    """Raise ValueError if ``|rate|`` (rad/s) exceeds the rings' rated speed ``max_rate``."""
    v = value_of(rate)
    if not abs(v) <= params.max_rate:
        raise ValueError(
            f"{params.label}: rate {v / units.DEG:.6g} deg/s exceeds the limit of"
            f" {params.max_rate / units.DEG:.6g} deg/s ({params.max_rate / units.RPM:.6g} rpm)"
        )


# -- servo, estimator and commands ---------------------------------------------------------------


def servo_params(design: Design, axis: int, inertia: float) -> ServoParams:
    """The position and rate loops of ``axis`` (``servo`` section, Hz to rad/s) for the model
    inertia ``inertia`` (kg m^2); the integral is compensation with the two-state estimator."""
    s = design.servo
    two_pi = 2 * math.pi
    return ServoParams(
        design.simulation.servo_period,
        inertia,
        two_pi * s.position_bandwidth[axis],
        two_pi * s.rate_bandwidth[axis],
        two_pi * s.integral_corner[axis],
        design.motor.peak_torque,
        design.estimator.kind == "two_state",
    )


def estimator_params(design: Design, axis: int, inertia: float) -> EstimatorParams:
    """The Kalman estimator of ``axis`` (Fig. 4): steady-state gains for the estimator's own
    design noise (``estimator.design_torque_noise``, ``design_sensor_noise``, weighted by
    the scales), on the model inertia ``inertia`` (kg m^2). The disturbances the loop is
    analysed against do not enter: a zero budget item leaves the loop unchanged."""
    t = design.simulation.servo_period
    est = design.estimator
    try:
        return EstimatorParams.design(
            t,
            inertia,
            est.kind,
            est.design_torque_noise[axis] ** 2 * est.process_noise_scale[axis],
            est.design_sensor_noise[axis] ** 2 * est.measurement_noise_scale[axis],
            (est.disturbance_rate_noise[axis] ** 2) * t,
        )
    except EstimatorDesignError as exc:
        raise DesignError(
            f"{AXIS_NAMES[axis]} axis estimator: {exc}; raise estimator.design_torque_noise_ftlb_rms or"
            " estimator.process_noise_scale, lower estimator.design_sensor_noise_arcsec_rms or"
            " estimator.measurement_noise_scale, or lengthen simulation.servo_period_s (the index grows as its square)"
        ) from None


def rate_command_lsb(design: Design) -> float:
    """One count of the rate command register (rad/s): full scale +-rate_max over the word."""
    return 2.0 * design.rate_test.rate_max / 2.0**design.servo.rate_command_bits


def rate_command(design: Design, rate: float, start: float = 0.0) -> CommandParams:
    """Rate mode from ``start`` (rad) at ``rate`` (rad/s), quantized to the rate resolution and
    to the rate register's count (Table 10)."""
    rate = quantize(rate, design.servo.rate_resolution)
    rate = quantize(rate, rate_command_lsb(design))
    return CommandParams(design.simulation.servo_period, "rate", start, float(rate))


def position_command(design: Design, angle: float) -> CommandParams:
    """Position mode: hold ``angle`` (rad) quantized to the position resolution (Table 10)."""
    held = float(quantize(angle, design.servo.position_resolution))
    return CommandParams(design.simulation.servo_period, "position", held, 0.0)


# -- the whole table -----------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class AxisModel:
    """Every component parameter of one axis (SI)."""

    name: str
    index: int
    inertia: float
    sensor_kind: str
    sensor: InductosynParams | OpticalEncoderParams
    estimator: EstimatorParams
    servo: ServoParams
    drive: MotorDriveParams
    bearing_kind: str
    bearing: MagneticBearingParams | AirBearingParams
    rings: RingFrictionParams
    command_noise_rms: float
    youla: YoulaSchedule | None = None  #: the Youla filters by band of commanded rate (None: none)

    @property
    def sensor_noise_rms(self) -> float:
        return self.sensor.noise_rms

    @property
    def torque_noise_rms(self) -> float:
        return self.drive.noise_rms


@dataclasses.dataclass(frozen=True)
class TableModel:
    """The parameters of the whole table: three axes, the unbalance feedforward, the harmonic
    phases of the budget view, the rate-test attitude, and the gimbal plant (finalized,
    continuous; built once per design and shared by every user of its kinematics and
    dynamics; the Diagram takes a clone); ``computed_torque``: the servo feeds forward the
    inverse dynamics of the commanded motion (``servo.computed_torque_feedforward``)."""

    design: Design
    axes: tuple[AxisModel, AxisModel, AxisModel]
    unbalance: UnbalanceParams
    phases: dict[str, float]
    hold_angles: tuple[float, float, float]
    plant: MultibodyPlant = dataclasses.field(compare=False, repr=False)
    computed_torque: bool = False


def axis_inertias(design: Design, angles: Sequence[float] | None = None, plant: MultibodyPlant | None = None):
    """Diagonal of the gimbal mass matrix (kg m^2) at ``angles`` (default: the rate-test hold
    angles): the inertia J each axis's estimator and servo model. ``plant``: the design's
    plant, if already built."""
    plant = plant if plant is not None else build_plant(design)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, np.asarray(angles if angles is not None else design.rate_test.hold_angles))
    return np.diag(plant.CalcMassMatrix(context)).copy()


def supported_masses(design: Design) -> list[float]:
    """Mass each axis's bearings carry (kg): its gimbal and everything inside it."""
    mp = mass_properties(design)
    chain = ["outer_gimbal", "middle_gimbal", "inner_gimbal", "test_package"]
    return [sum(mp[name].mass for name in chain[i:]) for i in range(3)]


def _axis(design: Design, i: int, inertia: float, mass: float, phases, rng: np.random.Generator) -> AxisModel:
    psi1, psi2, psi3 = phases
    kind = design.sensor.type
    if design.simulation.disturbances == "budget":
        if kind == "inductosyn":
            sensor = inductosyn_budget_params(design, psi2, psi3)
        else:
            sensor = dataclasses.replace(encoder_params(design, rng), noise_rms=design.rate_budget.phi3)
        drive = drive_budget_params(design, psi1)
    else:
        sensor = inductosyn_params(design, rng) if kind == "inductosyn" else encoder_params(design, rng)
        drive = drive_params(design, rng)
    bearing_kind = design.bearing.type
    if bearing_kind == "magnetic":
        bearing = magnetic_bearing_params(design, i, mass, rng)
    else:
        bearing = air_bearing_params(design, i)
    return AxisModel(
        name=AXIS_NAMES[i],
        index=i,
        inertia=inertia,
        sensor_kind=kind,
        sensor=sensor,
        estimator=estimator_params(design, i, inertia),
        servo=servo_params(design, i, inertia),
        drive=drive,
        bearing_kind=bearing_kind,
        bearing=bearing,
        rings=ring_params(design, inertia=inertia),
        command_noise_rms=design.rate_budget.phi1,
        youla=youla_schedule(design, i),
    )


def youla_schedule(design: Design, axis: int) -> YoulaSchedule | None:
    """The Youla filters of ``axis`` from ``[youla.<axis>]`` (None when it has none): the
    design file's lists cut band by band."""
    y = design.youla.axis(axis)
    if not y.model_states:
        return None
    cuts = {key: 0 for key in ("a", "m", "q", "qw", "g", "gw")}

    def take(key: str, values, count: int):
        out = values[cuts[key] : cuts[key] + count]
        cuts[key] += count
        return out

    filters = []
    for n, nq, ng in zip(y.model_states, y.q_sections, y.g_sections, strict=True):
        n = int(n)
        b = y.model_b[cuts["m"] : cuts["m"] + n]
        model = (np.reshape(take("a", y.model_a, n * n), (n, n)), b, take("m", y.model_c, n))
        q, g = sections_of(take("q", y.q_poles, 2 * int(nq))), sections_of(take("g", y.g_poles, 2 * int(ng)))
        q_weights = take("qw", y.q_weights, OrthonormalBasis(q).size)
        g_weights = take("gw", y.g_weights, OrthonormalBasis(g).size)
        filters.append(YoulaFilterParams.of(design.simulation.servo_period, model, q, q_weights, g, g_weights))
    return YoulaSchedule(tuple(y.band_edges), tuple(filters))


def table_model(design: Design) -> TableModel:
    """Component parameters of all three axes for ``design``.

    ``simulation.disturbances = "budget"``: the sensor error is Eq. 9 with the Table 4
    amplitudes (random phases psi2, psi3 from ``rate_budget.phase_seed``), torque ripple B at
    the motor's m cycles/rev (phase psi1), noises phi1-phi3. ``"components"``: the sensor's raw
    or calibrated Eq. 10 error, the motor type's ripple and cogging, the drive's noise (random
    phases from ``simulation.seed``).
    """
    t = design.simulation.servo_period
    phases = np.random.default_rng(design.rate_budget.phase_seed).uniform(0.0, 2 * math.pi, 3)
    plant = build_plant(design)
    inertias = axis_inertias(design, plant=plant)
    masses = supported_masses(design)
    rng = np.random.default_rng(design.simulation.seed)
    axes = tuple(_axis(design, i, float(inertias[i]), masses[i], phases, rng) for i in range(3))
    return TableModel(
        design,
        axes,
        UnbalanceParams(8 * t, design.servo.unbalance_compensation),
        {"psi1": float(phases[0]), "psi2": float(phases[1]), "psi3": float(phases[2])},
        tuple(design.rate_test.hold_angles),
        plant,
        design.servo.computed_torque,
    )


def retuned_model(model: TableModel, design: Design) -> TableModel:
    """``model`` with each axis's servo gains, estimator and Youla filters from ``design`` (its
    ``servo``, ``estimator`` and ``youla`` sections), and the settings that change only what the disturbances are, not
    the loop: the unbalance feedforward fraction, the computed-torque switch and the ripple
    compensation's residual (``servo.unbalance_compensation_fraction``,
    ``servo.computed_torque_feedforward``, ``motor.ripple_compensation_residual``). Every other
    section must be ``model``'s."""
    residual = design.motor.ripple_compensation_residual if design.simulation.disturbances == "components" else 1.0
    axes = tuple(
        dataclasses.replace(
            ax,
            servo=servo_params(design, ax.index, ax.inertia),
            estimator=estimator_params(design, ax.index, ax.inertia),
            drive=dataclasses.replace(ax.drive, ripple_residual=residual),
            youla=youla_schedule(design, ax.index),
        )
        for ax in model.axes
    )
    unbalance = dataclasses.replace(model.unbalance, fraction=design.servo.unbalance_compensation)
    return dataclasses.replace(
        model, design=design, axes=axes, unbalance=unbalance, computed_torque=design.servo.computed_torque
    )


def unbalance_phasor(model: TableModel, axis: int) -> complex:
    """The gravity torque on ``axis`` (N m) as it turns at the rate-test attitude, as the
    phasor of ``Re(P exp(j angle))`` (the package's unbalance; Drake's gravity torque at four
    quadrature angles)."""
    _check_axis(axis)
    plant = model.plant
    context = plant.CreateDefaultContext()
    q = np.array(model.design.rate_test.hold_angles, dtype=float)
    values = []
    for angle in (0.0, math.pi / 2, math.pi, 3 * math.pi / 2):
        q[axis] = angle
        plant.SetPositions(context, q)
        values.append(plant.CalcGravityGeneralizedForces(context)[axis])
    return complex(0.5 * (values[0] - values[2]), -0.5 * (values[1] - values[3]))
