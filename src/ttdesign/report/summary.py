"""The report's first page: the verdict against Table 10, and for each failing line how far it
misses, what binds it and the fix.

:func:`build_summary` reads the computed sections (:mod:`ttdesign.report.results`: the
compliance of the design state with its fixes, the tuning, the limit) and says, per failing
line, the predicted and required values, the shortfall, what sets the value (for the rate
stability the axis, rates and dominant sources of the prediction with the tuner's binding
constraint and the limit's verdict; for the pointing the worst-case attitude and the dominant
error; for a component line the design keys and values that set it) and the fix: the value of
the cheapest key that makes the line pass with the rest held
(:mod:`ttdesign.optimization.fixes`), or, given a synthesis of the design (``ttdesign
synthesize``'s ``summary.json``), the synthesis's cheapest change (:func:`synthesis_fixes`).
Every number is written by :mod:`ttdesign.report.formatting`. Nothing here writes files.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

from ttdesign.analysis.performance import ACTIVE_RTOL, AxisRate, active_points
from ttdesign.analysis.table10 import AT_LIMIT, POINTING_LINE, RATE_LINE, REQUIREMENTS, ComplianceLine
from ttdesign.design import Design, design_to_dict, units
from ttdesign.design.files import value_at
from ttdesign.report.formatting import against, margin, number, prose, requirement

__all__ = [
    "LOOP_WIDE_LINES",
    "Shortfall",
    "Summary",
    "binding_keys",
    "build_summary",
    "fix_text",
    "fixes_record",
    "synthesis_fixes",
]


@dataclasses.dataclass(frozen=True)
class Shortfall:
    """One failing Table 10 line as the summary shows it (strings, units included)."""

    line: str
    predicted: str  #: e.g. ``1.078 ppm``
    required: str  #: e.g. ``≤ 1 ppm``
    short_by: str  #: e.g. ``0.078 ppm (7.8%)``
    binds: str  #: what sets the predicted value
    fix: str | None = None  #: the cheapest change that fixes it


@dataclasses.dataclass(frozen=True)
class Summary:
    """The verdict (``passed`` of ``total`` Table 10 lines), the failing lines, the lines that
    pass at their limit, and which loop the design state has."""

    design: str
    passed: int
    total: int
    shortfalls: tuple[Shortfall, ...]
    notes: tuple[str, ...] = ()
    at_limit: tuple[str, ...] = ()
    loop: str = ""

    @property
    def all_pass(self) -> bool:
        return self.passed == self.total

    @property
    def verdict(self) -> str:
        """One sentence: ``17 of 20 Table 10 lines pass; 3 fail.``"""
        failed = self.total - self.passed
        return f"{self.passed} of {self.total} Table 10 lines pass" + (
            f"; {failed} fail." if failed else ": the design meets Table 10."
        )

    @property
    def has_fixes(self) -> bool:
        return any(s.fix for s in self.shortfalls)


def binding_keys(design: Design) -> dict[str, list[str]]:
    """Per Table 10 line, the design keys whose values set the prediction (file units): the
    records' own (:data:`ttdesign.analysis.table10.REQUIREMENTS`).

    Parameters
    ----------
    design : Design
        The design.

    Returns
    -------
    dict[str, list[str]]
        The keys by line name.
    """
    return {r.name: list(r.keys(design)) for r in REQUIREMENTS}


def _value_text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return number(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_value_text(v) for v in value) + "]"
    return str(value)


def _keys_text(design: Design, line: ComplianceLine) -> str:
    """``key = value`` of the keys that set ``line``, then the model in words."""
    data = design_to_dict(design)
    found = []
    for key in binding_keys(design).get(line.line, []):
        value = value_at(data, key, missing=None)  # no key of a design is None
        if value is not None:
            found.append(f"{key} = {_value_text(value)}")
    return "; ".join(found) + f" — {line.model}" if found else line.model


def _short_binding(text: str) -> str:
    """A binding constraint without its derivation: the part before a colon in parentheses."""
    head, sep, rest = text.partition(" (")
    return f"{head} ({rest.split(':')[0].rstrip(')')})" if sep else text


def _rate_binds(results: Mapping[str, Any]) -> str:
    """Where the predicted worst rate stability is and what limits it there: every tied worst
    point of the worst axis with its dominant source, the tuner's binding constraints, and what
    the limit of any LTI loop says."""
    axes = results["compliance"].data.predicted_rates.axes
    worst = axes[active_points([a.worst_ppm for a in axes])[0]]
    text = _worst_text(worst, results["compliance"].data.loop)
    tuning = results.get("tuning")
    if tuning is None:
        return text + _limit_verdict(results, worst.axis)
    row = next((r for r in tuning.table("tuning").as_dicts() if r["axis"] == worst.axis), None)
    if row is None:
        return text + "; this axis was not tuned (see the tuning section)" + _limit_verdict(results, worst.axis)
    binding = [b for b in str(row["binding_constraints"]).split("; ") if b and b != "none"]
    if binding:
        text += "; the tuner binds at " + "; ".join(_short_binding(b) for b in binding)
    return text + _limit_verdict(results, worst.axis)


def _worst_text(axis: AxisRate, loop: str) -> str:
    """``inner axis at 200 deg/s (the loop this report tuned), dominant source unbalance``;
    every tied point named where the optimum has several (``at 15.73 and 200 deg/s ...,
    dominant sources phi3 and unbalance``)."""
    rates = " and ".join(number(r / units.DEG) for r in axis.worst_rates)
    sources = " and ".join(axis.dominants)
    tied = (
        f"; {len(axis.worst_rates)} points tied within {number(100 * ACTIVE_RTOL)}%"
        if len(axis.worst_rates) > 1
        else ""
    )
    plural = "s" if len(axis.dominants) > 1 else ""
    return f"{axis.axis} axis at {rates} deg/s ({loop}{tied}), dominant source{plural} {sources}"


def _axis_words(axis: AxisRate) -> str:
    """``inner 1.078 ppm at 15.73 deg/s (phi3)``: an axis's worst and where it is."""
    where = " and ".join(
        f"{number(r / units.DEG)} deg/s ({d})" for r, d in zip(axis.worst_rates, axis.dominants, strict=True)
    )
    return f"{axis.axis} {number(axis.worst_ppm)} ppm at {where}"


def _limit_verdict(results: Mapping[str, Any], axis: str) -> str:
    """What the limit of any LTI loop (the ``limit`` section) says on ``axis``: its verdict
    and the limit's worst value, or nothing when the report has no limit. The report does not
    compute the limit with margins (minutes: ``ttdesign limit``), so it says which limit its
    verdict rests on."""
    limit = results.get("limit")
    verdicts = limit.data.verdicts if limit is not None and limit.data is not None else {}
    if axis not in verdicts:
        return ""
    verdict, peak = verdicts[axis]
    return (
        f"; a {verdict} by the limit of any LTI loop (at most {number(peak)} ppm on this axis; the limit with"
        " margins, which decides it, is ttdesign limit's)"
    )


def _pointing_binds(results: Mapping[str, Any]) -> str:
    pointing = results["compliance"].data.pointing
    if not pointing:
        return "Eq. 1-4 certified worst case of the component errors"
    angles = ", ".join(f"{axis} {number(a, 4)}°" for axis, a in pointing["worst_case_angles_deg"].items())
    shares = ", ".join(f"{k} {v:.0%}" for k, v in pointing["contribution_fraction_by_kind"].items())
    return f"worst at {angles}; dominant error {pointing['dominant_error']}; shares {shares}"


def _shortfall(line: ComplianceLine, design: Design, results: Mapping[str, Any], fix: str | None) -> Shortfall:
    required_cell = f"{line.sense} {line.required:g}"
    unit = f" {line.unit}"
    if math.isfinite(line.predicted):
        away = abs(line.margin)
        ratio = line.predicted / line.required if line.required else math.inf
        if line.sense == "<=" and ratio >= 2:
            relative = f" ({number(ratio, 3)}× the limit)"
        else:
            relative = f" ({number(100 * away / abs(line.required), 2)}%)" if line.required else ""
        short_by = f"{margin(away, required_cell)}{unit}{relative}"
    else:
        short_by = "unbounded (the linear loop is unstable)"
    if line.line.startswith("rate stability"):
        binds = _rate_binds(results)
    elif line.line == POINTING_LINE:
        binds = _pointing_binds(results)
    else:
        binds = _keys_text(design, line)
    return Shortfall(
        line.line,
        against(line.predicted, required_cell) + unit,
        requirement(required_cell) + unit,
        short_by,
        prose(binds),
        prose(fix) if fix is not None else None,
    )


#: Lines set by the whole loop (sensor noise, feedforward, gains, estimator): every change of a
#: synthesis may move them.
LOOP_WIDE_LINES = (RATE_LINE, "actuator peak torque")
#: Per component line, the design sections whose keys (a choice of type included) set it.
_LINE_SECTIONS = {
    "rate range (upper end)": ("signal_transmission.", "rate_test.rate_max"),
    "gimbal deflection": ("structure.", "materials."),
    "axis wobble": ("bearing.",),
    "axes orthogonality": ("bearing.",),
    "encoder position accuracy": ("sensor.",),
    "encoder broadband noise": ("sensor.",),
    "encoder resolution": ("sensor.",),
    "actuator torque ripple": ("motor.",),
}


def _change_text(change: Mapping[str, Any]) -> str:
    cost = float(change["cost"]) if change.get("cost") is not None else math.nan
    priced = f" (cost {number(cost, 3)})" if math.isfinite(cost) and cost != 0 else ""
    return f"{change['key']} {_value_text(change['before'])} → {_value_text(change['after'])}{priced}"


def _fix_text(line: ComplianceLine, design: Design, synthesis: Mapping[str, Any]) -> str:
    """The changes of ``synthesis`` that move ``line`` and the value they give."""
    changes = list(synthesis.get("changes", []))
    if line.line in LOOP_WIDE_LINES:
        mine = changes
    else:
        keys = set(binding_keys(design).get(line.line, []))
        sections = _LINE_SECTIONS.get(line.line, ())
        mine = [c for c in changes if c["key"] in keys or str(c["key"]).startswith(sections)]
    priced = [c for c in mine if c.get("cost") not in (0, 0.0)]
    free = [c for c in mine if c.get("cost") in (0, 0.0)]
    parts = [_change_text(c) for c in priced]
    if free:
        parts.append("at no cost: " + ", ".join(str(c["key"]) for c in free))
    text = "; ".join(parts) if parts else "no key of this line changes: the synthesized design as a whole"
    after = next((d for d in synthesis.get("lines", []) if d.get("line") == line.line), None)
    if after is not None:
        fixed = ComplianceLine(**{k: after[k] for k in ("line", "required", "predicted", "unit", "sense", "model")})
        value = against(fixed.predicted, f"{fixed.sense} {fixed.required:g}")
        text += f"; reaches {value} {fixed.unit}" + ("" if fixed.passed else " (still fails)")
    return text


def synthesis_fixes(
    design: Design, lines: Sequence[ComplianceLine], synthesis: Mapping[str, Any] | None
) -> dict[str, str]:
    """Per failing line of ``lines``, the cheapest change that fixes it: the changes of a
    synthesis (``ttdesign synthesize``'s ``summary.json``, parsed) that move the line, with
    their cost ([cost] section) and the value the synthesized design reaches. The rate line and
    the peak torque depend on the whole loop, so they list every change.

    Parameters
    ----------
    design : Design
        The design state.
    lines : Sequence[ComplianceLine]
        The compliance lines.
    synthesis : Mapping[str, Any] | None
        A synthesis's ``summary.json``, parsed, or None.

    Returns
    -------
    dict[str, str]
        The words by line name.
    """
    if not synthesis:
        return {}
    return {ln.line: _fix_text(ln, design, synthesis) for ln in lines if not ln.passed}


def _one_fix(fix: Any, unit: str) -> str:
    sense = "≤" if fix.sense == "<=" else "≥"
    cost = f"cost {number(fix.cost, 3)}" if fix.cost is not None else "no [cost] entry"
    return f"{fix.key} {sense} {number(fix.value)} ({cost}; reaches {number(fix.reaches)} {unit})"


def fix_text(fixes: Any, unit: str) -> str:
    """A line's fixes (:class:`~ttdesign.optimization.fixes.LineFixes`) in words: the best, the
    lines it would make fail, the alternatives, or why no single key fixes it.

    Parameters
    ----------
    fixes : Any
        A line's fixes.
    unit : str
        The line's unit.

    Returns
    -------
    str
        The words.
    """
    if fixes.best is None:
        return "no single key fixes it with the rest held: " + "; ".join(fixes.out_of_reach)
    text = _one_fix(fixes.best, unit)
    if fixes.best.breaks:
        text += "; but it makes fail: " + ", ".join(fixes.best.breaks)
    if len(fixes.options) > 1:
        text += "; or " + "; or ".join(_one_fix(f, unit) for f in fixes.options[1:])
    return text


def _fix_record(fix: Any) -> dict[str, Any]:
    return {
        "key": fix.key,
        "sense": fix.sense,
        "value": fix.value,
        "current": fix.current,
        "set": fix.setting,
        "cost": fix.cost,
        "reaches": fix.reaches,
        "breaks": list(fix.breaks),
    }


def fixes_record(fixes: Mapping[str, Any]) -> dict[str, Any]:
    """The fixes of every failing line as plain data (``summary.json``, ``check --json``): the
    best fix (None when no single key fixes the line), the alternatives and what cannot.

    Parameters
    ----------
    fixes : Mapping[str, Any]
        Each failing line's fixes by line name.

    Returns
    -------
    dict[str, Any]
        The record by line name.
    """
    return {
        line: {
            "fix": _fix_record(f.best) if f.best is not None else None,
            "alternatives": [_fix_record(o) for o in f.options[1:]],
            "out_of_reach": list(f.out_of_reach),
        }
        for line, f in fixes.items()
    }


def build_summary(design: Design, results: Mapping[str, Any], synthesis: Mapping[str, Any] | None = None) -> Summary:
    """The summary of a computed report: ``results`` maps section names to their
    :class:`~ttdesign.report.results.SectionResult` (``compliance`` required); ``design`` is the
    design state. Each failing line's fix is the compliance's (:mod:`ttdesign.optimization.fixes`),
    or, with ``synthesis`` (``ttdesign synthesize``'s ``summary.json`` of this design), the
    synthesis's cheapest change.

    Parameters
    ----------
    design : Design
        The design state.
    results : Mapping[str, Any]
        Section results by name.
    synthesis : Mapping[str, Any] | None
        A synthesis's ``summary.json``, parsed, or None.

    Returns
    -------
    Summary
        The summary.
    """
    data = results["compliance"].data
    lines: Sequence[ComplianceLine] = data.lines
    failing = [ln for ln in lines if not ln.passed]
    if synthesis:
        fixes = synthesis_fixes(design, lines, synthesis)
    else:
        fixes = {ln.line: fix_text(data.fixes[ln.line], ln.unit) for ln in failing if ln.line in data.fixes}
    shortfalls = tuple(_shortfall(ln, design, results, fixes.get(ln.line)) for ln in failing)
    rate = next((ln for ln in lines if ln.line.startswith("rate stability")), None)
    notes = []
    if synthesis:
        cost, base = float(synthesis["cost"]), float(synthesis["input_cost"])
        notes.append(
            f"Cheapest fix: ttdesign synthesize chose {synthesis.get('candidate', 'a candidate')}, cost"
            f" {number(cost)} against {number(base)} for this design ({number(cost - base, 3)} more;"
            " every cost is the [cost] section's assumption)."
        )
    if rate is not None:
        notes.append(prose(f"Rate stability: {rate.model}."))
        notes.append(
            "Predicted worst 1-deg rate stability by axis: "
            + "; ".join(map(_axis_words, data.predicted_rates.axes))
            + "."
        )
    at_limit = tuple(ln.line for ln in lines if ln.at_limit)
    if at_limit:
        notes.append(
            f"Passing at the limit (a margin under {AT_LIMIT:.0%} of the requirement): " + ", ".join(at_limit) + "."
        )
    return Summary(design.name, len(lines) - len(failing), len(lines), shortfalls, tuple(notes), at_limit, data.loop)
