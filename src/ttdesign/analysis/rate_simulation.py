"""Rate stability of one axis by simulation of the nonlinear Diagram (Eq. 5-6, Fig. 5): the
metrics of :mod:`ttdesign.analysis.rate_stability`'s closed form estimated from a record, with
batch-means confidence intervals.

:func:`simulate_point` runs one axis at a steady rate; :class:`StreamingAutocorrelator` and
:class:`IntervalAccumulator` process the record on line with memory bounded by the window.
SI units throughout.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
from scipy import stats

from ttdesign.analysis.rate_stability import check_rate, eq6_average_ppm
from ttdesign.analysis.simulate import make_simulator, rate_commands, run_chunks
from ttdesign.design import Design, units
from ttdesign.models.diagram import set_operating_point
from ttdesign.models.fast_diagram import simulation_table
from ttdesign.models.params import TableModel, table_model

__all__ = ["IntervalAccumulator", "SimulatedPoint", "StreamingAutocorrelator", "simulate_point"]


class StreamingAutocorrelator:
    """On-line autocorrelation of a stream for lags 0..L-1 samples; memory O(L), not the run.

    ``push`` takes chunks; :meth:`autocorrelation` returns ``R(k) = E[(x_t - m)(x_{t-k} - m)]``
    with m the running mean (the product sums and the sums of each lag's two factors are kept,
    so the mean is removed exactly at the end).
    """

    def __init__(self, lags: int):
        self.lags = lags
        self._tail = np.zeros(0)
        self._prod = np.zeros(lags)
        self._sum_now = np.zeros(lags)
        self._sum_then = np.zeros(lags)
        self._count = np.zeros(lags)

    def push(self, chunk: np.ndarray) -> None:
        x = np.concatenate([self._tail, np.asarray(chunk, dtype=float)])
        start = self._tail.size
        n = x.size
        for k in range(self.lags):
            lo = max(start, k)
            if lo >= n:
                continue
            now, then = x[lo:n], x[lo - k : n - k]
            self._prod[k] += now @ then
            self._sum_now[k] += now.sum()
            self._sum_then[k] += then.sum()
            self._count[k] += now.size
        self._tail = x[max(n - (self.lags - 1), 0) :] if self.lags > 1 else np.zeros(0)

    def autocorrelation(self) -> np.ndarray:
        count = np.maximum(self._count, 1)
        mean = self._sum_now[0] / count[0]
        return self._prod / count - mean * (self._sum_now + self._sum_then) / count + mean * mean

    @property
    def samples(self) -> int:
        return int(self._count[0])


class IntervalAccumulator:
    """On-line variance of ``x(t + L) - x(t)`` (a delay line of L samples: memory O(L))."""

    def __init__(self, lag: int):
        self.lag = lag
        self._tail = np.zeros(0)
        self._sum = 0.0
        self._sum_sq = 0.0
        self._count = 0

    def push(self, chunk: np.ndarray) -> None:
        x = np.concatenate([self._tail, np.asarray(chunk, dtype=float)])
        if x.size > self.lag:
            diff = x[self.lag :] - x[: -self.lag]
            first = max(self._tail.size - self.lag, 0)
            diff = diff[first:] if self._tail.size >= self.lag else diff
            self._sum += diff.sum()
            self._sum_sq += diff @ diff
            self._count += diff.size
        self._tail = x[-self.lag :] if x.size >= self.lag else x

    def variance(self) -> float:
        if self._count < 2:
            return float("nan")
        mean = self._sum / self._count
        return self._sum_sq / self._count - mean * mean

    def mean_square(self) -> float:
        """``E[(x(t + L) - x(t))^2]`` without removing a mean (for a zero-mean process)."""
        return self._sum_sq / self._count if self._count else float("nan")

    @property
    def count(self) -> int:
        return self._count


@dataclasses.dataclass
class SimulatedPoint:
    """Simulated metrics at one point with 95% confidence half-widths (batch means), SI."""

    axis: int
    rate: float
    duration: float
    seed: int
    position_jitter: float
    position_jitter_ci: float
    instantaneous_ppm: float
    instantaneous_ppm_ci: float
    interval_ppm: float
    interval_ppm_ci: float
    average_ppm: float
    rate_autocorrelation: np.ndarray | None = None
    autocorrelation_lags: np.ndarray | None = None
    steps: int = 0


def _batch_ci(values: np.ndarray) -> float:
    """95% half-width of the mean of independent batch estimates (Student t)."""

    values = np.asarray(values, dtype=float)
    if values.size < 2:
        return float("inf")
    return float(stats.t.ppf(0.975, values.size - 1) * values.std(ddof=1) / math.sqrt(values.size))


def simulate_point(
    design: Design,
    axis: int,
    rate: float,
    duration: float,
    seed: int | None = None,
    warmup: float = 2.0,
    batches: int = 10,
    correlation_window: float = 0.0,
    model: TableModel | None = None,
    progress: Callable[[float], None] | None = None,
) -> SimulatedPoint:
    """Simulate ``axis`` at ``rate`` for ``duration`` s after ``warmup`` s; metrics on line.

    The angle error is taken against the exact ramp (the command without its noise) and the
    rate error against the commanded rate; both are zero-mean in steady state, so their
    second moments are used directly (no batch mean removed: a slow harmonic is not
    mistaken for an offset). The record is cut into ``batches`` equal batches; the spread of
    the batch estimates gives the 95% confidence half-widths (Student t), so a batch should
    span whole periods of the slowest harmonic. With ``correlation_window`` (s) the rate's
    autocorrelation up to that lag is accumulated on line as well (Fig. 5).
    """

    check_rate(design, rate)
    rates = [0.0, 0.0, 0.0]
    rates[axis] = rate
    commands = rate_commands(design, rates)
    table = simulation_table(model or table_model(design), commands, seed=seed, logged=())
    simulator = make_simulator(table)
    set_operating_point(table, simulator.get_mutable_context(), [c.start for c in commands], [c.rate for c in commands])
    simulator.Initialize()
    period = design.simulation.servo_period
    command = commands[axis]
    for _ in run_chunks(table, simulator, warmup, chunk=max(warmup, period)):
        pass
    lag = max(round(design.rate_test.interval / abs(rate) / period), 1)
    per_batch = round(duration / batches / period)
    correlator = StreamingAutocorrelator(round(correlation_window / period) + 1) if correlation_window else None
    moments = []
    for _ in range(batches):
        e_sq = v_sq = 0.0
        count = 0
        interval = IntervalAccumulator(lag)
        for time, signals in run_chunks(
            table, simulator, per_batch * period, chunk=min(per_batch * period, 4.0), progress=progress
        ):
            error = signals["state"][:, axis] - (command.start + command.rate * time)
            velocity = signals["state"][:, 3 + axis] - command.rate
            e_sq += error @ error
            v_sq += velocity @ velocity
            count += error.size
            interval.push(error)
            if correlator is not None:
                correlator.push(velocity)
        moments.append((e_sq / count, v_sq / count, interval.mean_square()))
    arr = np.array(moments)
    theta0 = design.rate_test.interval
    jitter = math.sqrt(arr[:, 0].mean())
    out = SimulatedPoint(
        axis,
        command.rate,
        duration,
        design.simulation.seed if seed is None else seed,
        jitter,
        _batch_ci(np.sqrt(arr[:, 0])),
        units.ppm(math.sqrt(arr[:, 1].mean()) / abs(command.rate)),
        _batch_ci(units.ppm(np.sqrt(arr[:, 1]) / abs(command.rate))),
        units.ppm(math.sqrt(max(np.nanmean(arr[:, 2]), 0.0)) / theta0) if np.isfinite(arr[:, 2]).any() else math.nan,
        _batch_ci(units.ppm(np.sqrt(np.maximum(arr[:, 2], 0.0)) / theta0)),
        eq6_average_ppm(jitter, theta0),
        steps=round((duration + warmup) / period),
    )
    if correlator is not None:
        out.rate_autocorrelation = correlator.autocorrelation()
        out.autocorrelation_lags = np.arange(correlator.lags) * period
    return out
