"""The report's section results, typed: what each section computes besides its tables, read by
the summary, the figures and the page (never by string key).

Light to import (no model is built here): the writer, the summary, the plots and the page read
these, the sections (:mod:`ttdesign.report.sections`) make them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from ttdesign.analysis.performance import RateSummary, active_points
from ttdesign.analysis.table10 import ComplianceLine
from ttdesign.design import units
from ttdesign.report.tables import Table

__all__ = [
    "ComplianceData",
    "LimitData",
    "MonteCarloData",
    "RateCurve",
    "SceneData",
    "SectionResult",
    "TuningData",
    "curves",
]


@dataclasses.dataclass
class SectionResult:
    """Tables of one section, and its typed result besides (``data``; None for a section of
    tables only)."""

    tables: list[Table]
    data: Any = None

    def table(self, name: str) -> Table:
        return next(t for t in self.tables if t.name == name)


@dataclasses.dataclass(frozen=True)
class ComplianceData:
    """The Table 10 lines of the design state with their fixes; the pointing worst case (the
    ``ttdesign pointing`` record of the component errors: angles, dominant error, shares); the
    1-deg rate stability over the sweep as predicted (the component models) and as budgeted
    (Table 4), each with the loop of the state; and which loop that is, in words."""

    lines: tuple[ComplianceLine, ...]
    fixes: Mapping[str, Any]  #: line -> :class:`ttdesign.optimization.fixes.LineFixes`
    pointing: Mapping[str, Any]
    predicted_rates: RateSummary
    budget_rates: RateSummary
    loop: str


@dataclasses.dataclass(frozen=True)
class TuningData:
    """One axis's tuning (:class:`ttdesign.optimization.tuning.AxisTuning`, its design taken
    out), or None and why not."""

    tuning: Any
    reason: str = ""


@dataclasses.dataclass(frozen=True)
class LimitData:
    """Per axis: the verdict of the limit of any LTI loop and the limit's worst value (ppm), or
    why the limit was not computed."""

    verdicts: Mapping[str, tuple[str, float]]
    reason: str = ""


@dataclasses.dataclass(frozen=True)
class MonteCarloData:
    worst_case_arcsec: float  #: the certified worst case the samples are drawn against


@dataclasses.dataclass(frozen=True)
class SceneData:
    """The 3D page's motion: the worst-case pointing attitude (rad) and error (arcsec), the rate
    run's rates (deg/s) and its sampled times (s) and joint angles (rad), and how they were got."""

    worst_angles: tuple[float, ...]
    worst_arcsec: float
    rates_dps: tuple[float, ...]
    time: tuple[float, ...]
    angles: tuple[tuple[float, ...], ...]
    how: str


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


def curves(summary: RateSummary, label: str) -> list[RateCurve]:
    """Each axis's curve of a rate summary (the dominant source known at its worst points)."""
    out = []
    for axis in summary.axes:
        dominant = {r: d for r, d in zip(axis.worst_rates, axis.dominants, strict=True)}
        out.append(
            RateCurve(
                label,
                axis.axis,
                tuple(r / units.DEG for r, _ in axis.curve),
                tuple(p for _, p in axis.curve),
                tuple(dominant.get(r, "") for r, _ in axis.curve),
            )
        )
    return out
