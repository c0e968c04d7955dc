"""Component performance the report's trades and the compliance both read: the sensor's peak
error and noise after calibration or averaging, the worst 1-deg rate stability over a sweep
(closed form, Eq. 5-9), and stick-slip by simulation. SI units throughout."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from ttdesign.analysis.linearize import MarginalModeError
from ttdesign.analysis.rate_stability import RateAnalyzer, sweep_rates
from ttdesign.analysis.simulate import simulate
from ttdesign.design import Design, units
from ttdesign.models.diagram import AXIS_NAMES
from ttdesign.models.variants import sensor_kind

__all__ = [
    "ACTIVE_RTOL",
    "AxisRate",
    "RateSummary",
    "active_points",
    "rate_summary",
    "sensor_noise_and_resolution",
    "sensor_peak_error",
    "stick_slip",
]

#: Points within this fraction of the worst are all "the worst" (the active points of a minimax
#: optimum): a hundred times the tuner's feasibility tolerance (1e-7), so that which of two tied
#: points a maximum picks never depends on rounding (the BLAS kernel decides ties at 1e-13).
ACTIVE_RTOL = 1e-5


def active_points(values: Sequence[float], rtol: float = ACTIVE_RTOL) -> list[int]:
    """Indices, in order, of the ``values`` within ``rtol`` (relative) of their largest."""
    top = max(values)
    floor = top - rtol * abs(top) if math.isfinite(top) else top
    return [i for i, v in enumerate(values) if v >= floor]


@dataclasses.dataclass(frozen=True)
class AxisRate:
    """One axis over the sweep: worst 1-deg rate stability (ppm), the rates (rad/s) where it is
    (every point within :data:`ACTIVE_RTOL` of it) and the dominant source at each;
    ``unstable``: the sweep rates (rad/s) at which the linearized loop is unstable."""

    axis: str
    worst_ppm: float
    worst_rates: tuple[float, ...]
    dominants: tuple[str, ...]
    unstable: tuple[float, ...] = ()
    curve: tuple[tuple[float, float], ...] = ()  #: (rate rad/s, ppm) at every stable sweep rate

    @property
    def unstable_below(self) -> float | None:
        """The highest unstable sweep rate (rad/s), if any."""
        return max(self.unstable) if self.unstable else None

    @property
    def where(self) -> str:
        """The dominant source at each worst point, e.g. ``phi3 (inner, 15.7 deg/s); unbalance
        (inner, 200 deg/s)``."""
        return "; ".join(
            f"{d} ({self.axis}, {r / units.DEG:.3g} deg/s)"
            for d, r in zip(self.dominants, self.worst_rates, strict=True)
        )


@dataclasses.dataclass(frozen=True)
class RateSummary:
    axes: tuple[AxisRate, ...]

    @property
    def worst_ppm(self) -> float:
        return max(a.worst_ppm for a in self.axes)

    def text(self) -> str:
        """``outer/middle/inner`` worst ppm, e.g. ``0.79 / 0.98 / 30``."""
        return " / ".join(f"{a.worst_ppm:.3g}" for a in self.axes)

    @property
    def dominant(self) -> str:
        """What dominates at the worst points of the worst axis (of every axis tied with it)."""
        return "; ".join(self.axes[i].where for i in active_points([a.worst_ppm for a in self.axes]))


def rate_summary(
    design: Design, rates: Sequence[float] | np.ndarray | None = None, analyzer: RateAnalyzer | None = None
) -> RateSummary:
    """Worst 1-deg rate stability of each axis over the sweep's rates (closed form, Eq. 5-9).

    Rates at which the linearized loop is unstable (the slip rings' falling friction at low
    rates) are skipped and listed in ``unstable``. ``analyzer``: one already built for ``design``."""
    analyzer = analyzer or RateAnalyzer(design)
    rates = sweep_rates(design) if rates is None else np.asarray(rates, dtype=float)
    out = []
    for axis, name in enumerate(AXIS_NAMES):
        values, unstable = _axis_ppms(analyzer, axis, rates)
        if not values:
            out.append(AxisRate(name, math.inf, (float(rates[0]),), ("unstable",), tuple(unstable)))
            continue
        worst = [values[i][1] for i in active_points([ppm for ppm, _ in values])]
        dominants = tuple(analyzer.analyze(axis, rate).dominant() for rate in worst)
        curve = tuple((rate, ppm) for ppm, rate in values)
        out.append(AxisRate(name, max(ppm for ppm, _ in values), tuple(worst), dominants, tuple(unstable), curve))
    return RateSummary(tuple(out))


def _axis_ppms(analyzer: RateAnalyzer, axis: int, rates: np.ndarray) -> tuple[list[tuple[float, float]], list[float]]:
    """(ppm, rate) at every rate where the loop is stable, and the rates where it is not: all
    rates in one batch, one at a time only when some rate is unstable."""
    try:
        ppms = analyzer.interval_ppms(axis, rates)
        return [(float(p), float(r)) for p, r in zip(ppms, rates, strict=True)], []
    except MarginalModeError:
        pass
    values, unstable = [], []
    for rate in rates:
        try:
            values.append((analyzer.interval_ppm(axis, float(rate)), float(rate)))
        except MarginalModeError:
            unstable.append(float(rate))
    return values, unstable


def sensor_peak_error(design: Design) -> float:
    """Peak static error (rad) of the design's angle transducer after what it is calibrated
    by (its kind's :meth:`~ttdesign.models.variants.SensorKind.peak_error`: the Inductosyn's
    Eq. 10 residual for the phases of ``simulation.seed``, the optical encoder's harmonic bound
    after head averaging)."""
    return sensor_kind(design).peak_error(design)


def sensor_noise_and_resolution(design: Design) -> tuple[float, float]:
    """Broadband noise (rad rms) and output resolution (rad) of the design's angle transducer."""
    kind = sensor_kind(design)
    return kind.noise(design), kind.resolution(design)


def stick_slip(design: Design, rate: float, duration: float = 12.0) -> tuple[float, float]:
    """Simulate the inner axis at ``rate`` (rad/s) for ``duration`` s: the fraction of time
    it moves at less than half the commanded rate and its largest rate over the command."""

    result = simulate(design, [0.0, 0.0, rate], duration)
    v = result.rate[round(2.0 / design.simulation.servo_period) :, 2]
    return float(np.mean(np.abs(v) < 0.5 * rate)), float(np.abs(v).max() / rate)
