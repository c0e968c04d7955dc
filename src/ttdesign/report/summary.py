"""The report's first page: the verdict against Table 10, and for each failing line how far it
misses and what binds it.

:func:`build_summary` reads the computed sections (the compliance lines, the pointing worst
case, the tuned loops or the design's sweep) and says, per failing line, the predicted and
required values, the shortfall, and what sets the value: for the rate stability the axis, rate
and dominant source with the tuner's binding constraint and the Table 4 items that limit it;
for the pointing the worst-case attitude and the dominant error; for a component line the
design key and value that set it. Given a synthesis of the design (``ttdesign synthesize``'s
``summary.json``), each failing line shows instead the cheapest change that fixes it
(:func:`synthesis_fixes`): the synthesis's changes that move the line, their cost and the
value reached. Every number is written by :mod:`ttdesign.report.formatting`. Nothing here writes files.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

from ttdesign.analysis.performance import ACTIVE_RTOL, active_points
from ttdesign.analysis.table10 import REQUIREMENTS, ComplianceLine
from ttdesign.design import Design, design_to_dict
from ttdesign.models.kinematics import AXIS_NAMES
from ttdesign.report.formatting import against, margin, number, prose, requirement
from ttdesign.report.sections import design_value

__all__ = [
    "LOOP_WIDE_LINES",
    "RateCurve",
    "Shortfall",
    "Summary",
    "binding_keys",
    "build_summary",
    "rate_curves",
    "synthesis_fixes",
]


@dataclasses.dataclass(frozen=True)
class Shortfall:
    """One failing Table 10 line as the summary shows it (strings, units included)."""

    line: str
    predicted: str  #: e.g. ``1.288 ppm``
    required: str  #: e.g. ``≤ 1 ppm``
    short_by: str  #: e.g. ``0.29 ppm (29%)``
    binds: str  #: what sets the predicted value
    fix: str | None = None  #: the cheapest change that fixes it (synthesis), when known


@dataclasses.dataclass(frozen=True)
class Summary:
    """The verdict (``passed`` of ``total`` Table 10 lines) and the failing lines."""

    design: str
    passed: int
    total: int
    shortfalls: tuple[Shortfall, ...]
    notes: tuple[str, ...] = ()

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


@dataclasses.dataclass(frozen=True)
class RateCurve:
    """1-deg rate stability of one loop on one axis over the sweep (deg/s, ppm)."""

    label: str
    axis: str
    rates_dps: tuple[float, ...]
    ppm: tuple[float, ...]
    dominant: tuple[str, ...]

    @property
    def worst(self) -> tuple[float, tuple[tuple[float, str], ...]]:
        """The worst ppm and every point at it (within :data:`~ttdesign.analysis.performance.ACTIVE_RTOL`):
        the rate (deg/s) and the dominant source there, in rate order."""
        points = tuple((self.rates_dps[i], self.dominant[i]) for i in active_points(self.ppm))
        return max(self.ppm), points


def rate_curves(results: Mapping[str, Any]) -> list[RateCurve]:
    """The loops behind the rate-stability line: the design's loop and, when the report tuned
    it, the tuned loop (from the tuned Fig. 6); else the design's sweep (Fig. 6)."""
    if "tuning" in results:
        table = results["tuning"].table("tuning_fig6")
        labels = {"baseline": "design's loop", "tuned_two_state": "tuned loop"}
        pairs = [(key, f"{key}_interval_ppm", f"{key}_dominant") for key in labels]
    else:
        table = results["rate"].table("fig6_sweep")
        labels = {"design": "design's loop"}
        pairs = [("design", "interval_1deg_ppm", "dominant_source")]
    rows = table.as_dicts()
    out = []
    for key, ppm, dominant in pairs:
        for axis in AXIS_NAMES:
            data = [r for r in rows if r["axis"] == axis]
            if data:
                out.append(
                    RateCurve(
                        labels[key],
                        axis,
                        tuple(float(r["rate_dps"]) for r in data),
                        tuple(float(r[ppm]) for r in data),
                        tuple(str(r[dominant]) for r in data),
                    )
                )
    return out


def binding_keys(design: Design) -> dict[str, list[str]]:
    """Per Table 10 line, the design keys whose values set the prediction (file units): the
    records' own (:data:`ttdesign.analysis.table10.REQUIREMENTS`)."""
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
        value = design_value(data, key, missing=None)  # no key of a design is None
        if value is not None:
            found.append(f"{key} = {_value_text(value)}")
    return "; ".join(found) + f" — {line.model}" if found else line.model


def _short_binding(text: str) -> str:
    """A binding constraint without its derivation: the part before a colon in parentheses."""
    head, sep, rest = text.partition(" (")
    return f"{head} ({rest.split(':')[0].rstrip(')')})" if sep else text


def _rate_binds(results: Mapping[str, Any]) -> str:
    """Where the worst rate stability is and what limits it there: the tuner's binding
    constraints and the Table 4 items that alone would have to shrink (the tuning table)."""
    label = "tuned loop" if "tuning" in results else "design's loop"
    curves = [c for c in rate_curves(results) if c.label == label]
    worst = curves[active_points([c.worst[0] for c in curves])[0]]
    text = _worst_text(worst)
    if "tuning" not in results:
        return text + "; the loop was not tuned (run without --no-tune)"
    row = next((r for r in results["tuning"].table("tuning").as_dicts() if r["axis"] == worst.axis), None)
    if row is None:
        return text + "; this axis was not tuned (see the tuning section)"
    binding = [b for b in str(row["binding_constraints"]).split("; ") if b and b != "none"]
    if binding:
        text += "; the tuner binds at " + "; ".join(_short_binding(b) for b in binding)
    limits = [
        item.replace(": x", " ×").replace(": alone not enough", " (alone not enough)")
        for item in str(row["limiting_items_must_shrink_by"]).split("; ")
        if not item.startswith("none")
    ]
    if limits:
        text += "; to meet the goal alone, shrink " + ", or ".join(limits)
    return text + _limit_verdict(results, worst.axis)


def _worst_text(curve: RateCurve) -> str:
    """``inner axis at 200 deg/s (tuned loop), dominant source unbalance``; every tied point
    named where the optimum has several (``at 15.73 and 200 deg/s ..., dominant sources phi3 and
    unbalance``)."""
    points = curve.worst[1]
    rates = " and ".join(number(r) for r, _ in points)
    sources = " and ".join(d for _, d in points)
    tied = f"; {len(points)} points tied within {number(100 * ACTIVE_RTOL)}%" if len(points) > 1 else ""
    plural = "s" if len(points) > 1 else ""
    return f"{curve.axis} axis at {rates} deg/s ({curve.label}{tied}), dominant source{plural} {sources}"


def _limit_verdict(results: Mapping[str, Any], axis: str) -> str:
    """What the limit of any LTI loop (the ``limit`` section) says on ``axis``: its verdict
    and the limit's worst value, or nothing when the report has no limit."""
    limit = results.get("limit")
    verdicts = limit.extra.get("verdicts", {}) if limit is not None else {}
    if axis not in verdicts:
        return ""
    verdict, peak = verdicts[axis]
    return f"; a {verdict} (the limit of any LTI loop: at most {number(peak)} ppm on this axis)"


def _pointing_binds(results: Mapping[str, Any]) -> str:
    pointing = results["compliance"].extra.get("pointing")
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
    elif line.line == "pointing accuracy":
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
LOOP_WIDE_LINES = ("rate stability over 1 deg, all axes", "actuator peak torque")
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
    the peak torque depend on the whole loop, so they list every change."""
    if not synthesis:
        return {}
    return {ln.line: _fix_text(ln, design, synthesis) for ln in lines if not ln.passed}


def build_summary(design: Design, results: Mapping[str, Any], synthesis: Mapping[str, Any] | None = None) -> Summary:
    """The summary of a computed report: ``results`` maps section names to their
    :class:`~ttdesign.report.sections.SectionResult` (``compliance`` required). ``synthesis``:
    a synthesis of this design (``ttdesign synthesize``'s ``summary.json``); its cheapest
    changes are shown for each failing line instead of what binds it."""
    lines: Sequence[ComplianceLine] = [ComplianceLine(**d) for d in results["compliance"].extra["lines"]]
    failing = [ln for ln in lines if not ln.passed]
    fixes = synthesis_fixes(design, lines, synthesis)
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
    return Summary(design.name, len(lines) - len(failing), len(lines), shortfalls, tuple(notes))
