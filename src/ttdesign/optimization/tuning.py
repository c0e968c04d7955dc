"""Servo and estimator tuning: the loop that minimises the worst 1-deg rate stability (Fig. 4,
Table 4, Table 10).

Per axis the knobs are the position-loop bandwidth ``f_p``, the rate-loop bandwidth ``f_r``,
the integral corner ``f_i`` (``G_p = 2 pi f_p``, ``G_R = J 2 pi f_r (1 + 2 pi f_i / s)``) and
the estimator's Kalman weight on its design torque noise, ``process_noise_scale`` (the
two-state gains depend only on the tracking index, which grows as the square root of it;
three-state: also the random-walk rate of the disturbance torque). They are searched in log
space.

The problem, one per axis, in Drake's MathematicalProgram, solved by SNOPT (IPOPT where SNOPT
is not available)::

    minimise   t
    subject to interval_ppm(x, rate_k) <= t          every rate of the sweep
               gain margin >= tuning.gain_margin_db   both directions, loop broken at the drive
               phase margin >= tuning.phase_margin_deg
               crossover <= bearing natural frequency / tuning.bandwidth_factor
               peak torque at tuning.max_acceleration <= motor.peak_torque
               x inside the search box

Every function comes with its exact gradient (:mod:`ttdesign.optimization.loop_evaluation`):
the axis's plant is linearized once per sweep rate and each candidate's closed loop assembled
by matrix algebra, its interval statistic differentiated in reverse mode, the margins by the
envelope theorem at their least frequency. ``gradient="finite_difference"`` keeps the former
method for comparison (``bench/tune.py``): every candidate's Diagram retuned and linearized
again at every rate, the gradient by forward differences in log space (step ``FD_STEP``).
The program is solved from the best few of seeded starts and run to SNOPT's optimality
tolerance; the status says whether it converged.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator, Sequence

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.solvers import IpoptSolver, MathematicalProgram, SnoptSolver, SolverOptions

from ttdesign.analysis.closed_loop import closed_loop_names
from ttdesign.analysis.linearize import Linearizer, LinearModel, MarginalModeError, reduced
from ttdesign.analysis.margins import Margins, bearing_frequency, loop_margins, loop_slacks
from ttdesign.analysis.parallel import TaskPool, available_cpus, iter_tasks
from ttdesign.analysis.performance import active_points
from ttdesign.analysis.rate_stability import RateAnalyzer, RateResult, broadband_only, check_stable, sweep_rates
from ttdesign.analysis.torque_demand import peak_torque
from ttdesign.analysis.youla import BASIS_LEVELS, design_schedule, filtered_axes, with_schedule
from ttdesign.design import Design, units
from ttdesign.models.diagram import AXIS_NAMES, build_table_diagram
from ttdesign.models.params import retuned_model
from ttdesign.models.systems.estimator import EstimatorDesignError
from ttdesign.optimization.budget import RATE_ITEMS
from ttdesign.optimization.loop_evaluation import AxisEvaluator, LoopValues
from ttdesign.optimization.loop_gains import LoopGains, gains_of, with_gains

__all__ = [
    "AxisTuning",
    "TuningError",
    "bearing_frequency",
    "limiting_items",
    "peak_torque",
    "design_state",
    "tune",
    "tune_axes",
    "tune_axis",
    "tuned_design",
    "with_youla_filters",
]

#: Search box per knob (file units): wide enough that the margins, not the box, bound the loop.
SEARCH_BOX = {
    "position_bandwidth_hz": (0.05, 30.0),
    "rate_bandwidth_hz": (0.2, 100.0),
    # At least 0.05 Hz: a constant drag (Fig. 13) integrated out within seconds in position mode.
    "integral_hz": (0.05, 20.0),
    "process_noise_scale": (1e-4, 1e14),
    "disturbance_noise_ftlb_per_s": (1e-8, 1e-1),
}
#: Forward-difference step in log space (0.01 % of each knob), the finite-difference option.
FD_STEP = 1e-4
#: SNOPT's major optimality and feasibility tolerances: with exact gradients it converges.
OPTIMALITY_TOLERANCE = 1e-6
FEASIBILITY_TOLERANCE = 1e-7
#: Seeded samples of the search box tried as starting points, besides the design's own loop;
#: the program is solved from the best ``SOLVES`` of them (stable and feasible first).
START_SAMPLES = 24
START_SEED = 0
SOLVES = 2
#: The rate stability an unstable candidate is given (ppm), so the solver moves away from it.
UNSTABLE_PPM = 1e4


class TuningError(RuntimeError):
    """The tuning could not produce a loop (no feasible, stable candidate)."""


# -- one axis ----------------------------------------------------------------------------------


@dataclasses.dataclass
class Evaluation:
    """Everything the program needs at one candidate (and, once asked, the gradients: one
    column per knob)."""

    gains: LoopGains
    ppm: dict[float, float]  #: rate (rad/s) -> interval ppm
    margins: list[Margins]
    peak_torque: float  #: N m
    stable: bool = True
    margin_slack: float = -1.0  #: :func:`loop_slacks`
    bandwidth_slack: float = -1.0
    grad: dict[str, np.ndarray] | None = None  #: "ppm" (rates, knobs), "margin", "bandwidth", "torque"

    @property
    def worst_ppm(self) -> float:
        return max(self.ppm.values())

    @property
    def gain_margin_db(self) -> float:
        return min(m.gain_margin_db for m in self.margins) if self.margins else -60.0

    @property
    def phase_margin_deg(self) -> float:
        return min(m.phase_margin_deg for m in self.margins) if self.margins else -180.0

    @property
    def crossover_hz(self) -> float:
        return max(m.crossover_hz for m in self.margins) if self.margins else math.inf


class _Relinearized:
    """The former evaluation, kept for comparison (``gradient="finite_difference"``): every
    candidate's servo and estimator put into the closed-loop Diagram and the Diagram linearized
    again at every rate. Returns the same :class:`LoopValues` as the exact evaluator."""

    def __init__(self, exact: AxisEvaluator):
        self.exact = exact
        self.table = build_table_diagram(broadband_only(exact.analyzer.model), mode="analysis")
        self.linearizer = Linearizer(self.table)
        self.inputs, self.outputs = closed_loop_names(exact.axis)

    def _loop(self, rate: float) -> LinearModel:
        speeds = [0.0, 0.0, 0.0]
        speeds[self.exact.axis] = rate
        full = self.linearizer.at(list(self.exact.design.rate_test.hold_angles), speeds)
        loop = reduced(full.select(self.inputs, self.outputs))
        check_stable(loop)
        return loop

    def evaluate(self, x: np.ndarray, gradient: bool = False) -> LoopValues:
        ev = self.exact
        design = with_gains(ev.design, ev.axis, LoopGains.from_vector(x, ev.kind == "three_state"), ev.kind)
        self.linearizer.retune(retuned_model(broadband_only(ev.analyzer.model), design))
        loops = [self._loop(r) for r in ev.rates]
        loop = loops[ev.rates.index(ev.margin_rate)] if ev.margin_rate in ev.rates else self._loop(ev.margin_rate)
        margin, bandwidth, _ = ev.slacks(loop)
        siso = ev.margin_loop(loop)
        return LoopValues(ev.sweep.ppm_of_loops(loops), margin, bandwidth, ev.torque(loop), loop, siso)


class _Candidates:
    """Evaluations of one axis's candidates, cached by value, with gradients on request: exact
    (:class:`AxisEvaluator`) or forward differences of :class:`_Relinearized`."""

    def __init__(self, evaluator: AxisEvaluator, gradient: str):
        self.evaluator = evaluator
        self.gradient = gradient
        self.values_of = evaluator.evaluate if gradient == "exact" else _Relinearized(evaluator).evaluate
        self.rates = evaluator.rates
        self.three_state = evaluator.kind == "three_state"
        self._cache: dict[tuple, Evaluation] = {}
        self.evaluations = 0

    def _evaluation(self, x: np.ndarray, values: LoopValues | None) -> Evaluation:
        gains = LoopGains.from_vector(x, self.three_state)
        if values is None:
            return Evaluation(gains, dict.fromkeys(self.rates, UNSTABLE_PPM), [], math.inf, False)
        return Evaluation(
            gains,
            dict(zip(self.rates, (float(v) for v in values.ppm), strict=True)),
            [loop_margins(values.margin_model, self.evaluator.margin_rate)],
            values.peak_torque,
            True,
            values.margin_slack,
            values.bandwidth_slack,
        )

    def evaluate(self, x: np.ndarray, gradient: bool = False) -> Evaluation:
        key = _key(x)
        ev = self._cache.get(key)
        if ev is None or (gradient and ev.stable and ev.grad is None):
            self.evaluations += 1
            try:
                values = self.values_of(x, gradient=gradient and self.gradient == "exact")
            except (MarginalModeError, EstimatorDesignError):  # unstable, or no Kalman design there
                values = None
            ev = self._evaluation(x, values)
            if gradient and values is not None:
                ev.grad = self._gradient(x, values)
            self._cache[key] = ev
        return ev

    def _gradient(self, x: np.ndarray, values: LoopValues) -> dict[str, np.ndarray]:
        if self.gradient == "exact":
            return {
                "ppm": values.ppm_grad,
                "margin": values.margin_grad,
                "bandwidth": values.bandwidth_grad,
                "torque": values.torque_grad,
            }
        base = np.array([*values.ppm, values.margin_slack, values.bandwidth_slack, values.peak_torque])
        jac = np.zeros((base.size, x.size))
        for j in range(x.size):
            step = np.array(x, dtype=float)
            step[j] += FD_STEP
            self.evaluations += 1
            try:
                v = self.values_of(step)
                moved = np.array([*v.ppm, v.margin_slack, v.bandwidth_slack, v.peak_torque])
            except MarginalModeError:
                moved = base
            jac[:, j] = (moved - base) / FD_STEP
        r = len(self.rates)
        return {"ppm": jac[:r], "margin": jac[r], "bandwidth": jac[r + 1], "torque": jac[r + 2]}

    def best_feasible(self, limits: dict[str, float]) -> np.ndarray | None:
        """The evaluated candidate inside every loop constraint with the lowest worst ppm."""
        best, value = None, math.inf
        for key, ev in self._cache.items():
            if _feasible(ev, limits) and ev.worst_ppm < value:
                best, value = np.array(key), ev.worst_ppm
        return best


def _key(x) -> tuple:
    return tuple(np.round(np.asarray(x, dtype=float), 12))


def _evaluator_function(candidates: _Candidates, n: int, pick: Callable[[Evaluation, bool], tuple]) -> Callable:
    """A MathematicalProgram evaluator of the first ``n`` variables (the log knobs): ``pick``
    maps an evaluation to its values (and, with gradients, their Jacobian rows)."""

    def evaluator(z):
        if z.dtype != object:
            return pick(candidates.evaluate(np.asarray(z, dtype=float)[:n]), False)[0]
        values = ExtractValue(z).ravel()
        value, jac = pick(candidates.evaluate(values[:n], gradient=True), True)
        full = np.zeros((value.size, values.size))
        full[:, : jac.shape[1]] = jac
        return InitializeAutoDiff(value, full @ ExtractGradient(z)).ravel()

    return evaluator


def _ppm_rows(t_index: int):
    def pick(ev: Evaluation, gradient: bool):
        value = np.array(list(ev.ppm.values()))
        if not gradient:
            return (value, None)
        jac = ev.grad["ppm"] if ev.grad is not None else np.zeros((value.size, t_index))
        return value, jac

    return pick


def _slack(name: str, limits: dict[str, float]):
    def pick(ev: Evaluation, gradient: bool):
        if not ev.stable:
            return np.array([-100.0]), np.zeros((1, 1))
        if name == "torque":
            value, grad = 1.0 - ev.peak_torque / limits["peak_torque"], None
            if gradient and ev.grad is not None:
                grad = -ev.grad["torque"] / limits["peak_torque"]
        else:
            value = ev.margin_slack if name == "margin" else ev.bandwidth_slack
            grad = ev.grad[name] if gradient and ev.grad is not None else None
        if not math.isfinite(value):  # no crossover can occur above the limit: never binds
            value, grad = 100.0, None
        return np.array([value]), (np.zeros((1, 1)) if grad is None else np.asarray(grad)[None, :])

    return pick


def _program(candidates: _Candidates, limits: dict[str, float], names, lo: np.ndarray, hi: np.ndarray):
    """The epigraph program: minimise ``t`` with the interval rate stability at every sweep rate
    at most ``t`` and the three loop constraints, each named."""
    n = lo.size
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(n, "log_knob")
    t = prog.NewContinuousVariables(1, "worst_ppm")
    prog.AddBoundingBoxConstraint(lo, hi, x).evaluator().set_description(
        "search box: " + ", ".join(f"{k} in [{SEARCH_BOX[k][0]:g}, {SEARCH_BOX[k][1]:g}]" for k in names)
    )
    prog.AddBoundingBoxConstraint(0.0, np.inf, t).evaluator().set_description("worst ppm >= 0")
    prog.AddLinearCost([1.0], 0.0, t)
    rates = candidates.rates
    ppm = _evaluator_function(candidates, n, _ppm_rows(n))

    def epigraph(z):
        return ppm(z) - z[n]

    prog.AddConstraint(
        epigraph,
        np.full(len(rates), -np.inf),
        np.zeros(len(rates)),
        np.concatenate([x, t]),
        f"interval rate stability at each of the {len(rates)} sweep rates"
        f" ({math.degrees(rates[0]):.3g}-{math.degrees(rates[-1]):.3g} deg/s) <= worst_ppm",
    )
    ft = units.FT_LB
    for name, description in (
        (
            "margin",
            f"gain margin >= {limits['gain_margin_db']:g} dB (both directions) and phase margin >="
            f" {limits['phase_margin_deg']:g} deg (Nyquist curve outside the margin bands)",
        ),
        (
            "bandwidth",
            f"no crossover above {limits['crossover_hz']:.3g} Hz (bearing natural frequency / bandwidth factor)",
        ),
        ("torque", f"peak torque at the largest commanded acceleration <= {limits['peak_torque'] / ft:g} ft-lb"),
    ):
        prog.AddConstraint(_evaluator_function(candidates, n, _slack(name, limits)), [0.0], [np.inf], x, description)
    return prog, x, t


def _options(solver, name: str, iterations: int) -> SolverOptions:
    options = SolverOptions()
    if name == "SNOPT":
        options.SetOption(solver.solver_id(), "Major iterations limit", iterations)
        options.SetOption(solver.solver_id(), "Major optimality tolerance", OPTIMALITY_TOLERANCE)
        options.SetOption(solver.solver_id(), "Major feasibility tolerance", FEASIBILITY_TOLERANCE)
    else:
        options.SetOption(solver.solver_id(), "max_iter", iterations)
        options.SetOption(solver.solver_id(), "tol", OPTIMALITY_TOLERANCE)
    return options


def _violation(ev: Evaluation, limits: dict[str, float]) -> float:
    """Summed violation of the program's loop constraints (0 when all hold)."""
    return (
        max(-ev.margin_slack, 0.0)
        + max(-ev.bandwidth_slack, 0.0)
        + max(ev.peak_torque / limits["peak_torque"] - 1.0, 0.0)
    )


def _merit(ev: Evaluation, limits: dict[str, float]) -> tuple[float, float]:
    """Ordering of candidates: stable and feasible first (by the worst ppm), then feasible
    only approximately (by the violation), unstable last."""
    if not ev.stable:
        return (2.0, math.inf)
    violation = _violation(ev, limits)
    return (1.0, violation) if violation > 1e-6 else (0.0, ev.worst_ppm)


def _feasible(ev: Evaluation, limits: dict[str, float]) -> bool:
    """Stable and inside every loop constraint of the program (which imply the margins)."""
    return ev.stable and _violation(ev, limits) <= 1e-6


def _status(result, name: str) -> tuple[str, bool]:
    """The solver's outcome in words and whether it converged (met its optimality test)."""
    solution = result.get_solution_result().name
    if name == "SNOPT":
        info = result.get_solver_details().info
        # SNOPT info 1: optimality conditions satisfied; 3: requested accuracy could not be
        # achieved (converged as far as the functions allow); 3x: limits reached.
        converged = info in (1, 3)
        return f"{solution} (SNOPT info {info})", converged
    return solution, solution == "kSolutionFound"


def _starts(x0: np.ndarray, hints: Sequence[LoopGains], kind: str, lo: np.ndarray, hi: np.ndarray) -> list:
    """The design's loop, seeded samples of the box (``START_SEED``) and the hints."""
    rng = np.random.default_rng(START_SEED)
    starts = [np.clip(x0, lo, hi)] + [lo + (hi - lo) * rng.random(lo.size) for _ in range(START_SAMPLES)]
    for hint in hints:
        h = hint.vector()[:4]
        if kind == "three_state":  # with a disturbance estimate that hardly moves
            h = np.r_[h, lo[4]]
        starts.append(np.clip(h, lo, hi))
    return starts


def _solve_from(candidates: _Candidates, program, x_start: np.ndarray, solver, name: str, iterations: int):
    """One solve from ``x_start``: the answer (or None), its status, whether it converged."""
    prog, x, t = program
    prog.SetInitialGuess(x, x_start)
    prog.SetInitialGuess(t, [max(candidates.evaluate(x_start).worst_ppm, 1e-6)])
    result = solver.Solve(prog, None, _options(solver, name, iterations))
    status, converged = _status(result, name)
    return result.GetSolution(x), status, converged


def _search(candidates: _Candidates, limits, names, lo, hi, starts, iterations: int, progress) -> tuple:
    """The best loop from the ``SOLVES`` best starts (by merit): ``(x, status, converged,
    solves)``; the solver's answer, or the best feasible point it evaluated on the way."""
    solver, name = _solver()
    program = _program(candidates, limits, names, lo, hi)
    ranked = sorted(starts, key=lambda s: _merit(candidates.evaluate(s), limits))
    chosen = []
    for s in ranked:
        if all(_key(s) != _key(c) for c in chosen):
            chosen.append(s)
        if len(chosen) == SOLVES:
            break
    x_best, status, converged = chosen[0], "not run", False
    for i, start in enumerate(chosen, start=1):
        before = candidates.evaluations
        answer, run_status, run_converged = _solve_from(candidates, program, start, solver, name, iterations)
        run_status += f", {candidates.evaluations - before} evaluations"
        for x_new, found in ((answer, run_status), (candidates.best_feasible(limits), "best feasible point evaluated")):
            if x_new is None:
                continue
            # Inside the box (and so the schema's): the solver's bound tolerance may step past it.
            x_new = np.clip(x_new, lo, hi)
            if _merit(candidates.evaluate(x_new), limits) < _merit(candidates.evaluate(x_best), limits):
                x_best = x_new
                status, converged = found, run_converged and found == run_status
        if progress:
            worst = candidates.evaluate(x_best).worst_ppm
            progress(
                f"{AXIS_NAMES[candidates.evaluator.axis]} solve {i}/{len(chosen)}: {run_status}, best {worst:.4g} ppm"
            )
    return x_best, status, converged, len(chosen), name


def tune_axis(
    design: Design,
    axis: int,
    kind: str | None = None,
    goal_ppm: float | None = None,
    max_iterations: int | None = None,
    progress: Callable[[str], None] | None = None,
    hints: Sequence[LoopGains] = (),
    gradient: str = "exact",
) -> AxisTuning:
    """Tune ``axis``'s loop of ``design`` (estimator ``kind``, default the design's) to minimise
    its worst interval rate stability over the sweep, within the margins of ``[tuning]``.
    ``hints``: more starting loops (e.g. the two-state result for a three-state run);
    ``gradient``: ``"exact"``, or ``"finite_difference"`` (the former method, for comparison).

    Parameters
    ----------
    design : Design
        The design.
    axis : int
        Axis index (0 outer, 1 middle, 2 inner).
    kind : str | None
        The estimator's kind; None for the design's.
    goal_ppm : float | None
        Goal (ppm); None for ``tuning.goal_ppm``.
    max_iterations : int | None
        Largest number of iterations; None for the design's.
    progress : Callable[[str], None] | None
        Called with a line of progress.
    hints : Sequence[LoopGains]
        More starting loops.
    gradient : str
        ``"exact"`` or ``"finite_difference"``.

    Returns
    -------
    AxisTuning
        The tuned loop, its ppm, margins and torque.
    """
    if gradient not in ("exact", "finite_difference"):
        raise ValueError(f"gradient must be 'exact' or 'finite_difference', got {gradient!r}")
    kind = kind or design.estimator.kind
    goal = design.tuning.goal_ppm if goal_ppm is None else goal_ppm
    iterations = max_iterations or design.tuning.max_iterations
    base = dataclasses.replace(design, estimator=dataclasses.replace(design.estimator, kind=kind))
    base = with_schedule(base, axis, None)  # a Youla filter belongs to the gains it was designed around
    limits = _constraint_limits(base, axis)

    def slacks(loop: LinearModel):
        return loop_slacks(loop, limits["gain_margin_db"], limits["phase_margin_deg"], limits["crossover_hz"])

    candidates = _Candidates(AxisEvaluator(base, axis, kind, slacks), gradient)
    x0_gains = gains_of(base, axis)
    x0 = x0_gains.vector()
    names = x0_gains.names()
    lo = np.log([SEARCH_BOX[k][0] for k in names])
    hi = np.log([SEARCH_BOX[k][1] for k in names])
    before = candidates.evaluate(x0)
    starts = _starts(x0, (x0_gains, *hints), kind, lo, hi)
    x_best, status, converged, solves, solver = _search(candidates, limits, names, lo, hi, starts, iterations, progress)
    after = candidates.evaluate(x_best)
    if not _feasible(after, limits):
        if not _feasible(before, limits):
            raise TuningError(
                f"{AXIS_NAMES[axis]} axis: no loop in the search box meets the margins"
                f" (best: gain margin {after.gain_margin_db:.3g} dB, phase margin {after.phase_margin_deg:.3g} deg,"
                f" crossover {after.crossover_hz:.3g} Hz, peak torque {after.peak_torque / units.FT_LB:.3g} ft-lb)"
            )
        x_best, after, status, converged = x0, before, f"{status}; the design's own loop kept", False
    after.gains = after.gains.within(SEARCH_BOX)
    tuned = with_gains(base, axis, after.gains, kind)
    return _tuning_result(
        candidates, base, tuned, axis, kind, goal, (before, after), (solver, status, converged, solves), limits, x_best
    )


def _tuning_result(candidates, base, tuned, axis, kind, goal, evaluations, run, limits, x_best) -> AxisTuning:
    """The tuned axis with its baseline, the rates and sources that bind, the binding limits."""
    before, after = evaluations
    solver, status, converged, solves = run
    analyzer = candidates.evaluator.analyzer
    rates = candidates.rates
    before_results = [analyzer.analyze(axis, r) for r in rates]
    analyzer.retune(tuned)
    after_results = [analyzer.analyze(axis, r) for r in rates]
    names = after.gains.names()
    lo = np.log([SEARCH_BOX[k][0] for k in names])
    hi = np.log([SEARCH_BOX[k][1] for k in names])
    worst_before = [before_results[i] for i in active_points([r.interval_ppm for r in before_results])]
    worst_after = [after_results[i] for i in active_points([r.interval_ppm for r in after_results])]
    return AxisTuning(
        axis,
        kind,
        solver,
        status,
        goal,
        before,
        after,
        tuple(r.rate for r in worst_before),
        tuple(r.rate for r in worst_after),
        tuple(r.dominant() for r in worst_before),
        tuple(r.dominant() for r in worst_after),
        _binding(after, limits, x_best, lo, hi, names, analyzer.model.axes[axis].estimator),
        limiting_items(after_results, goal),
        candidates.evaluations,
        solves,
        tuned,
        converged,
    )


@dataclasses.dataclass
class AxisTuning:
    """The tuned loop of one axis, with the baseline it started from (SI inside; file units in
    :meth:`as_dict`)."""

    axis: int
    kind: str
    solver: str
    status: str
    goal_ppm: float
    before: Evaluation
    after: Evaluation
    #: The rates (rad/s) of the worst points: every sweep rate within
    #: :data:`~ttdesign.analysis.performance.ACTIVE_RTOL` of the
    #: worst (a minimax optimum has several active points; naming one would be rounding's pick).
    worst_rates_before: tuple[float, ...]
    worst_rates_after: tuple[float, ...]
    dominant_before: tuple[str, ...]  #: the dominant source at each of ``worst_rates_before``
    dominant_after: tuple[str, ...]
    binding: list[str]
    limiting: dict[str, dict]  #: :func:`limiting_items` of the tuned loop
    evaluations: int  #: candidates evaluated (finite differences included)
    solves: int  #: solver runs, one per start
    design: Design | None  #: the design with this axis's tuned loop (None: a report keeps the gains alone)
    converged: bool = False  #: the solver met its optimality test

    @property
    def goal_met(self) -> bool:
        return self.after.worst_ppm <= self.goal_ppm * (1 + 1e-9)

    def as_dict(self) -> dict:
        """The result as JSON-ready data (edge units: Hz, ppm, ft-lb, dB, deg).

        Returns
        -------
        dict
            The fields by name.
        """
        ft = units.FT_LB
        return {
            "axis": AXIS_NAMES[self.axis],
            "estimator": self.kind,
            "solver": self.solver,
            "solver_status": self.status,
            "goal_ppm": self.goal_ppm,
            "goal_met": self.goal_met,
            "gains_before": self.before.gains.as_dict(),
            "gains": self.after.gains.as_dict(),
            "worst_interval_ppm_before": self.before.worst_ppm,
            "worst_interval_ppm_after": self.after.worst_ppm,
            "worst_rates_dps_before": [math.degrees(r) for r in self.worst_rates_before],
            "worst_rates_dps_after": [math.degrees(r) for r in self.worst_rates_after],
            "dominant_sources_before": list(self.dominant_before),
            "dominant_sources_after": list(self.dominant_after),
            "gain_margin_db_before": self.before.gain_margin_db,
            "phase_margin_deg_before": self.before.phase_margin_deg,
            "gain_margin_db": self.after.gain_margin_db,
            "upper_gain_margin_db": _finite(min(m.upper_gain_margin_db for m in self.after.margins)),
            "lower_gain_margin_db": _finite(min(m.lower_gain_margin_db for m in self.after.margins)),
            "phase_margin_deg": self.after.phase_margin_deg,
            "crossover_hz": self.after.crossover_hz,
            "peak_torque_ftlb": self.after.peak_torque / ft,
            "binding_constraints": self.binding,
            "limiting_items": {
                k: {"rates_dps": v["rates_dps"], "must_shrink_by": _finite(v["must_shrink_by"])}
                for k, v in self.limiting.items()
            },
            "evaluations": self.evaluations,
            "solver_runs": self.solves,
            "converged": self.converged,
        }


def _finite(value: float) -> float | None:
    """JSON has no infinity: ``None`` stands for "unbounded" (no crossover, cannot be met)."""
    return value if math.isfinite(value) else None


def _constraint_limits(design: Design, axis: int) -> dict[str, float]:
    return {
        "gain_margin_db": design.tuning.gain_margin_db,
        "phase_margin_deg": math.degrees(design.tuning.phase_margin),
        "crossover_hz": bearing_frequency(design, axis) / design.tuning.bandwidth_factor,
        "peak_torque": design.motor.peak_torque,
    }


def _solver():
    snopt = SnoptSolver()
    if snopt.available() and snopt.enabled():
        return snopt, "SNOPT"
    return IpoptSolver(), "IPOPT"


def _item_of(source_name: str) -> str:
    return next((k for k, (_, srcs) in RATE_ITEMS.items() if source_name in srcs), "unbalance residual")


def limiting_items(results: Sequence[RateResult], goal: float) -> dict[str, dict]:
    """What keeps the tuned loop above ``goal``: for each rate that fails, the source group
    (a Table 4 item, or the unbalance residual) with the largest share; per group, the rates
    it dominates (deg/s) and the factor it alone must shrink by there, the loop as tuned and
    every other source as it is (``inf``: the others alone exceed the goal).

    Parameters
    ----------
    results : Sequence[RateResult]
        Closed-form results of the tuned loop.
    goal : float
        Goal (ppm).

    Returns
    -------
    dict[str, dict]
        Per source group, the rates (deg/s) it dominates and the factors.
    """
    out: dict[str, dict] = {}
    for r in results:
        if r.interval_ppm <= goal:
            continue
        scale = (r.interval * units.PPM) ** 2
        per_item: dict[str, float] = {}
        for c in r.contributions:
            item = _item_of(c.source.name)
            per_item[item] = per_item.get(item, 0.0) + c.interval_variance / scale
        item = max(per_item, key=per_item.get)
        mine = per_item[item]
        rest = r.interval_ppm**2 - mine
        factor = math.inf if rest >= goal**2 else math.sqrt(mine / (goal**2 - rest))
        entry = out.setdefault(item, {"rates_dps": [], "must_shrink_by": 1.0})
        entry["rates_dps"].append(math.degrees(r.rate))
        entry["must_shrink_by"] = max(entry["must_shrink_by"], factor)
    return out


def _binding(ev: Evaluation, limits: dict[str, float], x, lo, hi, names, estimator, tol: float = 0.02) -> list[str]:
    """Names of the constraints within ``tol`` of their limit at the solution; a two-state
    weight at its upper bound is said to be the filter's measurement-trusting limit, with the
    tuned estimator's gains."""
    out = []
    if ev.margin_slack <= tol:
        out.append(
            f"margins (>= {limits['gain_margin_db']:g} dB, >= {limits['phase_margin_deg']:g} deg):"
            f" gain margin {ev.gain_margin_db:.3g} dB, phase margin {ev.phase_margin_deg:.3g} deg"
        )
    if ev.bandwidth_slack <= tol:
        out.append(f"crossover <= {limits['crossover_hz']:.3g} Hz ({ev.crossover_hz:.3g} Hz)")
    if ev.peak_torque >= limits["peak_torque"] * (1 - tol):
        out.append(
            f"peak torque <= {limits['peak_torque'] / units.FT_LB:g} ft-lb ({ev.peak_torque / units.FT_LB:.3g} ft-lb)"
        )
    for j, name in enumerate(names):
        if x[j] <= lo[j] + 0.02:
            out.append(f"{name} at its lower search bound {math.exp(lo[j]):g}")
        if x[j] >= hi[j] - 0.02:
            out.append(f"{name} at its upper search bound {math.exp(hi[j]):g}")
            if name == "process_noise_scale" and estimator.kind == "two_state":
                alpha, beta = estimator.gains[0], estimator.gains[1] * estimator.period
                out[-1] += (
                    f" (the filter's measurement-trusting limit: alpha = 1 - {1.0 - alpha:.1e},"
                    f" beta = {beta:.6f}, against 1 and 2 as the weight grows without bound: the bound"
                    " stands for that limit, see docs/model.md)"
                )
    return out


def _tune_task(task: tuple) -> tuple[AxisTuning | None, str]:
    """One axis's tuning (a worker's task): the result without its design (the parent puts the
    tuned loops together), or None and why no loop met the margins."""
    design, axis, kind, goal, iterations, hints, gradient = task
    try:
        result = tune_axis(design, axis, kind, goal, iterations, None, hints, gradient)
    except (TuningError, MarginalModeError) as exc:
        return None, str(exc)
    return dataclasses.replace(result, design=None), ""


def tuned_design(design: Design, results: Sequence[AxisTuning | None]) -> Design:
    """``design`` with every tuned axis's loop (an axis without a result keeps the design's); a
    retuned axis loses its Youla filters (they belong to the gains they were designed around).

    Parameters
    ----------
    design : Design
        The design.
    results : Sequence[AxisTuning | None]
        Per axis, a result or None.

    Returns
    -------
    Design
        The design.
    """
    tuned = design
    for r in results:
        if r is not None:
            tuned = with_schedule(with_gains(tuned, r.axis, r.after.gains, r.kind), r.axis, None)
    return tuned


def tune_axes(
    design: Design,
    axes: Sequence[int] = (0, 1, 2),
    kind: str | None = None,
    goal_ppm: float | None = None,
    max_iterations: int | None = None,
    hints: Sequence[LoopGains] | None = None,
    gradient: str = "exact",
    workers: int | None = None,
    stop_at_failure: bool = False,
) -> list[tuple[AxisTuning | None, str]]:
    """Tune each of ``axes`` with the other axes at the design's loops (the axes are tuned
    apart, so side by side on ``workers`` processes): per axis the result (its ``design`` None:
    :func:`tuned_design` puts them together) or None and why. With ``stop_at_failure`` the
    axes after the first (in the order of ``axes``) that no loop tunes are left untuned (None
    and ``""``): a caller that gives up at that axis needs nothing of them (the synthesis's
    candidates mostly fail at the outer axis). By default a pool of one per axis when there
    are more CPUs than axes; on fewer (but more than one, and not in a pool's worker) the last
    axis goes to one spawned worker while this process tunes the others: a worker pays the
    interpreter's start and the imports (about one axis's tuning), so a pool of two was slower
    than this process alone (3 axes on 2 CPUs: 11.4 s against 9.2 s), and this way the worker's
    start overlaps this process's first axis (:func:`_beside_one_worker`).

    Parameters
    ----------
    design : Design
        The design.
    axes : Sequence[int]
        Axis indices.
    kind : str | None
        The estimator's kind; None for the design's.
    goal_ppm : float | None
        Goal (ppm); None for ``tuning.goal_ppm``.
    max_iterations : int | None
        Largest number of iterations; None for the design's.
    hints : Sequence[LoopGains] | None
        One more starting loop per axis of ``axes``.
    gradient : str
        ``"exact"`` or ``"finite_difference"``.
    workers : int | None
        Local processes (None: one per axis when the CPUs outnumber the axes, else this
        process alone).
    stop_at_failure : bool
        Stop at the first axis no loop tunes.

    Returns
    -------
    list[tuple[AxisTuning | None, str]]
        Per axis, the result or None and why.
    """
    tasks = [
        (design, axis, kind, goal_ppm, max_iterations, [hints[i]] if hints else [], gradient)
        for i, axis in enumerate(axes)
    ]
    out: list[tuple[AxisTuning | None, str]] = [(None, "")] * len(tasks)
    if workers is None and available_cpus() <= len(tasks):
        found = _beside_one_worker(tasks)
    else:
        found = iter_tasks(_tune_task, tasks, workers=workers)
    for i, result in found:
        out[i] = result
        # An axis not yet reported is still (None, ""): all earlier axes tuned means all reported.
        if stop_at_failure and result[0] is None and all(r is not None for r, _ in out[:i]):
            break  # the first failing axis in order is known; the pool's other tasks are ended
    return out


def design_state(design: Design, tune: bool = True, workers: int | None = None) -> tuple[Design, str]:
    """The design state every judging command evaluates: the design with each axis's loop
    tuned (:func:`tune_axes`; an axis no loop tunes keeps the file's, and so does an axis with
    Youla filters: ``ttdesign tune --structure youla`` tuned its gains and designed the filters
    around them), or with ``tune=False`` the design file's loop; and which loop that is, in
    words (the outputs say it).

    Parameters
    ----------
    design : Design
        The design.
    tune : bool
        Tune the loops (else the file's).
    workers : int | None
        Local processes (None: as :func:`tune_axes` chooses).

    Returns
    -------
    tuple[Design, str]
        The design state and its loop in words.
    """
    if not tune:
        return design, "the design file's loop (not tuned: --no-tune)"
    filtered = filtered_axes(design)
    axes = [i for i in range(len(AXIS_NAMES)) if i not in filtered]
    found = tune_axes(design, axes, kind=design.estimator.kind, workers=workers) if axes else []
    kept = [AXIS_NAMES[i] for i, (r, _) in zip(axes, found, strict=True) if r is None]
    words = "the tuned loop"
    if kept:
        words += f", the {' and '.join(kept)} axis as in the design file (no loop met the margins)"
    if filtered:
        names = " and ".join(AXIS_NAMES[i] for i in filtered)
        words += f", the {names} axis as in the design file with its Youla filters"
    return tuned_design(design, [r for r, _ in found]), words


def _beside_one_worker(tasks: list) -> Iterator[tuple[int, tuple[AxisTuning | None, str]]]:
    """``(index, _tune_task(task))``: the last task on one spawned worker, the others in this
    process meanwhile (all here on one CPU or in a pool's worker); this process's as they
    finish, then the worker's. A caller that stops reading ends the worker."""
    with TaskPool() as pool:
        if pool.workers < 2 or len(tasks) < 2:
            yield from ((i, _tune_task(task)) for i, task in enumerate(tasks))
            return
        away = pool.submit(_tune_task, tasks[-1])
        for i, task in enumerate(tasks[:-1]):
            yield i, _tune_task(task)
        for _, result in away:
            yield len(tasks) - 1, result


def tune(
    design: Design,
    axes: Sequence[int] = (0, 1, 2),
    kind: str | None = None,
    goal_ppm: float | None = None,
    max_iterations: int | None = None,
    progress: Callable[[str], None] | None = None,
    hints: Sequence[LoopGains] | None = None,
    gradient: str = "exact",
    workers: int | None = None,
) -> tuple[list[AxisTuning], Design]:
    """Tune each of ``axes``, each with the other axes at the design's loops (the loop the
    report's design state has, :func:`tune_axes`); returns the per-axis results and the design
    with every tuned loop (each result's ``design``). ``hints``: one extra starting loop per
    entry of ``axes``. Raises :class:`TuningError` naming the first axis no loop tunes.

    Parameters
    ----------
    design : Design
        The design.
    axes : Sequence[int]
        Axis indices.
    kind : str | None
        The estimator's kind; None for the design's.
    goal_ppm : float | None
        Goal (ppm); None for ``tuning.goal_ppm``.
    max_iterations : int | None
        Largest number of iterations; None for the design's.
    progress : Callable[[str], None] | None
        Called with a line of progress.
    hints : Sequence[LoopGains] | None
        One more starting loop per axis of ``axes``.
    gradient : str
        ``"exact"`` or ``"finite_difference"``.
    workers : int | None
        Local processes (None: as many as CPUs).

    Returns
    -------
    tuple[list[AxisTuning], Design]
        The per-axis results and the tuned design.
    """
    base = design
    if kind:
        base = dataclasses.replace(base, estimator=dataclasses.replace(base.estimator, kind=kind))
    found = tune_axes(base, axes, kind, goal_ppm, max_iterations, hints, gradient, workers, stop_at_failure=True)
    for result, reason in found:
        if result is None:
            raise TuningError(reason)
    results = [r for r, _ in found if r is not None]
    tuned = tuned_design(base, results)
    if progress:
        for r in results:
            progress(f"{AXIS_NAMES[r.axis]} axis tuned: {r.after.worst_ppm:.4g} ppm ({r.status})")
    return [dataclasses.replace(r, design=tuned) for r in results], tuned


def with_youla_filters(
    tuned: Design,
    results: Sequence[AxisTuning],
    goal_ppm: float,
    workers: int = 1,
    levels: Sequence[int] = BASIS_LEVELS,
    progress: Callable[[str], None] | None = None,
) -> tuple[Design, dict[int, list[float]]]:
    """``tuned`` (what :func:`tune` returned with ``results``) with the best loop with margins
    as Youla filters on each axis whose cascade misses ``goal_ppm``: one filter per band about
    each rate of the Fig. 6 sweep (:func:`~ttdesign.analysis.youla.design_schedule`, basis
    ``levels``, on ``workers`` processes); ``ttdesign tune --structure youla`` and the
    synthesis's Youla choice.

    Parameters
    ----------
    tuned : Design
        The tuned design (no filters on the axes of ``results``).
    results : Sequence[AxisTuning]
        The axes' tunings.
    goal_ppm : float
        Goal (ppm).
    workers : int
        Processes for the bands (1: this one).
    levels : Sequence[int]
        Basis levels to try, in order.
    progress : Callable[[str], None] | None
        Called with a line before each axis's filters.

    Returns
    -------
    tuple[Design, dict[int, list[float]]]
        The design with the filters, and per filtered axis its 1-deg figure (ppm) at each sweep
        rate.
    """
    rates = [float(r) for r in sweep_rates(tuned)]
    ppms: dict[int, list[float]] = {}
    for r in results:
        if r.goal_met:
            continue
        if progress:
            progress(f"{AXIS_NAMES[r.axis]}: the best loop with margins, {len(rates)} rate bands")
        tuned = with_schedule(tuned, r.axis, design_schedule(tuned, r.axis, rates, levels, workers))
        ppms[r.axis] = [float(v) for v in RateAnalyzer(tuned).interval_ppms(r.axis, rates)]
    return tuned, ppms
