"""The simulated sweep's estimator: the nonlinear Diagram against its linearization on the same
noise, the closed form giving the linear part exactly (control variates with common random
numbers; docs/model.md#simulated-sweep derives it).

The statistic of a run is the 1-deg interval mean square of the angle error, ``q_k = (1 - f)
(e_k - e_(k-L))^2 + f (e_k - e_(k-L-1))^2`` averaged over its ticks, with ``L + f = theta0 /
(rate P)`` the interval in servo periods P (the closed form's ``R(T)`` is interpolated the same
way between its neighbouring ticks). Beside the nonlinear Diagram each run steps a
:class:`LinearSurrogate`: the closed loop the closed form uses
(:meth:`~ttdesign.analysis.rate_stability.RateAnalyzer.linear_model`) driven by the very noise
samples of the Diagram and by every harmonic at the run's angle, started in its stationary
state, so that the expectation of its statistic over the noise and a uniformly distributed
start angle is exactly :attr:`LinearSurrogate.mean_square`, computed in closed form. The
estimate of the nonlinear mean square is that value plus the mean of the paired differences
``q_nonlinear - q_linear``, which have the nonlinearity's variance only.

On line (:func:`interval_blocks`) the two streams give per block of interval samples (which
samples and how they are batched: :class:`Sampling`) the sums of the difference and of each
statistic; :func:`run_blocks` sets a run's length from a pilot's blocks and
:func:`cv_estimate` gives the estimate with its 95% interval (Student t over the batch means)
and the variance ratio that says what the control variate saved. SI units: rad, rad^2, s.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from scipy import stats

from ttdesign.analysis.interval import unbalance_weights
from ttdesign.analysis.linearize import LinearModel, LinearStepper, discrete_lyapunov
from ttdesign.analysis.rate_stability import RateAnalyzer, broadband_interval_variance
from ttdesign.models.diagram import analysis_input
from ttdesign.models.kinematics import AXIS_NAMES
from ttdesign.models.systems.fast import held_samples
from ttdesign.models.systems.noise import NoiseParams

__all__ = [
    "BLOCK_SUMS",
    "MIN_BATCHES",
    "Estimate",
    "LinearSurrogate",
    "Sampling",
    "build_surrogate",
    "cv_estimate",
    "interval_blocks",
    "interval_lag",
    "run_blocks",
]

#: The block sums :func:`interval_blocks` keeps, in order.
BLOCK_SUMS = ("difference", "nonlinear", "linear")


def interval_lag(interval: float, rate: float, period: float) -> tuple[int, float]:
    """The interval ``theta0 / |rate|`` in servo periods as ``(L, f)``: L whole periods and the
    fraction f of one more (``interval`` rad, ``rate`` rad/s, ``period`` s)."""
    steps = interval / abs(rate) / period
    lag = math.floor(steps)
    if lag < 1:
        raise ValueError(f"an interval of {steps:g} servo periods is shorter than one period")
    return lag, steps - lag


@dataclasses.dataclass(frozen=True)
class LinearSurrogate:
    """One axis's closed loop at one operating point, linearized, as the control variate of
    the nonlinear Diagram: ``x+ = A x + B u``, angle error ``e = c x + d u`` (SI), the inputs
    ``u`` the axis's noise channels of the Diagram and its harmonics, each harmonic ``i`` the
    input vector ``Re(weights[i] exp(j orders[i] angle))`` at the axis's angle.

    ``mean_square`` is the exact expectation (rad^2) of the interval statistic of
    :func:`interval_blocks` over the noise and a uniform start angle, at every tick: the
    broadband part by the closed form's Lyapunov solution, each order's harmonics added as
    phasors (one angle drives them all), ``|a|^2 (1 - cos(order rate L P))`` interpolated as
    the statistic is. :meth:`start` draws the stationary state."""

    model: LinearModel  #: inputs as ``input_names``, output the angle (rad)
    channels: tuple[str, ...]  #: the noise channel of each noise input
    noise_columns: tuple[int, ...]  #: where each channel enters ``model``
    noise_rms: tuple[float, ...]
    orders: np.ndarray  #: cycles per revolution of each harmonic
    weights: np.ndarray  #: (harmonics, inputs), complex
    steady: np.ndarray  #: (harmonics, states) complex: the harmonic's steady state phasor
    factor: np.ndarray  #: (states, rank): the stationary covariance is ``factor factor^T``
    rate: float  #: rad/s
    lag: int
    lag_weight: float
    mean_square: float  #: rad^2

    def inputs(self, first: int, count: int, angle: float, noise: NoiseParams) -> np.ndarray:
        """The inputs at ticks ``first .. first + count - 1`` of a run started at ``angle``
        (rad): the Diagram's noise samples there and the harmonics at the ramp's angle."""
        u = np.zeros((count, self.model.B.shape[1]))
        samples = held_samples(noise, first, count)
        index = [noise.channels.index(c) for c in self.channels]
        u[:, list(self.noise_columns)] = samples[:, index]
        if self.orders.size:
            theta = angle + self.rate * (first + np.arange(count)) * self.model.period
            u += np.real(np.exp(1j * np.outer(theta, self.orders)) @ self.weights)
        return u

    def start(self, angle: float, noise: NoiseParams) -> np.ndarray:
        """The state at tick 1 of a run started at ``angle`` (rad): at tick 0 the stationary
        state (the harmonics' steady state, a draw of the noise's covariance) and a draw of the
        noise input (the Diagram's noise is zero there), both seeded by the run's noise
        stream, so that every tick of the run is stationary."""
        rng = np.random.default_rng([noise.seed, noise.stream, 0, 1])  # not a noise block's key
        x = self.factor @ rng.standard_normal(self.factor.shape[1])
        if self.orders.size:
            x = x + np.real(np.exp(1j * angle * self.orders) @ self.steady)
        u = self.inputs(0, 1, angle, noise)[0]
        u[list(self.noise_columns)] = np.array(self.noise_rms) * rng.standard_normal(len(self.noise_rms))
        return self.model.A @ x + self.model.B @ u

    def stepper(self) -> LinearStepper:
        return LinearStepper(self.model)

    def advance(
        self, stepper: LinearStepper, state: np.ndarray, first: int, count: int, angle: float, noise: NoiseParams
    ) -> tuple[np.ndarray, np.ndarray]:
        """The angle error (rad) at ticks ``first .. first + count - 1`` from the state at
        ``first``, and the state at ``first + count``."""
        out, state = stepper.run(state, self.inputs(first, count, angle, noise))
        return out[:, 0], state


def _harmonic_inputs(analyzer: RateAnalyzer, axis: int, rate: float, names: Sequence[str], records):
    """``(orders, weights)`` of every harmonic of ``axis`` at ``rate``: the components' records
    at their inputs and the gravity unbalance less its feedforward (its loop-input weights as
    the closed form's: gravity half a period early, the feedforward sampled and held)."""
    orders, weights = [], []
    for d in records:
        if d.kind == "broadband":
            continue
        w = np.zeros(len(names), dtype=complex)
        w[names.index(analysis_input(axis, d.port))] = d.phasor
        orders.append(d.order)
        weights.append(w)
    unbalance = analyzer.unbalance_phasor(axis)
    if abs(unbalance) > 0:
        u = analyzer.model.unbalance
        gravity, feedforward = (
            names.index(f"joint_torque[{axis}]"),
            names.index(f"{AXIS_NAMES[axis]}_torque_feedforward"),
        )
        w = unbalance_weights(abs(rate), analyzer.model.design.simulation.servo_period, u.fraction, u.period,
                              gravity, feedforward, len(names))  # fmt: skip
        orders.append(1.0)
        weights.append(unbalance * (w if rate > 0 else np.conj(w)))  # the conjugate phases turning backwards
    for order in orders:
        if order != round(order):
            raise ValueError(f"a harmonic of {order} cycles/rev: the phase average needs whole orders")
    return np.array(orders, dtype=float), np.array(weights, dtype=complex).reshape(len(orders), len(names))


def _harmonic_mean_square(model: LinearModel, steady: np.ndarray, weights, orders, rate, lag, weight) -> float:
    """The harmonics' share of the interval mean square averaged over the start angle: per
    order the angle phasor ``a`` of its harmonics together, ``|a|^2 (1 - cos x)`` for an
    interval of phase x, interpolated between L and L + 1 periods."""
    total = 0.0
    phasors = steady @ model.C[0] + weights @ model.D[0]
    for order in np.unique(orders):
        a = phasors[orders == order].sum()
        x = order * rate * model.period
        total += abs(a) ** 2 * ((1.0 - weight) * (1.0 - math.cos(x * lag)) + weight * (1.0 - math.cos(x * (lag + 1))))
    return float(total)


def build_surrogate(analyzer: RateAnalyzer, axis: int, rate: float, interval: float) -> LinearSurrogate:
    """The control variate of ``axis`` at ``rate`` (rad/s) for the statistic over ``interval``
    (rad): the closed form's loop (raises
    :class:`~ttdesign.analysis.linearize.MarginalModeError` where it is unstable), its inputs
    the axis's noise channels and harmonics, its exact mean square.

    Parameters
    ----------
    analyzer
        The closed form of the design (its model gives the noise rms of the Diagram).
    axis
        0 outer, 1 middle, 2 inner.
    rate
        The commanded rate (rad/s) the Diagram runs at.
    interval
        theta0 (rad).

    Returns
    -------
    LinearSurrogate
    """
    loop = analyzer.linear_model(axis, rate)
    records = analyzer.disturbances(axis, rate)
    noise = [d for d in records if d.kind == "broadband"]
    names = list(dict.fromkeys([analysis_input(axis, d.port) for d in records]))
    names += [f"joint_torque[{axis}]", f"{AXIS_NAMES[axis]}_torque_feedforward"]
    model = loop.select(names, [loop.output_names[0]])  # the angle
    period = model.period
    lag, weight = interval_lag(interval, rate, period)
    columns = tuple(names.index(analysis_input(axis, d.port)) for d in noise)
    rms = np.array([d.rms for d in noise])
    b, d = model.B[:, list(columns)] * rms, model.D[:, list(columns)] * rms
    p = discrete_lyapunov(model.A, b @ b.T)
    broadband = broadband_interval_variance(model, p, b, d, lag + weight)
    orders, weights = _harmonic_inputs(analyzer, axis, rate, names, records)
    eye = np.eye(model.A.shape[0])
    steady = np.array(
        [
            np.linalg.solve(np.exp(1j * o * rate * period) * eye - model.A, model.B @ w)
            for o, w in zip(orders, weights, strict=True)
        ]
    ).reshape(len(orders), eye.shape[0])
    harmonic = _harmonic_mean_square(model, steady, weights, orders, rate, lag, weight)
    values, vectors = np.linalg.eigh(0.5 * (p + p.T))
    factor = vectors * np.sqrt(np.maximum(values, 0.0))
    channels = tuple(f"{AXIS_NAMES[axis]}_{d.port}" for d in noise)
    return LinearSurrogate(
        model, channels, columns, tuple(float(r) for r in rms), orders, weights, steady, factor,
        float(rate), lag, weight, broadband + harmonic,
    )  # fmt: skip


# -- the statistic on line -----------------------------------------------------------------------

#: Batches a point's interval comes from, at least.
MIN_BATCHES = 8


@dataclasses.dataclass(frozen=True)
class Sampling:
    """Which interval samples a run's statistic uses and how they are batched.

    Interval sample j (the first with a whole delay line is 0) ends at the run's tick
    ``j + lag + 1`` of its statistics. Batch means must be nearly independent for the
    Student t interval, so a batch spans several correlation times (``width`` ticks, three
    time constants of the loop) and no two samples that share an angle error sample are in
    different batches: samples ``lag`` apart do (the end of one is the start of the other),
    and their squares are correlated (a quarter for Gaussian errors). So:

    - ``lag <= width``: every sample; a batch is a block of ``2 width`` samples, which spans
      the change over the interval's correlation (about the interval itself);
    - a longer interval makes that change as long correlated as the error itself: blocks of
      ``4 width``. While ``lag - width`` is shorter than a block, every sample is used and a
      batch is ``group`` blocks spanning ``4 lag + 2 width`` samples (three quarters of the
      pairs ``lag`` apart inside one batch);
    - longer: only the samples of windows of ``window`` samples (``lag - width`` rounded down
      to whole blocks) every ``2 lag``, so that no two used samples are ``lag`` apart within
      the correlation time; a block is a batch. A run shorter than one window uses every
      sample.

    Used samples are counted in order; used sample u goes to block ``u // block``."""

    lag: int
    weight: float
    block: int
    window: int = 0  #: used samples per window (0: every sample)
    group: int = 1  #: blocks per batch

    @classmethod
    def of(cls, lag: int, weight: float, width: int) -> Sampling:
        """The sampling of an interval of ``lag + weight`` ticks for a correlation time of
        ``width`` ticks (blocks of ``2 width`` samples)."""
        if lag <= width:
            return cls(lag, weight, 2 * width)
        block = 4 * width  # the change over the interval is now correlated as long as the error itself
        if lag - width < block:
            return cls(lag, weight, block, 0, math.ceil((4 * lag + 2 * width) / block))
        return cls(lag, weight, block, (lag - width) // block * block)

    def last_sample(self, blocks: int) -> int:
        """The interval sample j of the last used sample of ``blocks`` blocks."""
        used = blocks * self.block - 1
        if not self.window:
            return used
        return used // self.window * 2 * self.lag + used % self.window

    def used(self, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Which of the interval samples ``j`` are used, and their count among the used."""
        if not self.window:
            return np.ones(j.shape, dtype=bool), j
        phase = j % (2 * self.lag)
        return phase < self.window, j // (2 * self.lag) * self.window + phase


def interval_blocks(
    sampling: Sampling, tail: np.ndarray, chunk: np.ndarray, seen: int, blocks: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Add the interval statistics that ``chunk`` completes to their blocks.

    Parameters
    ----------
    sampling
        The interval (``lag + weight`` ticks) and the samples used (:class:`Sampling`).
    tail
        (2, t): the last ``min(seen, lag + 1)`` samples of the two streams (nonlinear, linear).
    chunk
        (2, n): their next samples.
    seen
        Samples of the streams before ``chunk``.
    blocks
        (b, 3): the sums of each block so far, ``BLOCK_SUMS`` (the difference of the two
        statistics, the nonlinear one, the linear one).

    Returns
    -------
    tuple
        The new tail and the blocks (grown as needed). A stream cut anywhere gives the same
        blocks up to the order of the sums.
    """
    lag, weight = sampling.lag, sampling.weight
    x = np.concatenate([tail, chunk], axis=1)
    t, n = tail.shape[1], x.shape[1]
    first = max(t, lag + 1)  # the first new sample with a whole delay line
    if first < n:
        now = x[:, first:]
        d0 = now - x[:, first - lag : n - lag]
        d1 = now - x[:, first - lag - 1 : n - lag - 1]
        keep, count = sampling.used(seen - t + first - (lag + 1) + np.arange(now.shape[1]))
        if keep.any():
            d0, d1, index = d0[:, keep], d1[:, keep], count[keep] // sampling.block
            squares = (1.0 - weight) * d0 * d0 + weight * d1 * d1
            # The difference from the difference of the streams: no cancellation of large squares.
            difference = (1.0 - weight) * (d0[0] - d0[1]) * (d0[0] + d0[1])
            difference += weight * (d1[0] - d1[1]) * (d1[0] + d1[1])
            lo, hi = int(index[0]), int(index[-1]) + 1
            if blocks.shape[0] < hi:
                blocks = np.vstack([blocks, np.zeros((hi - blocks.shape[0], len(BLOCK_SUMS)))])
            for column, values in enumerate((difference, squares[0], squares[1])):
                blocks[lo:hi, column] += np.bincount(index - lo, weights=values, minlength=hi - lo)
    return x[:, -(lag + 1) :], blocks


# -- length and estimate -------------------------------------------------------------------------


def run_blocks(pilot: np.ndarray, linear_mean_square: float, precision: float, sampling: Sampling) -> int:
    """Blocks of statistics per run for a relative standard error ``precision`` of the rms,
    from the pilot's blocks.

    Parameters
    ----------
    pilot
        (runs, pilot blocks, 3): the first blocks of every run (:func:`interval_blocks`).
    linear_mean_square
        The surrogate's exact mean square (rad^2; 0 without a surrogate: the blocks' linear
        statistic is then zero and the difference is the nonlinear statistic).
    precision
        The relative standard error asked of the rms (its mean square's is twice that).
    sampling
        The run's :class:`Sampling`.

    Returns
    -------
    int
        The pilot's blocks and after them the estimate's: whole batches, at least
        :data:`MIN_BATCHES` over the runs, enough for the precision if the blocks' differences
        are independent. The estimate leaves the pilot out, so that its interval does not
        depend on the data that set its length (a short run chosen for a pilot that happened
        to vary little would otherwise cover less often).
    """
    runs, have = pilot.shape[0], pilot.shape[1]
    block, group = sampling.block, sampling.group
    means = pilot[:, :, 0].ravel() / block
    mean_square = linear_mean_square + means.mean()
    if not mean_square > 0.0:
        mean_square = pilot[:, :, 1].mean() / block
    target = 2.0 * precision * mean_square  # the standard error of the mean square
    spread = means.var(ddof=1) if means.size > 1 else 0.0
    needed = math.ceil(spread / target**2) if target > 0 else 0
    return have + group * max(math.ceil(needed / (runs * group)), math.ceil(MIN_BATCHES / runs))


@dataclasses.dataclass(frozen=True)
class Estimate:
    """A point's interval mean square (rad^2) with its 95% half-width, the ratio of the plain
    estimator's batch variance to the control variate's and the batches it came from."""

    mean_square: float
    half_width: float
    variance_ratio: float
    batches: int


def cv_estimate(linear_mean_square: float, blocks: np.ndarray, group: int, block: int) -> Estimate:
    """The control-variate estimate from every run's blocks after its pilot.

    Parameters
    ----------
    linear_mean_square
        The surrogate's exact mean square (rad^2; 0 without a surrogate: the plain estimator).
    blocks
        (runs, blocks, 3) of :func:`interval_blocks`, every run the same whole number of
        batches.
    group
        Blocks per batch (:attr:`Sampling.group`).
    block
        Interval samples per block.

    Returns
    -------
    Estimate
        ``linear_mean_square`` plus the mean difference, its 95% half-width (Student t over the
        batch means, batches - 1 degrees of freedom); the variance ratio is that of the
        batch means of the nonlinear statistic to those of the difference (inf when the
        difference does not vary).
    """
    runs, count, _ = blocks.shape
    if count % group:
        raise ValueError(f"{count} blocks per run are not a whole number of batches of {group}")
    batches = blocks.reshape(runs, count // group, group, len(BLOCK_SUMS)).sum(axis=2).reshape(-1, len(BLOCK_SUMS))
    means = batches / (group * block)
    n = means.shape[0]
    difference, plain = means[:, 0], means[:, 1]
    spread = difference.var(ddof=1)
    half = float(stats.t.ppf(0.975, n - 1) * math.sqrt(spread / n))
    plain_spread = plain.var(ddof=1)
    ratio = plain_spread / spread if spread > 0 else (math.inf if plain_spread > 0 else 1.0)
    return Estimate(float(linear_mean_square + difference.mean()), half, float(ratio), n)
