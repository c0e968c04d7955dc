"""The control-variate estimator of the simulated sweep: the linear surrogate's exact mean square
against the closed form computed another way and against its own simulation from the first
tick, and the estimate's 95% interval covering a known answer at its nominal rate (a linear
case, and a quantizer whose effect is Widrow's ``q^2 / 12`` of white noise, computed in closed
form), on synthetic loops fed through the sweep's own on-line statistic in chunks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import lfilter

from ttdesign.analysis.control_variate import (
    Sampling,
    build_surrogate,
    cv_estimate,
    interval_blocks,
    interval_lag,
    run_blocks,
)
from ttdesign.analysis.rate_stability import RateAnalyzer
from ttdesign.design import units
from ttdesign.models.fast_diagram import noise_params
from ttdesign.models.params import rate_command


@pytest.fixture(scope="module")
def analyzer(design):
    return RateAnalyzer(design)


def test_exact_mean_square_is_the_closed_forms_interpolated_autocorrelation(design, analyzer):
    """Outer axis at 200 deg/s (5.12 servo periods per degree: the interpolation matters; no
    two harmonics of one order, so the phase average is the closed form's sum of sources):
    the surrogate's exact mean square against ``2 (R(0) - R(T))`` from the closed form's own
    autocorrelation of the angle at the two neighbouring ticks (one Lyapunov solution per
    source, the harmonics as ``var cos(w tau)``), to 1e-9."""
    rate = rate_command(design, 200.0 * units.DEG).rate
    surrogate = build_surrogate(analyzer, 0, rate, design.rate_test.interval)
    lag, weight = interval_lag(design.rate_test.interval, rate, design.simulation.servo_period)
    assert (lag, surrogate.lag) == (5, 5) and 0.1 < weight < 0.9
    result = analyzer.analyze(0, rate)
    r = result.autocorrelation(np.array([0, lag, lag + 1]) * design.simulation.servo_period, output="angle")
    expected = 2.0 * (r[0] - (1.0 - weight) * r[1] - weight * r[2])
    assert surrogate.mean_square == pytest.approx(expected, rel=1e-9)


def test_exact_mean_square_adds_one_orders_harmonics_as_phasors(design, analyzer):
    """Inner axis at 64 deg/s (16 periods per degree exactly): the unbalance and the sensor's
    A1 are both once per revolution, and one angle drives them, so the surrogate's value is the
    closed form's coherent total (``RateResult.coherent_totals``), not its sum of variances."""
    rate = rate_command(design, 64.0 * units.DEG).rate
    surrogate = build_surrogate(analyzer, 2, rate, design.rate_test.interval)
    result = analyzer.analyze(2, rate)
    coherent = result.coherent_totals()[2]
    assert surrogate.mean_square == pytest.approx(coherent, rel=1e-8)
    incoherent = sum(c.interval_variance for c in result.contributions)
    assert abs(surrogate.mean_square / incoherent - 1.0) > 1e-3  # the distinction is visible


def test_surrogate_is_stationary_from_its_first_tick(design, analyzer):
    """The surrogate's own statistic over its first 1000 ticks, from a start angle uniform on
    the revolution, 1500 seeded runs (seed 5): its mean is the exact mean square within 3.3
    standard errors (99.9%). A start from rest or without the harmonics' steady state would be
    off by far more (the start's transient fills a third of the window)."""
    rate = rate_command(design, 200.0 * units.DEG).rate
    surrogate = build_surrogate(analyzer, 2, rate, design.rate_test.interval)
    stepper, rng, values = surrogate.stepper(), np.random.default_rng(5), []
    ticks = 1000
    for run in range(1500):
        noise = noise_params(analyzer.model, 11, 1000 + run)
        angle = rng.uniform(0.0, 2.0 * math.pi)
        e, _ = surrogate.advance(stepper, surrogate.start(angle, noise), 1, ticks, angle, noise)
        sampling = Sampling(surrogate.lag, surrogate.lag_weight, ticks)
        _, blocks = interval_blocks(sampling, np.zeros((2, 0)), np.vstack([e, e]), 0, np.zeros((0, 3)))
        values.append(blocks[0, 2] / (ticks - surrogate.lag - 1))
    values = np.array(values)
    error = abs(values.mean() - surrogate.mean_square)
    assert error <= 3.3 * values.std(ddof=1) / math.sqrt(values.size), values.mean() / surrogate.mean_square


def test_interval_blocks_do_not_depend_on_where_the_stream_is_cut():
    x = np.random.default_rng(3).normal(size=(2, 1000))
    sampling = Sampling(37, 0.25, 100)
    tail, whole = interval_blocks(sampling, np.zeros((2, 0)), x, 0, np.zeros((0, 3)))
    assert tail.shape == (2, 38) and whole.shape == (10, 3)  # 1000 - 38 interval samples
    for cuts in ([10], [37, 38, 39], [500, 501, 999]):
        blocks, tail, seen = np.zeros((0, 3)), np.zeros((2, 0)), 0
        for chunk in np.split(x, cuts, axis=1):
            tail, blocks = interval_blocks(sampling, tail, chunk, seen, blocks)
            seen += chunk.shape[1]
        np.testing.assert_allclose(blocks, whole, rtol=1e-12)
    # The statistic by its definition, straight from the stream.
    d0, d1 = x[:, 38:] - x[:, 1:-37], x[:, 38:] - x[:, :-38]
    q = 0.75 * d0**2 + 0.25 * d1**2
    assert whole[:, 1].sum() == pytest.approx(q[0].sum(), rel=1e-12)
    assert whole[:, 0].sum() == pytest.approx((q[0] - q[1]).sum(), rel=1e-9)


# -- coverage on a loop with a known answer ------------------------------------------------------

#: The synthetic loop: x+ = a x - g y + w, y = Q(x + v): the angle error x of a servo whose
#: sensor (noise v, quantizer step q) dominates its noise; closed, x is AR(1) with pole a - g.
A, G, SIGMA_W, SIGMA_V = 1.4, 0.5, 0.1, 1.0
POLE = A - G
WIDTH = math.ceil(3.0 / -math.log(POLE))  # three time constants, in ticks
WARMUP = 400  # POLE**800: the nonlinear loop's start is forgotten to 1e-37


def _interval_truth(noise_variance: float, lag: int, weight: float) -> float:
    """The AR(1) interval mean square: ``2 s2 (1 - pole^k)``, ``s2`` the stationary variance,
    interpolated between k = lag and lag + 1."""
    s2 = noise_variance / (1.0 - POLE**2)
    return 2.0 * s2 * ((1.0 - weight) * (1.0 - POLE**lag) + weight * (1.0 - POLE ** (lag + 1)))


def _loops(lanes: int, steps: int, step: float, rng) -> tuple[np.ndarray, np.ndarray]:
    """The quantized loop and its linearization on the same noise, ``lanes`` runs of
    ``steps`` ticks after the warm-up: the linear one from a stationary draw (exact from its
    first tick), the quantized one from the same state and warmed up. Without a quantizer
    (``step = 0``) the first is the second computed another way (a filter)."""
    innovation = SIGMA_W**2 + G**2 * SIGMA_V**2
    x0 = rng.normal(0.0, math.sqrt(innovation / (1.0 - POLE**2)), lanes)
    nonlinear, linear = np.empty((lanes, steps)), np.empty((lanes, steps))
    drives = [] if step == 0.0 else None
    x, z = x0.copy(), x0.copy()
    for k in range(WARMUP + steps):
        if k >= WARMUP:
            linear[:, k - WARMUP], nonlinear[:, k - WARMUP] = x, z
        w, v = rng.normal(0.0, SIGMA_W, lanes), rng.normal(0.0, SIGMA_V, lanes)
        x = A * x - G * (x + v) + w
        if drives is None:
            z = A * z - G * step * np.floor((z + v) / step + 0.5) + w
        else:
            drives.append(w - G * v)
    if drives is not None:  # x_0 = x0, x_k = pole x_(k-1) + drive_(k-1)
        inputs = np.column_stack([x0, np.array(drives[:-1]).T])
        nonlinear = lfilter([1.0], [1.0, -POLE], inputs, axis=1)[:, WARMUP:]
    return nonlinear, linear


def _point(nonlinear, linear, sampling: Sampling, precision: float, linear_ms: float, chunk: int = 997):
    """One point of two runs through the sweep's statistic: a pilot of four blocks per run,
    the length from :func:`run_blocks`, the estimate from :func:`cv_estimate` on the blocks
    after the pilot."""
    streams = [np.vstack([nonlinear[r], linear[r]]) for r in range(2)]

    def feed(stream, blocks_per_run):
        end = sampling.lag + 2 + sampling.last_sample(blocks_per_run)
        if end > stream.shape[1]:
            raise AssertionError(f"the run needs {end} ticks, the loops were simulated for {stream.shape[1]}")
        tail, blocks = np.zeros((2, 0)), np.zeros((0, 3))
        for start in range(0, end, chunk):
            part = stream[:, start : min(start + chunk, end)]
            tail, blocks = interval_blocks(sampling, tail, part, start, blocks)
        assert blocks.shape[0] == blocks_per_run
        return blocks

    pilot = np.array([feed(s, 4) for s in streams])
    blocks_per_run = run_blocks(pilot, linear_ms, precision, sampling)
    blocks = np.array([feed(s, blocks_per_run)[4:] for s in streams])
    return cv_estimate(linear_ms, blocks, sampling.group, sampling.block)


@pytest.mark.parametrize(
    ("steps", "blocks"),
    [
        pytest.param(2.4, 16, id="lag shorter than the correlation time"),
        pytest.param(60.5, 48, id="lag longer by less than a block: long batches"),
        pytest.param(200.5, 44, id="lag longer: windows"),
        pytest.param(6000.25, 48, id="lag longer than the statistics: one window"),
    ],
)
def test_interval_covers_a_quantizers_effect_at_its_nominal_rate(steps, blocks):
    """A quantizer of step q = 1.5 sigma_v in the sensor adds white noise of variance
    ``q^2 / 12`` (Widrow: the input's Gaussian noise is 2/3 of a step wide, so the error is
    uniform and uncorrelated with everything to exp(-2 pi^2 / 1.5^2) = 1.6e-4 of itself), which
    raises the interval mean square by 18% here. 300 seeded points (seed 2025) of two runs each,
    the length set by the pilot for a precision of 3% (``blocks`` simulated, enough for the
    longest): the 95% interval covers that truth in a fraction inside the binomial 99.9% range
    around 0.95 (0.91 to 0.98 for 300), and the mean estimate is the truth within 3.3 of its
    standard errors and the linear value outside 10."""
    lag, weight = math.floor(steps), steps - math.floor(steps)
    sampling, q = Sampling.of(lag, weight, WIDTH), 1.5 * SIGMA_V
    linear_ms = _interval_truth(SIGMA_W**2 + G**2 * SIGMA_V**2, lag, weight)
    truth = _interval_truth(SIGMA_W**2 + G**2 * (SIGMA_V**2 + q**2 / 12.0), lag, weight)
    rng = np.random.default_rng(2025)
    estimates = []
    for _ in range(6):  # 50 points at a time: bounded memory
        nonlinear, linear = _loops(100, lag + 2 + sampling.last_sample(blocks), q, rng)
        estimates += [
            _point(nonlinear[p : p + 2], linear[p : p + 2], sampling, 0.03, linear_ms) for p in range(0, 100, 2)
        ]
    points = len(estimates)
    covered = sum(abs(e.mean_square - truth) <= e.half_width for e in estimates)
    assert 0.91 <= covered / points <= 0.98, covered / points
    values = np.array([e.mean_square for e in estimates])
    error = values.std(ddof=1) / math.sqrt(points)
    assert abs(values.mean() - truth) <= 3.3 * error, (values.mean() / truth, error / truth)
    assert abs(values.mean() - linear_ms) > 10 * error


def test_a_linear_loop_gives_the_exact_value_to_rounding():
    """The same linear loop computed two ways (a filter, a loop): the differences are
    rounding, so the estimate is the exact mean square to 1e-12 with an interval of that size,
    and the variance ratio is huge."""
    rng = np.random.default_rng(7)
    lag, weight = 60, 0.5
    sampling = Sampling.of(lag, weight, WIDTH)
    linear_ms = _interval_truth(SIGMA_W**2 + G**2 * SIGMA_V**2, lag, weight)
    nonlinear, linear = _loops(2, lag + 2 + sampling.last_sample(40), 0.0, rng)
    assert np.abs(nonlinear - linear).max() < 1e-12 * np.abs(linear).max()
    estimate = _point(nonlinear, linear, sampling, 0.05, linear_ms)
    assert estimate.mean_square == pytest.approx(linear_ms, rel=1e-12)
    assert estimate.half_width < 1e-12 * linear_ms
    assert estimate.variance_ratio > 1e12
