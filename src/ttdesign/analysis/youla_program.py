"""The program of the best loop with margins: the lowest 1-deg interval rate stability (Eq. 6 over theta0,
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
  :func:`~ttdesign.analysis.torque_demand.peak_torque_of`) within the motor's.

Where the design's loop breaks a bound, the bound starts at the loop's own value, so that
``Q = G = 0`` stays feasible and the result is never worse than the design's loop; the
classical margins of the result are computed again (:func:`~ttdesign.analysis.margins.loop_margins`)
and the bounds tightened until they hold. One program per axis and rate, solved by Drake's
Clarabel (interior point, conic): a global optimum for the basis.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram, ScsSolver

from ttdesign.analysis.closed_loop import Controller, close_loop, with_filter
from ttdesign.analysis.interval import IntervalProblem
from ttdesign.analysis.linearize import (
    LinearModel,
    discrete_lyapunov,
    minimal_realization,
    simulate_linear,
)
from ttdesign.analysis.margins import Margins, gain_margins
from ttdesign.analysis.rate_stability import RateAnalyzer, interval_problem
from ttdesign.analysis.torque_demand import TORQUE_SECONDS, holding_torque, parabolic_command
from ttdesign.models.kinematics import AXIS_NAMES
from ttdesign.models.systems.youla import OrthonormalBasis, YoulaFilterParams

__all__ = [
    "BASIS_LEVELS",
    "BASIS_TOLERANCE",
    "MarginBounds",
    "OrthonormalBasis",
    "TorqueResponse",
    "YoulaProgram",
    "basis_at",
    "break_points",
    "check_grid",
    "error_model",
    "feasible_start",
    "loop_maps",
    "margin_bounds",
    "optimum",
    "refined_optimum",
    "response_margins",
    "youla_filter",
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
    frequency for orders under 57 over 1 deg).

    Parameters
    ----------
    problem : IntervalProblem
        The interval statistic's data at one rate.
    level : int
        Basis level (0 the coarsest).
    resonances : bool
        Add the pole pairs at the harmonics' frequencies (``Q``'s basis).

    Returns
    -------
    OrthonormalBasis
        The basis.
    """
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
    (:func:`loop_maps`).

    Parameters
    ----------
    analyzer : RateAnalyzer
        The design's rate analyzer.
    axis : int
        Axis index (0 outer, 1 middle, 2 inner).
    rate : float
        Rate (rad/s).
    controller : Controller or None
        The controller (None: the design's).

    Returns
    -------
    LinearModel
        The closed loop in :func:`loop_maps`' form.
    """
    plant = analyzer.open_loop(axis).plant_at(rate)
    controller = controller or analyzer.loop_controller(axis, rate)
    return loop_maps(close_loop(plant, controller, axis, measurements=True), axis)


def loop_maps(loop: LinearModel, axis: int) -> LinearModel:
    """A closed loop of :func:`~ttdesign.analysis.closed_loop.close_loop` (with the
    measurements) with the outputs the program reads: the angle, the measured tracking error
    ``y - r`` (rad), the controller's torque command, the drive's modelled torque and the axis
    torque (N m); the inputs as they are (the injection at the drive's command is where the
    filter's ``v`` enters).

    Parameters
    ----------
    loop : LinearModel
        A closed loop of :func:`~ttdesign.analysis.closed_loop.close_loop` with the measurements.
    axis : int
        Axis index (0 outer, 1 middle, 2 inner).

    Returns
    -------
    LinearModel
        The loop with the program's outputs.
    """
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
    ``k``), ``|1 - S| <= k / (k - 1)`` (it may fall by ``k``).

    Parameters
    ----------
    gain_margin_db : float
        Gain margin, both ways (dB).
    phase_margin : float
        Phase margin (rad).
    band_omega : float
        Crossover limit (rad/s).
    peak_torque : float
        The motor's peak torque (N m).

    Returns
    -------
    MarginBounds
        The bounds.
    """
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
        """The statistic (rad^2) of the loop with coefficients ``c``.

        Parameters
        ----------
        c : np.ndarray
            Coefficients (1; ``Q``'s then ``G``'s).

        Returns
        -------
        float
            The statistic (rad^2).
        """
        x = np.concatenate([[1.0], c])
        return float(x @ self.gram @ x)

    def objective(self) -> np.ndarray:
        """The Gram matrix the program minimises: the mean of the band's (its own without a
        band).

        Returns
        -------
        np.ndarray
            The Gram matrix over ``[1, c]`` (rad^2), (size + 1, size + 1).
        """
        return np.mean(self.band_grams, axis=0) if self.band_grams else self.gram

    def band_variances(self, c: np.ndarray) -> np.ndarray:
        """The statistic (rad^2) at each rate of ``band_rates`` with coefficients ``c`` (the
        filter's maps are the design rate's: the plant hardly moves across a band).

        Parameters
        ----------
        c : np.ndarray
            Coefficients (1; ``Q``'s then ``G``'s).

        Returns
        -------
        np.ndarray
            The statistic at each rate of ``band_rates`` (rad^2).
        """
        x = np.concatenate([[1.0], c])
        return np.array([float(x @ g @ x) for g in self.band_grams])

    def responses(self, omega: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """The sensitivities at the drive's command (``"S"``) and at the gimbal torque
        (``"S_torque"``) at ``omega`` (rad/s), each affine in the coefficients: ``(value of the
        design's loop, coefficients (len(omega), size))``; ``T = 1 - S``.

        Parameters
        ----------
        omega : np.ndarray
            Frequencies (rad/s).

        Returns
        -------
        dict[str, tuple[np.ndarray, np.ndarray]]
            By name (``"S"``, ``"S_torque"``, ``"spread"``; 1): the design's loop's value and the
            coefficients' rows.
        """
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
        :data:`~ttdesign.analysis.torque_demand.TORQUE_SECONDS`, affine in the coefficients.

        Returns
        -------
        TorqueResponse
            The axis torque, affine in the coefficients.
        """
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
        of the rate band the filter is to serve.

        Parameters
        ----------
        analyzer : RateAnalyzer
            The design's rate analyzer.
        axis : int
            Axis index (0 outer, 1 middle, 2 inner).
        rate : float
            Rate (rad/s).
        level : int
            Basis level.
        controller : Controller or None
            The controller (None: the design's).
        band : Sequence[float]
            Rates at the ends of the filter's rate band (rad/s; empty: no band).

        Returns
        -------
        YoulaProgram
            The program's data.
        """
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
        statistic's data at its rate (``problem``, one rate), with the bases of ``level``.

        Parameters
        ----------
        maps : LinearModel
            A closed loop in :func:`loop_maps`' form.
        problem : IntervalProblem
            The interval statistic's data at the loop's rate.
        level : int
            Basis level.
        acceleration : float
            Commanded acceleration of the peak-torque model (rad/s^2).
        hold : float
            Holding torque (N m).

        Returns
        -------
        YoulaProgram
            The program's data.
        """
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
        """The torque at coefficients ``c`` (one simulation per basis).

        Parameters
        ----------
        c : np.ndarray
            Coefficients (1; ``Q``'s then ``G``'s).

        Returns
        -------
        np.ndarray
            The axis torque at each step (N m).
        """
        out, at = self.base.copy(), 0
        for basis, drive in zip(self.bases, self.drives, strict=True):
            out += _bank(basis, drive, c[None, at : at + basis.size])[:, 0]
            at += basis.size
        return out

    def rows(self, steps: Sequence[int]) -> np.ndarray:
        """The coefficients' rows at ``steps`` (the whole banks simulated once, on first use).

        Parameters
        ----------
        steps : Sequence[int]
            Step indices.

        Returns
        -------
        np.ndarray
            The rows (N m per coefficient, (len(steps), size)): the torque is ``base + rows @ c`` there.
        """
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
    ``Q`` at its damping's width.

    Parameters
    ----------
    program : YoulaProgram
        The program at one axis and rate.

    Returns
    -------
    np.ndarray
        The frequencies (rad/s), increasing.
    """
    period = program.maps.period
    poles = [p for p in program.basis_q.sections if p != 0.0]
    low = min([2 * math.pi * 1e-3] + [abs(math.log(abs(p))) / period / 3.0 for p in poles])
    nyquist = math.pi / period * (1.0 - 1e-9)
    about: list[float] = []
    for p in poles:
        if isinstance(p, complex):
            w, width = np.angle(p) / period, -math.log(abs(p)) / period
            about += list(w + width * np.array([-3.0, -1.0, -0.3, 0.0, 0.3, 1.0, 3.0]))
    extra = np.array([w for w in about if low <= w <= nyquist])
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


def feasible_start(bounds: MarginBounds, responses: dict, grid: np.ndarray, torque: TorqueResponse) -> MarginBounds:
    """The bounds, each raised to the design's loop's own value where that breaks it, so
    that the design's loop is feasible.

    Parameters
    ----------
    bounds : MarginBounds
        The program's bounds.
    responses : dict
        The program's responses on ``grid`` (:meth:`YoulaProgram.responses`).
    grid : np.ndarray
        Check frequencies (rad/s).
    torque : TorqueResponse
        The program's torque response (:meth:`YoulaProgram.torque`).

    Returns
    -------
    MarginBounds
        The bounds, raised where the design's loop breaks them.
    """
    domains = _domains(grid, bounds)
    raised = {}
    for name, _, field, _ in _FAMILIES:
        values = _family_values(name, responses, None)[domains[name]]
        own = float(values.max()) * (1.0 + 10 * CHECK_TOLERANCE) if values.size else 0.0
        raised[field] = max(getattr(bounds, field), own)
    own_torque = float(np.abs(torque.base).max()) + torque.hold
    raised["peak_torque"] = max(bounds.peak_torque, own_torque * (1.0 + 10 * CHECK_TOLERANCE))
    return dataclasses.replace(bounds, **raised)


def refined_optimum(
    program: YoulaProgram, grid: np.ndarray, responses: dict, bounds: MarginBounds, torque: TorqueResponse
):
    """The program solved without the constraints, then again with the frequencies and
    torque steps where the solution breaks a bound added (the largest peaks of each family,
    :data:`ADDED` a round), until none does or :data:`REFINE_ROUNDS` have passed:
    ``(coefficients, solver result, rounds, whether every constraint holds on the grid)``.

    Parameters
    ----------
    program : YoulaProgram
        The program at one axis and rate.
    grid : np.ndarray
        Check frequencies (rad/s).
    responses : dict
        The program's responses on ``grid`` (:meth:`YoulaProgram.responses`).
    bounds : MarginBounds
        The program's bounds.
    torque : TorqueResponse
        The program's torque response (:meth:`YoulaProgram.torque`).

    Returns
    -------
    tuple[np.ndarray, MathematicalProgramResult, int, bool]
        The coefficients, the solver's result, the rounds and whether every constraint holds.
    """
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
    weights (``c`` times the scales).

    Parameters
    ----------
    program : YoulaProgram
        The program at one axis and rate.
    c : np.ndarray
        Coefficients (1; ``Q``'s then ``G``'s).

    Returns
    -------
    YoulaFilterParams
        The filter.
    """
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
    :func:`~ttdesign.analysis.closed_loop.close_loop` with the measurements).

    Parameters
    ----------
    analyzer : RateAnalyzer
        The design's rate analyzer.
    axis : int
        Axis index (0 outer, 1 middle, 2 inner).
    rate : float
        Rate (rad/s).
    filt : YoulaFilterParams or None
        The filter (None: the design's loop alone).

    Returns
    -------
    LinearModel
        The closed loop with the measurements.
    """
    controller = analyzer.loop_controller(axis, rate)
    if filt is not None:
        controller = with_filter(controller, *filt.matrices())
    return close_loop(analyzer.open_loop(axis).plant_at(rate), controller, axis, measurements=True)


def break_points(loop: LinearModel, axis: int) -> tuple[LinearModel, LinearModel]:
    """The loop broken at the drive's command (injection to torque command: the tuner's
    margins) and at the gimbal torque (torque noise to the drive's modelled torque: a gain
    on the torque the gimbal receives, which the modelled torque does not carry).

    Parameters
    ----------
    loop : LinearModel
        A closed loop with the measurements (:func:`youla_loop`).
    axis : int
        Axis index (0 outer, 1 middle, 2 inner).

    Returns
    -------
    tuple[LinearModel, LinearModel]
        The loop broken at the drive's command and at the gimbal torque.
    """
    n = AXIS_NAMES[axis]
    drive = loop.select([f"{n}_torque_injection"], [f"{n}_torque_command"])
    return drive, loop.select([f"{n}_torque_noise"], [f"{n}_modelled_torque"])


def error_model(maps: LinearModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The loop's model of ``T_ev`` in :func:`youla_maps`' maps: ``(A, b, c)`` from the filter's
    torque ``v`` to the tracking error ``e`` (what the filter subtracts from ``y - r``).

    Parameters
    ----------
    maps : LinearModel
        A closed loop in :func:`youla_maps`' form.

    Returns
    -------
    tuple[np.ndarray, np.ndarray, np.ndarray]
        ``(A, b, c)`` of ``T_ev`` (rad per N m).
    """
    return maps.A, maps.B[:, [_V]], maps.C[[_E]]


def optimum(program: YoulaProgram, bounds: MarginBounds) -> tuple[np.ndarray, str, bool]:
    """The program's optimum under ``bounds`` (a bound of ``inf`` drops its family):
    ``(coefficients, the solver's status, whether every constraint holds on the check grid)``.

    Parameters
    ----------
    program : YoulaProgram
        The program at one axis and rate.
    bounds : MarginBounds
        The bounds (``inf``: that family dropped).

    Returns
    -------
    tuple[np.ndarray, str, bool]
        The coefficients, the solver's status and whether every constraint holds.
    """
    grid = check_grid(program)
    c, result, rounds, held = refined_optimum(program, grid, program.responses(grid), bounds, program.torque())
    return c, f"{result.get_solution_result().name} ({rounds} rounds)", held


def response_margins(program: YoulaProgram, c: np.ndarray, grid: np.ndarray, rate: float) -> tuple[Margins, Margins]:
    """The classical margins (:func:`~ttdesign.analysis.margins.gain_margins`) at the drive's
    command and at the gimbal torque of the loop with coefficients ``c``, from its exact
    sensitivities (``L = 1 / S - 1``), the crossings found on ``grid`` (rad/s).

    Parameters
    ----------
    program : YoulaProgram
        The program at one axis and rate.
    c : np.ndarray
        Coefficients (1; ``Q``'s then ``G``'s).
    grid : np.ndarray
        Frequencies the crossings are searched on (rad/s).
    rate : float
        The operating point's rate (rad/s), recorded with the margins.

    Returns
    -------
    tuple[Margins, Margins]
        The margins at the drive's command and at the gimbal torque.
    """
    nyquist = math.pi / program.maps.period
    out = []
    for key in ("S", "S_torque"):

        def loop_gain(w: np.ndarray, key: str = key) -> np.ndarray:
            s0, coeff = program.responses(np.asarray(w, dtype=float))[key]
            return 1.0 / (s0 + coeff @ c) - 1.0

        out.append(gain_margins(loop_gain, nyquist, rate, grid))
    return out[0], out[1]
