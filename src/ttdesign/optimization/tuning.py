"""Servo and estimator tuning: the loop that minimises the worst 1-deg rate stability (Fig. 4,
Table 4, Table 10).

Per axis the knobs are the position-loop bandwidth ``f_p``, the rate-loop bandwidth ``f_r``,
the integral corner ``f_i`` (``G_p = 2 pi f_p``, ``G_R = J 2 pi f_r (1 + 2 pi f_i / s)``) and
the estimator's Kalman weights: the steady-state gains depend only on the ratio of the torque
to the sensor noise weight, so the torque weight ``process_noise_scale`` is the knob (and, for
the three-state estimator, the random-walk rate of the disturbance torque). They are searched
in log space.

The problem, one per axis, in Drake's MathematicalProgram and solved by SNOPT (IPOPT where
SNOPT is not available)::

    minimise   t
    subject to interval_ppm(x, rate_k) <= t          every rate of the sweep (active set)
               gain margin >= tuning.gain_margin_db   both directions, loop broken at the drive
               phase margin >= tuning.phase_margin_deg
               crossover <= bearing natural frequency / tuning.bandwidth_factor
               peak torque at tuning.max_acceleration <= motor.peak_torque
               x inside the search box

The functions come from the linearized Diagram (the closed form of
:mod:`ttdesign.analysis.rate_stability`, the margins of :func:`loop_margins`); they have no analytic
gradient, so each evaluator returns forward differences in log space (step ``FD_STEP``) to the
solver. The sweep's rates enter by an active set: the program holds a subset, the solution is
checked at every sweep rate, the worst one missing is added and the program solved again.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.solvers import IpoptSolver, MathematicalProgram, SnoptSolver, SolverOptions
from scipy import optimize

from ttdesign.analysis.linearize import Linearizer, LinearModel, MarginalModeError, simulate_linear, stable_part
from ttdesign.analysis.rate_stability import RateAnalyzer, RateResult, sweep_rates
from ttdesign.design import Design, units
from ttdesign.models.diagram import AXIS_NAMES, steady_joint_friction
from ttdesign.models.params import supported_masses
from ttdesign.optimization.budget import RATE_ITEMS

__all__ = [
    "AxisTuning",
    "LoopGains",
    "Margins",
    "TuningError",
    "bearing_frequency",
    "gains_of",
    "limiting_items",
    "loop_margins",
    "loop_model",
    "open_loop",
    "peak_torque",
    "tune",
    "tune_axis",
    "with_gains",
]

#: Search box per knob (file units): wide enough that the margins, not the box, bound the loop.
SEARCH_BOX = {
    "position_bandwidth_hz": (0.05, 30.0),
    "rate_bandwidth_hz": (0.2, 100.0),
    # At least 0.05 Hz: a constant drag (Fig. 13) integrated out within seconds in position mode.
    "integral_hz": (0.05, 20.0),
    "process_noise_scale": (1e-4, 1e6),
    "disturbance_noise_ftlb_per_s": (1e-8, 1e-1),
}
#: Forward-difference step in log space (0.01 % of each knob).
FD_STEP = 1e-4
#: SNOPT's major optimality tolerance: the worst-ppm landscape is flat near its minimum (the
#: outer axis gains 10% over hundreds of evaluations below 1e-2), so 1e-2 stops there.
OPTIMALITY_TOLERANCE = 1e-2
#: Candidates one axis may evaluate (each with its finite differences) before the solver is
#: stopped and the best feasible candidate so far taken; about a minute of computing.
MAX_EVALUATIONS = 500
#: Seeded samples of the search box tried as starting points, besides the design's own loop.
START_SAMPLES = 24
START_SEED = 0
#: Number of frequencies of the margin search grid, log spaced up to Nyquist.
GRID_POINTS = 240


class TuningError(RuntimeError):
    """The tuning could not produce a loop (no feasible, stable candidate)."""


class _BudgetSpent(Exception):
    """Raised inside an evaluator to stop the solver when the evaluation budget is spent."""


@dataclasses.dataclass(frozen=True)
class LoopGains:
    """One axis's tuning knobs (file units: Hz, weights, ft-lb per sqrt(s))."""

    position_bandwidth_hz: float
    rate_bandwidth_hz: float
    integral_hz: float
    process_noise_scale: float
    disturbance_noise_ftlb_per_s: float | None = None  # three-state estimator only

    def names(self) -> list[str]:
        keys = ["position_bandwidth_hz", "rate_bandwidth_hz", "integral_hz", "process_noise_scale"]
        return keys + (["disturbance_noise_ftlb_per_s"] if self.disturbance_noise_ftlb_per_s is not None else [])

    def vector(self) -> np.ndarray:
        """The knobs as the program's decision variables (natural logs)."""
        return np.log([getattr(self, k) for k in self.names()])

    @classmethod
    def from_vector(cls, x: Sequence[float], three_state: bool) -> LoopGains:
        v = np.exp(np.asarray(x, dtype=float))
        return cls(*(float(a) for a in v[:4]), float(v[4]) if three_state else None)

    def as_dict(self) -> dict[str, float]:
        return {k: getattr(self, k) for k in self.names()}


def gains_of(design: Design, axis: int) -> LoopGains:
    """The knobs ``design`` has on ``axis``."""
    s, e = design.servo, design.estimator
    return LoopGains(
        s.position_bandwidth[axis],
        s.rate_bandwidth[axis],
        s.integral_corner[axis],
        e.process_noise_scale[axis],
        e.disturbance_rate_noise[axis] / units.FT_LB if e.kind == "three_state" else None,
    )


def _put(values: tuple, axis: int, value: float) -> tuple:
    out = list(values)
    out[axis] = value
    return tuple(out)


def with_gains(design: Design, axis: int, gains: LoopGains, kind: str | None = None) -> Design:
    """``design`` with ``axis``'s loop set to ``gains`` (and the estimator ``kind``, if given)."""
    s, e = design.servo, design.estimator
    servo = dataclasses.replace(
        s,
        position_bandwidth=_put(s.position_bandwidth, axis, gains.position_bandwidth_hz),
        rate_bandwidth=_put(s.rate_bandwidth, axis, gains.rate_bandwidth_hz),
        integral_corner=_put(s.integral_corner, axis, gains.integral_hz),
    )
    estimator = dataclasses.replace(
        e,
        kind=kind or e.kind,
        process_noise_scale=_put(e.process_noise_scale, axis, gains.process_noise_scale),
    )
    if gains.disturbance_noise_ftlb_per_s is not None:
        estimator = dataclasses.replace(
            estimator,
            disturbance_rate_noise=_put(
                e.disturbance_rate_noise, axis, gains.disturbance_noise_ftlb_per_s * units.FT_LB
            ),
        )
    return dataclasses.replace(design, servo=servo, estimator=estimator)


# -- the loop broken at the drive --------------------------------------------------------------


def loop_model(linearizer: Linearizer, design: Design, axis: int, rate: float) -> LinearModel:
    """The closed loop from the injection at ``axis``'s drive input to the servo's torque command
    (stable part), at the rate-test attitude with ``axis`` turning at ``rate`` (rad/s)."""
    rates = [0.0, 0.0, 0.0]
    rates[axis] = rate
    full = linearizer.at(list(design.rate_test.hold_angles), rates)
    n = AXIS_NAMES[axis]
    return stable_part(full.select([f"{n}_torque_injection"], [f"{n}_torque_command"]))


def open_loop(model: LinearModel, omega: float | np.ndarray) -> np.ndarray:
    """The loop gain ``L`` at ``omega`` (rad/s) from the closed loop ``T`` of :func:`loop_model`.

    With the injection ``d`` added to the command ``c`` (``u = c + d``) and ``c = -L u``,
    ``T = c / d = -L / (1 + L)``, so ``L = -T / (1 + T)``: exact, with no loop cut open in the
    Diagram (and so no need for the open loop to be stable).
    """
    t = model.frequency_response(omega)[:, 0, 0]
    return -t / (1.0 + t)


@dataclasses.dataclass(frozen=True)
class Margins:
    """Classical margins of the loop broken at the drive's torque command.

    ``upper``/``lower_gain_margin_db``: how far the loop gain may rise or fall before a closed
    loop pole reaches the unit circle (``L = -1/k`` at a phase crossover); ``inf`` when no
    crossover bounds that direction. ``phase_margin_deg``: the least ``180 - |arg L|`` over the
    gain crossovers; ``crossover_hz``: the highest gain crossover."""

    rate: float  #: operating point, rad/s
    upper_gain_margin_db: float
    lower_gain_margin_db: float
    phase_margin_deg: float
    crossover_hz: float
    gain_crossovers_hz: tuple[float, ...]
    phase_crossovers_hz: tuple[float, ...]

    @property
    def gain_margin_db(self) -> float:
        return min(self.upper_gain_margin_db, self.lower_gain_margin_db)


def loop_margins(model: LinearModel, rate: float = 0.0, points: int = GRID_POINTS) -> Margins:
    """Margins of :func:`open_loop` from a log grid (1 mHz to Nyquist), each crossing refined
    by Brent's method on the exact frequency response."""
    nyquist = math.pi / model.period
    omega = np.geomspace(2 * math.pi * 1e-3, nyquist * (1 - 1e-9), points)
    loop = open_loop(model, omega)
    mag = np.abs(loop)

    def log_mag(w: float) -> float:
        return float(np.log(np.abs(open_loop(model, w)[0])))

    def imag(w: float) -> float:
        value = open_loop(model, w)[0]
        return float(value.imag / max(abs(value), 1e-300))

    gain_cross, phase_cross = [], []
    for k in range(points - 1):
        if (mag[k] - 1.0) * (mag[k + 1] - 1.0) < 0:
            gain_cross.append(optimize.brentq(log_mag, omega[k], omega[k + 1], xtol=1e-12, rtol=1e-12))
        if loop[k].imag * loop[k + 1].imag < 0 and (loop[k].real < 0 or loop[k + 1].real < 0):
            w = optimize.brentq(imag, omega[k], omega[k + 1], xtol=1e-12, rtol=1e-12)
            if open_loop(model, w)[0].real < 0:
                phase_cross.append(w)
    # At Nyquist a real loop's L is real: a crossover there if it is negative.
    at_nyquist = open_loop(model, nyquist)[0]
    if at_nyquist.real < 0:
        phase_cross.append(nyquist)
    upper, lower = math.inf, math.inf
    for w in phase_cross:
        m = abs(open_loop(model, w)[0])
        db = 20 * math.log10(m)
        if m < 1:
            upper = min(upper, -db)
        else:
            lower = min(lower, db)
    pm = math.inf
    for w in gain_cross:
        pm = min(pm, 180.0 - abs(math.degrees(np.angle(open_loop(model, w)[0]))))
    return Margins(
        rate,
        upper,
        lower,
        pm,
        max(gain_cross) / (2 * math.pi) if gain_cross else 0.0,
        tuple(w / (2 * math.pi) for w in gain_cross),
        tuple(w / (2 * math.pi) for w in phase_cross),
    )


#: Widths of the bands that make the classical margins continuous (see :func:`loop_slacks`).
GM_BAND_DEG = 10.0
PM_BAND_DB = 1.0


def loop_slacks(
    model: LinearModel,
    gain_margin_db: float,
    phase_margin_deg: float,
    max_crossover_hz: float,
    points: int = GRID_POINTS,
) -> tuple[float, float]:
    """Continuous forms of the loop constraints, for the solver. The classical margins jump
    when a crossover appears or vanishes (the solver then stalls), so the program asks instead
    that the Nyquist curve keep out of two thin bands around the points the margins test:

    - the gain band: within ``GM_BAND_DEG`` of -180 deg with the gain within the gain margin of
      1 (both directions), and the phase band: within ``PM_BAND_DB`` of unit gain with the phase
      within the phase margin of -180 deg. The margin slack is the least over frequency of the
      normalised distance out of the bands (>= 0: both classical margins hold, with those small
      allowances to spare);
    - bandwidth slack: ``-ln max |L|`` from ``max_crossover_hz`` to Nyquist (>= 0: no crossover
      above the limit).

    The least is taken over a log grid, the exact gain and phase crossings, and a bounded
    search around the grid's least.
    """
    nyquist = math.pi / model.period
    omega = np.geomspace(2 * math.pi * 1e-3, nyquist * (1 - 1e-9), points)
    log_g = math.log(10 ** (gain_margin_db / 20.0))
    log_d = math.log(10 ** (PM_BAND_DB / 20.0))
    p, e = math.radians(phase_margin_deg), math.radians(GM_BAND_DEG)

    def outside(w: np.ndarray) -> np.ndarray:
        loop = open_loop(model, w)
        rho, theta = np.abs(np.log(np.abs(loop))), np.abs(np.angle(-loop))
        gain_band = np.maximum(rho / log_g - 1.0, theta / e - 1.0)
        phase_band = np.maximum(rho / log_d - 1.0, theta / p - 1.0)
        return np.minimum(gain_band, phase_band)

    def least(f, grid: np.ndarray, extra: Sequence[float] = ()) -> float:
        values = f(grid)
        k = int(np.argmin(values))
        best = float(values[k])
        if extra:
            best = min(best, float(f(np.asarray(extra)).min()))
        a, b = np.log(grid[max(k - 1, 0)]), np.log(grid[min(k + 1, grid.size - 1)])
        if b > a:
            found = optimize.minimize_scalar(
                lambda u: float(f(np.array([math.exp(u)]))[0]), bounds=(a, b), method="bounded", options={"xatol": 1e-6}
            )
            best = min(best, float(found.fun))
        return best

    m = loop_margins(model, points=points)
    crossings = [2 * math.pi * f for f in (*m.gain_crossovers_hz, *m.phase_crossovers_hz)]
    margin = least(outside, omega, crossings)
    w_limit = 2 * math.pi * max_crossover_hz
    if w_limit >= nyquist:
        return margin, math.inf
    high = np.concatenate([[w_limit], omega[omega > w_limit]])
    peak = -least(lambda w: -np.log(np.abs(open_loop(model, w))), high)
    return margin, -peak


def bearing_frequency(design: Design, axis: int) -> float:
    """The bearing's natural frequency (Hz) the loop must stay below: the magnetic bearing's
    suspension (Fig. 14, about 100 Hz), or the air bearing's radial stiffness on the mass it
    carries."""
    if design.bearing.type == "magnetic":
        return design.bearing.magnetic.natural_frequency
    mass = supported_masses(design)[axis]
    return math.sqrt(design.bearing.air.stiffness / mass) / (2 * math.pi)


def peak_torque(linearizer: Linearizer, analyzer: RateAnalyzer, axis: int, acceleration: float) -> float:
    """Peak motor torque (N m) to follow a command accelerating at ``acceleration`` (rad/s^2):
    the drive's response to the parabolic command (``commanded_rate = a t``, ``commanded_angle
    = a t^2 / 2``) on the linearized Diagram, at its largest over the transient, plus what
    holds the axis at the top rate (bearing drag, ring friction, the whole gravity unbalance)."""
    design = linearizer.table.model.design
    rates = [0.0, 0.0, 0.0]
    rates[axis] = design.rate_test.rate_min
    full = linearizer.at(list(design.rate_test.hold_angles), rates)
    n = AXIS_NAMES[axis]
    model = stable_part(full.select([f"{n}_commanded_angle", f"{n}_commanded_rate"], [f"{n}_axis_torque"]))
    t = model.period
    steps = round(12.0 / t)
    k = np.arange(steps) * t
    # commanded_rate = a k T; commanded_angle = the command generator's sum of the rate.
    rate = acceleration * k
    angle = acceleration * t * t * np.arange(steps) * (np.arange(steps) - 1) / 2.0
    response = simulate_linear(model, np.column_stack([angle, rate]))
    peak = float(np.abs(response[:, 0]).max())
    axis_model = linearizer.table.model.axes[axis]
    hold = abs(steady_joint_friction(axis_model, design.rate_test.rate_max)) + analyzer.unbalance_amplitude(axis)
    return peak + hold


# -- one axis ----------------------------------------------------------------------------------


@dataclasses.dataclass
class Evaluation:
    """Everything the program needs at one candidate."""

    gains: LoopGains
    ppm: dict[float, float]  #: rate (rad/s) -> interval ppm
    margins: list[Margins]
    peak_torque: float  #: N m
    stable: bool = True
    margin_slack: float = -1.0  #: :func:`loop_slacks`, least over the margin rates
    bandwidth_slack: float = -1.0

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


class _AxisProblem:
    """Evaluations of one axis's candidates, cached by value. One Diagram serves every
    candidate: its servo and estimator coefficients are replaced in place (pydrake never frees
    Python systems, so a Diagram per candidate would grow without bound)."""

    UNSTABLE_PPM = 1e4

    def __init__(self, design: Design, axis: int, kind: str):
        self.design = design
        self.limits = _constraint_limits(design, axis)
        self.axis = axis
        self.kind = kind
        self.three_state = kind == "three_state"
        self.names = list(SEARCH_BOX)[: 5 if self.three_state else 4]
        # The loop hardly changes with the rate (the bearing and rings slide at every rate of
        # the sweep); the search checks the margins at the lowest, the result at both ends.
        self.margin_rates = (design.rate_test.rate_min,)
        self._cache: dict[tuple, Evaluation] = {}
        self.budget = math.inf  #: new candidates allowed before the solver is stopped
        self._analyzer: RateAnalyzer | None = None
        self._current: tuple | None = None
        self.evaluations = 0

    def design_at(self, x: np.ndarray) -> Design:
        return with_gains(self.design, self.axis, LoopGains.from_vector(x, self.three_state), self.kind)

    def analyzer(self, x: np.ndarray) -> RateAnalyzer:
        """The one analyzer of this problem, retuned to candidate ``x``."""
        key = _key(x)
        if self._analyzer is None:
            self._analyzer = RateAnalyzer(self.design_at(np.asarray(x, dtype=float)))
        elif self._current != key:
            self._analyzer.retune(self.design_at(np.asarray(x, dtype=float)))
        self._current = key
        return self._analyzer

    def evaluate(self, x: np.ndarray, rates: Sequence[float]) -> Evaluation:
        key = _key(x)
        ev = self._cache.get(key)
        if ev is None:
            if self.evaluations >= self.budget:
                raise _BudgetSpent
            self.evaluations += 1
            analyzer = self.analyzer(x)
            design = analyzer.design
            try:
                models = [loop_model(analyzer.linearizer, design, self.axis, r) for r in self.margin_rates]
                margins = [loop_margins(m, r) for m, r in zip(models, self.margin_rates, strict=True)]
                slacks = [
                    loop_slacks(
                        m, self.limits["gain_margin_db"], self.limits["phase_margin_deg"], self.limits["crossover_hz"]
                    )
                    for m in models
                ]
                torque = peak_torque(
                    analyzer.linearizer, analyzer, self.axis, design.tuning.max_acceleration[self.axis]
                )
                stable = True
            except (MarginalModeError, RuntimeError):  # unstable, or a mode on the unit circle
                margins, slacks, torque, stable = [], [(-1.0, -1.0)], math.inf, False
            ev = Evaluation(
                LoopGains.from_vector(x, self.three_state),
                {},
                margins,
                torque,
                stable,
                min(m for m, _ in slacks),
                min(b for _, b in slacks),
            )
            self._cache[key] = ev
        missing = [r for r in rates if r not in ev.ppm]
        if missing:
            analyzer = self.analyzer(x) if ev.stable else None
            for r in missing:
                try:
                    ev.ppm[r] = analyzer.interval_ppm(self.axis, r) if analyzer else self.UNSTABLE_PPM
                except (MarginalModeError, RuntimeError):
                    ev.ppm[r] = self.UNSTABLE_PPM
        return ev

    def best_feasible(self, rates: Sequence[float], limits: dict[str, float]) -> np.ndarray | None:
        """The evaluated candidate that meets every loop constraint with the lowest worst ppm
        over ``rates`` (among those evaluated there)."""
        best, value = None, math.inf
        for key, ev in self._cache.items():
            if _feasible(ev, limits) and all(r in ev.ppm for r in rates):
                worst = max(ev.ppm[r] for r in rates)
                if worst < value:
                    best, value = np.array(key), worst
        return best

    def results(self, x: np.ndarray, rates: Sequence[float]) -> list[RateResult]:
        analyzer = self.analyzer(x)
        return [analyzer.analyze(self.axis, r) for r in rates]


def _key(x) -> tuple:
    return tuple(np.round(np.asarray(x, dtype=float), 12))


def _finite_difference(f: Callable[[np.ndarray], np.ndarray], n: int, epigraph: bool = False) -> Callable:
    """A MathematicalProgram evaluator of ``f`` (a function of the first ``n`` variables, the
    log knobs) whose AutoDiff gradient is a forward difference of step ``FD_STEP``. With
    ``epigraph`` the evaluator takes one more variable ``t`` and returns ``f - t``."""

    def value(v: np.ndarray) -> np.ndarray:
        out = f(v)
        return out - v[n] if epigraph else out

    def evaluator(z):
        if z.dtype != object:
            return value(np.asarray(z, dtype=float))
        values = ExtractValue(z).ravel()
        grad = ExtractGradient(z)
        f0 = f(values)
        jac = np.zeros((f0.size, values.size))
        for j in range(n):
            step = values.copy()
            step[j] += FD_STEP
            jac[:, j] = (f(step) - f0) / FD_STEP
        if epigraph:
            jac[:, n] = -1.0
            f0 = f0 - values[n]
        return InitializeAutoDiff(f0, jac @ grad).ravel()

    return evaluator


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
    worst_rate_before: float
    worst_rate_after: float
    dominant_before: str
    dominant_after: str
    binding: list[str]
    limiting: dict[str, dict]  #: :func:`limiting_items` of the tuned loop
    evaluations: int
    rounds: int
    design: Design  #: the design with this axis's tuned loop

    @property
    def goal_met(self) -> bool:
        return self.after.worst_ppm <= self.goal_ppm * (1 + 1e-9)

    def as_dict(self) -> dict:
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
            "worst_rate_dps_before": math.degrees(self.worst_rate_before),
            "worst_rate_dps_after": math.degrees(self.worst_rate_after),
            "dominant_source_before": self.dominant_before,
            "dominant_source_after": self.dominant_after,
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
            "active_set_rounds": self.rounds,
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
    every other source as it is (``inf``: the others alone exceed the goal)."""
    out: dict[str, dict] = {}
    for r in results:
        if r.interval_ppm <= goal:
            continue
        scale = (r.interval * 1e-6) ** 2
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


def tune_axis(
    design: Design,
    axis: int,
    kind: str | None = None,
    goal_ppm: float | None = None,
    max_iterations: int | None = None,
    progress: Callable[[str], None] | None = None,
    hints: Sequence[LoopGains] = (),
) -> AxisTuning:
    """Tune ``axis``'s loop of ``design`` (estimator ``kind``, default the design's) to minimise
    its worst interval rate stability over the sweep, within the margins of ``[tuning]``.
    ``hints``: more starting loops (e.g. the two-state result for a three-state run)."""
    kind = kind or design.estimator.kind
    goal = design.tuning.goal_ppm if goal_ppm is None else goal_ppm
    iterations = max_iterations or design.tuning.max_iterations
    problem = _AxisProblem(design, axis, kind)
    limits = problem.limits
    all_rates = [float(r) for r in sweep_rates(design)]
    x0_gains = gains_of(design, axis)
    if kind == "three_state" and x0_gains.disturbance_noise_ftlb_per_s is None:
        x0_gains = dataclasses.replace(
            x0_gains, disturbance_noise_ftlb_per_s=design.estimator.disturbance_rate_noise[axis] / units.FT_LB
        )
    if kind == "two_state":
        x0_gains = dataclasses.replace(x0_gains, disturbance_noise_ftlb_per_s=None)
    x0 = x0_gains.vector()
    baseline_design = with_gains(design, axis, x0_gains, kind)
    baseline = _AxisProblem(baseline_design, axis, kind)
    before = baseline.evaluate(x0, all_rates)
    before_results = baseline.results(x0, all_rates)
    names = x0_gains.names()
    lo = np.log([SEARCH_BOX[k][0] for k in names])
    hi = np.log([SEARCH_BOX[k][1] for k in names])
    n = x0.size
    solver, solver_name = _solver()
    active = sorted({all_rates[0], all_rates[-1], *all_rates[:: max(len(all_rates) // 8, 1)]})
    # A start the solver can move from: the design's loop or the best of seeded samples of
    # the box (a loop that is unstable gives the finite differences nothing to follow).
    rng = np.random.default_rng(START_SEED)
    starts = [np.clip(x0, lo, hi)] + [lo + (hi - lo) * rng.random(n) for _ in range(START_SAMPLES)]
    for hint in (x0_gains, *hints):
        h = hint.vector()[:4]
        if kind == "three_state":  # with a disturbance estimate that hardly moves
            h = np.r_[h, lo[4]]
        starts.append(np.clip(h, lo, hi))
    x_best = min(starts, key=lambda x: _merit(problem.evaluate(x, active), limits))
    status = "not run"
    rounds = 0
    t_best = max(problem.evaluate(x_best, active).worst_ppm, 1e-6)
    for rounds in range(1, 6):
        prog, x, t = _program(problem, limits, list(active), lo, hi)
        prog.SetInitialGuess(x, x_best)
        prog.SetInitialGuess(t, [t_best])
        problem.budget = MAX_EVALUATIONS
        try:
            result = solver.Solve(prog, None, _options(solver, solver_name, iterations))
            status = result.get_solution_result().name
            answer = result.GetSolution(x)
        except RuntimeError as exc:  # the budget, raised through the solver's callback
            if "_BudgetSpent" not in str(exc) and not isinstance(exc.__cause__, _BudgetSpent):
                raise
            status, answer = f"stopped after {MAX_EVALUATIONS} evaluations", None
        problem.budget = math.inf
        # The solver's answer, or the best feasible point it evaluated on the way (an SQP that
        # stops on a jump of a margin, e.g. a new crossover appearing, may end infeasible).
        for x_new in (answer, problem.best_feasible(active, limits)):
            if x_new is None:
                continue
            # Inside the box, also the schema's: the solver's bound tolerance and the finite
            # differences step just past it, and a written design must load again.
            x_new = np.clip(x_new, lo, hi)
            candidate = problem.evaluate(x_new, all_rates)
            if _merit(candidate, limits) < _merit(problem.evaluate(x_best, all_rates), limits):
                x_best = x_new
        incumbent = problem.evaluate(x_best, all_rates)
        t_best = incumbent.worst_ppm
        if answer is None:
            break
        if progress:
            progress(
                f"{AXIS_NAMES[axis]} round {rounds}: {status}, worst {incumbent.worst_ppm:.4g} ppm over"
                f" {len(all_rates)} rates ({len(active)} active), {problem.evaluations} evaluations"
            )
        worst_rate = max(incumbent.ppm, key=incumbent.ppm.get)
        if worst_rate in active or incumbent.ppm[worst_rate] <= max(incumbent.ppm[r] for r in active) * (1 + 1e-3):
            break
        active = sorted({*active, worst_rate})

    after = problem.evaluate(x_best, all_rates)
    if not _feasible(after, limits):
        if not _feasible(before, limits):
            raise TuningError(
                f"{AXIS_NAMES[axis]} axis: no loop in the search box meets the margins"
                f" (best: gain margin {after.gain_margin_db:.3g} dB, phase margin {after.phase_margin_deg:.3g} deg,"
                f" crossover {after.crossover_hz:.3g} Hz, peak torque {after.peak_torque / units.FT_LB:.3g} ft-lb)"
            )
        x_best, after = x0, before
    after_results = problem.results(x_best, all_rates)
    binding = _binding(after, limits, x_best, lo, hi, names)
    limiting = limiting_items(after_results, goal)
    worst_before = max(before_results, key=lambda r: r.interval_ppm)
    worst_after = max(after_results, key=lambda r: r.interval_ppm)
    return AxisTuning(
        axis,
        kind,
        solver_name,
        status,
        goal,
        before,
        after,
        worst_before.rate,
        worst_after.rate,
        worst_before.dominant(),
        worst_after.dominant(),
        binding,
        limiting,
        problem.evaluations + baseline.evaluations,
        rounds,
        with_gains(design, axis, after.gains, kind),
    )


def _program(
    problem: _AxisProblem, limits: dict[str, float], rates: list[float], lo: np.ndarray, hi: np.ndarray
) -> tuple[MathematicalProgram, np.ndarray, np.ndarray]:
    """The epigraph program of one active-set round: minimise ``t`` with the interval rate
    stability at each active rate at most ``t`` and the four loop constraints, each named."""
    n = lo.size
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(n, "log_knob")
    t = prog.NewContinuousVariables(1, "worst_ppm")
    prog.AddBoundingBoxConstraint(lo, hi, x).evaluator().set_description(
        "search box: " + ", ".join(f"{k} in [{SEARCH_BOX[k][0]:g}, {SEARCH_BOX[k][1]:g}]" for k in problem.names)
    )
    prog.AddBoundingBoxConstraint(0.0, np.inf, t).evaluator().set_description("worst ppm >= 0")
    prog.AddLinearCost([1.0], 0.0, t)
    z = np.concatenate([x, t])
    for rate in rates:

        def row(v, rate=rate):
            return np.array([problem.evaluate(v[:n], rates).ppm[rate]])

        prog.AddConstraint(
            _finite_difference(row, n, epigraph=True),
            [-np.inf],
            [0.0],
            z,
            f"interval rate stability at {math.degrees(rate):.4g} deg/s <= worst_ppm",
        )
    ft = units.FT_LB
    loop_constraints = (
        (
            f"gain margin >= {limits['gain_margin_db']:g} dB (both directions) and phase margin >="
            f" {limits['phase_margin_deg']:g} deg (Nyquist curve outside the margin bands)",
            lambda ev: ev.margin_slack,
        ),
        (
            f"no crossover above {limits['crossover_hz']:.3g} Hz (bearing natural frequency / bandwidth factor)",
            lambda ev: ev.bandwidth_slack,
        ),
        (
            f"peak torque at the largest commanded acceleration <= {limits['peak_torque'] / ft:g} ft-lb",
            lambda ev: 1.0 - ev.peak_torque / limits["peak_torque"],
        ),
    )
    for description, slack in loop_constraints:

        def row(v, slack=slack):
            ev = problem.evaluate(v, rates)
            return np.array([slack(ev) if ev.stable else -100.0])

        prog.AddConstraint(_finite_difference(row, n), [0.0], [np.inf], x, description)
    return prog, x, t


def _options(solver, name: str, iterations: int) -> SolverOptions:
    options = SolverOptions()
    if name == "SNOPT":
        options.SetOption(solver.solver_id(), "Major iterations limit", iterations)
        options.SetOption(solver.solver_id(), "Major optimality tolerance", OPTIMALITY_TOLERANCE)
        options.SetOption(solver.solver_id(), "Major feasibility tolerance", 1e-5)
    else:
        options.SetOption(solver.solver_id(), "max_iter", iterations)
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


def _binding(ev: Evaluation, limits: dict[str, float], x, lo, hi, names, tol: float = 0.02) -> list[str]:
    """Names of the constraints within ``tol`` of their limit at the solution."""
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
    return out


def tune(
    design: Design,
    axes: Sequence[int] = (0, 1, 2),
    kind: str | None = None,
    goal_ppm: float | None = None,
    max_iterations: int | None = None,
    progress: Callable[[str], None] | None = None,
    hints: Sequence[LoopGains] | None = None,
) -> tuple[list[AxisTuning], Design]:
    """Tune each of ``axes`` in turn (each with the others' loops as already tuned); returns the
    per-axis results and the design with every tuned loop. ``hints``: one extra starting loop
    per entry of ``axes``."""
    results = []
    current = design
    if kind:
        current = dataclasses.replace(current, estimator=dataclasses.replace(current.estimator, kind=kind))
    for i, axis in enumerate(axes):
        extra = [hints[i]] if hints else []
        result = tune_axis(current, axis, kind, goal_ppm, max_iterations, progress, extra)
        results.append(result)
        current = result.design
    return results, current
