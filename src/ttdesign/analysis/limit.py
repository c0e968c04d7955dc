"""The best any linear time-invariant loop can do: the lowest 1-deg interval rate stability
(Eq. 6 over theta0, Table 10) that any LTI controller reaches from the sensors it has.

At one axis and rate the plant (:class:`~ttdesign.analysis.closed_loop.OpenLoop`: the axis
with its controller taken out) is ``x+ = A x + b u + B_w w``, angle error ``e = c_e x``,
measured angle ``y = c_y x + d_w w``; ``w`` are the broadband noises of Eq. 7-9 that reach
the plant (sensor noise phi3, torque noise phi2) as unit white inputs scaled by their rms. The
controller is any causal LTI map from the measured angle to the torque command, with the
servo's one-period computation delay (``u_k`` from ``y_0 .. y_{k-1}``); the command it knows.
The statistic over ``N = k0 + f`` servo periods (``theta0 / rate``) is, by the interpolation of
:mod:`ttdesign.analysis.interval`, ``V = (1 - f) E|e_k - e_{k-k0}|^2 + f E|e_k - e_{k-k0-1}|^2``:
the variance of ``e`` weighted by ``Phi(w) = 2 - 2 (1 - f) cos(k0 w) - 2 f cos((k0 + 1) w)``.

The infimum over all such controllers (the derivation is in docs/model.md) splits ``e`` into
what no controller changes and what it sets freely. With the steady Kalman predictor of the
plant (Drake's ``DiscreteAlgebraicRiccatiEquation``, refined by Hewer's iteration; prior
covariance ``S``, gain ``L``, innovation variance ``r``, ``F = A - L c_y``), ``u`` first moves
``e`` ``h`` periods later (``c_e A^(h-1) b != 0``) and the controller may set any predicted
angle ``E[e_j | y up to j-h-1]``. So ``e_j = sum_i x_i nu_(j-i) + eps_j`` over the innovations
``nu`` with ``x_i`` free for lags ``i > h`` and fixed for ``i <= h`` (the part of the ``h``-step
prediction error the innovations explain; a finite head and a geometric tail ``x_(-m) = g
F'^m c_y' / r``), and ``eps`` the two-sided smoothing error of the angle, orthogonal to every
innovation (autocovariance ``c_e (I - S Omega) F^k S c_e'``, ``Omega = F' Omega F + c_y' c_y / r``).
With ``Phi = |W|^2`` and ``W`` its outer factor (a polynomial in ``z^-1``), the free lags cancel
what ``W`` does to them and::

    V_min = r || [W x]_(lags <= h) ||^2 + sum_k phi_k R_eps(k)

For ``N`` a whole number ``W = 1 - z^-N`` and everything is a matrix power: exact for any ``N``
(10^6 at 0.001 deg/s). For a fractional ``N`` with ``k0 <= EXACT_STEPS`` the outer factor of
``Phi`` is found from its roots (one per period: a fixed point per branch of
``lambda^-(k0+1)``, else the colleague matrix of ``Phi`` as a Chebyshev series; polished by
Newton), its coefficients by an FFT of its values summed in logarithms, and the infimum is
exact too; above, the value is ``(1 - f) V_min(k0) + f V_min(k0 + 1)``, a lower bound (the
minimum of a sum is at least the sum of the minima), 0.02-1.0 % (in ppm) below the exact
infimum on the default design wherever both were computed (k0 = 5-299; docs/model.md). The value is the
infimum, not a minimum: the loops that approach it have closed-loop poles approaching the
unit circle (a repetitive loop of period ``N``, the plant's sampling zero at -1).

It is exact when the plant's torque-to-angle transfer is minimum phase (zeros on or inside
the unit circle: the default design's only zero is the sampling zero at -1); otherwise it is
still a lower bound (:attr:`LimitPoint.exact` says which). The command noise phi1 reaches the
angle only through the controller, which may filter the command as it likes: its share of the
limit is zero. The harmonics (Eq. 8-10 and the unbalance) are sinusoids at known frequencies:
an internal model (a notch for a sensor harmonic, a resonator for a torque harmonic) removes
each at a cost that tends to zero, so they add nothing to the limit; only a sensor and a
torque harmonic at one frequency cannot be told apart from the angle alone
(:func:`harmonic_floor`, reported beside the limit, not in it: the design's feedforward gives
the controller the unbalance's phase).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from pydrake.math import DiscreteAlgebraicRiccatiEquation

from ttdesign.analysis.interval import unbalance_weights
from ttdesign.analysis.linearize import MarginalModeError, discrete_lyapunov, minimal_realization
from ttdesign.analysis.rate_stability import RateAnalyzer, check_rate, sweep_rates
from ttdesign.analysis.youla import KEPT, MarginLimit, margin_limits
from ttdesign.analysis.youla_program import BASIS_LEVELS
from ttdesign.design import Design
from ttdesign.design.paper import reference
from ttdesign.models.kinematics import AXIS_NAMES

__all__ = [
    "EXACT_STEPS",
    "AxisLimit",
    "factor_coefficients",
    "limit_study",
    "LimitError",
    "LimitPlant",
    "LimitPoint",
    "Predictor",
    "axis_limits",
    "harmonic_floor",
    "interval_limit",
    "limit_plant",
    "minimal_realization",
    "minimum_phase",
    "predictor",
    "weight_roots",
    "weighted_infimum",
]

#: Largest whole part k0 of a fractional interval for which the weight is factored exactly
#: (its roots by a companion matrix of size 2 k0 + 2).
EXACT_STEPS = 256
#: Hewer refinement steps after Drake's Riccati solution (each a Lyapunov equation).
REFINE_STEPS = 6
#: Largest relative error of the factored weight ``|W|^2`` against ``Phi`` accepted as exact.
FACTOR_TOLERANCE = 1e-9


class NoBroadbandNoise(Exception):
    """No broadband noise reaches the plant: the limit's broadband part is zero, exactly (any
    stabilizing loop reaches it), an answer rather than an error."""


class LimitError(RuntimeError):
    """The limit cannot be computed for this plant (a structure the formulas do not cover)."""


@dataclasses.dataclass(frozen=True)
class LimitPlant:
    """One axis's plant for the limit (SI): ``x+ = A x + b u + noise w``, angle ``c_e x``,
    measured angle ``c_y x + d_w w``, ``w`` unit white (the columns of ``noise`` are scaled by
    the sources' rms). ``computation_delay``: the controller's torque at tick k uses the
    measurements up to k-1 (the servo's), else up to k."""

    A: np.ndarray
    b: np.ndarray
    noise: np.ndarray
    c_e: np.ndarray
    c_y: np.ndarray
    d_w: np.ndarray
    period: float
    noise_names: tuple[str, ...] = ()
    computation_delay: bool = True

    @property
    def delay(self) -> int:
        """Periods from the torque command to its first effect on the angle (the relative degree)."""
        markov = []
        v = self.b.copy()
        for _ in range(self.A.shape[0] + 1):
            markov.append(float(self.c_e @ v))
            v = self.A @ v
        scale = max(abs(m) for m in markov)
        if scale == 0.0:
            raise LimitError("the torque command does not reach the angle")
        return next(k + 1 for k, m in enumerate(markov) if abs(m) > 1e-9 * scale)

    @property
    def lead(self) -> int:
        """Periods from the newest measurement the torque may use to the angle it first moves."""
        return self.delay - (0 if self.computation_delay else 1)


@dataclasses.dataclass(frozen=True)
class Predictor:
    """The steady one-step Kalman predictor of a :class:`LimitPlant` (SI): prior covariance
    ``covariance``, gain ``gain`` (``x+ = A x + b u + L (y - c_y x)``), innovation variance,
    ``closed = A - L c_y``, and the relative residual of the Riccati equation."""

    covariance: np.ndarray
    gain: np.ndarray
    innovation_variance: float
    closed: np.ndarray
    residual: float


@dataclasses.dataclass(frozen=True)
class LimitPoint:
    """The limit at one rate (SI inside; ``ppm`` properties): ``variance`` of the change of
    angle error over theta0 (rad^2), ``exact`` (the infimum itself, else a lower bound),
    ``method``, ``floor`` the variance the same-frequency harmonics add when the loop has only
    the angle to tell them apart (:func:`harmonic_floor`; rad^2)."""

    axis: int
    rate: float
    steps: float
    interval: float
    variance: float
    exact: bool
    method: str
    floor: float = 0.0

    @property
    def ppm(self) -> float:
        """The limit's rate stability over theta0 (ppm)."""
        return math.sqrt(max(self.variance, 0.0)) / self.interval * 1e6

    @property
    def with_floor_ppm(self) -> float:
        """The limit with the harmonic floor added (ppm): the best of a loop without a phase reference."""
        return math.sqrt(max(self.variance + self.floor, 0.0)) / self.interval * 1e6

    @property
    def axis_name(self) -> str:
        return AXIS_NAMES[self.axis]


# -- the plant ---------------------------------------------------------------------------------


def _noise_columns(analyzer: RateAnalyzer, axis: int, rate: float, inputs: Sequence[str]):
    """The broadband sources that reach the plant, grouped by the plant input they enter at
    (independent white noises at one input add in variance): names, input columns, rms."""
    groups: dict[int, list] = {}
    for s in analyzer.sources(axis, rate):
        if s.kind != "broadband" or s.rms == 0.0:
            continue
        if s.input == f"{AXIS_NAMES[axis]}_commanded_angle":
            continue  # the controller's own input: the limit's loop filters it out
        if s.input not in inputs:
            raise LimitError(f"broadband source {s.name} enters at {s.input}, not an input of the plant")
        groups.setdefault(inputs.index(s.input), []).append(s)
    names = tuple("+".join(s.name for s in g) for g in groups.values())
    rms = np.array([math.sqrt(sum(s.rms**2 for s in g)) for g in groups.values()])
    return names, list(groups), rms


def _open_plant(analyzer: RateAnalyzer, axis: int, rate: float):
    """The linearized plant of ``axis`` at ``rate`` with its controller taken out, and the
    indices of the axis's angle (output), measured angle (output) and torque command (input)."""
    plant = analyzer.open_loop(axis).plant_at(rate)
    name = AXIS_NAMES[axis]
    e = plant.output_index(f"state[{axis}]")
    y = plant.output_index(f"{name}_measured_angle")
    return plant, e, y, plant.input_index(f"{name}_torque_command")


def limit_plant(analyzer: RateAnalyzer, axis: int, rate: float, computation_delay: bool = True) -> LimitPlant:
    """The plant of ``axis`` at ``rate`` (rad/s) for the limit: the analysis Diagram linearized
    with the axis's controller taken out, minimal from the torque command and the broadband
    noises to the angle and the measured angle. Raises :class:`LimitError` when the drive's
    modelled torque (the controller's second input) carries noise, which the one-measurement
    formulas leave out; :class:`NoBroadbandNoise` when no broadband noise reaches it.

    Parameters
    ----------
    analyzer : RateAnalyzer
        The design's rate analyzer.
    axis : int
        Axis index (0 outer, 1 middle, 2 inner).
    rate : float
        Rate (rad/s).
    computation_delay : bool
        Give the controller the design's computation delay.

    Returns
    -------
    LimitPlant
        The plant.
    """
    check_rate(analyzer.design, rate)
    plant, e, y, u = _open_plant(analyzer, axis, rate)
    model = plant.output_index(f"{AXIS_NAMES[axis]}_modelled_torque")
    noise_names, columns, rms = _noise_columns(analyzer, axis, rate, plant.input_names)
    if not columns:
        raise NoBroadbandNoise(f"{AXIS_NAMES[axis]} axis")
    noise = plant.B[:, columns] * rms
    if np.abs(plant.D[e][columns]).max(initial=0.0) > 0.0 or plant.D[y, u] != 0.0:
        raise LimitError("the angle has a direct feedthrough the limit's plant form does not take")
    _check_modelled_torque(plant.A, plant.B[:, u], plant.B[:, columns], plant.C[model], plant.D[model][columns])
    a, bb, cc = minimal_realization(plant.A, np.column_stack([plant.B[:, u], noise]), plant.C[[e, y]])
    return LimitPlant(
        a, bb[:, 0], bb[:, 1:], cc[0], cc[1], plant.D[y][columns] * rms, plant.period, noise_names, computation_delay
    )


def _check_modelled_torque(a, b, noise, c, d) -> None:
    """The modelled torque must be a function of the torque command alone: its Markov
    parameters from each noise input (per unit of that input) negligible against those from
    the command (per N m)."""
    v_u, v_w = b.copy(), noise.copy()
    from_u, from_w = 0.0, float(np.abs(d).max(initial=0.0))
    for _ in range(a.shape[0] + 1):
        from_u = max(from_u, abs(float(c @ v_u)))
        from_w = max(from_w, float(np.abs(c @ v_w).max(initial=0.0)))
        v_u, v_w = a @ v_u, a @ v_w
    if from_w > 1e-9 * from_u:
        raise LimitError("the drive's modelled torque carries noise: the limit takes the angle as the only measurement")


# -- the Kalman predictor -------------------------------------------------------------------------


def _gramian_scale(a: np.ndarray, b: np.ndarray, c: np.ndarray, steps: int = 512) -> np.ndarray:
    """Diagonal state scaling that equalises the finite-horizon reachability (from ``b``) and
    observability (by ``c``) of each state: the Riccati equation solved in these coordinates
    has entries of one size (the plant's span twenty orders of magnitude)."""
    n = a.shape[0]
    reach, seen = np.zeros(n), np.zeros(n)
    x, y = b.copy(), c.copy()
    for _ in range(steps):
        reach += (x**2).sum(axis=1)
        seen += (y**2).sum(axis=0)
        x, y = a @ x, y @ a
    reach = np.maximum(reach, 1e-30 * reach.max())
    seen = np.maximum(seen, 1e-30 * seen.max())
    return (reach / seen) ** 0.25


def _riccati(a2: np.ndarray, c: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Drake's DARE for the filter (by duality), its failed preconditions as LimitError."""
    try:
        return DiscreteAlgebraicRiccatiEquation(a2.T, c[:, None], q2, np.array([[1.0]]))
    except (RuntimeError, SystemExit) as exc:  # pydrake reports a failed precondition as SystemExit
        raise LimitError(f"the Kalman predictor of the limit could not be designed: {exc}") from None


def predictor(plant: LimitPlant) -> Predictor:
    """The steady Kalman predictor of ``plant``: Drake's ``DiscreteAlgebraicRiccatiEquation``
    (the cross term of the sensor noise taken out, in balanced coordinates), refined by
    Hewer's iteration (the exact error covariance of the predictor with the last gain, a
    Lyapunov equation) until it no longer changes.

    Parameters
    ----------
    plant : LimitPlant
        The limit's plant.

    Returns
    -------
    Predictor
        The predictor.
    """
    r = float(plant.d_w @ plant.d_w)
    if not r > 0.0:
        raise LimitError("the measurement has no noise: the limit of a perfect sensor is not covered")
    s = _gramian_scale(plant.A, plant.noise, plant.c_y[None, :])
    a = plant.A * s[None, :] / s[:, None]
    bw = plant.noise / s[:, None]
    c = plant.c_y * s / math.sqrt(r)
    dw = plant.d_w / math.sqrt(r)
    cross = bw @ dw
    perp = bw - np.outer(cross, dw)  # the process noise the measurement noise does not share
    q2 = perp @ perp.T
    n = a.shape[0]
    # A floor far below roundoff of the balanced Q: Drake checks positivity by an LDL^T.
    sigma = _riccati(a - np.outer(cross, c), c, 0.5 * (q2 + q2.T) + 1e-13 * np.trace(q2) / n * np.eye(n))
    for _ in range(REFINE_STEPS):
        gain = (a @ sigma @ c + cross) / float(c @ sigma @ c + 1.0)
        m = bw - np.outer(gain, dw)
        new = discrete_lyapunov(a - np.outer(gain, c), m @ m.T)
        new = 0.5 * (new + new.T)
        change = np.abs(new - sigma).max() / np.abs(new).max()
        sigma = new
        if change < 1e-15:
            break
    rn = float(c @ sigma @ c + 1.0)
    gain = (a @ sigma @ c + cross) / rn
    residual = a @ sigma @ a.T + bw @ bw.T - rn * np.outer(gain, gain) - sigma
    cov = sigma * s[:, None] * s[None, :]
    gain_si = gain * s / math.sqrt(r)
    return Predictor(
        cov,
        gain_si,
        rn * r,
        plant.A - np.outer(gain_si, plant.c_y),
        float(np.abs(residual).max() / np.abs(sigma).max()),
    )


# -- the infimum for a factored weight -------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _Pieces:
    """What the infimum needs, whatever the weight: the fixed innovation weights of lags
    ``<= lead`` as ``x_(lead - m) = out M^m start`` (``M`` the head's shift register followed by
    ``F'``), their Gramian ``Lyap(M, start start')``, the innovation variance and the
    smoothing error's ``c_e (I - S Omega)`` and ``S c_e'``."""

    out: np.ndarray
    M: np.ndarray
    gram: np.ndarray
    innovation_variance: float
    smooth_left: np.ndarray
    smooth_right: np.ndarray
    closed: np.ndarray

    def smoothing_autocovariance(self, lag: int) -> float:
        """``R_eps(lag)`` of the two-sided smoothing error of the angle (rad^2)."""
        return float(self.smooth_left @ np.linalg.matrix_power(self.closed, lag) @ self.smooth_right)


def _pieces(plant: LimitPlant, pred: Predictor) -> _Pieces:
    """The fixed part of the angle error's innovation weights (docs/model.md, the limit)."""
    a, bw, ce, cy, dw = plant.A, plant.noise, plant.c_e, plant.c_y, plant.d_w
    h = plant.lead
    sig, f, rn = pred.covariance, pred.closed, pred.innovation_variance
    bl = bw - np.outer(pred.gain, dw)
    ft = f.T
    ce_a = [ce]  # c_e A^k, k = 0 .. h
    for _ in range(h):
        ce_a.append(ce_a[-1] @ a)
    ft_pow = [np.eye(a.shape[0])]
    for _ in range(h):
        ft_pow.append(ft_pow[-1] @ ft)
    head = []  # x_1 .. x_h: the prediction error's weight on the innovations of lags 1 .. h
    for i in range(1, h + 1):
        q = h - i
        g = ce_a[h] @ sig @ ft_pow[q] @ cy
        g += sum(ce_a[h - 1 - t] @ bw @ bl.T @ ft_pow[q - 1 - t] @ cy for t in range(q))
        g += ce_a[h - 1 - q] @ bw @ dw
        head.append(g / rn)
    tail = ce_a[h] @ sig @ ft_pow[h] + sum(ce_a[h - 1 - t] @ bw @ bl.T @ ft_pow[h - 1 - t] for t in range(h))
    n = a.shape[0]
    big = np.zeros((h + n, h + n))  # shift register of the head, then the geometric tail
    if h > 1:
        big[1:h, : h - 1] = np.eye(h - 1)
    if h:
        big[h:, h - 1] = cy / rn
    big[h:, h:] = ft
    start = np.zeros(h + n)
    if h:
        start[0] = 1.0
    else:
        start[h:] = cy / rn
    out = np.concatenate([np.array(head[::-1]), tail])
    omega = discrete_lyapunov(ft, np.outer(cy, cy) / rn)
    return _Pieces(
        out,
        big,
        discrete_lyapunov(big, np.outer(start, start)),
        rn,
        ce @ (np.eye(n) - sig @ omega),
        sig @ ce,
        f,
    )


def weighted_infimum(pieces: _Pieces, factor_at: np.ndarray, weight: dict[int, float]) -> float:
    """``r || [W x]_(lags <= lead) ||^2 + sum_k phi_k R_eps(k)`` (rad^2) for the weight
    ``Phi = |W|^2`` given as ``factor_at = W(M)`` (the outer factor evaluated at the pieces'
    matrix) and its autocorrelation coefficients ``weight = {k: phi_k}`` (``k >= 0``; ``phi_-k = phi_k``).

    Parameters
    ----------
    pieces : _Pieces
        The plant's predictor pieces.
    factor_at : np.ndarray
        W evaluated at the pieces' matrix.
    weight : dict[int, float]
        Autocorrelation coefficients phi_k of the weight, by k >= 0.

    Returns
    -------
    float
        The infimum (rad^2).
    """
    v = pieces.out @ factor_at
    controlled = pieces.innovation_variance * float(v @ pieces.gram @ v)
    smoothed = sum((1.0 if k == 0 else 2.0) * p * pieces.smoothing_autocovariance(k) for k, p in weight.items())
    return controlled + smoothed


# -- the interval weight and its outer factor -------------------------------------------------


def _weight_value(k0: int, f: float, omega: np.ndarray) -> np.ndarray:
    """``Phi(w) = 2 - 2 (1 - f) cos(k0 w) - 2 f cos((k0 + 1) w)``."""
    return 2.0 - 2.0 * (1.0 - f) * np.cos(k0 * omega) - 2.0 * f * np.cos((k0 + 1) * omega)


def _newton(lam: np.ndarray, n: int, f: float, steps: int = 8) -> np.ndarray:
    """Newton steps on ``lam^-2n`` times ``lam^n Phi``: ``alpha - 2 q + beta q^2`` with
    ``q = lam^-n`` (bounded outside the unit circle, where the roots sought are)."""
    for _ in range(steps):
        q = np.exp(-n * np.log(lam))
        beta = (1.0 - f) * lam + f
        value = (1.0 - f) / lam + f - 2.0 * q + beta * q * q
        slope = -(1.0 - f) / lam**2 + 2.0 * n * q / lam + (1.0 - f) * q * q - 2.0 * n * beta * q * q / lam
        lam = lam - value / slope
    return lam


def _branch_roots(k0: int, f: float, sweeps: int = 60) -> np.ndarray:
    """Starting values of the ``k0`` roots outside the unit circle: on the unit circle
    ``lam^(k0+1) Phi = 0`` reads ``beta q^2 - 2 q + alpha = 0`` with ``q = lam^-(k0+1)``; its
    root of ``|q| < 1`` is ``(1 - sqrt(1 - alpha beta)) / beta``, and ``lam = q^(-1/(k0+1))``
    on branch ``k`` of the root (``k = 1 .. k0``; branch 0 is the double root at 1). The fixed
    point iteration contracts by about ``1 / (k0+1)`` per sweep: O(k0) work, no companion matrix."""
    n = k0 + 1
    turn = np.exp(2j * math.pi * np.arange(1, n) / n)
    lam = turn * (1.0 + 1.0 / n)
    for _ in range(sweeps):
        alpha = (1.0 - f) / lam + f
        beta = (1.0 - f) * lam + f
        q = (1.0 - np.sqrt(1.0 - alpha * beta + 0j)) / beta
        q = np.where(np.abs(q) < 1.0, q, (1.0 + np.sqrt(1.0 - alpha * beta + 0j)) / beta)
        new = turn * np.exp(-np.log(q) / n)
        if np.max(np.abs(new - lam)) < 1e-15:
            return new
        lam = new
    return lam


def _colleague_roots(k0: int, f: float) -> np.ndarray:
    """The roots of ``lam^(k0+1) Phi`` outside the unit circle from ``Phi`` as a Chebyshev
    series in ``x = (lam + 1/lam) / 2`` (``2 - 2 (1 - f) T_k0(x) - 2 f T_(k0+1)(x)``: half the
    degree, and the colleague matrix of ``chebroots`` is well conditioned): its simple root
    ``x = 1`` (the double root ``lam = 1``) left out, each other ``x`` gives the root
    ``lam = x + sqrt(x^2 - 1)`` of modulus above 1."""
    series = np.zeros(k0 + 2)
    series[0], series[k0], series[k0 + 1] = 2.0, -2.0 * (1.0 - f), -2.0 * f
    x = np.polynomial.chebyshev.chebroots(series).astype(complex)
    x = np.delete(x, int(np.argmin(np.abs(x - 1.0))))
    lam = x + np.sqrt(x * x - 1.0)
    return np.where(np.abs(lam) >= 1.0, lam, 1.0 / lam)


def _factor_error(k0: int, f: float, roots: np.ndarray) -> tuple[float, float]:
    """``w0`` and the largest error of ``|W|^2`` against ``Phi`` on a check grid, relative to
    the largest ``Phi`` (infinite unless the roots are ``k0`` distinct ones outside the circle)."""
    omega = np.linspace(0.0, math.pi, 97)[1:]
    z = np.exp(-1j * omega)
    phi = _weight_value(k0, f, omega)
    log_w = np.log(1.0 - z) + np.sum(np.log(1.0 - z[:, None] / roots[None, :]), axis=1)
    best = int(np.argmax(phi))
    w0 = math.sqrt(phi[best]) / math.exp(log_w[best].real)
    error = float(np.max(np.abs(w0**2 * np.exp(2.0 * log_w.real) - phi)) / phi.max())
    distinct = np.unique(np.round(roots, 9)).size == roots.size
    if roots.size != k0 or np.any(np.abs(roots) <= 1.0) or not distinct:
        error = math.inf
    return w0, error


def weight_roots(k0: int, f: float) -> tuple[np.ndarray, float, float]:
    """The outer factor of the fractional interval weight ``Phi`` (0 < f < 1): it is
    ``W(lam) = w0 (1 - lam) prod_i (1 - lam / rho_i)`` (``lam = z^-1``) over the ``k0`` roots
    ``rho_i`` of the self-reciprocal polynomial ``lam^(k0+1) Phi`` outside the unit circle (its
    other roots are their mirrors ``1 / conj(rho)`` and a double root at 1). The roots come
    from :func:`_branch_roots` (O(k0)), else :func:`_colleague_roots`, polished by Newton.
    Returns the roots, ``w0`` and the largest error of ``|W|^2`` against ``Phi`` on a check
    grid relative to the largest ``Phi`` (infinite when the roots are not ``k0`` distinct
    ones outside the unit circle).

    Parameters
    ----------
    k0 : int
        Whole periods of the interval.
    f : float
        Fraction of one more period (0 < f < 1).

    Returns
    -------
    tuple[np.ndarray, float, float]
        The roots, w0 and the relative error.
    """
    roots = _newton(_branch_roots(k0, f), k0 + 1, f)
    w0, error = _factor_error(k0, f, roots)
    if error > FACTOR_TOLERANCE:
        roots = _newton(_colleague_roots(k0, f), k0 + 1, f)
        w0, error = _factor_error(k0, f, roots)
    return roots, w0, error


def factor_coefficients(roots: np.ndarray, w0: float) -> np.ndarray:
    """The coefficients ``w_0 .. w_(k0+1)`` of ``W(lam) = w0 (1 - lam) prod (1 - lam / rho)``:
    its values on a grid of the unit circle summed in logarithms (the partial products of
    hundreds of factors would overflow; ``|W| <= 2`` there) and an inverse FFT (exact for a
    polynomial of degree below the grid's size).

    Parameters
    ----------
    roots : np.ndarray
        The roots rho outside the unit circle.
    w0 : float
        The factor's gain.

    Returns
    -------
    np.ndarray
        The coefficients w_0 .. w_(k0+1).
    """
    degree = roots.size + 1
    size = 1 << (2 * degree + 1).bit_length()
    z = np.exp(-2j * math.pi * np.arange(size) / size)
    terms = np.log(1.0 - z[:, None] / roots[None, :])
    values = np.zeros(size, dtype=complex)
    nonzero = np.abs(1.0 - z) > 0.0
    values[nonzero] = w0 * np.exp(np.log(1.0 - z[nonzero]) + terms[nonzero].sum(axis=1))
    coefficients = np.fft.ifft(values)
    if np.abs(coefficients.imag).max() > 1e-9 or np.abs(coefficients[degree + 1 :]).max() > 1e-9:
        raise LimitError("the interval weight's outer factor is not a real polynomial to roundoff")
    return coefficients.real[: degree + 1]


def _factor_at(matrix: np.ndarray, coefficients: np.ndarray) -> np.ndarray:
    """``W(M) = sum_m w_m M^m`` by Horner's rule (``M`` is stable: every partial sum bounded)."""
    eye = np.eye(matrix.shape[0])
    out = coefficients[-1] * eye
    for c in coefficients[-2::-1]:
        out = out @ matrix + c * eye
    return out


def _integer_infimum(pieces: _Pieces, steps: int) -> float:
    """The infimum for a whole number of periods: ``W = 1 - z^-N``."""
    factor = np.eye(pieces.M.shape[0]) - np.linalg.matrix_power(pieces.M, steps)
    return weighted_infimum(pieces, factor, {0: 2.0, steps: -1.0})


def interval_limit(
    plant: LimitPlant, steps: float, pred: Predictor | None = None, exact_steps: int = EXACT_STEPS
) -> tuple[float, bool, str]:
    """The lowest variance (rad^2) of the change of angle error over ``steps`` servo periods
    that any LTI controller of ``plant`` reaches: ``(variance, exact, method)``. ``exact``:
    the infimum itself (a whole ``steps``, or a fractional one with ``k0 <= exact_steps`` whose
    weight factors to FACTOR_TOLERANCE, on a minimum-phase plant), else a lower bound.

    Parameters
    ----------
    plant : LimitPlant
        The limit's plant.
    steps : float
        Interval in servo periods.
    pred : Predictor | None
        Its Kalman predictor; None to compute it.
    exact_steps : int
        Largest ``k0`` for the exact fractional infimum.

    Returns
    -------
    tuple[float, bool, str]
        Variance (rad^2), whether it is exact, and the method in words.
    """
    pred = pred or predictor(plant)
    pieces = _pieces(plant, pred)
    k0 = math.floor(steps)
    f = steps - k0
    if k0 < 1:
        raise LimitError(f"the interval is {steps:.3g} servo periods: at least one is needed")
    phase = minimum_phase(plant)
    tag = "" if phase else "; the plant is not minimum phase: a lower bound"
    if f == 0.0:
        return _integer_infimum(pieces, k0), phase, "whole number of periods" + tag
    bound = (1.0 - f) * _integer_infimum(pieces, k0) + f * _integer_infimum(pieces, k0 + 1)
    if k0 <= exact_steps:
        roots, w0, error = weight_roots(k0, f)
        if error <= FACTOR_TOLERANCE:
            factor = _factor_at(pieces.M, factor_coefficients(roots, w0))
            weight = {0: 2.0, k0: -(1.0 - f), k0 + 1: -f}
            value = weighted_infimum(pieces, factor, weight)
            if _plausible(pieces, value, bound):
                return value, phase, "fractional, weight factored" + tag
    return bound, False, "fractional: (1 - f) V(k0) + f V(k0 + 1), a lower bound"


def _plausible(pieces: _Pieces, value: float, bound: float) -> bool:
    """Whether a factored infimum is inside what it must be: at least the interpolated bound,
    and its controlled part at most ``4 r ||x_fixed||^2`` (``|W| <= 2`` on the unit circle)
    above the smoothing part (roundoff allowed)."""
    fixed = pieces.innovation_variance * float(pieces.out @ pieces.gram @ pieces.out)
    return bound * (1.0 - 1e-9) <= value <= bound + 4.0 * fixed * (1.0 + 1e-9) and math.isfinite(value)


def minimum_phase(plant: LimitPlant, tol: float = 1e-6) -> bool:
    """Whether the torque-to-angle transfer has no zero outside the unit circle: with
    ``z^h`` taken off it is biproper, its zeros the eigenvalues of ``A - b c_e A^h / (c_e A^(h-1) b)``
    (``h`` its delay; the states it does not reach or see give zeros at their own poles, inside).

    Parameters
    ----------
    plant : LimitPlant
        The limit's plant.
    tol : float
        Tolerance on the zeros' magnitudes.

    Returns
    -------
    bool
        Whether it is minimum phase.
    """
    d = plant.delay
    top = plant.c_e @ np.linalg.matrix_power(plant.A, d)
    first = float(plant.c_e @ np.linalg.matrix_power(plant.A, d - 1) @ plant.b)
    zeros = np.linalg.eigvals(plant.A - np.outer(plant.b, top) / first)
    return bool(np.all(np.abs(zeros) <= 1.0 + tol))


# -- the harmonics ---------------------------------------------------------------------------------


def harmonic_floor(analyzer: RateAnalyzer, axis: int, rate: float) -> float:
    """What the harmonics add to the limit (rad^2) when the loop has only the measured angle:
    a sensor harmonic and a torque harmonic (or the unbalance residual) at one sampled
    frequency cannot be told apart, and the best loop trades them at that frequency:
    ``min_q sum_i p_i |g_i + q h_i|^2 = sum p |g|^2 - |sum p conj(h) g|^2 / sum p |h|^2`` over
    the sources of the frequency (``g``, ``h`` their open-loop angle and measured-angle
    responses, ``p = 1 - cos(order theta0)``, ``q`` the loop's value there). A harmonic alone
    at its frequency adds nothing (a notch or a resonator of the internal model removes it).

    Parameters
    ----------
    analyzer : RateAnalyzer
        The design's rate analyzer.
    axis : int
        Axis index (0 outer, 1 middle, 2 inner).
    rate : float
        Rate (rad/s).

    Returns
    -------
    float
        The added variance (rad^2).
    """
    design = analyzer.design
    theta0, period = design.rate_test.interval, design.simulation.servo_period
    plant, e, y, u = _open_plant(analyzer, axis, rate)
    inputs = plant.input_names
    unbalance = analyzer.model.unbalance
    groups: dict[float, list] = {}
    for s in analyzer.sources(axis, rate):
        factor = 1.0 - math.cos(s.order * theta0)
        if s.kind == "broadband" or factor == 0.0 or s.amplitude == 0.0:
            continue
        omega = abs(s.order * rate)
        if s.kind == "unbalance":
            gravity = plant.input_index(f"joint_torque[{axis}]")
            weights = unbalance_weights(omega, period, unbalance.fraction, unbalance.period, gravity, u, len(inputs))
        else:
            weights = np.zeros(len(inputs), dtype=complex)
            weights[inputs.index(s.input)] = 1.0
        response = plant.frequency_response(omega)[0]
        g, h = s.phasor * (response[e] @ weights), s.phasor * (response[y] @ weights)
        theta = math.fmod(omega * period, 2.0 * math.pi)
        if theta > math.pi:  # the same real sinusoid as at 2 pi - theta, the loop's value conjugate
            theta, g, h = 2.0 * math.pi - theta, np.conj(g), np.conj(h)
        control = abs(response[e, u]) > 1e-12 * max(abs(response[e]).max(), 1e-300)
        groups.setdefault(round(theta, 12), []).append((factor, g, h, control))
    return sum(_traded(members) for members in groups.values())


def _traded(members: list) -> float:
    """``min_q sum_i p_i |g_i + q h_i|^2`` for the sources of one frequency (rad^2). By
    Lagrange's identity it is ``sum_(i<j) |a_i b_j - a_j b_i|^2 / sum_i |b_i|^2`` with
    ``a = sqrt(p) g``, ``b = sqrt(p) h``: no difference of large numbers (at low rates the
    open-loop response to a torque is 1e14 times the sensor's)."""
    p = np.array([m[0] for m in members])
    a = np.sqrt(p) * np.array([m[1] for m in members])
    b = np.sqrt(p) * np.array([m[2] for m in members])
    if not all(m[3] for m in members):
        return float(np.sum(np.abs(a) ** 2))  # no control authority at this frequency: it passes as it is
    norm = float(np.sum(np.abs(b) ** 2))
    if len(members) < 2 or norm == 0.0:
        return 0.0
    cross = np.outer(a, b) - np.outer(b, a)
    return float(np.sum(np.abs(np.triu(cross, 1)) ** 2) / norm)


# -- the sweep ---------------------------------------------------------------------------------------


def axis_limits(
    analyzer: RateAnalyzer, axis: int, rates: Sequence[float], computation_delay: bool = True
) -> list[LimitPoint]:
    """The limit of ``axis`` at each of ``rates`` (rad/s), with the harmonic floor.

    Parameters
    ----------
    analyzer : RateAnalyzer
        The design's rate analyzer.
    axis : int
        Axis index (0 outer, 1 middle, 2 inner).
    rates : Sequence[float]
        Rates (rad/s).
    computation_delay : bool
        Give the limit's controller the design's computation delay.

    Returns
    -------
    list[LimitPoint]
        One point per rate.
    """
    theta0 = analyzer.design.rate_test.interval
    out = []
    for rate in rates:
        try:
            plant = limit_plant(analyzer, axis, float(rate), computation_delay)
        except NoBroadbandNoise:
            steps = theta0 / abs(float(rate)) / analyzer.design.simulation.servo_period
            variance, exact, method = 0.0, True, "no broadband noise"
        else:
            steps = theta0 / abs(float(rate)) / plant.period
            variance, exact, method = interval_limit(plant, steps)
        floor = harmonic_floor(analyzer, axis, float(rate))
        out.append(LimitPoint(axis, float(rate), steps, theta0, variance, exact, method, floor))
    return out


# -- the study: the limit beside the design's loop ------------------------------------------------

#: The verdicts of :attr:`AxisLimit.verdict`.
VERDICTS = ("meets", "loop problem", "hardware problem", "not established")


@dataclasses.dataclass(frozen=True)
class AxisLimit:
    """One axis over the sweep: the limit of any LTI loop (:class:`LimitPoint` per rate), the
    limit with margins (:class:`~ttdesign.analysis.youla.MarginLimit` per rate, the best loop
    that keeps the margins of ``[tuning]``; ``None`` when not computed), the design's loop
    (``tuned_ppm``: the design's loop as given, the closed form of
    :meth:`~ttdesign.analysis.rate_stability.RateAnalyzer.interval_ppms` with the design's
    gains, tuned only if the design file was; ``None`` where that loop is unstable) and the
    requirement ``goal_ppm`` (Table 10)."""

    axis: int
    points: tuple[LimitPoint, ...]
    tuned_ppm: tuple[float | None, ...]
    goal_ppm: float
    margins: tuple[MarginLimit, ...] | None = None

    @property
    def axis_name(self) -> str:
        return AXIS_NAMES[self.axis]

    @property
    def worst_limit(self) -> LimitPoint:
        """The sweep point where the limit is highest."""
        return max(self.points, key=lambda p: p.ppm)

    @property
    def worst_margins(self) -> MarginLimit | None:
        """The sweep point where the limit with margins is highest (None when not computed)."""
        return None if self.margins is None else max(self.margins, key=lambda m: m.ppm)

    @property
    def worst_tuned(self) -> int:
        """Index of the sweep point where the design's loop is worst (an unstable point first)."""
        values = [math.inf if t is None else t for t in self.tuned_ppm]
        return int(np.argmax(values))

    @property
    def verdict(self) -> str:
        """``meets`` (the design's loop meets the goal at every rate), ``hardware problem`` (the
        limit of any LTI loop, or the limit with margins where it is a converged optimum, is
        above the goal somewhere: no loop that keeps the margins meets it with these sensors
        and disturbances), ``loop problem`` (the design's loop fails, a better one with the
        margins meets the goal at every rate; without the limit with margins: the limit of any
        LTI loop does) or ``not established`` (the limit with margins is above the goal only
        where it is an upper bound: its basis not converged, or the design's loop kept)."""
        worst = self.tuned_ppm[self.worst_tuned]
        if worst is not None and worst <= self.goal_ppm:
            return "meets"
        if self.worst_limit.ppm > self.goal_ppm:
            return "hardware problem"
        if self.margins is None:
            return "loop problem"
        above = [m for m in self.margins if not (m.margins_met and m.ppm <= self.goal_ppm)]
        if not above:
            return "loop problem"
        proven = any(m.margins_met and m.converged for m in above)
        return "hardware problem" if proven else "not established"

    def summary(self) -> str:
        """The verdict in one line, with the numbers it rests on (ppm, deg/s).

        Returns
        -------
        str
            The line.
        """
        k = self.worst_tuned
        tuned, at = self.tuned_ppm[k], self.points[k]
        loop = "unstable" if tuned is None else f"{tuned:.4g} ppm"
        worst = self.worst_limit
        text = (
            f"{self.axis_name}: {self.verdict}: the design's loop is worst at {math.degrees(at.rate):.4g} deg/s"
            f" ({loop}; limit there {at.ppm:.4g} ppm); the limit of any LTI loop is at most"
            f" {worst.ppm:.4g} ppm (at {math.degrees(worst.rate):.4g} deg/s) against {self.goal_ppm:g} ppm"
        )
        if self.margins is None:
            return text + (
                " (the verdict from the limit of any LTI loop: the limit with margins, which decides it, was not"
                " computed here; ttdesign limit computes it)"
            )
        best = self.worst_margins
        settled = "converged" if best.converged else "not converged: an upper bound"
        if KEPT in best.status:
            settled = f"{KEPT}: an upper bound"
        text += (
            f"; the limit with margins (decides the verdict) is at most {best.ppm:.4g} ppm"
            f" (at {math.degrees(best.rate):.4g} deg/s, basis of {best.basis_size}, {settled})"
        )
        if best.plant_gains:
            shown = ", ".join(
                f"x{g:g} {'stable' if r < 1.0 else 'unstable'} ({p:.4g} ppm)" for g, r, p in best.plant_gains
            )
            text += f"; its loop there at plant gain {shown}"
        missing = [m for m in self.margins if not m.margins_met]
        if missing:
            text += f"; no loop that keeps the margins was found at {len(missing)} rate(s)"
        if self.verdict == "not established":
            text += (
                f"; not established: above {self.goal_ppm:g} ppm only where the limit with margins is an upper bound"
                " (a larger basis, or a loop the program did not find, may meet it)"
            )
        return text


def _tuned_ppms(analyzer: RateAnalyzer, axis: int, rates: Sequence[float]) -> tuple[float | None, ...]:
    """The design's loop at every rate (batched), one rate at a time only when one is unstable."""
    try:
        return tuple(float(v) for v in analyzer.interval_ppms(axis, rates))
    except MarginalModeError:
        pass
    out: list[float | None] = []
    for rate in rates:
        try:
            out.append(analyzer.interval_ppm(axis, float(rate)))
        except MarginalModeError:
            out.append(None)
    return tuple(out)


def limit_study(
    design: Design,
    axes: Sequence[int] = (0, 1, 2),
    rates: Sequence[float] | None = None,
    analyzer: RateAnalyzer | None = None,
    goal_ppm: float | None = None,
    margins: bool = False,
    workers: int = 1,
    levels: Sequence[int] = BASIS_LEVELS,
) -> list[AxisLimit]:
    """The limit of any LTI loop on each of ``axes`` at each of ``rates`` (rad/s; default the
    Fig. 6 sweep) beside the design's own loop, with a verdict per axis against ``goal_ppm``
    (default Table 10's 1 ppm). The design's loop gains are used as they are (no tuning); the
    limit's controller has the same computation delay as the design's (its torque command has
    no direct term from the measured angle). ``analyzer``: one already built for ``design``.
    ``margins``: the limit with margins too (:func:`ttdesign.analysis.youla.margin_limits` with
    the basis ``levels``, in ``workers`` processes), which then decides the verdict.

    Parameters
    ----------
    design : Design
        The design.
    axes : Sequence[int]
        Axis indices.
    rates : Sequence[float] | None
        Rates (rad/s); None for the Fig. 6 sweep.
    analyzer : RateAnalyzer | None
        One built for ``design``, or None to build one.
    goal_ppm : float | None
        Goal (ppm); None for 1 ppm.
    margins : bool
        Also the limit with margins.
    workers : int
        Local processes for the limit with margins.
    levels : Sequence[int]
        The basis levels the limit with margins tries.

    Returns
    -------
    list[AxisLimit]
        One limit per axis.
    """
    analyzer = analyzer or RateAnalyzer(design)
    rates = [float(r) for r in (sweep_rates(design) if rates is None else rates)]
    for rate in rates:
        check_rate(design, rate)
    goal = reference()["table10"]["rate_stability_ppm"] if goal_ppm is None else goal_ppm
    out = []
    for axis in axes:
        delay = bool(analyzer.controller(axis).D[0, 0] == 0.0)
        points = axis_limits(analyzer, axis, rates, computation_delay=delay)
        tuned = _tuned_ppms(analyzer, axis, rates)
        best = None
        if margins:
            best = tuple(margin_limits(design, axis, rates, levels, analyzer=analyzer, workers=workers))
        out.append(AxisLimit(axis, tuple(points), tuned, float(goal), best))
    return out
