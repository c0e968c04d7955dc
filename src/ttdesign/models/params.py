"""The adapter from a design to the components: each system's frozen ``Params`` (SI).

The systems under :mod:`ttdesign.models.systems` know only their own parameter dataclasses;
this module reads the :class:`~ttdesign.design.Design` and makes them (the drive, rings,
servo, estimator with its Kalman gains and commands here; the sensor and the bearing by their
kind, :mod:`ttdesign.models.variants`), and assembles the whole table's :class:`TableModel`
(every axis's components, the unbalance feedforward, the harmonic phases and the gimbal
plant, built once per design).

Two views of the disturbances (``simulation.disturbances``): ``budget``, the Table 4
residuals of Eq. 7-9 (the paper's Fig. 6); ``components``, the component models' own errors
(the raw or calibrated Inductosyn's Eq. 10 error, the motor type's Table 8 ripple and
cogging, the drive's noise).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from pydrake.multibody.plant import MultibodyPlant

from ttdesign.design import Design, DesignError, units
from ttdesign.design.config import filter_period_fits
from ttdesign.models.kinematics import AXIS_NAMES
from ttdesign.models.plant import build_plant
from ttdesign.models.structure import mass_properties
from ttdesign.models.systems._scalar import quantize, value_of
from ttdesign.models.systems.estimator import EstimatorDesignError, EstimatorParams
from ttdesign.models.systems.motor import MotorDriveParams
from ttdesign.models.systems.servo import CommandParams, ServoParams
from ttdesign.models.systems.transmission import RingFrictionParams
from ttdesign.models.systems.unbalance import UnbalanceParams
from ttdesign.models.systems.youla import OrthonormalBasis, YoulaFilterParams, YoulaSchedule, sections_of
from ttdesign.models.variants import bearing_kind, sensor_kind

__all__ = [
    "AxisModel",
    "TableModel",
    "axis_inertias",
    "check_ring_rate",
    "drive_budget_params",
    "drive_params",
    "estimator_params",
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


def _check_axis(axis: int) -> None:
    if axis not in (0, 1, 2):
        raise ValueError(f"axis must be 0 (outer), 1 (middle) or 2 (inner), got {axis!r}")


# -- drive ---------------------------------------------------------------------------------------


def drive_params(design: Design, rng: np.random.Generator | None = None) -> MotorDriveParams:
    """Components view of the motor drive: Table 8 ripple and cogging of ``motor.type`` as
    fractions of the command with random phases (uniform on [0, 2 pi) from ``rng``; zero
    without one), no absolute ripple, the drive electronics' broadband noise ``motor.noise``;
    the compensation table leaves ``motor.ripple_compensation_residual`` of the ripple and
    cogging. (What the drive's peak ripple is at a torque:
    :meth:`~ttdesign.models.systems.motor.MotorDriveParams.peak_ripple`.)

    Parameters
    ----------
    design : Design
        The design (``motor`` and its selected type).
    rng : numpy.random.Generator or None, optional
        Draws the ripple and cogging phases (default None: both 0).

    Returns
    -------
    MotorDriveParams
        The drive (SI: N m, s).
    """
    m = design.motor
    kind = m.selected
    ripple_phase, cogging_phase = rng.uniform(0.0, 2.0 * math.pi, 2) if rng is not None else (0.0, 0.0)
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
    already the residual the budget allows: the compensation table's residual does not apply.

    Parameters
    ----------
    design : Design
        The design (``motor``, ``rate_budget``: B and phi2).
    psi1 : float
        The ripple's phase (rad).

    Returns
    -------
    MotorDriveParams
        The drive (SI: N m, s).
    """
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


def ring_params(design: Design, kind: str | None = None, inertia: float | None = None) -> RingFrictionParams:
    """The rings of ``kind`` (a ring technology the design describes) for the design's number of
    lines (the per-100-lines torques scaled), at the servo period.

    Parameters
    ----------
    design : Design
        The design (``signal_transmission``, the servo period).
    kind : str or None, optional
        The ring technology (default ``signal_transmission.type``).
    inertia : float or None, optional
        The axis inertia J (kg m^2): the micro-damping is then ``sigma1 = 2 zeta sqrt(sigma0 J)``
        for ``signal_transmission.bristle_damping_ratio`` zeta; without it (default), none.

    Returns
    -------
    RingFrictionParams
        The rings' LuGre parameters (SI: N m, rad, rad/s).

    Raises
    ------
    ValueError
        If the design does not describe ``kind``.
    """
    section = design.signal_transmission
    kind = section.type if kind is None else kind
    if kind not in section.variants:
        raise ValueError(f"unknown ring type {kind!r} (use one of: {', '.join(section.variants)})")
    ring = section.variants[kind]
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
    """Raise ValueError if ``|rate|`` (rad/s) exceeds the rings' rated speed ``max_rate``.

    Parameters
    ----------
    rate : float or AutoDiffXd
        The axis rate (rad/s).
    params : RingFrictionParams
        The rings (their ``max_rate``, rad/s).

    Raises
    ------
    ValueError
        Naming the rings, the rate and the limit (deg/s and rpm).
    """
    v = value_of(rate)
    if not abs(v) <= params.max_rate:
        raise ValueError(
            f"{params.label}: rate {v / units.DEG:.6g} deg/s exceeds the limit of"
            f" {params.max_rate / units.DEG:.6g} deg/s ({params.max_rate / units.RPM:.6g} rpm)"
        )


# -- servo, estimator and commands ---------------------------------------------------------------


def servo_params(design: Design, axis: int, inertia: float) -> ServoParams:
    """The position and rate loops of ``axis`` (``servo`` section, Hz to rad/s) for the model
    inertia ``inertia`` (kg m^2); the integral is compensation with the two-state estimator.

    Parameters
    ----------
    design : Design
        The design (``servo`` bandwidths in Hz, ``motor.peak_torque``, ``estimator.kind``).
    axis : int
        The axis index (0 outer, 1 middle, 2 inner).
    inertia : float
        The model inertia J (kg m^2).

    Returns
    -------
    ServoParams
        The loops (bandwidths in rad/s).
    """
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
    analysed against do not enter: a zero budget item leaves the loop unchanged.

    Parameters
    ----------
    design : Design
        The design (``estimator``, ``simulation.servo_period``).
    axis : int
        The axis index (0 outer, 1 middle, 2 inner).
    inertia : float
        The model inertia J (kg m^2).

    Returns
    -------
    EstimatorParams
        The estimator's kind and steady-state gains.

    Raises
    ------
    ~ttdesign.design.schema.DesignError
        If no steady-state estimator exists for these noises, naming the keys that help.
    """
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
    """One count of the rate command register (rad/s): full scale +-rate_max over the word.

    Parameters
    ----------
    design : Design
        The design (``rate_test.rate_max``, ``servo.rate_command_bits``).

    Returns
    -------
    float
        ``2 rate_max / 2^bits`` (rad/s).
    """
    return 2.0 * design.rate_test.rate_max / 2.0**design.servo.rate_command_bits


def rate_command(design: Design, rate: float, start: float = 0.0) -> CommandParams:
    """Rate mode from ``start`` (rad) at ``rate`` (rad/s), quantized to the rate resolution and
    to the rate register's count (Table 10).

    Parameters
    ----------
    design : Design
        The design (``servo.rate_resolution``, the rate register, the servo period).
    rate : float
        The commanded rate (rad/s).
    start : float, optional
        The ramp's start angle (rad; default 0).

    Returns
    -------
    CommandParams
        The rate-mode command, its rate quantized.
    """
    rate = quantize(rate, design.servo.rate_resolution)
    rate = quantize(rate, rate_command_lsb(design))
    return CommandParams(design.simulation.servo_period, "rate", start, float(rate))


def position_command(design: Design, angle: float) -> CommandParams:
    """Position mode: hold ``angle`` (rad) quantized to the position resolution (Table 10).

    Parameters
    ----------
    design : Design
        The design (``servo.position_resolution``, the servo period).
    angle : float
        The angle to hold (rad).

    Returns
    -------
    CommandParams
        The position-mode command.
    """
    held = float(quantize(angle, design.servo.position_resolution))
    return CommandParams(design.simulation.servo_period, "position", held, 0.0)


# -- the whole table -----------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class AxisModel:
    """Every component parameter of one axis (SI)."""

    name: str
    index: int
    inertia: float
    sensor_kind: str  #: the sensor kind's name (:func:`~ttdesign.models.variants.sensor_kind`)
    sensor: Any  #: its parameters (InductosynParams, OpticalEncoderParams, ...)
    estimator: EstimatorParams
    servo: ServoParams
    drive: MotorDriveParams
    bearing_kind: str  #: the bearing kind's name (:func:`~ttdesign.models.variants.bearing_kind`)
    bearing: Any  #: its parameters (MagneticBearingParams, AirBearingParams, ...)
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
    axes: tuple[AxisModel, ...]  #: outer, middle, inner
    unbalance: UnbalanceParams
    phases: dict[str, float]
    hold_angles: tuple[float, float, float]
    plant: MultibodyPlant = dataclasses.field(compare=False, repr=False)
    computed_torque: bool = False


def axis_inertias(design: Design, angles: Sequence[float] | None = None, plant: MultibodyPlant | None = None):
    """Diagonal of the gimbal mass matrix (kg m^2): the inertia J each axis's estimator and servo
    model.

    Parameters
    ----------
    design : Design
        The design (its structure and the rate-test hold angles).
    angles : sequence of float or None, optional
        Gimbal angles, outer, middle, inner (rad; default the rate-test hold angles).
    plant : MultibodyPlant or None, optional
        The design's plant, if already built (default: built here).

    Returns
    -------
    numpy.ndarray
        J of the outer, middle and inner axes (kg m^2).
    """
    plant = plant if plant is not None else build_plant(design)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, np.asarray(angles if angles is not None else design.rate_test.hold_angles))
    return np.diag(plant.CalcMassMatrix(context)).copy()


def supported_masses(design: Design) -> list[float]:
    """Mass each axis's bearings carry (kg): its gimbal and everything inside it.

    Parameters
    ----------
    design : Design
        The design (its structure).

    Returns
    -------
    list of float
        The mass (kg) of the outer, middle and inner axes.
    """
    mp = mass_properties(design)
    chain = ["outer_gimbal", "middle_gimbal", "inner_gimbal", "test_package"]
    return [sum(mp[name].mass for name in chain[i:]) for i in range(3)]


def _axis(design: Design, i: int, inertia: float, mass: float, phases, rng: np.random.Generator) -> AxisModel:
    psi1, psi2, psi3 = phases
    sensor_kind_, bearing_kind_ = sensor_kind(design), bearing_kind(design)
    if design.simulation.disturbances == "budget":
        sensor = sensor_kind_.budget_params(design, (psi2, psi3), rng)
        drive = drive_budget_params(design, psi1)
    else:
        sensor = sensor_kind_.params(design, rng)
        drive = drive_params(design, rng)
    return AxisModel(
        name=AXIS_NAMES[i],
        index=i,
        inertia=inertia,
        sensor_kind=sensor_kind_.name,
        sensor=sensor,
        estimator=estimator_params(design, i, inertia),
        servo=servo_params(design, i, inertia),
        drive=drive,
        bearing_kind=bearing_kind_.name,
        bearing=bearing_kind_.params(design, i, mass, rng),
        rings=ring_params(design, inertia=inertia),
        command_noise_rms=design.rate_budget.phi1,
        youla=youla_schedule(design, i),
    )


def youla_schedule(design: Design, axis: int) -> YoulaSchedule | None:
    """The Youla filters of ``axis`` from ``[youla.<axis>]`` (None when it has none): the
    design file's lists cut band by band.

    Parameters
    ----------
    design : Design
        The design.
    axis : int
        Axis index (0 outer, 1 middle, 2 inner).

    Returns
    -------
    YoulaSchedule | None
        The axis's filters by band, or None.
    """
    y = design.youla.axis(axis)
    if not y.model_states:
        return None
    if not filter_period_fits(y.servo_period, design.simulation.servo_period):
        # A design file's rule refuses this; a design put together in code reaches it here.
        raise DesignError(
            f"youla.{AXIS_NAMES[axis]}.servo_period_s = {y.servo_period!r} s is not simulation.servo_period_s ="
            f" {design.simulation.servo_period!r} s: the filters are discrete systems of their own period"
        )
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
        filters.append(YoulaFilterParams.of(y.servo_period, model, q, q_weights, g, g_weights))
    return YoulaSchedule(tuple(y.band_edges), tuple(filters))


def table_model(design: Design) -> TableModel:
    """Component parameters of all three axes for ``design``.

    ``simulation.disturbances = "budget"``: the sensor error is Eq. 9 with the Table 4
    amplitudes (random phases psi2, psi3 from ``rate_budget.phase_seed``), torque ripple B at
    the motor's m cycles/rev (phase psi1), noises phi1-phi3. ``"components"``: the sensor's raw
    or calibrated Eq. 10 error, the motor type's ripple and cogging, the drive's noise (random
    phases from ``simulation.seed``).

    Parameters
    ----------
    design : Design
        The design.

    Returns
    -------
    TableModel
        The three axes' parameters, the unbalance feedforward, the budget phases (rad) and the
        gimbal plant.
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
        design.rate_test.hold_angles,
        plant,
        design.servo.computed_torque,
    )


def retuned_model(model: TableModel, design: Design) -> TableModel:
    """``model`` with each axis's servo gains, estimator and Youla filters from ``design`` (its
    ``servo``, ``estimator`` and ``youla`` sections), and the settings that change only what the disturbances are, not
    the loop: the unbalance feedforward fraction, the computed-torque switch and the ripple
    compensation's residual (``servo.unbalance_compensation_fraction``,
    ``servo.computed_torque_feedforward``, ``motor.ripple_compensation_residual``). Every other
    section must be ``model``'s.

    Parameters
    ----------
    model : TableModel
        The table's parameters.
    design : Design
        The design with the new ``servo`` and ``estimator`` sections.

    Returns
    -------
    TableModel
        The retuned parameters (its ``design`` is ``design``).
    """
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
    quadrature angles).

    Parameters
    ----------
    model : TableModel
        The table's parameters (its plant and the rate-test hold angles).
    axis : int
        The axis index (0 outer, 1 middle, 2 inner).

    Returns
    -------
    complex
        P (N m).

    Raises
    ------
    ValueError
        For an axis index other than 0, 1, 2.
    """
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
