"""The best loop with margins: the lowest 1-deg interval rate stability (Eq. 6 over theta0,
Table 10) over every controller that stabilizes the axis and keeps the margins of ``[tuning]``,
by a convex program around the design's own loop (its Youla parametrization).

At one axis and rate the design's loop ``K0`` (estimator and servo, Fig. 4) closes the plant
(:class:`~ttdesign.analysis.closed_loop.OpenLoop`). A filter adds ``v`` to the torque command::

    v = Q e + G d2r,    e = (y - r) - T_ev v,    d2r = (1 - z^-1)^2 r

``y`` the measured angle, ``r`` the commanded angle, ``T_ev`` the closed loop of ``K0`` from
``v`` (the drive's command, where the margins' injection enters) to ``y - r``, ``Q`` and ``G``
stable and strictly proper (the servo's one-period computation delay is kept). The filter's
``e`` holds what the disturbances do to the measured tracking error and nothing of ``v``, so
every closed-loop map is affine in the filter: ``T(Q, G) = T0 + T_zv (Q T_ew + G d2 T_rw)``,
``Q = G = 0`` is the design's loop, and every stable ``Q`` gives an internally stable loop
(Boyd and Barratt 1991, ch. 7: with ``T_ew`` the closed loop's measurement map, every
stabilizing controller of the axis is one of these for some stable ``Q``). The estimator's
innovation would not do: the estimator reads the drive's modelled torque, so ``v`` reaches
its innovation only through what its two-state model leaves out, and a filter of the
innovation would hardly move the loop at the drive (the margins) while it moves the rest.
``G`` filters the command (its double zero at ``z = 1`` leaves a ramp alone): without it
``Q`` could not tell the command noise phi1 from the sensor noise phi3 (both enter ``e``).

``Q`` and ``G`` are finite sums of orthonormal basis functions (:class:`OrthonormalBasis`: the
Takenaka-Malmquist cascade of real poles log-spaced in frequency, resonant pole pairs at each
harmonic's frequency for ``Q`` and pure delays, grown by :data:`BASIS_LEVELS` until the optimum
moves less than :data:`BASIS_TOLERANCE`). The statistic is the closed form's
(:mod:`ttdesign.analysis.interval`): the broadband noises through the interval weighting (one
Lyapunov equation of the regressors), each harmonic at its own frequency; it is a convex
quadratic ``[1 c]' Gamma [1 c]`` in the coefficients ``c``. The constraints, on a frequency grid
refined where they bind, each a second-order cone on the real and imaginary parts of an
affine response:

- at the drive's command (the tuner's margins, :func:`ttdesign.analysis.margins.loop_model`)
  and at the gimbal torque (a plant gain the drive's modelled torque does not carry: the
  inertia, the torque reaching the gimbal), ``|S| <= Ms`` with ``Ms`` the smaller of
  ``1 / (2 sin(PM / 2))`` and ``k / (k - 1)`` (``k`` the gain margin as a ratio; 1.31 for 6 dB
  and 45 deg: the phase margin and the gain's rise) and ``|T| = |1 - S| <= k / (k - 1)`` (2:
  the gain's fall), together the classical margins at both break points;
- ``|T| <= 1/2`` at the drive from the crossover limit (the bearing's natural frequency over
  ``tuning.bandwidth_factor``) to Nyquist: ``|L| < 1`` there, no crossover near the bearing's
  suspension and unmodelled modes;
- the peak torque following ``tuning.max_acceleration`` (the tuner's model,
  :func:`~ttdesign.analysis.margins.peak_torque_of`) within the motor's.

Where the design's loop breaks a bound, the bound starts at the loop's own value, so that
``Q = G = 0`` stays feasible and the result is never worse than the design's loop; the
classical margins of the result are computed again (:func:`~ttdesign.analysis.margins.loop_margins`)
and the bounds tightened until they hold. One program per axis and rate, solved by Drake's
Clarabel (interior point, conic): a global optimum for the basis.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from collections.abc import Sequence

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram, ScsSolver
from scipy import linalg

from ttdesign.analysis.closed_loop import Controller, close_loop, with_filter
from ttdesign.analysis.interval import IntervalProblem
from ttdesign.analysis.linearize import (
    LinearModel,
    MarginalModeError,
    discrete_lyapunov,
    minimal_realization,
    simulate_linear,
)
from ttdesign.analysis.margins import (
    TORQUE_SECONDS,
    Margins,
    bearing_frequency,
    gain_margins,
    holding_torque,
    loop_margins,
    parabolic_command,
)
from ttdesign.analysis.parallel import map_tasks
from ttdesign.analysis.rate_stability import RateAnalyzer, interval_problem
from ttdesign.design import Design, YoulaAxis
from ttdesign.models.kinematics import AXIS_NAMES
from ttdesign.models.systems.youla import OrthonormalBasis, YoulaFilterParams, YoulaSchedule, section_pairs

__all__ = [
    "BASIS_LEVELS",
    "BASIS_TOLERANCE",
    "MarginBounds",
    "MarginLimit",
    "OrthonormalBasis",
    "TorqueResponse",
    "YoulaPoint",
    "YoulaProgram",
    "basis_at",
    "break_points",
    "check_grid",
    "margin_bounds",
    "margin_limit",
    "margin_limits",
    "band_edges",
    "compact_filter",
    "design_schedule",
    "schedule_section",
    "with_schedule",
    "balanced",
    "minimal",
    "reduced_filter",
    "response_margins",
    "youla_filter",
    "loop_maps",
    "optimum",
    "plant_gain_figures",
    "plant_gain_loop",
    "rate_band",
    "youla_loop",
    "youla_maps",
]

#: Basis levels tried, in order (each doubles the density of the previous one and holds it).
BASIS_LEVELS = (0, 1, 2)
#: The optimum has stopped moving when one level lowers it (in ppm) by less than this.
BASIS_TOLERANCE = 0.01
#: Highest frequency of the real poles, as a fraction of Nyquist.
TOP_FRACTION = 0.5
#: Every pole of the filter settles (time constant) within this many revolutions of the axis at
#: the rate. Slower poles lower the statistic further (the limit of any LTI loop is approached
#: by loops whose poles approach the unit circle: the interval weight does not see a slow
#: drift, and an internal model of zero width removes its harmonic for free), but the filter
#: would then take longer than that to settle, and a rate test would wait for it.
SETTLE_REVOLUTIONS = 1.0
#: Log-spaced frequencies of the check of every solution (besides those about each resonance).
CHECK_POINTS = 2400
#: Largest number of rounds of adding the frequencies (and torque steps) where a solution
#: breaks a constraint (at most ``ADDED`` per family and round), and of tightening the bounds
#: until the classical margins hold.
REFINE_ROUNDS, ADDED, TIGHTEN_ROUNDS = 40, 24, 6
#: Relative slack of a constraint's check (the solver's own tolerance is 1e-8).
CHECK_TOLERANCE = 1e-6
#: |T| at the drive above the crossover limit: |L| < 1 there.
BAND_PEAK = 0.5
#: ``|Q dT|`` over the rate band: the filter's model of ``T_ev`` is the design rate's, and the
#: plant moves with the rate (the friction's linearization); at 1/2 every plant of the band is
#: stable with the filter and the loop's maps move by at most a factor 2 from the affine ones.
SPREAD_GAIN = 0.5
#: Rates of the band (log-spaced, its ends included) whose mean statistic the filter minimises:
#: a loop tuned to one interval alone parks its noise where that interval's weight is zero (at
#: multiples of ``1 / (N T)``), which the next rate's interval sees.
BAND_RATES = 5

# The closed loop's inputs and outputs this module reads (:func:`youla_maps`).
_CMD, _SENSOR, _TORQUE, _V = 0, 3, 4, 6
_Z, _E, _C, _M, _TAU = 0, 1, 2, 3, 4


# -- the basis -----------------------------------------------------------------------------------


def _levels(lo: float, hi: float, level: int) -> np.ndarray:
    """Log-spaced values from ``lo`` to ``hi``, ``2^(level + 1)`` per decade on a grid anchored
    at ``hi``: each level holds the previous one."""
    per = 2 ** (level + 1)
    k = np.arange(0, math.floor(per * math.log10(hi / lo)) + 1)
    return hi * 10.0 ** (-k / per)


def basis_at(problem: IntervalProblem, level: int, resonances: bool) -> OrthonormalBasis:
    """The basis at one rate (``problem`` holds one): every pole settles (time constant)
    within :data:`SETTLE_REVOLUTIONS` of the axis at the rate, ``tau``. Real poles log-spaced
    from ``1 / (2 pi tau)`` to ``TOP_FRACTION`` of Nyquist, ``2^(level + 1)`` per decade;
    ``4 * 2^level`` delays; with ``resonances``, pole pairs at each harmonic's (aliased)
    frequency, damping ratios log-spaced from 1 down to the least that settles within ``tau``,
    ``2^level`` per decade (a harmonic sits at ``order theta0 / (N T)``, below the interval's
    frequency for orders under 57 over 1 deg)."""
    period = problem.period
    settle = SETTLE_REVOLUTIONS * 2 * math.pi / abs(float(problem.rates[0]))
    top = TOP_FRACTION * 0.5 / period
    lowest = min(1.0 / (2 * math.pi * settle), top)
    poles: list[float | complex] = [math.exp(-2 * math.pi * f * period) for f in _levels(lowest, top, level)]
    if resonances:
        live = problem.harmonic_factor[0] > 0.0
        turns = np.abs(np.angle(np.exp(1j * problem.harmonic_omega[0][live] * period)))
        for theta in np.unique(np.round(turns, 12)):
            least = period / settle / theta  # the damping of a time constant ``settle``
            if theta > 0.999 * math.pi or least >= 1.0:
                continue
            for zeta in _levels(least, 1.0, level - 1):
                poles.append(complex(np.exp((-zeta + 1j) * theta)))
    poles += [0.0] * (4 * 2**level)
    return OrthonormalBasis(tuple(poles))


# -- the closed loop of the design's controller -----------------------------------------------------


def youla_maps(analyzer: RateAnalyzer, axis: int, rate: float, controller: Controller | None = None) -> LinearModel:
    """The closed loop of ``axis`` at ``rate`` (rad/s) for ``controller`` (default the
    design's, its own Youla filter of the rate's band included) in the form the program reads
    (:func:`loop_maps`)."""
    plant = analyzer.open_loop(axis).plant_at(rate)
    controller = controller or analyzer.loop_controller(axis, rate)
    return loop_maps(close_loop(plant, controller, axis, measurements=True), axis)


def loop_maps(loop: LinearModel, axis: int) -> LinearModel:
    """A closed loop of :func:`~ttdesign.analysis.closed_loop.close_loop` (with the
    measurements) with the outputs the program reads: the angle, the measured tracking error
    ``y - r`` (rad), the controller's torque command, the drive's modelled torque and the axis
    torque (N m); the inputs as they are (the injection at the drive's command is where the
    filter's ``v`` enters)."""
    n = AXIS_NAMES[axis]
    rows = [loop.output_index(k) for k in (f"state[{axis}]", f"{n}_measured_angle", f"{n}_torque_command")]
    rows += [loop.output_index(f"{n}_modelled_torque"), loop.output_index(f"{n}_axis_torque")]
    c, d = loop.C[rows], loop.D[rows].copy()
    d[_E, _CMD] -= 1.0  # y - r
    if d[_Z, _V] != 0.0 or d[_E, _V] != 0.0:
        raise ValueError("the angle or the measurement has a direct term from the drive's command")
    names = ["angle", "tracking_error", "torque_command", "modelled_torque", "axis_torque"]
    return LinearModel(loop.A, loop.B, c, d, loop.period, loop.input_names, names)


@dataclasses.dataclass(frozen=True)
class MarginBounds:
    """The program's bounds (1, on responses): the sensitivity and complementary sensitivity
    at the drive's command and at the gimbal torque, ``|T|`` at the drive above
    ``band_omega`` (rad/s), the peak torque (N m), and ``|Q dT|`` over the rate band's plants
    (``dT`` the change of ``T_ev`` from the design rate's plant: below 1, every plant of the
    band is stable with the filter, by the small-gain theorem)."""

    sensitivity: float
    complementary: float
    torque_sensitivity: float
    torque_complementary: float
    band: float
    band_omega: float
    peak_torque: float
    spread: float = math.inf


def margin_bounds(gain_margin_db: float, phase_margin: float, band_omega: float, peak_torque: float) -> MarginBounds:
    """The bounds that imply a gain margin ``gain_margin_db`` (both ways) and a phase margin
    ``phase_margin`` (rad) at both break points, no crossover above ``band_omega`` (rad/s) and
    the motor's ``peak_torque`` (N m): ``|S| <= min(1 / (2 sin(PM / 2)), k / (k - 1))`` (the
    Nyquist curve outside that circle about -1: the phase margin, and the gain may rise by
    ``k``), ``|1 - S| <= k / (k - 1)`` (it may fall by ``k``)."""
    k = 10.0 ** (gain_margin_db / 20.0)
    rise = k / (k - 1.0)
    s = min(1.0 / (2.0 * math.sin(phase_margin / 2.0)), rise)
    return MarginBounds(s, rise, s, rise, BAND_PEAK, band_omega, peak_torque, SPREAD_GAIN)


# -- the program's data at one rate ------------------------------------------------------------------


def _second_difference(z: np.ndarray) -> np.ndarray:
    return (1.0 - 1.0 / z) ** 2


@dataclasses.dataclass
class YoulaProgram:
    """What the program of one axis and rate is made of (SI): the design's closed loop
    (:func:`youla_maps`), the interval statistic's data at the rate (``problem``, one rate), the
    bases of ``Q`` and ``G`` (``None``: no command noise to filter) with the scales that make
    their coefficients of order one (N m per rad, and per rad of ``d2r``), the statistic's Gram
    matrix over ``[1, c]`` (rad^2; ``c`` the coefficients of ``Q`` then ``G``), for the peak
    torque the acceleration (rad/s^2) and the holding torque (N m), and the design's loop at the
    ends of the rate band the filter serves (same form as ``maps``)."""

    maps: LinearModel
    problem: IntervalProblem
    basis_q: OrthonormalBasis
    basis_g: OrthonormalBasis | None
    scale_q: float
    scale_g: float
    gram: np.ndarray
    acceleration: float
    hold: float
    neighbours: tuple[LinearModel, ...] = ()
    band_grams: tuple[np.ndarray, ...] = ()
    band_rates: tuple[float, ...] = ()

    @property
    def size(self) -> int:
        """Number of coefficients (``Q``'s, then ``G``'s)."""
        return self.basis_q.size + (self.basis_g.size if self.basis_g else 0)

    def variance(self, c: np.ndarray) -> float:
        """The statistic (rad^2) of the loop with coefficients ``c``."""
        x = np.concatenate([[1.0], c])
        return float(x @ self.gram @ x)

    def objective(self) -> np.ndarray:
        """The Gram matrix the program minimises: the mean of the band's (its own without a
        band)."""
        return np.mean(self.band_grams, axis=0) if self.band_grams else self.gram

    def band_variances(self, c: np.ndarray) -> np.ndarray:
        """The statistic (rad^2) at each rate of ``band_rates`` with coefficients ``c`` (the
        filter's maps are the design rate's: the plant hardly moves across a band)."""
        x = np.concatenate([[1.0], c])
        return np.array([float(x @ g @ x) for g in self.band_grams])

    def responses(self, omega: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """The sensitivities at the drive's command (``"S"``) and at the gimbal torque
        (``"S_torque"``) at ``omega`` (rad/s), each affine in the coefficients: ``(value of the
        design's loop, coefficients (len(omega), size))``; ``T = 1 - S``."""
        h = self.maps.frequency_response(omega)
        beta = self.scale_q * self.basis_q.response(np.exp(1j * omega * self.maps.period))
        pad = np.zeros((omega.size, self.size - self.basis_q.size), dtype=complex)
        s0 = 1.0 + h[:, _C, _V]
        t0 = 1.0 + h[:, _M, _TORQUE]
        spread = np.zeros(omega.size)
        for other in self.neighbours:
            spread = np.maximum(spread, np.abs(other.frequency_response(omega)[:, _E, _V] - h[:, _E, _V]))
        return {
            "S": (s0, np.hstack([(s0 * h[:, _E, _V])[:, None] * beta, pad])),
            "S_torque": (t0, np.hstack([(h[:, _M, _V] * h[:, _E, _TORQUE])[:, None] * beta, pad])),
            "spread": (np.zeros(omega.size, dtype=complex), np.hstack([spread[:, None] * beta, pad])),
        }

    def torque(self) -> TorqueResponse:
        """The axis torque (N m) following the parabolic command of the peak-torque model for
        :data:`~ttdesign.analysis.margins.TORQUE_SECONDS`, affine in the coefficients."""
        m, period = self.maps, self.maps.period
        command = parabolic_command(self.acceleration, period, round(TORQUE_SECONDS / period))
        inputs = m.input_names
        base = simulate_linear(m.select(inputs[:2], [m.output_names[_TAU]]), command)[:, 0]
        to_torque = m.select([inputs[_V]], [m.output_names[_TAU]])
        error = simulate_linear(m.select(inputs[:2], [m.output_names[_E]]), command)
        drives = [simulate_linear(to_torque, self.scale_q * error)]
        if self.basis_g is not None:
            r = command[:, :1]
            d2 = r - 2.0 * np.vstack([[[0.0]], r[:-1]]) + np.vstack([[[0.0], [0.0]], r[:-2]])
            drives.append(simulate_linear(to_torque, self.scale_g * d2))
        bases = [self.basis_q] + ([self.basis_g] if self.basis_g is not None else [])
        return TorqueResponse(base, tuple(bases), tuple(drives), self.hold)

    @classmethod
    def build(
        cls,
        analyzer: RateAnalyzer,
        axis: int,
        rate: float,
        level: int,
        controller: Controller | None = None,
        band: Sequence[float] = (),
    ) -> YoulaProgram:
        """The program's data for ``axis`` at ``rate`` (rad/s) around ``controller`` (default
        the design's loop) with the bases of ``level``; ``band``: the rates (rad/s) at the ends
        of the rate band the filter is to serve."""
        maps = youla_maps(analyzer, axis, rate, controller)
        problem = interval_problem(analyzer, axis, np.array([float(rate)]), maps.input_names)
        acceleration = analyzer.design.tuning.max_acceleration[axis]
        program = cls.of_maps(maps, problem, level, acceleration, holding_torque(analyzer, axis))
        program.neighbours = tuple(youla_maps(analyzer, axis, r, controller) for r in band if r != rate)
        if band:
            rates = np.geomspace(min(band), max(band), BAND_RATES)
            program.band_rates = tuple(float(r) for r in rates)
            program.band_grams = tuple(
                _gram(
                    maps,
                    interval_problem(analyzer, axis, np.array([r]), maps.input_names),
                    program.basis_q,
                    program.basis_g,
                    program.scale_q,
                    program.scale_g,
                )
                for r in program.band_rates
            )
        return program

    @classmethod
    def of_maps(
        cls, maps: LinearModel, problem: IntervalProblem, level: int, acceleration: float = 0.0, hold: float = 0.0
    ) -> YoulaProgram:
        """The program's data for a closed loop in :func:`loop_maps`'s form and the interval
        statistic's data at its rate (``problem``, one rate), with the bases of ``level``."""
        basis_q = basis_at(problem, level, resonances=True)
        cols = list(problem.broadband_columns)
        command = _CMD in cols and problem.broadband_rms[0, cols.index(_CMD)] > 0.0
        basis_g = basis_at(problem, level, resonances=False) if command else None
        omega = np.geomspace(2 * math.pi * 1e-3, math.pi / maps.period, 64)
        h = maps.frequency_response(omega)
        scale_q = 1.0 / np.abs(h[:, _E, _V]).max()
        scale_g = 1.0 / np.abs(h[:, _Z, _V] * _second_difference(np.exp(1j * omega * maps.period))).max()
        gram = _gram(maps, problem, basis_q, basis_g, scale_q, scale_g)
        return cls(maps, problem, basis_q, basis_g, scale_q, scale_g, gram, acceleration, hold)


def _bank(basis: OrthonormalBasis, signal: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
    """The basis functions applied to ``signal`` (steps, 1): (steps, size); with ``rows``
    (k, size), those combinations of them: (steps, k)."""
    a, b, c = basis.matrices()
    if rows is not None:
        c = rows @ c
    bank = LinearModel(a, b[:, None], c, np.zeros((c.shape[0], 1)), 1.0, ["in"], [f"f{i}" for i in range(c.shape[0])])
    return simulate_linear(bank, signal)


@dataclasses.dataclass
class TorqueResponse:
    """The axis torque of the peak-torque model (N m per step), affine in the coefficients:
    the design's loop's (``base``) plus each basis's functions driven by its signal (the
    torque ``v`` makes through ``Q``'s or ``G``'s input), ``hold`` the holding torque."""

    base: np.ndarray
    bases: tuple[OrthonormalBasis, ...]
    drives: tuple[np.ndarray, ...]
    hold: float
    _full: np.ndarray | None = None

    def of(self, c: np.ndarray) -> np.ndarray:
        """The torque at coefficients ``c`` (one simulation per basis)."""
        out, at = self.base.copy(), 0
        for basis, drive in zip(self.bases, self.drives, strict=True):
            out += _bank(basis, drive, c[None, at : at + basis.size])[:, 0]
            at += basis.size
        return out

    def rows(self, steps: Sequence[int]) -> np.ndarray:
        """The coefficients' rows at ``steps`` (the whole banks simulated once, on first use)."""
        if self._full is None:
            self._full = np.hstack([_bank(b, d) for b, d in zip(self.bases, self.drives, strict=True)])
        return self._full[list(steps)]


def _regressors(maps: LinearModel, problem: IntervalProblem, basis_q, basis_g, scale_q: float, scale_g: float):
    """One system from the broadband noises (unit white, scaled by their rms) to the angle of
    the design's loop and to each basis function's share of it: states the loop driven by the
    noises, a copy driven by ``v = scale_q e`` (``T_zv T_ew``) and the bank of ``Q``; with
    ``G``, two delays of the command noise, a copy driven by ``scale_g d2r`` and ``G``'s bank
    (SISO maps commute, so the banks sit after the loop's copies)."""
    cols = list(problem.broadband_columns)
    rms = problem.broadband_rms[0]
    n, nw = maps.A.shape[0], len(cols)
    aq, bq, cq = basis_q.matrices()
    parts = [n, n, aq.shape[0]] + ([2, n, basis_g.size] if basis_g is not None else [])
    at = np.cumsum([0, *parts])
    a = np.zeros((at[-1], at[-1]))
    b = np.zeros((at[-1], nw))
    bv = maps.B[:, _V]
    a[: at[1], : at[1]] = maps.A
    b[: at[1]] = maps.B[:, cols] * rms
    a[at[1] : at[2], at[1] : at[2]] = maps.A
    a[at[1] : at[2], : at[1]] = scale_q * np.outer(bv, maps.C[_E])
    b[at[1] : at[2]] = scale_q * np.outer(bv, maps.D[_E, cols] * rms)
    a[at[2] : at[3], at[2] : at[3]] = aq
    a[at[2] : at[3], at[1] : at[2]] = np.outer(bq, maps.C[_Z])
    rows = [np.zeros((1, at[-1])), np.zeros((cq.shape[0], at[-1]))]
    rows[0][0, : at[1]] = maps.C[_Z]
    rows[1][:, at[2] : at[3]] = cq
    if basis_g is not None:
        j = cols.index(_CMD)
        ag, bg, cg = basis_g.matrices()
        a[at[3] + 1, at[3]] = 1.0  # d2 <- d1; d1 <- w
        b[at[3], j] = rms[j]
        d2 = np.zeros(at[-1])  # d2r = w - 2 d1 + d2 (the delays hold the scaled noise)
        d2[at[3]], d2[at[3] + 1] = -2.0, 1.0
        a[at[4] : at[5], at[4] : at[5]] = maps.A
        a[at[4] : at[5]] += scale_g * np.outer(bv, d2)
        b[at[4] : at[5], j] = scale_g * bv * rms[j]
        a[at[5] :, at[5] :] = ag
        a[at[5] :, at[4] : at[5]] = np.outer(bg, maps.C[_Z])
        rows.append(np.zeros((cg.shape[0], at[-1])))
        rows[2][:, at[5] :] = cg
    c = np.vstack(rows)
    d = np.zeros((c.shape[0], nw))
    d[0] = maps.D[_Z, cols] * rms
    return a, b, c, d


def _gram(maps: LinearModel, problem: IntervalProblem, basis_q, basis_g, scale_q: float, scale_g: float) -> np.ndarray:
    """The statistic's Gram matrix over ``[1, c]`` (rad^2): the broadband part
    ``2 R(0) - R(N) - R(N)'`` of the regressors (:func:`_regressors`; ``R(N)`` interpolated
    between the whole periods, as the closed form does), and each harmonic's
    ``(1 - cos(order theta0)) Re(conj(h) h')`` of its angle phasor and its shares."""
    a, b, c, d = _regressors(maps, problem, basis_q, basis_g, scale_q, scale_g)
    p = discrete_lyapunov(a, b @ b.T)
    r0 = c @ p @ c.T + d @ d.T
    v = a @ p @ c.T + b @ d.T
    steps = float(problem.steps[0])
    k0, f = math.floor(steps), steps - math.floor(steps)
    row = c @ np.linalg.matrix_power(a, k0 - 1) if k0 >= 1 else None
    r_k0 = r0 if row is None else row @ v
    r_k1 = c @ v if row is None else row @ (a @ v)
    lag = (1.0 - f) * r_k0 + f * r_k1
    gram = 2.0 * r0 - lag - lag.T
    live = problem.harmonic_factor[0] > 0.0
    weights, omega, factor = (
        problem.harmonic_weights[0][live],
        problem.harmonic_omega[0][live],
        problem.harmonic_factor[0][live],
    )
    if omega.size:
        h = maps.frequency_response(omega)
        z = np.exp(1j * omega * maps.period)
        angle = np.einsum("hm,hm->h", h[:, _Z], weights)
        error = np.einsum("hm,hm->h", h[:, _E], weights)
        parts = [angle[:, None], (scale_q * h[:, _Z, _V] * error)[:, None] * basis_q.response(z)]
        if basis_g is not None:
            share = scale_g * h[:, _Z, _V] * _second_difference(z) * weights[:, _CMD]
            parts.append(share[:, None] * basis_g.response(z))
        vec = np.hstack(parts)
        gram += np.einsum("h,hi,hj->ij", factor, np.conj(vec), vec).real
    # A variance: positive semidefinite, but the weight's differences of slow states leave
    # roundoff-negative eigenvalues (1e-10 of the largest); they are set to zero.
    values, vectors = np.linalg.eigh(0.5 * (gram + gram.T))
    return (vectors * np.maximum(values, 0.0)) @ vectors.T


# -- the program ----------------------------------------------------------------------------------

#: The constraint families: (response, which side of S, bound field of MarginBounds, text).
_FAMILIES = (
    ("S", "S", "sensitivity", "|S| at the drive's command"),
    ("T", "S", "complementary", "|T| = |1 - S| at the drive's command"),
    ("S_torque", "S_torque", "torque_sensitivity", "|S| at the gimbal torque"),
    ("T_torque", "S_torque", "torque_complementary", "|T| = |1 - S| at the gimbal torque"),
    ("band", "S", "band", "|T| at the drive's command above the crossover limit"),
    ("spread", "spread", "spread", "|Q (T_ev' - T_ev)| over the plants of the rate band"),
)
#: The families bounded by ``|1 - value|`` (the complementary sensitivities); the others by ``|value|``.
_COMPLEMENTS = ("T", "T_torque", "band")


def _family_values(family: str, responses: dict, c: np.ndarray | None) -> np.ndarray:
    """``|S|`` or ``|1 - S|`` of a family at the coefficients ``c`` (None: the design's loop)."""
    s0, coeff = responses[_FAMILIES_BY_NAME[family][1]]
    s = s0 if c is None else s0 + coeff @ c
    return np.abs(1.0 - s) if family in _COMPLEMENTS else np.abs(s)


_FAMILIES_BY_NAME = {f[0]: f for f in _FAMILIES}


def _constraint_rows(family: str, responses: dict, where: np.ndarray):
    """The affine rows ``(value0, coeff)`` of ``S`` (or of ``1 - S``) of a family at the grid
    indices ``where``."""
    s0, coeff = responses[_FAMILIES_BY_NAME[family][1]]
    if family in _COMPLEMENTS:
        return 1.0 - s0[where], -coeff[where]
    return s0[where], coeff[where]


@dataclasses.dataclass
class _Active:
    """The frequencies (indices into the program's grid) and torque steps each family is
    constrained at, grown round by round where a solution breaks a bound."""

    frequencies: dict[str, set[int]]
    steps: set[int]


def _whitening(hessian: np.ndarray) -> np.ndarray:
    """``W`` with ``W' H W = I`` for the objective's Hessian ``H`` with its eigenvalues below
    ``1e-12`` of the largest raised to that (they span more than ten orders of magnitude, and
    the smallest are roundoff): the program is solved for ``p``, ``c = W p``, its steps well
    scaled. The raise is a ridge on directions the statistic does not see, which keeps the
    program bounded there (a roundoff linear term would otherwise run off along them) and
    moves the optimum by a part in 1e12."""
    values, vectors = np.linalg.eigh(0.5 * (hessian + hessian.T))
    scale = np.maximum(values, max(float(values.max()), 1e-300) * 1e-12)
    return vectors / np.sqrt(scale)


def _solve(program: YoulaProgram, grid: np.ndarray, responses: dict, bounds: MarginBounds, active: _Active, torque):
    """One conic program: minimise the statistic (scaled by the design's loop's) over the
    coefficients with the constraints at the active frequencies and torque steps, each named.
    Returns the coefficients and the solver's result (Clarabel; SCS where Clarabel fails)."""
    g = program.objective() / program.gram[0, 0]
    w = _whitening(g[1:, 1:])
    prog = MathematicalProgram()
    p = prog.NewContinuousVariables(program.size, "p")
    cost = prog.AddQuadraticCost(2.0 * np.eye(program.size), 2.0 * (w.T @ g[1:, 0]), g[0, 0], p, is_convex=True)
    cost.evaluator().set_description(
        "1-deg interval statistic (broadband through the interval weight, every harmonic at its frequency),"
        f" the mean over {max(len(program.band_rates), 1)} rate(s) of the band"
    )
    for name, _, field, text in _FAMILIES:
        bound = getattr(bounds, field)
        for k in sorted(active.frequencies[name]):
            v0, coeff = _constraint_rows(name, responses, np.array([k]))
            row = coeff[0] @ w
            a = np.vstack([np.zeros(program.size), row.real, row.imag])
            binding = prog.AddLorentzConeConstraint(a, np.array([bound, v0[0].real, v0[0].imag]), p)
            binding.evaluator().set_description(f"{text} <= {bound:.4g} at {grid[k] / (2 * math.pi):.5g} Hz")
    if active.steps:
        steps = sorted(active.steps)
        rows, base = torque.rows(steps) @ w, torque.base[steps]
        room = bounds.peak_torque - torque.hold
        binding = prog.AddLinearConstraint(rows, -room - base, room - base, p)
        binding.evaluator().set_description(
            f"peak torque <= {bounds.peak_torque:.4g} N m following the largest commanded acceleration"
        )
    result = ClarabelSolver().Solve(prog)
    if not result.is_success():
        result = ScsSolver().Solve(prog)
    return w @ np.asarray(result.GetSolution(p)), result


def check_grid(program: YoulaProgram) -> np.ndarray:
    """The frequencies (rad/s) every solution is checked at: log-spaced from below the
    slowest pole of the bases (or 1 mHz) to Nyquist, with points about each resonance of
    ``Q`` at its damping's width."""
    period = program.maps.period
    poles = [p for p in program.basis_q.sections if p != 0.0]
    low = min([2 * math.pi * 1e-3] + [abs(math.log(abs(p))) / period / 3.0 for p in poles])
    nyquist = math.pi / period * (1.0 - 1e-9)
    extra = []
    for p in poles:
        if isinstance(p, complex):
            w, width = np.angle(p) / period, -math.log(abs(p)) / period
            extra += list(w + width * np.array([-3.0, -1.0, -0.3, 0.0, 0.3, 1.0, 3.0]))
    extra = np.array([w for w in extra if low <= w <= nyquist])
    return np.unique(np.concatenate([np.geomspace(low, nyquist, CHECK_POINTS), extra]))


def _violations(values: np.ndarray, bound: float, allowed: np.ndarray, count: int) -> list[int]:
    """Indices where ``values`` break ``bound`` (beyond the check's tolerance), the largest
    local peaks first, at most ``count``."""
    over = (values > bound * (1.0 + CHECK_TOLERANCE)) & allowed
    if not over.any():
        return []
    padded = np.concatenate([[-np.inf], values, [-np.inf]])
    peak = (padded[1:-1] >= padded[:-2]) & (padded[1:-1] >= padded[2:])
    picked = np.flatnonzero(over & peak)
    if picked.size == 0:
        picked = np.flatnonzero(over)
    return [int(k) for k in picked[np.argsort(-values[picked])][:count]]


def _domains(grid: np.ndarray, bounds: MarginBounds) -> dict[str, np.ndarray]:
    """Where each family holds: everywhere, the band from its frequency up."""
    everywhere = np.ones(grid.size, dtype=bool)
    return {name: (grid >= bounds.band_omega if name == "band" else everywhere) for name, *_ in _FAMILIES}


def _start_bounds(bounds: MarginBounds, responses: dict, domains: dict, torque: TorqueResponse) -> MarginBounds:
    """The bounds, each raised to the design's loop's own value where that breaks it, so
    that the design's loop is feasible."""
    raised = {}
    for name, _, field, _ in _FAMILIES:
        values = _family_values(name, responses, None)[domains[name]]
        own = float(values.max()) * (1.0 + 10 * CHECK_TOLERANCE) if values.size else 0.0
        raised[field] = max(getattr(bounds, field), own)
    own_torque = float(np.abs(torque.base).max()) + torque.hold
    raised["peak_torque"] = max(bounds.peak_torque, own_torque * (1.0 + 10 * CHECK_TOLERANCE))
    return dataclasses.replace(bounds, **raised)


def _refined(program: YoulaProgram, grid: np.ndarray, responses: dict, bounds: MarginBounds, torque: TorqueResponse):
    """The program solved without the constraints, then again with the frequencies and
    torque steps where the solution breaks a bound added (the largest peaks of each family,
    :data:`ADDED` a round), until none does or :data:`REFINE_ROUNDS` have passed:
    ``(coefficients, solver result, rounds, whether every constraint holds on the grid)``."""
    domains = _domains(grid, bounds)
    active = _Active({name: set() for name, *_ in _FAMILIES}, set())
    for rounds in range(1, REFINE_ROUNDS + 1):
        c, result = _solve(program, grid, responses, bounds, active, torque)
        if not result.is_success():
            return np.zeros(program.size), result, rounds, False
        added = 0
        for name, _, field, _ in _FAMILIES:
            new = set(_violations(_family_values(name, responses, c), getattr(bounds, field), domains[name], ADDED))
            added += len(new - active.frequencies[name])
            active.frequencies[name] |= new
        steps = set(
            _violations(np.abs(torque.of(c)) + torque.hold, bounds.peak_torque, torque.base == torque.base, ADDED)
        )
        added += len(steps - active.steps)
        active.steps |= steps
        if added == 0:
            return c, result, rounds, True
    return c, result, rounds, False


# -- the filter and its loop ------------------------------------------------------------------------


def youla_filter(program: YoulaProgram, c: np.ndarray) -> YoulaFilterParams:
    """The filter of coefficients ``c`` (what the Diagram's Youla filter runs): the model of
    ``T_ev`` (the design's closed loop from ``v`` to ``y - r``, its minimal realization: the
    loop's other states neither reach nor see it), ``Q``'s and ``G``'s bases with their
    weights (``c`` times the scales)."""
    maps = program.maps
    a, b, cm = minimal_realization(maps.A, maps.B[:, [_V]], maps.C[[_E]])
    mq = program.basis_q.size
    g_sections = program.basis_g.sections if program.basis_g is not None else ()
    return YoulaFilterParams.of(
        maps.period,
        (a, b[:, 0], cm[0]),
        program.basis_q.sections,
        program.scale_q * c[:mq],
        g_sections,
        program.scale_g * c[mq:],
    )


def youla_loop(analyzer: RateAnalyzer, axis: int, rate: float, filt: YoulaFilterParams | None) -> LinearModel:
    """The closed loop of ``axis`` at ``rate`` (rad/s) with the design's controller and the
    filter ``filt`` adding to its torque command (the outputs of
    :func:`~ttdesign.analysis.closed_loop.close_loop` with the measurements)."""
    controller = analyzer.loop_controller(axis, rate)
    if filt is not None:
        controller = with_filter(controller, *filt.matrices())
    return close_loop(analyzer.open_loop(axis).plant_at(rate), controller, axis, measurements=True)


def break_points(loop: LinearModel, axis: int) -> tuple[LinearModel, LinearModel]:
    """The loop broken at the drive's command (injection to torque command: the tuner's
    margins) and at the gimbal torque (torque noise to the drive's modelled torque: a gain
    on the torque the gimbal receives, which the modelled torque does not carry)."""
    n = AXIS_NAMES[axis]
    drive = loop.select([f"{n}_torque_injection"], [f"{n}_torque_command"])
    return drive, loop.select([f"{n}_torque_noise"], [f"{n}_modelled_torque"])


# -- one axis and rate ----------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class YoulaPoint:
    """The best loop with margins at one rate (SI inside; ``ppm`` properties): the statistic
    of the program's optimum and of the design's loop (rad^2), the basis level that converged
    and its size, the optimum (the mean statistic over the band) at each level tried (rad^2),
    the classical margins of the result
    at the drive's command and at the gimbal torque, its peak torque (N m), the bounds it was
    solved with, the solver's status, whether the margins of ``[tuning]`` hold (false only when
    no loop was found that keeps them: then the design's loop), the program (for the filter)
    and its coefficients."""

    axis: int
    rate: float
    interval: float
    variance: float
    design_variance: float
    level: int
    basis_size: int
    history: tuple[float, ...]
    drive_margins: Margins
    torque_margins: Margins
    peak_torque: float
    bounds: MarginBounds
    status: str
    margins_met: bool
    seconds: float
    program: YoulaProgram = dataclasses.field(repr=False, compare=False)
    coefficients: np.ndarray = dataclasses.field(repr=False, compare=False)
    #: Each level's ``(program, coefficients, margins_met)``, for the smallest good filter.
    solutions: tuple = dataclasses.field(default=(), repr=False, compare=False)

    @property
    def ppm(self) -> float:
        """The limit with margins: the program's optimum (ppm over theta0)."""
        return math.sqrt(max(self.variance, 0.0)) / self.interval * 1e6

    @property
    def design_ppm(self) -> float:
        """The design's loop as given (``Q = G = 0``), ppm."""
        return math.sqrt(max(self.design_variance, 0.0)) / self.interval * 1e6

    @property
    def converged(self) -> bool:
        """Whether the last basis level moved the optimum by less than :data:`BASIS_TOLERANCE`."""
        return _settled(self.history)

    def filter(self) -> YoulaFilterParams:
        """The exact filter of the optimum (:func:`youla_filter`)."""
        return youla_filter(self.program, self.coefficients)


def _settled(history: Sequence[float]) -> bool:
    """Whether the last of the optima ``history`` (rad^2) is within :data:`BASIS_TOLERANCE`
    (in ppm) of the one before."""
    if len(history) < 2:
        return False
    last, before = (math.sqrt(max(v, 0.0)) for v in history[-2:][::-1])
    return before - last <= BASIS_TOLERANCE * last


def optimum(program: YoulaProgram, bounds: MarginBounds) -> tuple[np.ndarray, str, bool]:
    """The program's optimum under ``bounds`` (a bound of ``inf`` drops its family):
    ``(coefficients, the solver's status, whether every constraint holds on the check grid)``."""
    grid = check_grid(program)
    c, result, rounds, held = _refined(program, grid, program.responses(grid), bounds, program.torque())
    return c, f"{result.get_solution_result().name} ({rounds} rounds)", held


def response_margins(program: YoulaProgram, c: np.ndarray, grid: np.ndarray, rate: float) -> tuple[Margins, Margins]:
    """The classical margins (:func:`~ttdesign.analysis.margins.gain_margins`) at the drive's
    command and at the gimbal torque of the loop with coefficients ``c``, from its exact
    sensitivities (``L = 1 / S - 1``), the crossings found on ``grid`` (rad/s)."""
    nyquist = math.pi / program.maps.period
    out = []
    for key in ("S", "S_torque"):

        def loop_gain(w: np.ndarray, key: str = key) -> np.ndarray:
            s0, coeff = program.responses(np.asarray(w, dtype=float))[key]
            return 1.0 / (s0 + coeff @ c) - 1.0

        out.append(gain_margins(loop_gain, nyquist, rate, grid))
    return out[0], out[1]


def _meets(margins: Margins, gain_db: float, phase_deg: float) -> bool:
    return margins.gain_margin_db >= gain_db * (1 - 1e-9) and margins.phase_margin_deg >= phase_deg * (1 - 1e-9)


def _tightened(bounds: MarginBounds, drive_fails: bool, torque_fails: bool, factor: float = 0.97) -> MarginBounds:
    """The bounds of a failing break point brought ``factor`` closer to 1 (``|S|``: toward 1;
    ``|T|``: down)."""
    out = bounds
    if drive_fails:
        out = dataclasses.replace(
            out, sensitivity=1.0 + factor * (out.sensitivity - 1.0), complementary=factor * out.complementary
        )
    if torque_fails:
        out = dataclasses.replace(
            out,
            torque_sensitivity=1.0 + factor * (out.torque_sensitivity - 1.0),
            torque_complementary=factor * out.torque_complementary,
        )
    return out


@dataclasses.dataclass(frozen=True)
class _Solved:
    program: YoulaProgram
    coefficients: np.ndarray
    bounds: MarginBounds
    margins: tuple[Margins, Margins]
    peak_torque: float
    status: str
    margins_met: bool


def rate_band(design: Design, rate: float) -> tuple[float, float]:
    """The rates (rad/s) a filter designed at ``rate`` serves: half a step of the Fig. 6 sweep
    either side (geometrically), within the rate range; a rate test knows its commanded rate,
    so the servo computer picks the band's filter."""
    t = design.rate_test
    step = (t.rate_max / t.rate_min) ** (0.5 / max(t.sweep_points - 1, 1))
    return max(abs(rate) / step, t.rate_min), min(abs(rate) * step, t.rate_max)


def _level(analyzer: RateAnalyzer, axis: int, rate: float, level: int, bounds: MarginBounds) -> _Solved:
    """The program at one basis level, its bounds tightened until the classical margins of the
    result hold (at most :data:`TIGHTEN_ROUNDS`; else the design's loop). The bounds start at
    the design's loop's own values where that loop breaks them but meets the classical margins
    (the bounds are sufficient, not necessary), so that it stays feasible."""
    design = analyzer.design
    gain_db, phase_deg = design.tuning.gain_margin_db, math.degrees(design.tuning.phase_margin)
    program = YoulaProgram.build(analyzer, axis, rate, level, band=rate_band(design, rate))
    grid = check_grid(program)
    responses = program.responses(grid)
    torque = program.torque()
    zero = np.zeros(program.size)
    own = response_margins(program, zero, grid, rate)
    own_met = all(_meets(m, gain_db, phase_deg) for m in own)
    if own_met:
        bounds = _start_bounds(bounds, responses, _domains(grid, bounds), torque)
    status = "not solved"
    for _ in range(TIGHTEN_ROUNDS):
        c, result, rounds, held = _refined(program, grid, responses, bounds, torque)
        status = f"{result.get_solution_result().name} ({rounds} rounds{'' if held else ', a bound still broken'})"
        x = np.concatenate([[1.0], c])
        if not held or (own_met and x @ program.objective() @ x > program.objective()[0, 0]):
            c, status = zero, status + "; the design's loop kept"
        margins = response_margins(program, c, grid, rate)
        fails = (not _meets(margins[0], gain_db, phase_deg), not _meets(margins[1], gain_db, phase_deg))
        if not any(fails) or not c.any():
            peak = float(np.abs(torque.of(c)).max()) + torque.hold
            return _Solved(program, c, bounds, margins, peak, status, not any(fails))
        bounds = _tightened(bounds, *fails)
    peak = float(np.abs(torque.base).max()) + torque.hold
    return _Solved(program, zero, bounds, own, peak, status + "; margins not met: the design's loop kept", own_met)


def margin_limit(analyzer: RateAnalyzer, axis: int, rate: float, levels: Sequence[int] = BASIS_LEVELS) -> YoulaPoint:
    """The best loop with margins of ``axis`` at ``rate`` (rad/s) around ``analyzer``'s design:
    the program at each basis level of ``levels`` in turn until the optimum moves by less than
    :data:`BASIS_TOLERANCE` (the bounds of :func:`margin_bounds` from ``[tuning]``)."""
    start = time.perf_counter()
    design = analyzer.design
    band = 2 * math.pi * bearing_frequency(design, axis) / design.tuning.bandwidth_factor
    base = margin_bounds(design.tuning.gain_margin_db, design.tuning.phase_margin, band, design.motor.peak_torque)
    history: list[float] = []
    solutions = []
    for level in levels:
        solved = _level(analyzer, axis, rate, level, base)
        x = np.concatenate([[1.0], solved.coefficients])
        history.append(float(x @ solved.program.objective() @ x))
        solutions.append((solved.program, solved.coefficients, solved.margins_met))
        if _settled(history):
            break
    program = solved.program
    return YoulaPoint(
        axis,
        float(rate),
        design.rate_test.interval,
        program.variance(solved.coefficients),
        float(program.gram[0, 0]),
        level,
        program.size,
        tuple(history),
        *solved.margins,
        solved.peak_torque,
        solved.bounds,
        solved.status,
        solved.margins_met,
        time.perf_counter() - start,
        program,
        solved.coefficients,
        tuple(solutions),
    )


# -- the sweep ----------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class MarginLimit:
    """What the limit study keeps of a :class:`YoulaPoint` (SI; ``ppm`` properties): the rate,
    the statistic of the best loop with margins and of the design's loop (rad^2), the basis
    level and size, whether the optimum had stopped moving, the least gain margin (dB, both
    ways) and phase margin (deg) of the two break points, the peak torque (N m), the status,
    whether the margins hold (false: no loop that keeps them was found, the design's loop)."""

    axis: int
    rate: float
    interval: float
    variance: float
    design_variance: float
    level: int
    basis_size: int
    converged: bool
    gain_margin_db: float
    phase_margin_deg: float
    peak_torque: float
    status: str
    margins_met: bool
    seconds: float

    @property
    def ppm(self) -> float:
        return math.sqrt(max(self.variance, 0.0)) / self.interval * 1e6

    @property
    def design_ppm(self) -> float:
        return math.sqrt(max(self.design_variance, 0.0)) / self.interval * 1e6

    @classmethod
    def of(cls, point: YoulaPoint) -> MarginLimit:
        drive, torque = point.drive_margins, point.torque_margins
        return cls(
            point.axis,
            point.rate,
            point.interval,
            point.variance,
            point.design_variance,
            point.level,
            point.basis_size,
            point.converged,
            min(drive.gain_margin_db, torque.gain_margin_db),
            min(drive.phase_margin_deg, torque.phase_margin_deg),
            point.peak_torque,
            point.status,
            point.margins_met,
            point.seconds,
        )


def _sweep_task(task) -> list[MarginLimit]:
    """One worker's share of :func:`margin_limits` (module level: the pool pickles it)."""
    design, axis, rates, levels = task
    analyzer = RateAnalyzer(design)
    return [MarginLimit.of(margin_limit(analyzer, axis, r, levels)) for r in rates]


def margin_limits(
    design: Design,
    axis: int,
    rates: Sequence[float],
    levels: Sequence[int] = BASIS_LEVELS,
    analyzer: RateAnalyzer | None = None,
    workers: int = 1,
) -> list[MarginLimit]:
    """The best loop with margins of ``axis`` at each of ``rates`` (rad/s) around ``design``'s
    loop (:func:`margin_limit`), in ``workers`` processes (each linearizes the axis once; the
    rates dealt out in turn), or in this one with ``analyzer``."""
    rates = [float(r) for r in rates]
    if workers <= 1 or len(rates) < 2:
        analyzer = analyzer or RateAnalyzer(design)
        return [MarginLimit.of(margin_limit(analyzer, axis, r, levels)) for r in rates]
    count = min(workers, len(rates))
    tasks = [(design, axis, rates[i::count], tuple(levels)) for i in range(count)]
    shares = map_tasks(_sweep_task, tasks, workers=count)
    out: list[MarginLimit] = [None] * len(rates)  # type: ignore[list-item]
    for i, share in enumerate(shares):
        out[i::count] = share
    return out


# -- the filter a design carries: order reduction and the schedule --------------------------------

#: Largest rise of the statistic (mean over the band) that order reduction may cost.
REDUCTION_COST = 0.05
#: Hankel singular value thresholds tried, relative to the largest, coarsest first.
REDUCTION_TOLERANCES = (1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 1e-6, 1e-7, 1e-8)


def _root(gram: np.ndarray) -> np.ndarray:
    """``L`` with ``L L' = gram`` (a Gramian, positive semidefinite to roundoff)."""
    values, vectors = np.linalg.eigh(0.5 * (gram + gram.T))
    return vectors * np.sqrt(np.maximum(values, 0.0))


def balanced(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The balanced realization of a stable ``c (zI - a)^-1 b`` (square-root method, the
    states balanced first so the Gramians have entries of one size) with its Hankel
    singular values, largest first: ``(a, b, c, sigma)``; truncate to the first ``r``."""
    _, (scale, _) = linalg.matrix_balance(a, permute=False, separate=True)
    a1, b1, c1 = a * scale[None, :] / scale[:, None], b / scale[:, None], c * scale[None, :]
    lp = _root(discrete_lyapunov(a1, b1 @ b1.T))
    lq = _root(discrete_lyapunov(a1.T, c1.T @ c1))
    u, sigma, vt = np.linalg.svd(lq.T @ lp)
    keep = sigma > 1e-14 * sigma[0]
    u, sigma, vt = u[:, keep], sigma[keep], vt[keep]
    t = lp @ vt.T / np.sqrt(sigma)
    ti = (u / np.sqrt(sigma)).T @ lq.T
    return ti @ a1 @ t, ti @ b1, c1 @ t, sigma


def _truncated(a, b, c, sigma, tol: float):
    r = max(1, int(np.sum(sigma > tol * sigma[0])))
    return a[:r, :r], b[:r], c[:, :r]


def _pieces(program: YoulaProgram, coefficients: np.ndarray):
    """The three stable systems the exact filter interconnects, balanced: the model of
    ``T_ev`` (from ``v``), ``Q`` (from ``e``) and ``G d2`` (from ``r``)."""
    maps = program.maps
    mq = program.basis_q.size
    aq, bq, cq = program.basis_q.matrices()
    pieces = [
        balanced(maps.A, maps.B[:, [_V]], maps.C[[_E]]),
        balanced(aq, bq[:, None], program.scale_q * (coefficients[:mq] @ cq)[None, :]),
    ]
    if program.basis_g is not None:
        ag, bg, cg = program.basis_g.matrices()
        n = ag.shape[0]
        a = np.zeros((n + 2, n + 2))  # two delays of r, then G's bank driven by d2r
        a[1, 0] = 1.0
        a[2:, 2:] = ag
        a[2:, 0], a[2:, 1] = -2.0 * bg, bg
        b = np.zeros((n + 2, 1))
        b[0, 0], b[2:, 0] = 1.0, bg
        c = np.zeros((1, n + 2))
        c[0, 2:] = program.scale_g * (coefficients[mq:] @ cg)
        pieces.append(balanced(a, b, c))
    return pieces


def _assembled(period: float, model, q, g) -> YoulaFilterParams:
    """The filter from its three pieces (each ``(a, b, c)``): ``e = (y - r) - c_m x_m``,
    ``v = c_q x_q + c_g x_g``, the model driven by ``v``."""
    (am, bm, cm), (aq, bq, cq) = model, q
    ag, bg, cg = g if g is not None else (np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)))
    nm, nq, ng = am.shape[0], aq.shape[0], ag.shape[0]
    size = nm + nq + ng
    out = np.concatenate([np.zeros(nm), cq[0], cg[0]])
    a, b = np.zeros((size, size)), np.zeros((size, 2))
    a[:nm, :nm] = am
    a[:nm] += np.outer(bm[:, 0], out)
    a[nm : nm + nq, nm : nm + nq] = aq
    a[nm : nm + nq, :nm] = -np.outer(bq[:, 0], cm[0])
    b[nm : nm + nq] = np.column_stack([bq[:, 0], -bq[:, 0]])
    a[nm + nq :, nm + nq :] = ag
    b[nm + nq :, 1] = bg[:, 0]
    return YoulaFilterParams.of(period, a, b, out)


def reduced_filter(analyzer: RateAnalyzer, point: YoulaPoint) -> tuple[YoulaFilterParams, float]:
    """The filter of ``point`` with its pieces truncated (balanced truncation, one Hankel
    singular value threshold for all three) to the fewest states whose mean statistic over
    the band (the closed form on the band's own plants) is at most :data:`REDUCTION_COST`
    above the exact filter's, stable and with the margins of ``[tuning]``: ``(filter, its
    mean statistic over the band, rad^2)``."""
    design = analyzer.design
    gain_db, phase_deg = design.tuning.gain_margin_db, math.degrees(design.tuning.phase_margin)
    program = point.program
    rates = list(program.band_rates or (point.rate,))
    sweep = analyzer.sweep_model(point.axis, rates)

    def cost(filt: YoulaFilterParams) -> float:
        try:
            return float(
                np.mean(sweep.variance(with_filter(analyzer.loop_controller(point.axis, point.rate), *filt.matrices())))
            )
        except MarginalModeError:
            return math.inf

    exact = point.filter()
    full = cost(exact)
    pieces = _pieces(program, point.coefficients)
    for tol in REDUCTION_TOLERANCES:
        parts = [_truncated(*p, tol) for p in pieces]
        filt = _assembled(program.maps.period, parts[0], parts[1], parts[2] if len(parts) > 2 else None)
        if filt.size >= exact.size:
            break
        value = cost(filt)
        if value > full * (1.0 + REDUCTION_COST) ** 2:
            continue
        drive, torque = break_points(youla_loop(analyzer, point.axis, point.rate, filt), point.axis)
        margins = (loop_margins(minimal(drive), point.rate), loop_margins(minimal(torque), point.rate))
        if all(_meets(m, gain_db, phase_deg) for m in margins):
            return filt, value
    return exact, full


def minimal(model: LinearModel) -> LinearModel:
    """A minimal realization of a one-input, one-output ``model`` (the Youla loop holds a
    model of the loop it was designed around, whose modes cancel: a modal form of the whole
    cannot resolve them)."""
    a, b, c = minimal_realization(model.A, model.B, model.C)
    return LinearModel(a, b, c, model.D, model.period, model.input_names, model.output_names)


def compact_filter(point: YoulaPoint) -> tuple[YoulaFilterParams, int]:
    """The filter of ``point`` in the smallest basis whose optimum (the band's mean statistic)
    is within :data:`REDUCTION_COST` of the last level's and keeps the margins: the order
    reduction the program itself measures (balanced truncation of ``Q`` costs far more: the
    loop it undoes at low frequency magnifies any error there). Returns it and its level."""
    best = point.history[-1]
    for level, (program, c, met) in enumerate(point.solutions):
        x = np.concatenate([[1.0], c])
        if met and float(x @ program.objective() @ x) <= best * (1.0 + REDUCTION_COST) ** 2:
            return youla_filter(program, c), level
    return point.filter(), len(point.solutions) - 1


def band_edges(rates: Sequence[float]) -> tuple[float, ...]:
    """The edges (rad/s) between bands centred at ``rates`` (increasing): their geometric means."""
    rates = sorted(abs(float(r)) for r in rates)
    return tuple(math.sqrt(a * b) for a, b in itertools.pairwise(rates))


def _schedule_task(task) -> list[YoulaFilterParams]:
    """One worker's share of :func:`design_schedule` (module level: the pool pickles it)."""
    design, axis, rates, levels = task
    analyzer = RateAnalyzer(design)
    return [compact_filter(margin_limit(analyzer, axis, r, levels))[0] for r in rates]


def design_schedule(
    design: Design, axis: int, rates: Sequence[float], levels: Sequence[int] = BASIS_LEVELS, workers: int = 1
) -> YoulaSchedule:
    """The Youla filters of ``axis`` around ``design``'s loop (which must have none), one per
    band centred at each of ``rates`` (rad/s; the bands meet at the geometric means), each
    the best loop with margins of its band (:func:`margin_limit`, :func:`compact_filter`), in
    ``workers`` processes."""
    rates = sorted(abs(float(r)) for r in rates)
    count = max(1, min(workers, len(rates)))
    tasks = [(design, axis, rates[i::count], tuple(levels)) for i in range(count)]
    shares = map_tasks(_schedule_task, tasks, workers=count) if count > 1 else [_schedule_task(tasks[0])]
    filters: list[YoulaFilterParams] = [None] * len(rates)  # type: ignore[list-item]
    for i, share in enumerate(shares):
        filters[i::count] = share
    return YoulaSchedule(band_edges(rates), tuple(filters))


def schedule_section(schedule: YoulaSchedule | None) -> YoulaAxis:
    """The design file's ``[youla.<axis>]`` of ``schedule`` (SI; empty: None)."""
    if schedule is None:
        return YoulaAxis((), (), (), (), (), (), (), (), (), (), ())
    f = schedule.filters
    return YoulaAxis(
        tuple(schedule.edges),
        tuple(float(len(x.model_c)) for x in f),
        tuple(v for x in f for row in x.model_a for v in row),
        tuple(v for x in f for v in x.model_b),
        tuple(v for x in f for v in x.model_c),
        tuple(float(len(x.q_sections)) for x in f),
        tuple(v for x in f for v in section_pairs(x.q_sections)),
        tuple(v for x in f for v in x.q_weights),
        tuple(float(len(x.g_sections)) for x in f),
        tuple(v for x in f for v in section_pairs(x.g_sections)),
        tuple(v for x in f for v in x.g_weights),
    )


def with_schedule(design: Design, axis: int, schedule: YoulaSchedule | None) -> Design:
    """``design`` with ``axis``'s Youla filters set to ``schedule`` (None: removed)."""
    names = ("outer", "middle", "inner")
    youla = dataclasses.replace(design.youla, **{names[axis]: schedule_section(schedule)})
    return dataclasses.replace(design, youla=youla)


def plant_gain_loop(loop: LinearModel, axis: int, gain: float) -> LinearModel:
    """``loop`` (a closed loop with the measurements, :func:`youla_loop`) with the torque the
    gimbal receives scaled by ``gain`` and the drive's modelled torque (what the estimator
    reads) not: the torque noise input fed ``(gain - 1)`` times the modelled torque (a plant
    gain, or an inertia ``1 / gain`` times the model's, that the controller does not know)."""
    n = AXIS_NAMES[axis]
    noise, model = loop.input_index(f"{n}_torque_noise"), loop.output_index(f"{n}_modelled_torque")
    if np.abs(loop.D[model]).max(initial=0.0) > 0.0:
        raise ValueError("the modelled torque has a direct term: the plant gain loop is algebraic")
    a = loop.A + (gain - 1.0) * np.outer(loop.B[:, noise], loop.C[model])
    c = loop.C + (gain - 1.0) * np.outer(loop.D[:, noise], loop.C[model])
    return LinearModel(a, loop.B, c, loop.D, loop.period, loop.input_names, loop.output_names)


def plant_gain_figures(
    analyzer: RateAnalyzer, axis: int, rate: float, gains: Sequence[float] = (0.8, 1.2)
) -> list[tuple[float, float, float]]:
    """For each plant gain of ``gains`` (:func:`plant_gain_loop`) the design's loop (its Youla
    filter included) at ``rate`` (rad/s): ``(gain, spectral radius, 1-deg figure in ppm)``
    (the figure ``inf`` where the loop is unstable)."""
    loop = youla_loop(analyzer, axis, rate, None)
    sweep = analyzer.sweep_model(axis, [rate])
    out = []
    for gain in gains:
        perturbed = plant_gain_loop(loop, axis, gain)
        radius = perturbed.spectral_radius()
        ppm = float(sweep.ppm_of_loops([perturbed])[0]) if radius < 1.0 else math.inf
        out.append((float(gain), radius, ppm))
    return out
