"""The fix of each failing Table 10 line (what the summary, the report and ``ttdesign check``
propose): for every continuous key the line depends on (its record's knobs,
:class:`ttdesign.analysis.table10.Knob`), the value that makes the line pass with every other
key and the loop held, and the cheapest of them under the ``[cost]`` model.

- A line that follows from the components alone is evaluated again at each trial value (its
  record's own evaluator), and the value found by bisection (the lines are monotone in their
  knobs), rounded toward passing to four significant digits and verified.
- The rate stability over 1 deg is evaluated from its parts, exactly, with the loop held: at
  every sweep point each source's share of the 1-deg variance scales with the square of its
  amplitude (the drive noise, the torque noise, the command noise, the ripple residual, the
  package unbalance), and the unbalance the feedforward leaves is the quadratic of its two
  paths in the compensation fraction (as :func:`ttdesign.optimization.synthesis.rate_points`).
- The chosen fix is applied and every line evaluated again: a line that passed and fails with
  it is named (``breaks``).

A fix's cost is the change of the design's ``[cost]`` total; a key the model prices no change of
has no cost (``None``), and the cheapest priced fix is preferred to it. Values in file units.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from ttdesign.analysis.rate_stability import sources_only, sweep_rates
from ttdesign.analysis.table10 import (
    PREDICTION_VIEW,
    RATE_LINE,
    ComplianceLine,
    Evaluator,
    Knob,
    compliance,
    in_view,
    requirement,
)
from ttdesign.design import Design, DesignError, units, with_overrides
from ttdesign.design.schema import file_value
from ttdesign.models.systems.motor import COMPENSATED
from ttdesign.models.variants import sensor_kind
from ttdesign.optimization.synthesis import design_cost

__all__ = ["Fix", "LineFixes", "fixes"]

#: Significant digits of a fix's value (rounded toward passing, then verified).
DIGITS = 4
#: Relative tolerance of the bisection on a knob (against the span searched).
TOLERANCE = 1e-6


@dataclasses.dataclass(frozen=True)
class Fix:
    """One way to make ``line`` pass: ``key`` moved to ``value`` (``sense``: ``<=`` for a knob
    that helps lower, ``>=`` higher; every axis of a per-axis key capped at it), the
    ``--set`` text that applies it (``setting``), its ``cost`` (None: no ``[cost]`` entry), the
    line's prediction then (``reaches``) and the lines that pass now and would fail with it."""

    line: str
    key: str
    sense: str
    value: float
    current: Any
    setting: str
    cost: float | None
    reaches: float
    breaks: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True)
class LineFixes:
    """The fixes of one failing line, best first, and the knobs that cannot fix it alone
    (``key: best <value> at <limit>``)."""

    line: str
    options: tuple[Fix, ...]
    out_of_reach: tuple[str, ...] = ()

    @property
    def best(self) -> Fix | None:
        return self.options[0] if self.options else None


# -- design values -----------------------------------------------------------------------------------


def _current(design: Design, key: str) -> Any:
    """The design's value of ``key`` (file units; a per-axis value as a list), read alone."""
    value = file_value(design, key)
    return list(value) if isinstance(value, tuple) else value


def _setting(current: Any, knob: Knob, value: float) -> str:
    """The ``--set`` text that moves ``knob`` to ``value``: a per-axis list capped on every axis
    (a value already better stays)."""
    if isinstance(current, list):
        better = min if knob.better == "lower" else max
        return f"{knob.key}=" + ",".join(_text(better(float(c), value)) for c in current)
    return f"{knob.key}={_text(value)}"


def _text(value: float) -> str:
    """A value as the fix writes it: the digits it was rounded to, no float noise."""
    return f"{float(value):.12g}"


def _moved(design: Design, knob: Knob, value: float) -> Design | None:
    """``design`` with ``knob`` at ``value`` (None: the value breaks a rule of the design)."""
    try:
        return with_overrides(design, [_setting(_current(design, knob.key), knob, value)])
    except DesignError:
        return None


def _rounded(value: float, toward: str) -> float:
    """``value`` to :data:`DIGITS` significant digits, rounded toward ``"lower"`` or ``"higher"``."""
    if value == 0 or not math.isfinite(value):
        return value
    step = 10.0 ** (math.floor(math.log10(abs(value))) - DIGITS + 1)
    return (math.floor if toward == "lower" else math.ceil)(value / step) * step


# -- one knob -----------------------------------------------------------------------------------------


def _search(passes: Callable[[float], bool], start: float, limit: float) -> float | None:
    """The value nearest ``start`` on the way to ``limit`` at which ``passes`` holds (it holds
    from there on); None if it fails even at ``limit``."""
    if not passes(limit):
        return None
    fails, holds = start, limit
    while abs(holds - fails) > TOLERANCE * max(abs(start), abs(limit), 1e-300):
        mid = 0.5 * (fails + holds)
        if passes(mid):
            holds = mid
        else:
            fails = mid
    return holds


def _valid_end(start: float, limit: float, valid: Callable[[float], bool]) -> float:
    """The furthest value from ``start`` toward ``limit`` that makes a valid design (a thicker
    skin stops where the shells no longer fit: the design's own rules), by bisection."""
    if valid(limit):
        return limit
    ok, bad = start, limit
    while abs(bad - ok) > TOLERANCE * max(abs(start), abs(limit), 1e-300):
        mid = 0.5 * (ok + bad)
        if valid(mid):
            ok = mid
        else:
            bad = mid
    return ok


def _knob_fix(
    line: ComplianceLine, knob: Knob, current: Any, value_of: Callable[[float], float | None]
) -> tuple[float, float] | str:
    """``(value, prediction there)`` of ``knob`` that makes ``line`` pass, or why none does."""
    base = float(max(current) if knob.better == "lower" else min(current)) if isinstance(current, list) else current
    base = float(base)

    def passes(v: float) -> bool:
        got = value_of(v)
        return got is not None and _passes(line, got)

    limit = _valid_end(base, knob.limit, lambda v: value_of(v) is not None)
    found = _search(passes, base, limit)
    if found is None:
        best = value_of(limit)
        shown = "no valid design" if best is None else f"{best:.4g} {line.unit}"
        return f"{knob.key}: {shown} at {limit:.4g}"
    rounded = _rounded(found, knob.better)
    # The rounded value is on the passing side of the one found, so it passes too; say so only
    # when it does (a line flat near its limit may not), else keep the value found.
    value = rounded if passes(rounded) else found
    reaches = value_of(value)
    assert reaches is not None  # it passes there, so it is a valid design
    return value, reaches


def _passes(line: ComplianceLine, predicted: float) -> bool:
    return dataclasses.replace(line, predicted=predicted).passed


# -- the rate line from its parts ------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _Point:
    parts: dict[str, float]  #: ppm^2 per source at the design's values
    unbalance: tuple[float, float, float]  #: k |g|^2, k Re(g f*), k |f|^2 (ppm^2): gravity and feedforward paths


class _RateParts:
    """The 1-deg variance at every sweep point and axis, source by source, with the loop held
    (the prediction's view): the rate line at other values of its knobs, exactly."""

    def __init__(self, ev: Evaluator):
        self.design = in_view(ev.design, PREDICTION_VIEW)
        analyzer = ev.analyzer(PREDICTION_VIEW)
        theta0 = self.design.rate_test.interval
        scale = (theta0 * units.PPM) ** 2
        self.fraction = self.design.servo.unbalance_compensation
        self.points: list[_Point] = []
        for axis in range(3):
            k = analyzer.unbalance_amplitude(axis) ** 2 * (1.0 - math.cos(theta0)) / scale
            for rate in sweep_rates(self.design):
                result = analyzer.analyze(axis, float(rate))
                parts = {c.source.name: c.interval_variance / scale for c in result.contributions}
                g, f = (path[0] for path in analyzer.unbalance_paths(result.model, axis, float(rate)))
                self.points.append(
                    _Point(parts, (k * abs(g) ** 2, k * float((g * f.conjugate()).real), k * abs(f) ** 2))
                )

    def worst(self, scales: Mapping[str, float], fraction: float | None = None, unbalance: float = 1.0) -> float:
        """The worst ppm with each source's amplitude times ``scales[name]`` (default 1), the
        package unbalance times ``unbalance`` and the feedforward at ``fraction``."""
        f = self.fraction if fraction is None else fraction
        worst = 0.0
        for p in self.points:
            total = sum(v * scales.get(name, 1.0) ** 2 for name, v in p.parts.items() if name != "unbalance")
            a, b, c = p.unbalance
            total += unbalance**2 * max(a - 2.0 * f * b + f * f * c, 0.0)
            worst = max(worst, total)
        return math.sqrt(worst)

    def value_of(self, knob: Knob) -> Callable[[float], float | None] | None:
        """The rate line as a function of ``knob`` (None: the knob does not reach the line here)."""
        d = self.design
        key = knob.key
        sensor = sensor_kind(d)
        if key in {sensor.key(k.key) for k in sensor.noise_knobs}:  # the sensor's noise scales phi3
            n0 = sensor.noise(d)

            def phi3(v: float) -> float | None:
                moved = _moved(d, knob, v)
                return None if moved is None or n0 == 0 else self.worst({"phi3": sensor.noise(moved) / n0})

            return phi3
        if key == "motor.noise_ftlb_rms":
            return lambda v: self.worst({"phi2": v / _current(d, key)}) if _current(d, key) > 0 else None
        if key == "rate_budget.phi1":
            return lambda v: self.worst({"phi1": v / _current(d, key)}) if _current(d, key) > 0 else None
        if key == "structure.test_package_unbalance_inlb":
            u0 = _current(d, key)
            return (lambda v: self.worst({}, unbalance=v / u0)) if u0 > 0 else None
        if key == "servo.unbalance_compensation_fraction":
            return lambda v: self.worst({}, fraction=v)
        if key == "motor.ripple_compensation_residual":
            r0 = _current(d, key)
            return (lambda v: self.worst(dict.fromkeys(COMPENSATED, v / r0))) if r0 > 0 else None
        return None


# -- the fixes -----------------------------------------------------------------------------------------


def _static_value(design: Design, line: ComplianceLine, knob: Knob) -> Callable[[float], float | None]:
    record = requirement(line.line)

    def value_of(v: float) -> float | None:
        moved = _moved(design, knob, v)
        return None if moved is None else record.evaluate(Evaluator(moved)).predicted

    return value_of


def _cost(design: Design, moved: Design) -> float | None:
    change = design_cost(moved) - design_cost(design)
    return None if change == 0.0 else change


def _options(design: Design, line: ComplianceLine, ev: Evaluator, rate: _RateParts | None) -> LineFixes:
    options, out = [], []
    for knob in requirement(line.line).knobs(design):
        value_of = rate.value_of(knob) if rate is not None else _static_value(design, line, knob)
        if value_of is None:
            continue
        current = _current(design, knob.key)
        found = _knob_fix(line, knob, current, value_of)
        if isinstance(found, str):
            out.append(found)
            continue
        value, reaches = found
        moved = _moved(design, knob, value)
        if moved is None:
            continue
        sense = "<=" if knob.better == "lower" else ">="
        options.append(
            Fix(
                line.line,
                knob.key,
                sense,
                value,
                current,
                _setting(current, knob, value),
                _cost(design, moved),
                reaches,
            )
        )
    # Priced first, cheapest first; then the ones the [cost] model does not price.
    options.sort(key=lambda f: (f.cost is None, f.cost if f.cost is not None else 0.0))
    return LineFixes(line.line, tuple(options), tuple(out))


def _with_breaks(design: Design, fix: Fix, lines: Sequence[ComplianceLine], ev: Evaluator) -> Fix:
    """``fix`` with the lines that pass now and fail once it is applied (every line evaluated
    again, the loop held; on the same linearization where the fix moves a source only)."""
    moved = with_overrides(design, [fix.setting])
    passing = {ln.line for ln in lines if ln.passed}
    after = compliance(moved, Evaluator(moved, plants_of=ev if sources_only(fix.key) else None))
    return dataclasses.replace(fix, breaks=tuple(ln.line for ln in after if ln.line in passing and not ln.passed))


def fixes(design: Design, lines: Sequence[ComplianceLine], evaluator: Evaluator | None = None) -> dict[str, LineFixes]:
    """Per failing line of ``lines`` (the compliance of the design state ``design``), its fixes
    (see the module docstring); the best one of each checked against every other line."""
    ev = evaluator if evaluator is not None and evaluator.design is design else Evaluator(design)
    failing = [ln for ln in lines if not ln.passed and math.isfinite(ln.predicted)]
    rate = _RateParts(ev) if any(ln.line == RATE_LINE for ln in failing) else None
    if rate is not None:  # the parts add up to the line: the same closed form, summed by source
        line = next(ln for ln in failing if ln.line == RATE_LINE)
        if not math.isclose(rate.worst({}), line.predicted, rel_tol=1e-6):
            raise AssertionError(f"the rate line's parts give {rate.worst({})} ppm, the line {line.predicted}")
    out = {}
    for line in failing:
        found = _options(design, line, ev, rate if line.line == RATE_LINE else None)
        if found.best is not None:
            best = _with_breaks(design, found.best, lines, ev)
            found = dataclasses.replace(found, options=(best, *found.options[1:]))
        out[line.line] = found
    return out
