"""The synthesis's rate program: with a tuned loop held, the 1-deg interval variance at every
sweep point is a known function of the continuous values (the sensor's tunable noise enters
in proportion to its variance, the unbalance as a quadratic in the feedforward's fraction, the
ripple and cogging as the square of their residual, the rest is fixed: :func:`rate_points`),
so one convex MathematicalProgram chooses them at least cost, each constraint named by its
Table 10 line and operating point (:func:`rate_program`)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram

from ttdesign.analysis.rate_stability import RateAnalyzer, sweep_rates
from ttdesign.analysis.table10 import RATE_LINE
from ttdesign.design import Design, units
from ttdesign.models.kinematics import AXIS_NAMES
from ttdesign.models.systems.motor import COMPENSATED
from ttdesign.models.variants import TunableNoise, sensor_kind

__all__ = ["SAFETY", "RateChoice", "RatePoints", "rate_points", "rate_program", "tunable_noise"]

A = units.ARCSEC
#: The rate program aims this much (relative) inside the goal, so that the verification's
#: closed form, summed in another order, cannot land a roundoff above it.
SAFETY = 1e-6


def tunable_noise(design: Design) -> tuple[str, TunableNoise | None]:
    """The sensor's noise the synthesis may buy down (its full key), or ("", None)."""
    kind = sensor_kind(design)
    noise = kind.tunable_noise(design)
    return (kind.key(noise.key), noise) if noise is not None else ("", None)


@dataclasses.dataclass(frozen=True)
class RatePoints:
    """The 1-deg interval variance at every sweep point of a tuned design as a function of the
    continuous values, the loop held (ppm^2):
    ``V = alpha s^2 + beta (1 - mu - w)^2 + rho r^2 + gamma`` with ``s`` the Inductosyn drive
    noise (arcsec rms; ``alpha = 0`` for an encoder), ``w`` the unbalance residual
    (``1 - unbalance_compensation_fraction``) and ``r`` the ripple residual
    (``motor.ripple_compensation_residual``; ``rho = 0`` when the design's is 0, whose ripple
    term is then unknown and ``r`` stays 0)."""

    names: tuple[str, ...]  #: "<axis> at <rate> deg/s"
    alpha: np.ndarray
    beta: np.ndarray
    mu: np.ndarray
    gamma: np.ndarray
    noise_knob: bool
    rho: np.ndarray | None = None
    ripple_knob: bool = False

    def variance(self, s: float, w: float, r: float) -> np.ndarray:
        ripple = self.rho * r**2 if self.rho is not None else 0.0
        return self.alpha * s**2 + self.beta * (1.0 - self.mu - w) ** 2 + ripple + self.gamma


def rate_points(design: Design, analyzer: RateAnalyzer | None = None) -> RatePoints:
    """:class:`RatePoints` of ``design`` (its own loop). Raises :class:`MarginalModeError` if
    the loop is unstable at some point."""
    analyzer = analyzer or RateAnalyzer(design)
    theta0 = design.rate_test.interval
    scale = (theta0 * units.PPM) ** 2
    tunable = sensor_kind(design).tunable_noise(design)
    knob = tunable is not None
    thermal = tunable.other / A if tunable is not None else 0.0
    s0 = tunable.value / A if tunable is not None else 0.0
    w0 = 1.0 - design.servo.unbalance_compensation
    r0 = design.motor.ripple_compensation_residual
    names: list[str] = []
    rows: list[tuple[float, float, float, float, float]] = []
    for axis in range(3):
        gravity = analyzer.unbalance_phasor(axis)
        k = abs(gravity) ** 2 * (1.0 - math.cos(theta0)) / scale
        for rate in sweep_rates(design):
            result = analyzer.analyze(axis, float(rate))
            parts = {c.source.name: c.interval_variance / scale for c in result.contributions}
            total = sum(parts.values())
            model = analyzer.linear_model(axis, float(rate))
            g, f = (path[0] for path in analyzer.unbalance_paths(model, axis, float(rate)))
            a, b, c = abs(g) ** 2, float(np.real(g * np.conj(f))), abs(f) ** 2
            unbalance = k * (a - 2.0 * (1.0 - w0) * b + (1.0 - w0) ** 2 * c)
            if not math.isclose(unbalance, parts.get("unbalance", 0.0), rel_tol=1e-6, abs_tol=1e-12 * total):
                raise AssertionError("the unbalance paths do not add up to the analyzer's unbalance share")
            noise = parts.get("phi3", 0.0) if knob else 0.0
            alpha = noise / (s0**2 + thermal**2) if knob else 0.0
            mu = b / c if c > 0 else 0.0
            ripple = sum(parts.get(name, 0.0) for name in COMPENSATED) if r0 > 0 else 0.0
            fixed = total - unbalance - noise - ripple + alpha * thermal**2 + k * (a - (b * b / c if c > 0 else 0.0))
            rows.append((alpha, k * c, mu, fixed, ripple / r0**2 if r0 > 0 else 0.0))
            names.append(f"{AXIS_NAMES[axis]} at {math.degrees(rate):.4g} deg/s")
    alphas, betas, mus, gammas, rhos = (np.array(col) for col in zip(*rows, strict=True))
    return RatePoints(tuple(names), alphas, betas, mus, gammas, knob, rhos, r0 > 0)


@dataclasses.dataclass(frozen=True)
class RateChoice:
    """The program's answer: drive noise (arcsec rms, or None), unbalance residual, cost,
    ripple residual (None: not a knob)."""

    drive_noise_arcsec: float | None
    unbalance_residual: float
    cost: float
    worst_ppm: float
    ripple_residual: float | None = None


def rate_program(
    points: RatePoints,
    design: Design,
    goal_ppm: float,
    noise_max_arcsec: float | None,
    ripple_max: float | None = None,
    fixed: Mapping[str, float] | None = None,
) -> RateChoice | list[str]:
    """The least costly drive noise, unbalance residual and ripple residual with every point's
    variance within ``goal_ppm``^2 (one Lorentz cone per point, named by its Table 10 line and
    point; the costs as rotated cones: a convex program, solved by Clarabel).
    ``noise_max_arcsec``: the largest drive noise the noise line allows; ``ripple_max``: the
    largest ripple residual the ripple line allows (default the design's); ``fixed``: values
    held (``"w"`` unbalance residual, ``"s"`` drive noise, ``"r"`` ripple residual). Returns
    the choice or the names of the points no value can bring within the goal."""
    c = design.cost
    g2 = (goal_ppm * (1.0 - SAFETY)) ** 2
    _, tunable = tunable_noise(design)
    s_lo = tunable.cost.floor / A if tunable is not None else 0.0
    r_hi = design.motor.ripple_compensation_residual if ripple_max is None else ripple_max
    r_lo = min(c.ripple_residual.floor, r_hi)
    # Points out of reach even with the quietest drive and both residuals at their best.
    reach = points.variance(s_lo if points.noise_knob else 0.0, 1.0 - points.mu, r_lo if points.ripple_knob else 0.0)
    hopeless = [n for n, v in zip(points.names, reach, strict=True) if v > g2]
    if hopeless:
        return hopeless
    prog = MathematicalProgram()
    fixed = fixed or {}
    exact: dict[str, float] = {}

    def box(name: str, lo: float, hi: float) -> tuple[float, float]:
        if name not in fixed:
            return lo, hi
        exact[name] = min(max(fixed[name], lo), hi)  # a held value stays within what the lines allow
        return exact[name], exact[name]

    knobs = {"w": _knob(prog, "unbalance_residual", c.unbalance_residual, *box("w", c.unbalance_residual.floor, 1.0))}
    if points.noise_knob and tunable is not None:
        ref = tunable.cost.reference / A
        hi = max(noise_max_arcsec if noise_max_arcsec is not None else ref, s_lo)
        knobs["s"] = _knob(prog, "drive_noise", tunable.cost, *box("s", s_lo, hi), ref)
    if points.ripple_knob:
        knobs["r"] = _knob(prog, "ripple_residual", c.ripple_residual, *box("r", r_lo, r_hi))
    variables = [k[0] for k in knobs.values()]
    column = {name: i for i, name in enumerate(knobs)}
    for i, name in enumerate(points.names):
        # [sqrt(goal^2 - gamma), sqrt(alpha) s, sqrt(beta) (1 - mu - w), sqrt(rho) r] in the Lorentz cone.
        a = np.zeros((4, len(variables)))
        a[2, column["w"]] = -math.sqrt(points.beta[i])
        if "s" in column:
            a[1, column["s"]] = math.sqrt(points.alpha[i])
        if "r" in column and points.rho is not None:
            a[3, column["r"]] = math.sqrt(points.rho[i])
        b = np.array([math.sqrt(g2 - points.gamma[i]), 0.0, math.sqrt(points.beta[i]) * (1.0 - points.mu[i]), 0.0])
        prog.AddLorentzConeConstraint(a, b, variables).evaluator().set_description(f"{RATE_LINE}: {name}")
    costs = [k[1] for k in knobs.values()]
    prog.AddLinearCost(np.ones(len(costs)), 0.0, costs)
    result = ClarabelSolver().Solve(prog)
    if not result.is_success():
        return [f"the rate program found no values ({result.get_solution_result()})"]
    value = {name: float(result.GetSolution(k[0])) for name, k in knobs.items()}
    value.update(exact)  # a held value exactly (the solver returns it to roundoff)
    worst = float(np.sqrt(points.variance(value.get("s", 0.0), value["w"], value.get("r", 0.0)).max()))
    return RateChoice(value.get("s"), value["w"], float(result.get_optimal_cost()), worst, value.get("r"))


def _knob(prog: MathematicalProgram, name: str, cost, lo: float, hi: float, reference: float | None = None):
    """A continuous value in [lo, hi] and its tightening cost (variable and cost variable)."""
    x = prog.NewContinuousVariables(1, name)[0]
    t = prog.NewContinuousVariables(1, f"{name}_cost")[0]
    what = name.replace("_", " ")
    prog.AddBoundingBoxConstraint(lo, hi, x).evaluator().set_description(f"{what} within its floor and its allowed top")
    prog.AddBoundingBoxConstraint(0.0, np.inf, t)
    _cost_cone(prog, t, x, cost.weight, cost.reference if reference is None else reference, what)
    return x, t


def _cost_cone(prog: MathematicalProgram, t, x, weight: float, reference: float, what: str) -> None:
    """``t >= weight (reference / x - 1)``: ``(t + weight) x >= weight reference`` as a
    rotated Lorentz cone."""
    z = math.sqrt(max(weight * reference, 0.0))
    prog.AddRotatedLorentzConeConstraint(
        np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]), np.array([weight, 0.0, z]), [t, x]
    ).evaluator().set_description(f"cost of the {what} >= weight * (reference / value - 1)")
