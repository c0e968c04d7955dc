"""The 1-deg interval rate stability of a set of closed loops, batched over the sweep's rates,
with its exact gradient (reverse mode) with respect to the loops' matrices.

For one axis at rate ``w`` the closed loop ``x+ = A x + B u``, angle ``= c x + d u`` (SI) is
driven by the broadband noises of Eq. 7-9 (white, rms ``phi``, at three of its inputs) and by
harmonics (Eq. 8-10, the gravity unbalance). The variance of the angle error's change over
the interval ``T = theta0 / w`` (``k0 + f`` servo periods) is::

    V = 2 (R(0) - R(T)) + sum_h |c (z_h I - A)^-1 b_h + d_h|^2 (1 - cos(order_h theta0))

with ``P = A P A' + B_n B_n'`` (stationary covariance), ``R(0) = c P c' + d_n d_n'``,
``R(k) = c A^(k-1) (A P c' + B_n d_n')`` interpolated linearly between ``k0`` and ``k0 + 1``
(zero once ``rho(A)^k0 < 1e-18``), ``z_h = exp(j w_h T_s)``, ``b_h``, ``d_h`` the harmonic's
complex combination of inputs (its phasor folded in). The rate stability is
``sqrt(V) / theta0`` (ppm x 1e6): the same numbers as
:meth:`ttdesign.analysis.rate_stability.RateAnalyzer.interval_ppm`, one rate at a time there.

The gradient of ``V`` with respect to ``A``, ``B``, ``c``, ``d`` is propagated backwards
through every step: the Lyapunov equation by its adjoint ``S = A' S A + P_bar`` (one more
equation per rate), the matrix power by the reverse of its binary exponentiation, and the
frequency responses by their left solves; contracted with the derivatives of the loop's
matrices it gives the derivative of the rate stability with respect to any loop parameter.
"""

from __future__ import annotations

import dataclasses
import math
from typing import cast

import numpy as np

from ttdesign.design import units

__all__ = [
    "IntervalProblem",
    "IntervalResult",
    "interval_variance",
    "lyapunov_stack",
    "power_rows",
    "power_rows_reverse",
]

#: Where the lag correlation is taken as decayed (as :func:`rate_stability._interpolated_r`).
DECAYED = 1e-18
#: A loop with a mode this close to the unit circle has no stationary statistic.
UNSTABLE_MARGIN = 1e-9


@dataclasses.dataclass(frozen=True)
class IntervalProblem:
    """What the statistic needs at each of ``R`` rates besides the loop (SI): the broadband
    inputs (columns of the loop's B and D, rms per rate), the harmonics as complex weights
    ``W`` over the loop's inputs (phasor folded in: ``b_h = B W_h``), their angular frequency
    and their interval factor ``1 - cos(order theta0)`` (0 pads a rate with fewer harmonics),
    the interval in servo periods and theta0 (rad)."""

    rates: np.ndarray  #: (R,) rad/s
    broadband_columns: tuple[int, ...]  #: loop inputs carrying the broadband noises
    broadband_rms: np.ndarray  #: (R, nb)
    harmonic_weights: np.ndarray  #: (R, H, inputs) complex
    harmonic_omega: np.ndarray  #: (R, H) rad/s
    harmonic_factor: np.ndarray  #: (R, H)
    steps: np.ndarray  #: (R,) interval in servo periods
    period: float
    interval: float  #: theta0, rad


@dataclasses.dataclass
class IntervalResult:
    """Variance of the interval statistic per rate (rad^2) and, when asked, its gradient with
    respect to the loop matrices (``A``, ``B``, the angle row of ``C`` and of ``D``)."""

    variance: np.ndarray  #: (R,)
    radius: np.ndarray  #: (R,) spectral radius of each loop (>= 1: unstable)
    grad_a: np.ndarray | None = None  #: (R, n, n)
    grad_b: np.ndarray | None = None  #: (R, n, inputs)
    grad_c: np.ndarray | None = None  #: (R, n)
    grad_d: np.ndarray | None = None  #: (R, inputs)

    def ppm(self, interval: float) -> np.ndarray:
        """Rate stability over the interval (ppm)."""
        return units.ppm(np.sqrt(np.maximum(self.variance, 0.0)) / interval)


def lyapunov_stack(a: np.ndarray, q: np.ndarray, max_doublings: int = 64, strict: bool = True) -> np.ndarray:
    """``P = sum_k A^k Q A^k'`` for a stack of stable ``A`` (Smith doubling, as
    :func:`ttdesign.analysis.linearize.discrete_lyapunov`, every matrix of the stack at once;
    ``Q`` need not be symmetric: with ``A'`` it solves the adjoint equation).

    Parameters
    ----------
    a : numpy.ndarray
        The stack of state matrices (R, n, n).
    q : numpy.ndarray
        The stack of input terms (R, n, n).
    max_doublings : int, optional
        At most this many doublings.
    strict : bool, optional
        Raise for a member whose sum does not converge (a mode on the unit circle, or a
        transient growth past the range of a float); with ``False`` it comes back as NaN.

    Returns
    -------
    numpy.ndarray
        P (R, n, n).
    """
    p = np.array(q, dtype=float)
    power = np.array(a, dtype=float)
    scale = np.maximum(np.abs(p).max(axis=(1, 2)), 1e-300)
    with np.errstate(over="ignore", invalid="ignore"):
        for _ in range(max_doublings):
            term = power @ p @ np.swapaxes(power, 1, 2)
            p = p + term
            power = power @ power
            bad = ~np.isfinite(p).all(axis=(1, 2))
            small = (np.abs(term).max(axis=(1, 2)) <= 1e-17 * scale) & (np.abs(power).max(axis=(1, 2)) < 1e-8)
            if (small | bad).all():
                break
            scale = np.maximum(np.abs(p).max(axis=(1, 2)), scale)
        else:
            bad = ~small
    if bad.any():
        if strict:
            raise ValueError("discrete Lyapunov sum did not converge: a mode is on or too near the unit circle")
        p[bad] = np.nan
    return p


def power_rows(c: np.ndarray, a: np.ndarray, exponents: np.ndarray) -> tuple[np.ndarray, list]:
    """``u = c A^m`` per member of the stack ``a`` for exponents ``m`` (binary exponentiation: at
    level j the square ``A^(2^j)`` of only the members whose exponent still has bits, multiplied
    in where bit j is set).

    Parameters
    ----------
    c : numpy.ndarray
        The rows (R, n).
    a : numpy.ndarray
        The stack (R, n, n).
    exponents : numpy.ndarray
        The exponent of each member (R,), integers >= 0.

    Returns
    -------
    u : numpy.ndarray
        ``c A^m`` (R, n).
    levels : list
        What :func:`power_rows_reverse` needs.
    """
    u = np.array(c, dtype=float)
    levels = []
    idx = np.flatnonzero(exponents > 0)
    sq = a[idx]
    j = 0
    while idx.size:
        bit = ((exponents[idx] >> j) & 1).astype(bool)
        sel = idx[bit]
        u_prev = u[sel].copy()
        if sel.size:
            u[sel] = np.einsum("ri,rij->rj", u_prev, sq[bit])
        j += 1
        keep = (exponents[idx] >> j) > 0
        levels.append((idx, sq, bit, u_prev, keep))
        idx = idx[keep]
        sq = sq[keep] @ sq[keep]
    return u, levels


def power_rows_reverse(u_bar: np.ndarray, levels: list, shape: tuple) -> tuple[np.ndarray, np.ndarray]:
    """The reverse of :func:`power_rows`: the gradients with respect to ``c`` and to the stack ``a``.

    Parameters
    ----------
    u_bar : numpy.ndarray
        The gradient with respect to the result u (R, n).
    levels : list
        :func:`power_rows`'s levels.
    shape : tuple
        The shape of the stack ``a``.

    Returns
    -------
    c_bar : numpy.ndarray
        The gradient with respect to ``c`` (R, n).
    a_bar : numpy.ndarray
        The gradient with respect to ``a`` (``shape``).
    """
    u_bar = np.array(u_bar, dtype=float)
    a_bar = np.zeros(shape)
    later = None  # the gradient of the next level's squares, sq[keep] @ sq[keep]
    for idx, sq, bit, u_prev, keep in reversed(levels):
        g = np.zeros_like(sq)
        if later is not None:
            s = np.swapaxes(sq[keep], 1, 2)
            g[keep] += later @ s + s @ later
        sel = idx[bit]
        if sel.size:
            g[bit] += np.einsum("ri,rj->rij", u_prev, u_bar[sel])
            u_bar[sel] = np.einsum("rj,rij->ri", u_bar[sel], sq[bit])
        later = g
    if levels:
        a_bar[levels[0][0]] = later
    return u_bar, a_bar


def _broadband(a, b, c, d, problem: IntervalProblem, gradient: bool):
    """``2 (R(0) - R(T))`` of the broadband noises per rate, and its gradient."""
    cols = list(problem.broadband_columns)
    rms = problem.broadband_rms
    bn = b[:, :, cols] * rms[:, None, :]  # (R, n, nb)
    dn = d[:, cols] * rms  # (R, nb)
    radius = np.abs(np.linalg.eigvals(a)).max(axis=1)
    if (radius >= 1.0 - UNSTABLE_MARGIN).any():  # no stationary variance: the caller says which
        return np.full(a.shape[0], np.nan), radius, None
    p = lyapunov_stack(a, bn @ np.swapaxes(bn, 1, 2), strict=False)
    if not np.isfinite(p).all():  # transient growth past a float's range: no usable variance
        return np.full(a.shape[0], np.nan), radius, None
    pc = np.einsum("rij,rj->ri", p, c)
    r0 = np.einsum("ri,ri->r", c, pc) + np.einsum("ri,ri->r", dn, dn)
    k0 = np.floor(problem.steps).astype(np.int64)
    frac = problem.steps - k0
    live = radius ** np.maximum(k0, 1) >= DECAYED
    v = np.einsum("rij,rj->ri", a, pc) + np.einsum("rij,rj->ri", bn, dn)  # A P c' + B_n d_n'
    av = np.einsum("rij,rj->ri", a, v)
    q = (1.0 - frac)[:, None] * v + frac[:, None] * av
    # R(k0) = c A^(k0-1) v, R(k0 + 1) = c A^(k0-1) A v; k0 = 0 takes R(0) in place of R(k0).
    m = np.maximum(k0 - 1, 0)
    u, trail = power_rows(c, a, np.where(live, m, 0))
    zero = k0 == 0
    rt_pos = np.einsum("ri,ri->r", u, q)
    rt_zero = (1.0 - frac) * r0 + frac * np.einsum("ri,ri->r", c, v)
    rt = np.where(live, np.where(zero, rt_zero, rt_pos), 0.0)
    value = 2.0 * (r0 - rt)
    if not gradient:
        return value, radius, None
    return value, radius, _broadband_gradient(a, b, c, d, problem, p, pc, v, u, q, trail, live, zero, frac)


def _broadband_gradient(a, b, c, d, problem, p, pc, v, u, q, trail, live, zero, frac):
    """Reverse pass of :func:`_broadband` (see the module's formulas)."""
    cols = list(problem.broadband_columns)
    rms = problem.broadband_rms
    bn = b[:, :, cols] * rms[:, None, :]
    dn = d[:, cols] * rms
    at = np.swapaxes(a, 1, 2)
    pos = (live & ~zero).astype(float)
    zer = (live & zero).astype(float)
    # value = 2 R0 - 2 RT; RT = u . q (k0 > 0) or (1 - f) R0 + f c . v (k0 = 0).
    w_r0 = 2.0 - 2.0 * (1.0 - frac) * zer  # weight of R0
    g_a = np.zeros_like(a)
    g_c = 2.0 * w_r0[:, None] * pc  # R0 = c P c': 2 P c
    g_dn = 2.0 * w_r0[:, None] * dn
    p_bar = w_r0[:, None, None] * np.einsum("ri,rj->rij", c, c)
    # k0 > 0: -2 u . q, q = ((1 - f) I + f A) v, u = c A^m
    q_bar = -2.0 * pos[:, None] * u
    u_bar = -2.0 * pos[:, None] * q
    v_bar = (1.0 - frac)[:, None] * q_bar + frac[:, None] * np.einsum("ri,rij->rj", q_bar, a)
    g_a += frac[:, None, None] * np.einsum("ri,rj->rij", q_bar, v)
    # k0 = 0: -2 f c . v
    v_bar += (-2.0 * frac * zer)[:, None] * c
    g_c += (-2.0 * frac * zer)[:, None] * v
    # v = A P c' + B_n d_n'
    g_a += np.einsum("ri,rj->rij", v_bar, pc)
    av_bar = np.einsum("rji,rj->ri", a, v_bar)  # A' v_bar
    p_bar += np.einsum("ri,rj->rij", av_bar, c)
    g_c += np.einsum("rij,ri->rj", p, av_bar)
    g_bn = np.einsum("ri,rj->rij", v_bar, dn)
    g_dn += np.einsum("ri,rij->rj", v_bar, bn)
    c_from_u, g_a_power = power_rows_reverse(u_bar, trail, a.shape)
    g_c += c_from_u
    g_a += g_a_power
    # P = A P A' + B_n B_n': adjoint S = A' S A + P_bar
    s = lyapunov_stack(at, p_bar)
    sym = s + np.swapaxes(s, 1, 2)
    g_a += sym @ a @ p
    g_bn += sym @ bn
    g_b = np.zeros_like(b)
    g_b[:, :, cols] = g_bn * rms[:, None, :]
    g_d = np.zeros_like(d)
    g_d[:, cols] = g_dn * rms
    return g_a, g_b, g_c, g_d


def _harmonics(a, b, c, d, problem: IntervalProblem, gradient: bool):
    """``sum_h |c (z_h I - A)^-1 b_h + d_h|^2 (1 - cos(order_h theta0))`` per rate."""
    w = problem.harmonic_weights  # (R, H, m)
    if w.shape[1] == 0:
        return np.zeros(a.shape[0]), None
    n = a.shape[1]
    z = np.exp(1j * problem.harmonic_omega * problem.period)  # (R, H)
    resolvent = z[:, :, None, None] * np.eye(n) - a[:, None, :, :]  # (R, H, n, n)
    b_h = np.einsum("rim,rhm->rhi", b, w)  # (R, H, n)
    d_h = np.einsum("rm,rhm->rh", d, w)
    y = np.linalg.solve(resolvent, b_h[..., None])[..., 0]
    h = np.einsum("ri,rhi->rh", c, y) + d_h
    factor = problem.harmonic_factor
    value = (np.abs(h) ** 2 * factor).sum(axis=1)
    if not gradient:
        return value, None
    gamma = 2.0 * factor * np.conj(h)  # d value = Re(gamma dH)
    xi = np.linalg.solve(np.swapaxes(resolvent, 2, 3), np.broadcast_to(c[:, None, :, None], (*z.shape, n, 1)))[
        ..., 0
    ]  # rows c (zI - A)^-1
    g_a = np.real(np.einsum("rh,rhi,rhj->rij", gamma, xi, y))
    g_c = np.real(np.einsum("rh,rhi->ri", gamma, y))
    g_b = np.real(np.einsum("rh,rhi,rhm->rim", gamma, xi, w))
    g_d = np.real(np.einsum("rh,rhm->rm", gamma, w))
    return value, (g_a, g_b, g_c, g_d)


def interval_variance(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, problem: IntervalProblem, gradient: bool = False
) -> IntervalResult:
    """The interval statistic's variance at every rate for stacked closed loops: the variance of
    ``e(t + T) - e(t)``, ``T = theta0 / rate``, of the angle error (rate stability over an
    interval: ``sqrt(2 (R(0) - R(T))) / theta0``, Eq. 5-9's sources), with its gradient.

    Parameters
    ----------
    a : numpy.ndarray
        The loops' state matrices (R, n, n).
    b : numpy.ndarray
        Their input matrices (R, n, inputs).
    c : numpy.ndarray
        Their angle rows (R, n).
    d : numpy.ndarray
        Their angle feedthrough (R, inputs).
    problem : IntervalProblem
        The sources and intervals per rate.
    gradient : bool, optional
        Also the gradient with respect to ``a``, ``b``, ``c`` and ``d``.

    Returns
    -------
    IntervalResult
        The variances (rad^2) per rate, each loop's spectral radius and, with ``gradient``, the
        gradients. If any loop is unstable (a mode within ``UNSTABLE_MARGIN`` of the unit circle)
        the variances are NaN and ``radius`` says which.
    """
    v_bb, radius, g_bb = _broadband(a, b, c, d, problem, gradient)
    if not np.isfinite(v_bb).all():
        return IntervalResult(v_bb, radius)
    v_h, g_h = _harmonics(a, b, c, d, problem, gradient)
    out = IntervalResult(v_bb + v_h, radius)
    if gradient:
        parts = [g for g in (g_bb, g_h) if g is not None]
        out.grad_a, out.grad_b, out.grad_c, out.grad_d = (cast(np.ndarray, sum(g[i] for g in parts)) for i in range(4))
    return out


def unbalance_weights(
    omega: float, period: float, fraction: float, hold: float, gravity: int, feedforward: int, inputs: int
) -> np.ndarray:
    """The loop-input weights of gravity less its feedforward at ``omega`` (rad/s): gravity at
    input ``gravity`` half a period early (the plant's midpoint step), the feedforward at input
    ``feedforward``, ``fraction`` of it sampled every ``hold`` s and held (``sinc``), visible one
    tick after its sample (as :meth:`RateAnalyzer.unbalance_response`)."""
    x = omega * hold / 2.0
    sinc = math.sin(x) / x if x > 0 else 1.0
    steps = hold / period
    w = np.zeros(inputs, dtype=complex)
    w[gravity] = np.exp(1j * omega * period / 2)
    w[feedforward] = -fraction * sinc * np.exp(-1j * omega * (steps + 1) / 2 * period)
    return w
