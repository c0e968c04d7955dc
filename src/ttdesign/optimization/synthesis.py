"""Design synthesis: the cheapest table that meets every line of Table 10 (``ttdesign
synthesize``).

The search has two levels.

**Discrete choices** (:func:`candidates`): the angle transducer (Inductosyn raw or calibrated;
optical encoder with 1-32 heads and 25-28 bits), the bearing (Table 6), the motor (Table 8),
the rings, the gimbal material (Table 5) and the estimator; each combination costs the sum of
its ``[cost]`` entries. Candidates are taken in order of a lower bound on their total cost.

**Continuous values** per candidate, the loop gains among them: the Inductosyn's drive noise,
the share of the gravity unbalance the feedforward leaves, the share of the drive's ripple
and cogging the compensation table leaves, the gimbal skin. Lines that need no loop
(:func:`ttdesign.analysis.table10.static_lines`) are monotone in them: each is met at
the least costly value by bisection (the skin for the deflection, the drive noise for the
noise line, the ripple residual for the ripple line), or the candidate is dropped without
tuning when a line fails even at the best values (a certified prune: no loop changes those
lines). The cost of those forced values adds
to the candidate's lower bound. The survivors get their loops tuned
(:func:`ttdesign.optimization.tuning.tune`); with the tuned loop held, the 1-deg interval
variance at every sweep point and axis is a known function of the continuous values (the
sensor noise enters in proportion to its variance, the unbalance as a quadratic in the
feedforward fraction, the ripple and cogging as the square of their residual, the rest is
fixed), so one MathematicalProgram per candidate chooses
them at least cost, each constraint named by its Table 10 line and operating point
(:func:`rate_program`). The loop is then tuned again at the chosen values and the program
solved again (alternating, so the result is a local optimum of the joint problem). Every
answer is verified by the full compliance of the written design, the rate line by the closed
form of its own (tuned) loop. Candidates stop when the cheapest verified one costs no more
than the next lower bound.

The rate line is evaluated with the component models' own disturbances
(``simulation.disturbances = "components"``): the synthesis chooses hardware, and the Table 4
budget view describes an allocation, not a table.
"""

from __future__ import annotations

import collections
import dataclasses
import heapq
import itertools
import math
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from typing import Any

import numpy as np

from ttdesign.analysis.limit import LimitError, limit_study
from ttdesign.analysis.linearize import MarginalModeError
from ttdesign.analysis.parallel import TaskPool, available_cpus
from ttdesign.analysis.table10 import (
    POINTING_LINE,
    RATE_LINE,
    REQUIREMENTS,
    ComplianceLine,
    compliance,
    static_lines,
)
from ttdesign.analysis.youla import BASIS_LEVELS, filtered_axes
from ttdesign.design import Design, DesignError, design_from_dict, design_to_dict, units
from ttdesign.design.paper import reference
from ttdesign.models.kinematics import AXIS_NAMES
from ttdesign.models.variants import (
    BearingKind,
    MotorKind,
    RingKind,
    SensorKind,
    bearing_kind,
    kinds,
    motor_kind,
    ring_kind,
    sensor_kind,
)
from ttdesign.optimization.rate_program import RateChoice, RatePoints, rate_points, rate_program, tunable_noise
from ttdesign.optimization.tuning import TuningError, tune, with_youla_filters

__all__ = [
    "Candidate",
    "CandidateResult",
    "Change",
    "Synthesis",
    "SynthesisInfeasible",
    "candidates",
    "changes",
    "meets",
    "screen",
    "design_cost",
    "evaluate_candidate",
    "synthesize",
]

A = units.ARCSEC
#: The design keys a candidate's discrete choices set (file keys; each kind's own options set
#: keys of its section: :meth:`~ttdesign.models.variants.Kind.options`).
SENSOR = "sensor.type"
BEARING = "bearing.type"
MOTOR = "motor.type"
RINGS = "signal_transmission.type"
MATERIAL = "structure.gimbal_material"
ESTIMATOR = "estimator.kind"
#: The continuous values (file keys; and the sensor kind's tunable noise, if it has one).
UNBALANCE = "servo.unbalance_compensation_fraction"
SKIN = "structure.skin_thickness_in"
RIPPLE = "motor.ripple_compensation_residual"
#: Relative tolerance of the bisections on the continuous values.
BISECTION_TOL = 1e-4
#: Rounds of tuning and program per candidate (tune at the input values, choose, tune again).
ROUNDS = 2
#: The loop structures a candidate may fly: the PI/P cascade alone, or with Youla filters
#: where the cascade misses the rate goal (``ttdesign tune --structure``).
STRUCTURES = ("cascade", "youla")


class SynthesisInfeasible(ValueError):
    """No candidate within the bounds meets every line; the message names the lines."""


@dataclasses.dataclass(frozen=True)
class Candidate:
    """One combination of discrete choices: the keys it sets (file units) and its cost."""

    settings: tuple[tuple[str, Any], ...]
    cost: float

    @property
    def label(self) -> str:
        s = dict(self.settings)
        parts = [
            sensor_kind(s[SENSOR]).option_label(s),
            bearing_kind(s[BEARING]).option_label(s),
            motor_kind(s[MOTOR]).option_label(s),
            ring_kind(s[RINGS]).option_label(s),
        ]
        return ", ".join([*parts, s[MATERIAL], s[ESTIMATOR]])


@dataclasses.dataclass(frozen=True)
class Change:
    """One key the synthesis changed against the input design, with what it costs."""

    key: str
    before: Any
    after: Any
    cost: float  #: cost of this change (cost units; negative: it saves)


@dataclasses.dataclass
class CandidateResult:
    """What one candidate reached: its design (file units), cost and lines, or why it failed."""

    candidate: Candidate
    lower_bound: float
    feasible: bool
    cost: float = math.inf
    data: dict | None = None  #: the design, file units (tuned gains and chosen values in)
    lines: list[ComplianceLine] = dataclasses.field(default_factory=list)
    reason: str = ""
    front: list[tuple[float, float, float]] = dataclasses.field(default_factory=list)  #: (cost, ppm, arcsec)
    tuned: bool = False
    youla_axes: tuple[str, ...] = ()  #: the axes its design flies with Youla filters


@dataclasses.dataclass
class Synthesis:
    """The cheapest candidate that meets every line, and the search that found it."""

    input_data: dict
    best: CandidateResult | None
    changes: list[Change]
    results: list[CandidateResult]  #: every candidate looked at, in order
    input_cost: float
    margin: float
    screened: int  #: candidates dropped without tuning (a line fails at the best values)
    total: int  #: candidates in the search
    structure: str = "cascade"  #: the loops the candidates could fly (:data:`STRUCTURES`)

    @property
    def front(self) -> list[tuple[float, float, float, str]]:
        """Pareto front over the tuned candidates: (cost, worst ppm, pointing arcsec, label),
        no point both cheaper and better on both."""
        points = [(c, p, q, r.candidate.label) for r in self.results for c, p, q in r.front]
        keep = [
            pt
            for pt in points
            if not any(o[0] <= pt[0] and o[1] <= pt[1] and o[2] <= pt[2] and o[:3] != pt[:3] for o in points)
        ]
        return sorted(set(keep))


# -- the cost model ------------------------------------------------------------------------------


def _options(slot: str, base: type, design: Design) -> list[tuple[tuple[tuple[str, Any], ...], float]]:
    """The options of every registered kind for ``slot`` (its ``type`` key) that ``design``
    describes (a kind without its section in the design has no parameters to try), with their
    costs."""
    return [
        (((slot, kind.name), *((kind.key(k), v) for k, v in option.settings)), option.cost)
        for kind in kinds(base)
        if kind.name in kind.variants(design)
        for option in kind.options(design)
    ]


def _discrete_cost(design: Design) -> float:
    """The discrete part of a design's cost."""
    c = design.cost
    total = sensor_kind(design).cost(design)
    total += bearing_kind(design).cost(design)
    total += motor_kind(design).cost(design)
    total += ring_kind(design).cost(design)
    total += getattr(c, design.structure.gimbal_material)
    total += c.three_state_estimator if design.estimator.kind == "three_state" else 0.0
    return float(total)


def _tightening(cost, value: float) -> float:
    return cost.weight * max(cost.reference / value - 1.0, 0.0)


def _continuous_cost(design: Design) -> float:
    """The continuous part: the sensor's tunable noise below its reference (the Inductosyn's
    drive noise), the
    unbalance and ripple residuals below their references, the skin above its reference."""
    c = design.cost
    total = _tightening(c.unbalance_residual, max(1.0 - design.servo.unbalance_compensation, 1e-300))
    total += _tightening(c.ripple_residual, max(design.motor.ripple_compensation_residual, 1e-300))
    noise = sensor_kind(design).tunable_noise(design)
    if noise is not None:
        total += _tightening(noise.cost, noise.value)
    t = design.structure.skin_thickness
    total += c.skin_thickness.weight * max(t / c.skin_thickness.reference - 1.0, 0.0)
    return float(total)


def design_cost(design: Design) -> float:
    """Total relative cost of ``design`` under its own ``[cost]`` model (cost units).

    Parameters
    ----------
    design : Design
        The design.

    Returns
    -------
    float
        Cost (``[cost]`` units).
    """
    return _discrete_cost(design) + _continuous_cost(design)


def candidates(design: Design) -> list[Candidate]:
    """Every combination of the discrete choices, cheapest first (ties in a fixed order).

    Parameters
    ----------
    design : Design
        The design (its ``[cost]`` and kinds).

    Returns
    -------
    list[Candidate]
        The candidates.
    """
    c = design.cost
    sensors = _options(SENSOR, SensorKind, design)
    bearings = _options(BEARING, BearingKind, design)
    motors = _options(MOTOR, MotorKind, design)
    rings = _options(RINGS, RingKind, design)
    materials = [(((MATERIAL, m),), getattr(c, m)) for m in ("cfrp", "aluminum")]
    estimators = [(((ESTIMATOR, "two_state"),), 0.0), (((ESTIMATOR, "three_state"),), c.three_state_estimator)]
    out = []
    for parts in itertools.product(sensors, bearings, motors, rings, materials, estimators):
        settings = tuple(kv for keys, _ in parts for kv in keys)
        out.append(Candidate(settings, float(sum(cost for _, cost in parts))))
    return sorted(out, key=lambda k: k.cost)


# -- design dictionaries ---------------------------------------------------------------------------


def _get(data: Mapping[str, Any], key: str) -> Any:
    node: Any = data
    for part in key.split("."):
        node = node[part]
    return node


def _with(data: Mapping[str, Any], settings: Iterable[tuple[str, Any]]) -> dict:
    """A copy of the design table ``data`` with the dotted ``settings`` written in."""
    out = _copy(data)
    for key, value in settings:
        *path, last = key.split(".")
        node = out
        for part in path:
            node = node[part]
        node[last] = value
    return out


def _copy(data: Any) -> Any:
    if isinstance(data, dict):
        return {k: _copy(v) for k, v in data.items()}
    if isinstance(data, list):
        return [_copy(v) for v in data]
    return data


# -- the lines and their margin --------------------------------------------------------------------

#: The lines a model of the hardware predicts (the records' ``modelled``); ``--margin``
#: applies to these. The others (resolutions, command noises, rate range, test package, lines)
#: restate the specification.
MARGIN_LINES = tuple(r.name for r in REQUIREMENTS if r.modelled)


def meets(line: ComplianceLine, margin: float) -> bool:
    """Whether ``line`` passes with ``margin`` (a fraction of the requirement, on the
    :data:`MARGIN_LINES`; the other lines as Table 10 states them).

    Parameters
    ----------
    line : ComplianceLine
        A compliance line.
    margin : float
        Fraction of the requirement, >= 0 and < 1.

    Returns
    -------
    bool
        Whether it passes.
    """
    if line.line not in MARGIN_LINES or margin == 0.0:
        return line.passed
    if line.sense == "<=":
        return line.predicted <= line.required * (1.0 - margin)
    return line.predicted >= line.required * (1.0 + margin)


def _goal(line_name: str, required: float, margin: float) -> float:
    return required * (1.0 - margin) if line_name in MARGIN_LINES else required


def _failing(design: Design, margin: float, only: Iterable[str] | None = None) -> list[ComplianceLine]:
    return [ln for ln in static_lines(design, only) if not meets(ln, margin)]


#: The static line groups in the order the screen tries them (cheapest first).
_SCREEN_ORDER = (
    ("gimbal deflection", "axis wobble", "axes orthogonality"),
    ("test package mass", "test package cube", "electrical lines"),
    ("position mode resolution", "position mode command noise", "rate mode resolution", "rate mode command noise"),
    ("encoder position accuracy", "encoder broadband noise", "encoder resolution"),
    (POINTING_LINE, "rate range (upper end)", "rate range (lower end)"),
    ("actuator torque ripple", "actuator broadband noise"),
)


# -- the continuous values forced by the static lines ---------------------------------------------


@dataclasses.dataclass(frozen=True)
class _Screen:
    """A candidate after the static lines: dropped (``failed``), or the values they force."""

    candidate: Candidate
    data: dict | None  #: the candidate's design with the forced values (None: dropped)
    lower_bound: float
    failed: tuple[ComplianceLine, ...] = ()


def _bisect(data: dict, key: str, lo: float, hi: float, passes: Callable[[dict], bool], increasing: bool) -> float:
    """The value of ``key`` in [lo, hi] nearest the cheap end that ``passes``: the smallest if
    ``increasing`` (a larger value helps), else the largest; ``passes`` holds at the far end."""
    cheap, costly = (lo, hi) if increasing else (hi, lo)
    if passes(_with(data, [(key, cheap)])):
        return cheap
    while abs(costly - cheap) > BISECTION_TOL * max(abs(costly), abs(cheap)):
        mid = 0.5 * (cheap + costly)
        if passes(_with(data, [(key, mid)])):
            costly = mid
        else:
            cheap = mid
    return costly


def _best_values(data: dict, design: Design) -> list[tuple[str, Any]]:
    """The continuous values at their best (costliest) ends: what the screen tries."""
    c = design.cost
    best = [
        (SKIN, _skin_max(data, design)),
        (UNBALANCE, 1.0 - c.unbalance_residual.floor),
        (RIPPLE, min(c.ripple_residual.floor, _get(data, RIPPLE))),
    ]
    key, noise = tunable_noise(design)
    if noise is not None:
        best.append((key, noise.cost.floor / A))
    return best


def _valid(data: dict) -> bool:
    try:
        design_from_dict(data)
    except DesignError:
        return False
    return True


def _skin_max(data: dict, design: Design) -> float:
    """The thickest skin (in) within ``cost.skin_thickness.max_in`` that the structure's rules
    allow (the square tube must still fit inside the inner gimbal)."""
    t_in = _get(data, SKIN)
    top = max(t_in, design.cost.skin_thickness.max / units.INCH)
    return _bisect(data, SKIN, t_in, top, _valid, False)


def screen(base: dict, candidate: Candidate, margin: float) -> _Screen:
    """Drop ``candidate`` if a static line fails even at the best continuous values; else
    set the skin, the drive noise and the ripple residual the static lines need (the least
    costly) and bound the candidate's cost from below by the discrete and the forced
    continuous cost.

    Parameters
    ----------
    base : dict
        The input design file's data.
    candidate : Candidate
        The discrete choices.
    margin : float
        Fraction of the requirement, >= 0 and < 1.

    Returns
    -------
    _Screen
        The screened candidate (its data None when dropped) and its cost bound.
    """
    data = _with(base, candidate.settings)
    design = _design(data)
    best = _design(_with(data, _best_values(data, design)))
    for group in _SCREEN_ORDER:
        failed = _failing(best, margin, group)
        if failed:
            return _Screen(candidate, None, math.inf, tuple(failed))
    c = design.cost

    def deflection_ok(d: dict) -> bool:
        return not _failing(_design(d), margin, ["gimbal deflection"])

    t_in = _get(data, SKIN)
    skin = _bisect(data, SKIN, t_in, _skin_max(data, design), deflection_ok, True)
    data = _with(data, [(SKIN, skin)])
    key, noise = tunable_noise(design)
    if noise is not None:

        def noise_ok(d: dict) -> bool:
            return not _failing(_design(d), margin, ["encoder broadband noise"])

        floor = noise.cost.floor / A
        noise_in = _get(data, key)
        data = _with(data, [(key, _bisect(data, key, min(floor, noise_in), noise_in, noise_ok, False))])

    def ripple_ok(d: dict) -> bool:
        return not _failing(_design(d), margin, ["actuator torque ripple"])

    r_in = _get(data, RIPPLE)
    data = _with(data, [(RIPPLE, _bisect(data, RIPPLE, min(c.ripple_residual.floor, r_in), r_in, ripple_ok, False))])
    # The rate program may still loosen the unbalance residual to its free reference: bound with it.
    free = _with(data, [(UNBALANCE, 1.0 - c.unbalance_residual.reference)])
    return _Screen(candidate, data, design_cost(_design(free)))


def _design(data: Mapping[str, Any]) -> Design:
    return design_from_dict(data)


# -- one candidate -----------------------------------------------------------------------------


def _rate_goal(margin: float) -> float:
    return _goal(RATE_LINE, reference()["table10"]["rate_stability_ppm"], margin)


def _chosen(data: dict, choice: RateChoice, design: Design) -> dict:
    settings = [(UNBALANCE, 1.0 - choice.unbalance_residual)]
    if choice.drive_noise_arcsec is not None:
        settings.append((tunable_noise(design)[0], choice.drive_noise_arcsec))
    if choice.ripple_residual is not None:
        settings.append((RIPPLE, choice.ripple_residual))
    return _with(data, settings)


def _round(
    design: Design,
    goal: float,
    noise_max: float | None,
    ripple_max: float,
    given: Design,
    structure: str = "cascade",
    levels: Sequence[int] = BASIS_LEVELS,
) -> tuple[dict, Design, RatePoints] | str:
    """Tune ``design``'s loops and choose the continuous values for them (kept at ``given``'s
    where that costs nothing more): the chosen design (file units), the tuned design and its
    points, or why not. With ``structure`` ``"youla"``, each axis whose cascade misses the goal
    also gets the best loop with margins as Youla filters (basis ``levels``), and the loops
    whose values cost less are kept (the filters are software: they cost nothing)."""
    try:
        results, tuned = tune(design, kind=design.estimator.kind, goal_ppm=goal)
        points = rate_points(tuned)
    except (TuningError, MarginalModeError) as exc:
        return f"{RATE_LINE}: no stable loop ({exc})"
    choice = _choice(points, tuned, goal, (noise_max, ripple_max), given)
    if structure == "youla" and not all(r.goal_met for r in results):
        try:
            filtered = with_youla_filters(tuned, results, goal, levels=levels)[0]
            filtered_points = rate_points(filtered)
        except MarginalModeError:
            pass  # the cascade's choice stands
        else:
            other = _choice(filtered_points, filtered, goal, (noise_max, ripple_max), given)
            if isinstance(other, RateChoice) and (isinstance(choice, list) or other.cost < choice.cost - 1e-12):
                choice, points, tuned = other, filtered_points, filtered
    if isinstance(choice, list):
        return (
            f"{RATE_LINE}: out of reach at "
            + ", ".join(choice[:4])
            + (f" and {len(choice) - 4} more points" if len(choice) > 4 else "")
        )
    return _chosen(design_to_dict(tuned), choice, tuned), tuned, points


def _choice(points: RatePoints, tuned: Design, goal: float, tops, given: Design) -> RateChoice | list[str]:
    """The rate program's least costly values for ``tuned``'s loop (:func:`_settled`), or the
    points out of reach."""
    choice = rate_program(points, tuned, goal, *tops)
    if not isinstance(choice, list):
        choice = _settled(choice, points, tuned, goal, tops, given)
    return choice


def _settled(choice: RateChoice, points: RatePoints, tuned: Design, goal: float, tops, given: Design) -> RateChoice:
    """``choice`` with each continuous value put back to ``given``'s where that costs nothing
    more (the program is indifferent over a value's free range, and its optimum can sit a
    roundoff inside a bound): the rest chosen again around it, so no change is made for
    nothing."""
    _, noise = tunable_noise(given)
    inputs = {
        "w": 1.0 - given.servo.unbalance_compensation,
        "r": given.motor.ripple_compensation_residual,
        "s": noise.value / A if noise is not None else 0.0,  # held to no effect without the knob
    }
    held: dict[str, float] = {}
    for name, value in inputs.items():
        trial = rate_program(points, tuned, goal, tops[0], tops[1], fixed={**held, name: value})
        if isinstance(trial, RateChoice) and trial.cost <= choice.cost + 1e-9:
            choice, held = trial, {**held, name: value}
    return choice


def evaluate_candidate(
    screened: _Screen,
    margin: float = 0.0,
    rounds: int = ROUNDS,
    structure: str = "cascade",
    levels: Sequence[int] = BASIS_LEVELS,
) -> CandidateResult:
    """Tune the loop of a screened candidate, choose its continuous values (:func:`rate_program`)
    and verify every line on the written design; alternate ``rounds`` times (tune again at the
    chosen values), keeping the cheapest verified answer.

    Parameters
    ----------
    screened : _Screen
        A candidate the screen kept.
    margin : float
        Fraction of the requirement, >= 0 and < 1.
    rounds : int
        Rounds of tuning and choosing.
    structure : str
        ``"cascade"``, or ``"youla"``: Youla filters where the cascade misses the goal (:func:`_round`).
    levels : Sequence[int]
        Basis levels of the Youla filters, in order.

    Returns
    -------
    CandidateResult
        The candidate's design, cost and lines.
    """
    data = screened.data
    if data is None:
        raise ValueError("a candidate dropped by the screen has nothing to evaluate")
    goal = _rate_goal(margin)
    key, noise = tunable_noise(_design(data))
    noise_max = _get(data, key) if noise is not None else None
    ripple_max = _get(data, RIPPLE)  # what the ripple line allows (the screen's bisection)
    design = given = _design(data)
    best: CandidateResult | None = None
    reason = ""
    for _ in range(rounds):
        outcome = _round(design, goal, noise_max, ripple_max, given, structure, levels)
        if isinstance(outcome, str):
            reason = outcome
            break
        chosen, tuned, points = outcome
        lines = compliance(_design(chosen))
        failed = [ln for ln in lines if not meets(ln, margin)]
        if failed:
            reason = "verification: " + "; ".join(f"{ln.line} {ln.predicted:.4g} {ln.unit}" for ln in failed)
            break
        cost = design_cost(_design(chosen))
        if best is None or cost < best.cost - 1e-12:
            pointing = next(ln.predicted for ln in lines if ln.line == POINTING_LINE)
            best = CandidateResult(
                screened.candidate,
                screened.lower_bound,
                True,
                cost,
                chosen,
                lines,
                front=_front(points, tuned, chosen, goal, (noise_max, ripple_max), pointing),
                tuned=True,
                youla_axes=tuple(AXIS_NAMES[i] for i in filtered_axes(tuned)),
            )
        design = _design(chosen)  # tune again at the chosen values
    if best is not None:
        return best
    return CandidateResult(screened.candidate, screened.lower_bound, False, reason=reason, tuned=True)


def _front(points: RatePoints, tuned: Design, chosen: dict, goal: float, tops, pointing: float):
    """(cost, worst ppm, pointing) of this candidate's loop for goals around ``goal``: what a
    looser or tighter rate line would cost with the continuous values re-chosen."""
    out = []
    for g in goal * np.geomspace(0.7, 1.5, 9):
        choice = rate_program(points, tuned, float(g), *tops)
        if isinstance(choice, RateChoice):
            out.append((design_cost(_design(_chosen(chosen, choice, tuned))), choice.worst_ppm, pointing))
    return out


def _evaluate_task(task: tuple[_Screen, float, int, str]) -> CandidateResult:
    """Picklable entry point for the process pool and Dask."""
    return evaluate_candidate(*task)


# -- the search ------------------------------------------------------------------------------------


def _leaves(data: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out = {}
    for key, value in data.items():
        if isinstance(value, Mapping):
            out.update(_leaves(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def changes(before: Mapping[str, Any], after: Mapping[str, Any]) -> list[Change]:
    """Every key whose value differs, with the cost of changing it alone (the design's cost
    with that one key changed, less the input's; the loop gains cost nothing).

    Parameters
    ----------
    before : Mapping[str, Any]
        The input design file's data.
    after : Mapping[str, Any]
        The chosen design's data.

    Returns
    -------
    list[Change]
        The changes.
    """
    old, new = _leaves(before), _leaves(after)
    base = design_cost(_design(before))
    out = []
    for axis in AXIS_NAMES:  # an axis's filters are one change, and software: they cost nothing
        if any(new[k] != old.get(k) for k in new if k.startswith(f"youla.{axis}.")):
            out.append(Change(f"youla.{axis}", _filters_shown(before, axis), _filters_shown(after, axis), 0.0))
    for key in sorted(k for k in new if new[k] != old.get(k) and not k.startswith("youla.")):
        try:
            alone = design_cost(_design(_with(before, [(key, new[key])]))) - base
        except DesignError:  # valid only together with another change
            alone = math.nan
        out.append(Change(key, old.get(key), new[key], alone))
    return out


def _filters_shown(data: Mapping[str, Any], axis: str) -> str:
    """An axis's Youla filters in a few words (the change table's before and after)."""
    section = data.get("youla", {}).get(axis, {})
    bands = len(section.get("model_states", ()))
    return f"Youla filters, {bands} rate band{'' if bands == 1 else 's'}" if bands else "the cascade alone"


def _pareto_stats(results: Sequence[CandidateResult], screens: Sequence[_Screen]) -> str:
    """Which lines stopped the candidates: per line, how many and the best value reached."""
    stopped: dict[str, list[float]] = {}
    for s in screens:
        for ln in s.failed[:1]:
            stopped.setdefault(ln.line, []).append(ln.predicted)
    parts = [
        f"{line} (stopped {len(v)} candidates at the best values; best {min(v):.4g})" for line, v in stopped.items()
    ]
    parts += [f"{r.candidate.label}: {r.reason}" for r in results if not r.feasible][:3]
    return "; ".join(parts)


def _limit_evidence(results: Sequence[CandidateResult], screens: Mapping[str, _Screen], margin: float) -> str:
    """What the limit of any LTI loop (:func:`ttdesign.analysis.limit.limit_study`) says on
    the cheapest candidate the rate line stopped, at its best continuous values: a hardware
    problem (the limit above the goal: no loop meets it) or a loop problem."""
    stopped = [r for r in results if not r.feasible and r.reason.startswith("rate stability")]
    if not stopped:
        return ""
    first = min(stopped, key=lambda r: r.candidate.cost)
    data = screens[first.candidate.label].data
    assert data is not None  # a screened survivor (its lines passed the screen)
    try:
        best = _design(_with(data, _best_values(data, _design(data))))
        verdicts = limit_study(best, goal_ppm=_rate_goal(margin))
    except (LimitError, MarginalModeError, DesignError) as exc:
        return f"; the limit of any LTI loop for {first.candidate.label}: not computed ({exc})"
    return f"; the limit of any LTI loop for {first.candidate.label} at its best values: " + "; ".join(
        v.summary() for v in verdicts if v.verdict != "meets"
    )


def synthesize(
    design: Design,
    margin: float = 0.0,
    max_cost: float = math.inf,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: Callable[[str, int, int], None] | None = None,
    rounds: int = ROUNDS,
    structure: str = "cascade",
) -> Synthesis:
    """The cheapest candidate (module docstring) meeting every Table 10 line with ``margin``,
    at most ``max_cost``; candidates are tuned on the local pool (``workers``) or the Dask
    ``scheduler``. Raises :class:`SynthesisInfeasible` naming the lines when none does.
    ``progress(what, done, total)`` is called after each candidate.

    Parameters
    ----------
    design : Design
        The design.
    margin : float
        Fraction of the requirement, >= 0 and < 1.
    max_cost : float
        Largest cost (``[cost]`` units).
    scheduler : str | None
        Dask scheduler address, or None for a local process pool.
    workers : int | None
        Local processes (None: as many as CPUs).
    progress : Callable[[str, int, int], None] | None
        Called with what, done and total.
    rounds : int
        Rounds of tuning and choosing per candidate.
    structure : str
        The loops a candidate may fly (:data:`STRUCTURES`): ``"youla"`` adds the best loop with
        margins as Youla filters on each axis whose cascade misses the rate goal, where that
        lets the continuous values cost less (minutes per such candidate).

    Returns
    -------
    Synthesis
        The cheapest design, its changes and every candidate's outcome.
    """
    if not (0.0 <= margin < 1.0):
        raise DesignError(f"--margin: got {margin!r}; allowed: a fraction >= 0 and < 1")
    if not (max_cost > 0.0):
        raise DesignError(f"--max-cost: got {max_cost!r}; allowed: a number > 0 (cost units)")
    if structure not in STRUCTURES:
        raise DesignError(f"--structure: got {structure!r}; allowed: {', '.join(STRUCTURES)}")
    given = design_to_dict(design)
    base = _with(given, [("simulation.disturbances", "components")])
    pool = candidates(design)
    batch = max(1, workers if workers is not None else available_cpus())
    queue: list[tuple[float, int, _Screen]] = []
    results: list[CandidateResult] = []
    dropped: list[_Screen] = []
    best: CandidateResult | None = None
    tried: dict[str, _Screen] = {}
    i = 0
    # Up to ``batch`` candidates in flight, each the one a single worker would take next if
    # none before it lowered the bound, with the state of the search before its step: when one
    # does lower it, the steps after it are undone and taken again with the lower bound (their
    # tunings abandoned). The search is the one a single worker makes (the same candidates,
    # table and answer), its tunings side by side and the next candidate screened while the
    # last one tunes.
    pending: collections.deque[tuple[tuple[int, list, int], _Screen, Iterator[tuple[int, Any]]]] = collections.deque()
    abandoned = False
    with TaskPool(scheduler, workers) as tasks:  # one pool for every candidate: its workers import once
        while True:
            bound = min(best.cost if best else math.inf, max_cost)
            while len(pending) < batch:
                step = (i, list(queue), len(dropped))
                while i < len(pool) and pool[i].cost < bound and (not queue or pool[i].cost <= queue[0][0]):
                    s = screen(base, pool[i], margin)
                    i += 1
                    if s.data is None:
                        dropped.append(s)
                    elif s.lower_bound < bound:
                        heapq.heappush(queue, (s.lower_bound, i, s))
                    if progress and i % 25 == 0:
                        progress("screened", i, len(pool))
                nxt = pool[i].cost if i < len(pool) else math.inf
                if not (queue and queue[0][0] < bound and queue[0][0] <= nxt):
                    break
                s = heapq.heappop(queue)[2]
                pending.append((step, s, tasks.submit(_evaluate_task, (s, margin, rounds, structure))))
            if not pending:
                break
            _, s, running = pending.popleft()
            ((_, r),) = tuple(running)  # read to its end: a pool's iterator closed early ends the pool
            if progress:
                progress(f"tuned {r.candidate.label}", i, len(pool))
            tried[s.candidate.label] = s
            results.append(r)
            if r.feasible and (best is None or r.cost < best.cost):
                best = r
            if pending and min(best.cost if best else math.inf, max_cost) != bound:
                i, queue, kept = pending[0][0]
                del dropped[kept:]
                pending.clear()
                abandoned = True
        if abandoned:
            tasks.abandon()  # do not wait for tunings whose results nobody reads
    if best is None:
        raise SynthesisInfeasible(
            f"no candidate within the bounds meets every Table 10 line (margin {margin:g}, max cost {max_cost:g}): "
            + _pareto_stats(results, dropped)
            + _limit_evidence(results, tried, margin)
        )
    assert best.data is not None  # a feasible result carries its design
    return Synthesis(
        given,
        best,
        changes(given, best.data),
        results,
        design_cost(design),
        margin,
        len(dropped),
        len(pool),
        structure,
    )
