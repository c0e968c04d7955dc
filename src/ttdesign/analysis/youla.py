"""The best loop with margins (:mod:`ttdesign.analysis.youla_program`'s convex program) at each
rate of a sweep and as a design's filters: the limit with margins at one axis and rate (the
program at growing basis levels until the optimum stops moving, the bounds tightened until the
classical margins of the result hold), the limit study's record of it, the filter a design
carries (order reduction where it costs under :data:`REDUCTION_COST`, one filter per band of
the commanded rate: :func:`design_schedule`, the ``[youla.<axis>]`` section) and the loop's
figures at a plant gain the controller does not know. SI inside, ppm at the properties.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from collections.abc import Sequence

import numpy as np
from scipy import linalg

from ttdesign.analysis.closed_loop import with_filter
from ttdesign.analysis.linearize import LinearModel, MarginalModeError, discrete_lyapunov, minimal_realization
from ttdesign.analysis.margins import Margins, bearing_frequency, loop_margins
from ttdesign.analysis.parallel import map_tasks
from ttdesign.analysis.rate_stability import RateAnalyzer
from ttdesign.analysis.youla_program import (
    BASIS_LEVELS,
    BASIS_TOLERANCE,
    TIGHTEN_ROUNDS,
    MarginBounds,
    YoulaProgram,
    break_points,
    check_grid,
    error_model,
    feasible_start,
    margin_bounds,
    refined_optimum,
    response_margins,
    youla_filter,
    youla_loop,
)
from ttdesign.design import Design, YoulaAxis, units
from ttdesign.models.kinematics import AXIS_NAMES
from ttdesign.models.systems.youla import YoulaFilterParams, YoulaSchedule, section_pairs

__all__ = [
    "KEPT",
    "PLANT_GAINS",
    "REDUCTION_COST",
    "MarginLimit",
    "YoulaPoint",
    "balanced",
    "band_edges",
    "compact_filter",
    "filtered_axes",
    "design_schedule",
    "margin_limit",
    "margin_limits",
    "minimal",
    "plant_gain_figures",
    "plant_gain_loop",
    "rate_band",
    "reduced_filter",
    "schedule_section",
    "with_schedule",
]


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
    #: ``(gain, spectral radius, ppm)`` at plant gains the controller is not told (:func:`plant_gain_figures`)
    plant_gains: tuple[tuple[float, float, float], ...]
    program: YoulaProgram = dataclasses.field(repr=False, compare=False)
    coefficients: np.ndarray = dataclasses.field(repr=False, compare=False)
    #: Each level's ``(program, coefficients, margins_met)``, for the smallest good filter.
    solutions: tuple = dataclasses.field(default=(), repr=False, compare=False)

    @property
    def ppm(self) -> float:
        """The limit with margins: the program's optimum (ppm over theta0)."""
        return units.ppm(math.sqrt(max(self.variance, 0.0)) / self.interval)

    @property
    def design_ppm(self) -> float:
        """The design's loop as given (``Q = G = 0``), ppm."""
        return units.ppm(math.sqrt(max(self.design_variance, 0.0)) / self.interval)

    @property
    def converged(self) -> bool:
        """Whether the last basis level moved the optimum by less than :data:`BASIS_TOLERANCE`
        and it is the program's optimum (not the design's loop, kept where the program found no
        better loop that keeps the margins: an upper bound)."""
        return _settled(self.history) and KEPT not in self.status

    def filter(self) -> YoulaFilterParams:
        """The exact filter of the optimum (:func:`youla_filter`).

        Returns
        -------
        YoulaFilterParams
            The filter.
        """
        return youla_filter(self.program, self.coefficients)


def _settled(history: Sequence[float]) -> bool:
    """Whether the last of the optima ``history`` (rad^2) is within :data:`BASIS_TOLERANCE`
    (in ppm) of the one before."""
    if len(history) < 2:
        return False
    last, before = (math.sqrt(max(v, 0.0)) for v in history[-2:][::-1])
    return before - last <= BASIS_TOLERANCE * last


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
    so the servo computer picks the band's filter.

    Parameters
    ----------
    design : Design
        The design (its rate test's sweep).
    rate : float
        Rate the filter is designed at (rad/s).

    Returns
    -------
    tuple[float, float]
        The band's lowest and highest rate (rad/s).
    """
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
        bounds = feasible_start(bounds, responses, grid, torque)
    status = "not solved"
    for _ in range(TIGHTEN_ROUNDS):
        c, result, rounds, held = refined_optimum(program, grid, responses, bounds, torque)
        status = f"{result.get_solution_result().name} ({rounds} rounds{'' if held else ', a bound still broken'})"
        x = np.concatenate([[1.0], c])
        if not held or (own_met and x @ program.objective() @ x > program.objective()[0, 0]):
            c, status = zero, f"{status}; {KEPT}"
        margins = response_margins(program, c, grid, rate)
        fails = (not _meets(margins[0], gain_db, phase_deg), not _meets(margins[1], gain_db, phase_deg))
        if not any(fails) or not c.any():
            peak = float(np.abs(torque.of(c)).max()) + torque.hold
            return _Solved(program, c, bounds, margins, peak, status, not any(fails))
        bounds = _tightened(bounds, *fails)
    peak = float(np.abs(torque.base).max()) + torque.hold
    return _Solved(program, zero, bounds, own, peak, f"{status}; margins not met: {KEPT}", own_met)


def margin_limit(analyzer: RateAnalyzer, axis: int, rate: float, levels: Sequence[int] = BASIS_LEVELS) -> YoulaPoint:
    """The best loop with margins of ``axis`` at ``rate`` (rad/s) around ``analyzer``'s design:
    the program at each basis level of ``levels`` in turn until the optimum moves by less than
    :data:`BASIS_TOLERANCE` (the bounds of :func:`margin_bounds` from ``[tuning]``).

    Parameters
    ----------
    analyzer : RateAnalyzer
        The design's rate analyzer.
    axis : int
        Axis index (0 outer, 1 middle, 2 inner).
    rate : float
        Rate (rad/s).
    levels : Sequence[int]
        Basis levels to try, in order.

    Returns
    -------
    YoulaPoint
        The limit with margins at the rate.
    """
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
    filt = youla_filter(program, solved.coefficients) if solved.coefficients.any() else None
    plant_gains = tuple(plant_gain_figures(analyzer, axis, rate, filt=filt))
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
        plant_gains,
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
    plant_gains: tuple[tuple[float, float, float], ...] = ()

    @property
    def ppm(self) -> float:
        return units.ppm(math.sqrt(max(self.variance, 0.0)) / self.interval)

    @property
    def design_ppm(self) -> float:
        return units.ppm(math.sqrt(max(self.design_variance, 0.0)) / self.interval)

    @classmethod
    def of(cls, point: YoulaPoint) -> MarginLimit:
        """The record of ``point``, its margins the lesser of the two break points'.

        Parameters
        ----------
        point : YoulaPoint
            The limit with margins at one rate.

        Returns
        -------
        MarginLimit
            Its record.
        """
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
            point.plant_gains,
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
    rates dealt out in turn), or in this one with ``analyzer``.

    Parameters
    ----------
    design : Design
        The design.
    axis : int
        Axis index (0 outer, 1 middle, 2 inner).
    rates : Sequence[float]
        Rates (rad/s).
    levels : Sequence[int]
        Basis levels to try, in order.
    analyzer : RateAnalyzer or None
        The design's rate analyzer for a run in this process (None: built here).
    workers : int
        Worker processes (1: this one).

    Returns
    -------
    list[MarginLimit]
        One record per rate, in the order of ``rates``.
    """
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

#: What a point's status says where the program found no better loop that keeps the margins.
KEPT = "the design's loop kept"
#: Plant gains (the torque the gimbal receives over the model's) the limit with margins reports.
PLANT_GAINS = (0.8, 1.2)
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
    singular values, largest first: ``(a, b, c, sigma)``; truncate to the first ``r``.

    Parameters
    ----------
    a : np.ndarray
        State matrix (n, n), stable.
    b : np.ndarray
        Input matrix (n, m).
    c : np.ndarray
        Output matrix (p, n).

    Returns
    -------
    tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
        ``(a, b, c, sigma)``: the balanced realization and its Hankel singular values.
    """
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


def _truncated(a, b, c, sigma, tol: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r = max(1, int(np.sum(sigma > tol * sigma[0])))
    return a[:r, :r], b[:r], c[:, :r]


def _pieces(
    program: YoulaProgram, coefficients: np.ndarray
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """The three stable systems the exact filter interconnects, balanced: the model of
    ``T_ev`` (from ``v``), ``Q`` (from ``e``) and ``G d2`` (from ``r``)."""
    maps = program.maps
    mq = program.basis_q.size
    aq, bq, cq = program.basis_q.matrices()
    pieces = [
        balanced(*error_model(maps)),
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
    mean statistic over the band, rad^2)``.

    Parameters
    ----------
    analyzer : RateAnalyzer
        The design's rate analyzer.
    point : YoulaPoint
        The limit with margins whose filter is reduced.

    Returns
    -------
    tuple[YoulaFilterParams, float]
        The filter and its mean statistic over the band (rad^2).
    """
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
    cannot resolve them).

    Parameters
    ----------
    model : LinearModel
        A one-input, one-output linear model.

    Returns
    -------
    LinearModel
        Its minimal realization.
    """
    a, b, c = minimal_realization(model.A, model.B, model.C)
    return LinearModel(a, b, c, model.D, model.period, model.input_names, model.output_names)


def compact_filter(point: YoulaPoint) -> tuple[YoulaFilterParams, int]:
    """The filter of ``point`` in the smallest basis whose optimum (the band's mean statistic)
    is within :data:`REDUCTION_COST` of the last level's and keeps the margins: the order
    reduction the program itself measures (balanced truncation of ``Q`` costs far more: the
    loop it undoes at low frequency magnifies any error there). Returns it and its level.

    Parameters
    ----------
    point : YoulaPoint
        The limit with margins, with each level's solution.

    Returns
    -------
    tuple[YoulaFilterParams, int]
        The filter and the index of its level among those tried.
    """
    best = point.history[-1]
    for level, (program, c, met) in enumerate(point.solutions):
        x = np.concatenate([[1.0], c])
        if met and float(x @ program.objective() @ x) <= best * (1.0 + REDUCTION_COST) ** 2:
            return youla_filter(program, c), level
    return point.filter(), len(point.solutions) - 1


def band_edges(rates: Sequence[float]) -> tuple[float, ...]:
    """The edges (rad/s) between bands centred at ``rates`` (increasing): their geometric means.

    Parameters
    ----------
    rates : Sequence[float]
        Band centres (rad/s; the sign ignored).

    Returns
    -------
    tuple[float, ...]
        The ``len(rates) - 1`` edges (rad/s), increasing.
    """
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
    ``workers`` processes.

    Parameters
    ----------
    design : Design
        The design, without Youla filters on ``axis``.
    axis : int
        Axis index (0 outer, 1 middle, 2 inner).
    rates : Sequence[float]
        Band centres (rad/s).
    levels : Sequence[int]
        Basis levels to try, in order.
    workers : int
        Worker processes (1: this one).

    Returns
    -------
    YoulaSchedule
        The band edges (rad/s) and one filter per band.
    """
    rates = sorted(abs(float(r)) for r in rates)
    count = max(1, min(workers, len(rates)))
    tasks = [(design, axis, rates[i::count], tuple(levels)) for i in range(count)]
    shares = map_tasks(_schedule_task, tasks, workers=count) if count > 1 else [_schedule_task(tasks[0])]
    filters: list[YoulaFilterParams] = [None] * len(rates)  # type: ignore[list-item]
    for i, share in enumerate(shares):
        filters[i::count] = share
    return YoulaSchedule(band_edges(rates), tuple(filters))


def schedule_section(schedule: YoulaSchedule | None) -> YoulaAxis:
    """The design file's ``[youla.<axis>]`` of ``schedule`` (SI; empty: None).

    Parameters
    ----------
    schedule : YoulaSchedule or None
        The filters (None: none).

    Returns
    -------
    YoulaAxis
        The design file's section (SI).
    """
    if schedule is None:
        return YoulaAxis(0.0, (), (), (), (), (), (), (), (), (), (), ())
    f = schedule.filters
    return YoulaAxis(
        schedule.period,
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


def filtered_axes(design: Design) -> list[int]:
    """The axes that have Youla filters in ``design`` (indices, 0 outer).

    Parameters
    ----------
    design : Design
        The design.

    Returns
    -------
    list[int]
        Axis indices.
    """
    return [i for i in range(len(AXIS_NAMES)) if design.youla.axis(i).model_states]


def with_schedule(design: Design, axis: int, schedule: YoulaSchedule | None) -> Design:
    """``design`` with ``axis``'s Youla filters set to ``schedule`` (None: removed).

    Parameters
    ----------
    design : Design
        The design.
    axis : int
        Axis index (0 outer, 1 middle, 2 inner).
    schedule : YoulaSchedule or None
        The filters (None: remove them).

    Returns
    -------
    Design
        The design with them.
    """
    names = ("outer", "middle", "inner")
    youla = dataclasses.replace(design.youla, **{names[axis]: schedule_section(schedule)})
    return dataclasses.replace(design, youla=youla)


def plant_gain_loop(loop: LinearModel, axis: int, gain: float) -> LinearModel:
    """``loop`` (a closed loop with the measurements, :func:`youla_loop`) with the torque the
    gimbal receives scaled by ``gain`` and the drive's modelled torque (what the estimator
    reads) not: the torque noise input fed ``(gain - 1)`` times the modelled torque (a plant
    gain, or an inertia ``1 / gain`` times the model's, that the controller does not know).

    Parameters
    ----------
    loop : LinearModel
        A closed loop with the measurements (:func:`youla_loop`).
    axis : int
        Axis index (0 outer, 1 middle, 2 inner).
    gain : float
        Plant gain (1: the model's).

    Returns
    -------
    LinearModel
        The loop at that plant gain.
    """
    n = AXIS_NAMES[axis]
    noise, model = loop.input_index(f"{n}_torque_noise"), loop.output_index(f"{n}_modelled_torque")
    if np.abs(loop.D[model]).max(initial=0.0) > 0.0:
        raise ValueError("the modelled torque has a direct term: the plant gain loop is algebraic")
    a = loop.A + (gain - 1.0) * np.outer(loop.B[:, noise], loop.C[model])
    c = loop.C + (gain - 1.0) * np.outer(loop.D[:, noise], loop.C[model])
    return LinearModel(a, loop.B, c, loop.D, loop.period, loop.input_names, loop.output_names)


def plant_gain_figures(
    analyzer: RateAnalyzer,
    axis: int,
    rate: float,
    gains: Sequence[float] = PLANT_GAINS,
    filt: YoulaFilterParams | None = None,
) -> list[tuple[float, float, float]]:
    """For each plant gain of ``gains`` (:func:`plant_gain_loop`) the design's loop (its Youla
    filter included, and ``filt`` added) at ``rate`` (rad/s): ``(gain, spectral radius, 1-deg
    figure in ppm)`` (the figure ``inf`` where the loop is unstable).

    Parameters
    ----------
    analyzer : RateAnalyzer
        The design's rate analyzer.
    axis : int
        Axis index (0 outer, 1 middle, 2 inner).
    rate : float
        Rate (rad/s).
    gains : Sequence[float]
        Plant gains (1: the model's).
    filt : YoulaFilterParams or None
        A filter added to the design's loop (None: none).

    Returns
    -------
    list[tuple[float, float, float]]
        ``(gain, spectral radius, ppm)`` per gain.
    """
    loop = youla_loop(analyzer, axis, rate, filt)
    sweep = analyzer.sweep_model(axis, [rate])
    out = []
    for gain in gains:
        perturbed = plant_gain_loop(loop, axis, gain)
        radius = perturbed.spectral_radius()
        ppm = float(sweep.ppm_of_loops([perturbed])[0]) if radius < 1.0 else math.inf
        out.append((float(gain), radius, ppm))
    return out
