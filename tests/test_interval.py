"""The batched interval statistic against a direct computation from the impulse response."""

from __future__ import annotations

import numpy as np
import pytest

from ttdesign.analysis.interval import IntervalProblem, interval_variance, lyapunov_stack, power_rows


def _random_loops(rng: np.random.Generator, count: int, n: int, inputs: int):
    a = rng.normal(size=(count, n, n))
    a *= (0.9 / np.abs(np.linalg.eigvals(a)).max(axis=1))[:, None, None]  # spectral radius 0.9
    b = rng.normal(size=(count, n, inputs))
    c = rng.normal(size=(count, n))
    d = rng.normal(size=(count, inputs))
    return a, b, c, d


def _direct_variance(a, b, c, d, rms, steps, weights, omega, factor, period, terms=4000):
    """``2 (R(0) - R(T))`` from the summed impulse response (R(k) = sum_j h_j h_j+k, linear
    between neighbouring samples) plus the harmonics' ``|H(e^jwT)|^2 factor`` from the
    frequency response summed as a series: no Lyapunov equation, no matrix power."""
    bn = b[:, :2] * rms
    dn = d[:2] * rms
    h = [dn]
    x = bn
    for _ in range(terms):
        h.append(c @ x)
        x = a @ x
    h = np.array(h)  # (terms + 1, nb)

    def r(k: int) -> float:
        return float(np.sum(h[: len(h) - k] * h[k:]))

    k0 = int(np.floor(steps))
    f = steps - k0
    value = 2.0 * (r(0) - ((1 - f) * r(k0) + f * r(k0 + 1)))
    for w, om, fac in zip(weights, omega, factor, strict=True):
        z = np.exp(1j * om * period)
        bh, dh = b @ w, d @ w
        response = dh + sum(c @ np.linalg.matrix_power(a, k) @ bh * z ** -(k + 1) for k in range(terms // 10))
        value += abs(response) ** 2 * fac
    return value


def test_lyapunov_stack_equals_the_series_and_flags_a_marginal_member():
    rng = np.random.default_rng(7)
    a, b, _, _ = _random_loops(rng, 3, 4, 2)
    q = b @ np.swapaxes(b, 1, 2)
    p = lyapunov_stack(a, q)
    for k in range(3):
        series = sum(np.linalg.matrix_power(a[k], j) @ q[k] @ np.linalg.matrix_power(a[k], j).T for j in range(600))
        np.testing.assert_allclose(p[k], series, rtol=1e-10, atol=1e-12)
    a[1] = np.eye(4)  # on the unit circle: no stationary covariance
    with pytest.raises(ValueError, match="did not converge"):
        lyapunov_stack(a, q)
    loose = lyapunov_stack(a, q, strict=False)
    assert np.isnan(loose[1]).all()
    np.testing.assert_allclose(loose[0], p[0], rtol=1e-12)


def test_power_rows_equal_matrix_powers():
    rng = np.random.default_rng(3)
    a, _, c, _ = _random_loops(rng, 4, 3, 1)
    exponents = np.array([0, 1, 5, 37])
    u, _ = power_rows(c, a, exponents)
    for k, m in enumerate(exponents):
        np.testing.assert_allclose(u[k], c[k] @ np.linalg.matrix_power(a[k], int(m)), rtol=1e-12, atol=1e-14)


def test_interval_variance_equals_the_direct_sum():
    rng = np.random.default_rng(11)
    count, n, inputs = 3, 4, 3
    a, b, c, d = _random_loops(rng, count, n, inputs)
    period = 1e-3
    steps = np.array([0.4, 3.0, 17.6])  # k0 = 0, a whole number, a fraction
    rms = rng.uniform(0.5, 2.0, size=(count, 2))
    weights = np.zeros((count, 1, inputs), dtype=complex)
    weights[:, 0, 2] = np.exp(1j * rng.uniform(0, 2 * np.pi, size=count))
    omega = rng.uniform(10.0, 900.0, size=(count, 1))
    factor = rng.uniform(0.1, 2.0, size=(count, 1))
    problem = IntervalProblem(np.ones(count), (0, 1), rms, weights, omega, factor, steps, period, 1.0)
    result = interval_variance(a, b, c, d, problem)
    for k in range(count):
        expected = _direct_variance(a[k], b[k], c[k], d[k], rms[k], steps[k], weights[k], omega[k], factor[k], period)
        assert result.variance[k] == pytest.approx(expected, rel=1e-9)
    assert (result.radius < 1).all()


def test_an_unstable_member_gives_nan_and_its_radius():
    rng = np.random.default_rng(5)
    a, b, c, d = _random_loops(rng, 2, 3, 2)
    a[0] *= 1.2 / 0.9  # radius 1.2
    problem = IntervalProblem(
        np.ones(2),
        (0, 1),
        np.ones((2, 2)),
        np.zeros((2, 0, 2), complex),
        np.zeros((2, 0)),
        np.zeros((2, 0)),
        np.array([2.5, 2.5]),
        1e-3,
        1.0,
    )
    result = interval_variance(a, b, c, d, problem)
    assert np.isnan(result.variance).all()
    assert result.radius[0] == pytest.approx(1.2)


def test_an_adjoint_sum_that_overflows_gives_no_value_not_an_error():
    """A loop whose forward sum converges but whose adjoint overflows (a transient growth of
    1e160 with a tiny noise: the variance is finite, its gradient is not) is no usable point:
    NaN, which the sweep turns into MarginalModeError (the tuner's unstable candidate), as the
    forward sum's overflow is; before, the adjoint raised ValueError out of SNOPT's callback
    and stopped the synthesis."""
    growth = 1e160
    a = np.array([[[0.9, growth], [0.0, 0.9]]])
    b = np.array([[[0.0], [1e-200]]])
    c, d = np.array([[1.0, 0.0]]), np.zeros((1, 1))
    none = np.zeros((1, 0))
    problem = IntervalProblem(
        np.array([0.1]), (0,), np.ones((1, 1)), np.zeros((1, 0, 1), complex), none, none, np.array([5.0]), 1e-3, 0.01
    )
    assert np.isfinite(interval_variance(a, b, c, d, problem).variance).all()
    result = interval_variance(a, b, c, d, problem, gradient=True)
    assert np.isnan(result.variance).all() and result.grad_a is None
