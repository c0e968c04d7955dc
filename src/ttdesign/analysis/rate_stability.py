"""Rate stability of one axis (Eq. 5-9, Fig. 5-6, Tables 2 and 4): the closed form.

At an operating point (one axis at a steady rate, the others holding the rate-test attitude)
the Diagram is linear in its disturbances. Every source of Eq. 7-9 (and the gravity unbalance
the feedforward leaves) enters at an exported input of the analysis Diagram:

- broadband noises (phi1 command, phi2 torque, phi3 sensor): white, sampled and held at the
  servo period; stationary covariance from a discrete Lyapunov equation of the exact linear
  model (:mod:`ttdesign.analysis.linearize`), autocorrelation ``R(k T) = C A^k P C^T + ...``;
- harmonics (torque ripple B at m cycles/rev, the sensor's Eq. 9/10 harmonics, the unbalance
  residual at one cycle/rev): sinusoids at ``order * rate``; their response is the loop's
  discrete frequency response at that frequency (above Nyquist it aliases, as sampling does).

Contributions are reported per source (variances add: the sources are independent). Metrics:

- instantaneous rate stability (Eq. 5): rms of (rate - commanded) / commanded;
- position jitter: rms of the angle error;
- average rate stability over theta0 (Eq. 6): jitter / theta0;
- interval rate stability: the rms error of the mean rate over theta0,
  ``sqrt(2 (R(0) - R(T))) / theta0`` with ``T = theta0 / rate`` and R the angle error's
  autocorrelation (the 360-, 720- and 1440-speed harmonics cancel exactly over 1 deg).

The same metrics by simulation of the nonlinear Diagram: :mod:`ttdesign.analysis.rate_simulation`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from ttdesign.analysis.closed_loop import (
    Controller,
    OpenLoop,
    check_stable,
    close_loop,
    close_loops,
    closed_loop_names,
    controller_matrices,
    with_filter,
)
from ttdesign.analysis.interval import (
    UNSTABLE_MARGIN,
    IntervalProblem,
    IntervalResult,
    interval_variance,
    unbalance_weights,
)
from ttdesign.analysis.linearize import LinearModel, MarginalModeError, discrete_lyapunov
from ttdesign.design import Design, units
from ttdesign.models.diagram import analysis_input, steady_joint_friction
from ttdesign.models.kinematics import AXIS_NAMES
from ttdesign.models.params import TableModel, retuned_model, table_model, unbalance_phasor
from ttdesign.models.systems.disturbance import Disturbance
from ttdesign.models.systems.servo import command_disturbances
from ttdesign.models.variants import SensorKind, kinds

__all__ = [
    "Source",
    "Contribution",
    "RateResult",
    "RateAnalyzer",
    "eq6_average_ppm",
    "check_rate",
    "broadband_only",
    "check_servo_stable",
    "SOURCE_KEYS",
    "sources_only",
    "without_ring_friction",
    "broadband_interval_variance",
    "sweep_rates",
    "result_summary",
]

BROADBAND_INPUTS = {"phi1": "commanded_angle", "phi2": "torque_noise", "phi3": "sensor_noise"}


def check_rate(design: Design, rate: float) -> None:
    """Raise ValueError unless ``rate_min <= |rate| <= rate_max`` (rad/s, either sign).

    Parameters
    ----------
    design : Design
        The design.
    rate : float
        Rate (rad/s).
    """
    lo, hi = design.rate_test.rate_min, design.rate_test.rate_max
    if not (lo <= abs(rate) <= hi) or not math.isfinite(rate):
        raise ValueError(
            f"rate {math.degrees(rate):g} deg/s is outside the range +-{math.degrees(lo):g} to"
            f" {math.degrees(hi):g} deg/s (rate_test.rate_min_dps, rate_test.rate_max_dps)"
        )


def eq6_average_ppm(jitter: float, interval: float) -> float:
    """Eq. 6: average rate stability = position jitter / observation interval (ppm).

    Parameters
    ----------
    jitter : float
        Position jitter (rad).
    interval : float
        Interval (rad).

    Returns
    -------
    float
        Average rate stability (ppm).
    """
    return units.ppm(jitter / interval)


@dataclasses.dataclass(frozen=True)
class Source(Disturbance):
    """A component's disturbance (:class:`~ttdesign.models.systems.disturbance.Disturbance`)
    at the exported input ``input`` of the analysis Diagram where it enters (e.g.
    ``"inner_sensor_noise"``); ``kind`` ``"unbalance"`` for the gravity torque the feedforward
    leaves (SI)."""

    input: str = ""


def _source(d: Disturbance, input_name: str) -> Source:
    """A component's disturbance record at the analysis input ``input_name`` where it enters."""
    return Source(d.name, d.kind, d.port, d.rms, d.order, d.phasor, d.description, input_name)


@dataclasses.dataclass(frozen=True)
class Contribution:
    """What one source does at the operating point (SI; variances)."""

    source: Source
    position_variance: float
    rate_variance: float
    interval_variance: float  #: variance of e(t + T) - e(t), T = theta0 / rate
    frequency: float = 0.0  #: physical frequency, Hz (harmonics)
    aliased_frequency: float = 0.0  #: where sampling at the servo period puts it, Hz
    response: tuple[complex, complex] = (0j, 0j)  #: harmonics: angle and rate phasors (SI)


@dataclasses.dataclass
class RateResult:
    """The closed-form rate stability of one axis at one rate."""

    axis: int
    rate: float  #: rad/s
    interval: float  #: theta0, rad
    contributions: list[Contribution]
    model: LinearModel  #: stable part, inputs of this axis, outputs angle and rate of this axis
    period: float

    @property
    def axis_name(self) -> str:
        return AXIS_NAMES[self.axis]

    def _total(self, attr: str) -> float:
        return float(sum(getattr(c, attr) for c in self.contributions))

    @property
    def position_jitter(self) -> float:
        """rms angle error (rad)."""
        return math.sqrt(self._total("position_variance"))

    @property
    def instantaneous_ppm(self) -> float:
        """Eq. 5: rms rate error over the commanded rate (ppm)."""
        return units.ppm(math.sqrt(self._total("rate_variance")) / abs(self.rate))

    @property
    def average_ppm(self) -> float:
        """Eq. 6: jitter over theta0 (ppm)."""
        return eq6_average_ppm(self.position_jitter, self.interval)

    @property
    def interval_ppm(self) -> float:
        """The rms error of the mean rate over theta0 in ppm, ``sqrt(2 (R(0) - R(T))) / theta0``."""
        return units.ppm(math.sqrt(max(self._total("interval_variance"), 0.0)) / self.interval)

    def coherent_totals(self) -> tuple[float, float, float]:
        """Angle, rate and interval variances for the design's particular harmonic phases:
        harmonics at the same order add as phasors (what one simulation realises); the
        contributions and the metrics above are the expectation over random phases (Eq. 8-9).

        Returns
        -------
        tuple[float, float, float]
            Angle (rad^2), rate ((rad/s)^2) and interval (rad^2) variances.
        """
        pos = rate = interval = 0.0
        groups: dict[float, list[Contribution]] = {}
        for c in self.contributions:
            if c.source.kind == "broadband":
                pos += c.position_variance
                rate += c.rate_variance
                interval += c.interval_variance
            else:
                groups.setdefault(c.source.order, []).append(c)
        for order, members in groups.items():
            y0 = sum(c.response[0] for c in members)
            y1 = sum(c.response[1] for c in members)
            pos += 0.5 * abs(y0) ** 2
            rate += 0.5 * abs(y1) ** 2
            interval += abs(y0) ** 2 * (1.0 - math.cos(order * self.interval))
        return pos, rate, interval

    def dominant(self, metric: str = "interval_variance") -> str:
        """The name of the source with the largest ``metric``.

        Parameters
        ----------
        metric : str
            A variance field of :class:`Contribution`.

        Returns
        -------
        str
            The source's name.
        """
        best = max(self.contributions, key=lambda c: getattr(c, metric))
        return best.source.name

    def ppm_by_source(self, metric: str = "interval") -> dict[str, float]:
        """Each source's metric alone (ppm; for the jitter, arcsec-free fraction of theta0).

        Parameters
        ----------
        metric : str
            ``"interval"``, ``"instantaneous"`` or ``"average"``.

        Returns
        -------
        dict[str, float]
            Each source's value (ppm) by name.
        """
        out = {}
        for c in self.contributions:
            if metric == "interval":
                out[c.source.name] = units.ppm(math.sqrt(max(c.interval_variance, 0.0)) / self.interval)
            elif metric == "instantaneous":
                out[c.source.name] = units.ppm(math.sqrt(c.rate_variance) / abs(self.rate))
            elif metric == "average":
                out[c.source.name] = units.ppm(math.sqrt(c.position_variance) / self.interval)
        return out

    def autocorrelation(self, lags: np.ndarray, output: str = "rate") -> np.ndarray:
        """R(tau) of the rate (or angle) error at lags (s), summed over the sources.

        Parameters
        ----------
        lags : np.ndarray
            Lags (s).
        output : str
            ``"rate"`` or ``"angle"``.

        Returns
        -------
        np.ndarray
            R(tau) ((rad/s)^2 or rad^2), shape of ``lags``.
        """
        index = 1 if output == "rate" else 0
        lags = np.asarray(lags, dtype=float)
        total = np.zeros(lags.shape)
        for c in self.contributions:
            total += _source_autocorrelation(self.model, c, lags, index, self.rate, self.period)
        return total


def _source_autocorrelation(model, c: Contribution, lags, index, rate, period):
    s = c.source
    if s.kind in ("harmonic", "unbalance"):
        var = c.rate_variance if index == 1 else c.position_variance
        omega = abs(s.order * rate)
        return var * np.cos(omega * lags)
    j = model.input_index(s.input)
    b, d = model.B[:, [j]], model.D[:, [j]]
    p = discrete_lyapunov(model.A, b @ b.T)
    steps = np.rint(np.abs(lags) / period).astype(int)
    return _autocovariance(model, p, b, d, steps, index, index) * s.rms**2


def _autocovariance(model: LinearModel, p: np.ndarray, b: np.ndarray, d: np.ndarray, steps, i: int = 0, j: int = 0):
    """Covariance of outputs i and j at lags ``steps`` (samples) for unit white noise on the
    inputs whose columns are ``b``, ``d`` (stationary state covariance ``p``):
    ``R(0) = c_i P c_j' + d_i d_j'``, ``R(k) = c_i A^(k-1) (A P c_j' + b d_j')``.

    One lag (an int): by a matrix power (the interval statistic's lag can be 10^6 samples).
    An array of lags: the whole series by iteration up to the largest, stopping once decayed."""
    c = model.C
    if np.ndim(steps) == 0:
        k = int(steps)
        if k == 0:
            return float(c[i] @ p @ c[j] + d[i] @ d[j])
        ak = np.linalg.matrix_power(model.A, k - 1)
        return float(c[i] @ ak @ (model.A @ p @ c[j] + b @ d[j]))
    top = int(steps.max()) if steps.size else 0
    series = np.zeros(top + 1)
    series[0] = c[i] @ p @ c[j] + d[i] @ d[j]
    w = model.A @ p @ c[j] + b @ d[j]
    scale = np.abs(w).max()
    for k in range(1, top + 1):
        series[k] = c[i] @ w
        w = model.A @ w
        if k % 256 == 0 and np.abs(w).max() < 1e-18 * scale:
            break  # decayed: the rest of the series is zero
    return series[steps]


_Matrices = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _stack(models: Sequence[LinearModel]) -> _Matrices:
    """The ``(A, B, C, D)`` of linear models of one size, stacked along a first axis."""
    a, b, c, d = (np.stack([getattr(model, m) for model in models]) for m in "ABCD")
    return a, b, c, d


class LoopSweep:
    """The interval statistic of one axis at many rates for any controller (and, with its
    derivatives, the gradient): the plants linearized once, the closed loops assembled and
    evaluated together (:func:`ttdesign.analysis.interval.interval_variance`), rates grouped
    by the size of their reduced plant."""

    def __init__(self, analyzer: RateAnalyzer, axis: int, rates: Sequence[float] | np.ndarray):
        self.axis = axis
        self.rates = np.array([float(r) for r in rates])
        self.interval = analyzer.design.rate_test.interval
        loop = analyzer.open_loop(axis)
        plants = [loop.plant_at(r) for r in self.rates]
        inputs, _ = closed_loop_names(axis)
        groups: dict[int, list[int]] = {}
        for i, plant in enumerate(plants):
            groups.setdefault(plant.A.shape[0], []).append(i)
        self.groups = [np.array(g) for g in groups.values()]
        self.stacks = [_stack([plants[i] for i in g]) for g in self.groups]
        self.problems = [interval_problem(analyzer, axis, self.rates[g], inputs) for g in self.groups]

    @staticmethod
    def _angle(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> _Matrices:
        return a, b, c[:, 0], d[:, 0]

    def _check(self, result: IntervalResult, group: np.ndarray) -> None:
        unstable = result.radius >= 1.0 - UNSTABLE_MARGIN
        if unstable.any():
            k = int(np.argmax(result.radius))
            where = math.degrees(self.rates[group[k]])
            raise MarginalModeError(
                f"the loop has a mode with |lambda| = {result.radius[k]:.9f} at {where:.4g} deg/s"
                " (on or outside the unit circle): the servo is unstable at this operating point"
            )
        if not np.isfinite(result.variance).all():
            raise MarginalModeError(
                "the loop's transient growth overflows the variance sum (a mode within"
                f" {1.0 - result.radius.max():.3g} of the unit circle): the servo is effectively unstable"
            )

    def variance(self, controller: Controller) -> np.ndarray:
        """Variance (rad^2) of the change of angle error over the interval, per rate. Raises
        :class:`MarginalModeError` if a loop is unstable."""
        out = np.empty(self.rates.size)
        for g, stack, problem in zip(self.groups, self.stacks, self.problems, strict=True):
            result = interval_variance(*self._angle(*close_loops(*stack, controller)), problem)
            self._check(result, g)
            out[g] = result.variance
        return out

    def ppm(self, controller: Controller) -> np.ndarray:
        """Interval rate stability (ppm) per rate."""
        return units.ppm(np.sqrt(np.maximum(self.variance(controller), 0.0)) / self.interval)

    def ppm_and_gradient(self, controller: Controller, derivatives: Sequence[Controller]):
        """Interval rate stability (ppm) per rate and its derivative with respect to each
        parameter whose controller derivative is in ``derivatives``: ``(ppm (R,), jac (R, p))``."""
        ppm = np.empty(self.rates.size)
        jac = np.empty((self.rates.size, len(derivatives)))
        for g, stack, problem in zip(self.groups, self.stacks, self.problems, strict=True):
            result = interval_variance(*self._angle(*close_loops(*stack, controller)), problem, gradient=True)
            self._check(result, g)
            ga, gb, gc, gd = result.grad_a, result.grad_b, result.grad_c, result.grad_d
            assert ga is not None and gb is not None and gc is not None and gd is not None, "asked with the gradient"
            value = np.sqrt(np.maximum(result.variance, 0.0))
            ppm[g] = units.ppm(value / self.interval)
            scale = units.ppm(0.5 / np.maximum(value, 1e-300) / self.interval)  # d sqrt(V) = dV / 2 sqrt(V)
            for j, dk in enumerate(derivatives):
                da, db, dc, dd = self._angle(*close_loops(*stack, dk, derivative=True))
                dv = (
                    np.einsum("rij,rij->r", ga, da)
                    + np.einsum("rij,rij->r", gb, db)
                    + np.einsum("ri,ri->r", gc, dc)
                    + np.einsum("ri,ri->r", gd, dd)
                )
                jac[g, j] = scale * dv
        return ppm, jac

    def ppm_of_loops(self, loops: Sequence[LinearModel]) -> np.ndarray:
        """Interval rate stability (ppm) per rate of closed loops given whole, one per rate
        (e.g. by linearizing a retuned closed-loop Diagram), same inputs and outputs."""
        out = np.empty(self.rates.size)
        for g, problem in zip(self.groups, self.problems, strict=True):
            models = [loops[i] for i in g]
            sizes: dict[int, list[int]] = {}
            for k, m in enumerate(models):
                sizes.setdefault(m.A.shape[0], []).append(k)
            for members in sizes.values():
                sub = dataclasses.replace(problem, **{f: getattr(problem, f)[members] for f in _PER_RATE})
                stacked = _stack([models[k] for k in members])
                result = interval_variance(*self._angle(*stacked), sub)
                self._check(result, g[members])
                out[g[members]] = result.variance
        return units.ppm(np.sqrt(np.maximum(out, 0.0)) / self.interval)


#: The fields of an IntervalProblem that hold one entry per rate.
_PER_RATE = ("rates", "broadband_rms", "harmonic_weights", "harmonic_omega", "harmonic_factor", "steps")


def interval_problem(analyzer: RateAnalyzer, axis: int, rates: np.ndarray, inputs: Sequence[str]) -> IntervalProblem:
    """The loop-independent data of the interval statistic of ``axis`` at ``rates``: the
    components' sources (broadband rms per rate, harmonics as input weights with their phasor
    folded in), the unbalance left by the feedforward, the interval in servo periods."""
    design = analyzer.design
    theta0, period = design.rate_test.interval, design.simulation.servo_period
    sources = [analyzer.sources(axis, float(r)) for r in rates]
    broadband = [[s for s in ss if s.kind == "broadband"] for ss in sources]
    harmonics = [[s for s in ss if s.kind != "broadband"] for ss in sources]
    columns = tuple(inputs.index(s.input) for s in broadband[0])
    rms = np.array([[s.rms for s in bb] for bb in broadband])
    # Harmonics a whole number of cycles per interval (the speed harmonics over 1 deg) cancel
    # exactly: they are left out.
    harmonics = [[s for s in hs if 1.0 - math.cos(s.order * theta0) != 0.0] for hs in harmonics]
    count = max((len(h) for h in harmonics), default=0)
    weights = np.zeros((rates.size, count, len(inputs)), dtype=complex)
    omega = np.zeros((rates.size, count))
    factor = np.zeros((rates.size, count))
    unbalance = analyzer.model.unbalance
    gravity, feedforward = inputs.index(f"joint_torque[{axis}]"), inputs.index(f"{AXIS_NAMES[axis]}_torque_feedforward")
    for r, (rate, hs) in enumerate(zip(rates, harmonics, strict=True)):
        for h, s in enumerate(hs):
            if s.kind == "unbalance":
                w = unbalance_weights(
                    abs(rate), period, unbalance.fraction, unbalance.period, gravity, feedforward, len(inputs)
                )
            else:
                w = np.zeros(len(inputs), dtype=complex)
                w[inputs.index(s.input)] = 1.0
            weights[r, h] = s.phasor * w
            omega[r, h] = abs(s.order * rate)
            factor[r, h] = 1.0 - math.cos(s.order * theta0)
    return IntervalProblem(rates, columns, rms, weights, omega, factor, theta0 / np.abs(rates) / period, period, theta0)


def _interpolated_r(model: LinearModel, p: np.ndarray, b: np.ndarray, d: np.ndarray, steps: float) -> float:
    """R(T) of the angle at a non-integer number of samples: linear between neighbours (zero
    beyond the correlation time, where A^k has decayed)."""
    k0 = math.floor(steps)
    frac = steps - k0
    radius = model.spectral_radius()
    if radius ** max(k0, 1) < 1e-18:
        return 0.0
    r0 = _autocovariance(model, p, b, d, k0)
    if frac == 0.0:
        return r0
    return (1 - frac) * r0 + frac * _autocovariance(model, p, b, d, k0 + 1)


def broadband_interval_variance(model: LinearModel, p: np.ndarray, b: np.ndarray, d: np.ndarray, steps: float) -> float:
    """``2 (R(0) - R(T))`` of the angle (output 0 of ``model``): the variance (rad^2) of its
    change over ``steps`` servo periods (not necessarily whole: R linear between neighbours)
    for unit white noise on the inputs whose columns are ``b``, ``d`` (stationary state
    covariance ``p``). The closed form's broadband interval statistic.

    Parameters
    ----------
    model : LinearModel
        The closed loop.
    p : np.ndarray
        Stationary state covariance.
    b : np.ndarray
        Columns of B of the noise inputs.
    d : np.ndarray
        Columns of D of the noise inputs.
    steps : float
        Interval in servo periods.

    Returns
    -------
    float
        Interval variance (rad^2).
    """
    r0 = _autocovariance(model, p, b, d, 0)
    r_t = _interpolated_r(model, p, b, d, steps)
    return 2.0 * (r0 - r_t)


def _alias(frequency: float, period: float) -> float:
    fs = 1.0 / period
    f = math.fmod(abs(frequency), fs)
    return min(f, fs - f)


class RateAnalyzer:
    """Closed-form rate stability for a design, any number of points and loops.

    Each axis's plant (its controller taken out, the other axes with theirs) is linearized
    once per rate (:class:`~ttdesign.analysis.closed_loop.OpenLoop`); the closed loop for the
    design's (or any retuned) servo and estimator is assembled around it by matrix algebra.
    The Diagram is linearized with the harmonics taken out (their slopes with angle would
    otherwise enter A at the particular angle of the operating point); they are put back as
    inputs at their frequencies."""

    def __init__(self, design: Design, model: TableModel | None = None, plants_of: RateAnalyzer | None = None):
        """``plants_of``: an analyzer of a design that differs from ``design`` only in what the
        disturbances are (:func:`sources_only`): its linearized plants are shared, not built
        again (the plant is linearized with the harmonics out, and the noises enter at unit
        inputs, so the two are the same to the bit)."""
        self.design = design
        self.model = model or table_model(design)
        self._open: dict[int, OpenLoop] = {} if plants_of is None else plants_of._open
        self._gravity: dict[int, complex] = {}  # the loop does not change it: kept on retune

    def open_loop(self, axis: int) -> OpenLoop:
        """The plant of ``axis`` (built and linearized on first use).

        Parameters
        ----------
        axis : int
            Axis index (0 outer, 1 middle, 2 inner).

        Returns
        -------
        OpenLoop
            The plant.
        """
        if axis not in self._open:
            self._open[axis] = OpenLoop(broadband_only(self.model), axis)
        return self._open[axis]

    def controller(self, axis: int) -> Controller:
        """The estimator and servo of ``axis`` as one linear system (without a Youla filter:
        the loop the tuner tunes and the Youla filter is designed around).

        Parameters
        ----------
        axis : int
            Axis index (0 outer, 1 middle, 2 inner).

        Returns
        -------
        Controller
            The controller.
        """
        ax = self.model.axes[axis]
        return controller_matrices(ax.servo, ax.estimator)

    def loop_controller(self, axis: int, rate: float) -> Controller:
        """The controller of ``axis`` at ``rate`` (rad/s) as the design has it: the estimator
        and servo with the Youla filter of the rate's band, if the axis has one.

        Parameters
        ----------
        axis : int
            Axis index (0 outer, 1 middle, 2 inner).
        rate : float
            Commanded rate (rad/s).

        Returns
        -------
        Controller
            The controller.
        """
        schedule = self.model.axes[axis].youla
        if schedule is None:
            return self.controller(axis)
        return with_filter(self.controller(axis), *schedule.at(rate).matrices())

    def retune(self, design: Design) -> None:
        """Analyse ``design``'s servo and estimator from now on, and its unbalance feedforward
        fraction, computed-torque switch and ripple residual (:func:`.params.retuned_model`;
        the design's other sections must be this analyzer's): the closed loops are reassembled;
        a plant whose other axes' loops changed is retuned and linearized again. The fraction
        and the residual change sources only, no plant: the unbalance term's variance is
        quadratic in the fraction, the ripple's is the residual squared times its own.

        Parameters
        ----------
        design : Design
            The retuned design.
        """
        new = retuned_model(self.model, design)
        changed = {
            ax.index
            for ax, old in zip(new.axes, self.model.axes, strict=True)
            if (ax.servo, ax.estimator) != (old.servo, old.estimator)
        }
        # A Youla filter is a system of its own in the other axes' loops: rebuilt, not retuned.
        rebuilt = {ax.index for ax, old in zip(new.axes, self.model.axes, strict=True) if ax.youla != old.youla}
        self.design, self.model = design, new
        for axis in [a for a in self._open if rebuilt - {a}]:
            del self._open[axis]
        for axis, loop in self._open.items():
            if changed - {axis}:
                loop.retune(broadband_only(new))

    # -- the sources --------------------------------------------------------------------------

    def unbalance_phasor(self, axis: int) -> complex:
        """The gravity torque on ``axis`` (N m) as it turns at the rate-test attitude
        (:func:`ttdesign.models.params.unbalance_phasor`).

        Parameters
        ----------
        axis : int
            Axis index (0 outer, 1 middle, 2 inner).

        Returns
        -------
        complex
            Gravity torque phasor (N m).
        """
        if axis not in self._gravity:
            self._gravity[axis] = unbalance_phasor(self.model, axis)
        return self._gravity[axis]

    def unbalance_amplitude(self, axis: int) -> float:
        """Peak gravity torque (N m) on ``axis`` as it turns at the rate-test attitude.

        Parameters
        ----------
        axis : int
            Axis index (0 outer, 1 middle, 2 inner).

        Returns
        -------
        float
            Peak gravity torque (N m).
        """
        return abs(self.unbalance_phasor(axis))

    def unbalance_response(self, model: LinearModel, axis: int, rate: float) -> np.ndarray:
        """Angle and rate response (per N m of unbalance) to gravity minus its feedforward,
        ``gravity - f * feedforward`` of :meth:`unbalance_paths` for the design's fraction.

        Parameters
        ----------
        model : LinearModel
            The closed loop.
        axis : int
            Axis index (0 outer, 1 middle, 2 inner).
        rate : float
            Rate (rad/s).

        Returns
        -------
        np.ndarray
            Angle (rad) and rate (rad/s) phasors per N m.
        """
        gravity, feedforward = self.unbalance_paths(model, axis, rate)
        return gravity - self.model.unbalance.fraction * feedforward

    def unbalance_paths(self, model: LinearModel, axis: int, rate: float) -> tuple[np.ndarray, np.ndarray]:
        """The two paths of the unbalance to the angle and rate (per N m), apart: gravity, and a
        feedforward of all of it (the response is ``gravity - f * feedforward`` for a fraction f).

        Gravity acts on the gimbals continuously (in the plant's midpoint step: the
        ``joint_torque`` input half a period early); the feedforward enters the servo as
        ``f`` times the unbalance sampled every P and held (``sinc(w P / 2)``, visible one tick
        after its sample, so a delay of ``(P + 1) / 2`` periods). Both paths come from the same
        linearized Diagram.

        Parameters
        ----------
        model : LinearModel
            The closed loop.
        axis : int
            Axis index (0 outer, 1 middle, 2 inner).
        rate : float
            Rate (rad/s).

        Returns
        -------
        tuple[np.ndarray, np.ndarray]
            Gravity's and the whole feedforward's angle (rad) and rate (rad/s) phasors per N m.
        """
        omega = abs(rate)
        period = model.period
        hold = self.model.unbalance.period
        h = model.frequency_response(omega)[0]
        gravity = h[:, model.input_index(f"joint_torque[{axis}]")]
        ff = h[:, model.input_index(f"{AXIS_NAMES[axis]}_torque_feedforward")]
        x = omega * hold / 2.0
        sinc = math.sin(x) / x if x > 0 else 1.0
        steps = hold / period
        return (
            gravity * np.exp(1j * omega * period / 2),
            sinc * np.exp(-1j * omega * (steps + 1) / 2 * period) * ff,
        )

    def sources(self, axis: int, rate: float) -> list[Source]:
        """Every disturbance source of ``axis`` at ``rate`` (SI), as the components describe
        them (:meth:`disturbances`), at the analysis Diagram's input where each enters, and the
        gravity unbalance the feedforward leaves.

        Parameters
        ----------
        axis : int
            Axis index (0 outer, 1 middle, 2 inner).
        rate : float
            Rate (rad/s).

        Returns
        -------
        list[Source]
            The sources.
        """
        out = [_source(d, analysis_input(axis, d.port)) for d in self.disturbances(axis, rate)]
        unbalance = self.unbalance_phasor(axis)
        if abs(unbalance) > 0:
            out.append(
                Source(
                    "unbalance",
                    "unbalance",
                    "joint_torque",
                    order=1.0,
                    phasor=unbalance,
                    description="gravity unbalance left by the feedforward, 1 cycle/rev",
                    input=f"joint_torque[{axis}]",
                )
            )
        return out

    def disturbances(self, axis: int, rate: float) -> list[Disturbance]:
        """The components' own disturbance records of ``axis`` turning at ``rate`` (rad/s):
        command noise, the drive's (at the torque that holds the steady joint friction), the
        sensor's; broadband first, then harmonics.

        Parameters
        ----------
        axis : int
            Axis index (0 outer, 1 middle, 2 inner).
        rate : float
            Rate (rad/s).

        Returns
        -------
        list[Disturbance]
            The records.
        """
        ax = self.model.axes[axis]
        records = (
            command_disturbances(ax.command_noise_rms)
            + ax.drive.disturbances(steady_joint_friction(ax, rate))
            + ax.sensor.disturbances()
        )
        return [d for d in records if d.kind == "broadband"] + [d for d in records if d.kind != "broadband"]

    # -- the analysis ---------------------------------------------------------------------------

    def linear_model(self, axis: int, rate: float, controller: Controller | None = None) -> LinearModel:
        """The closed loop of ``axis`` at ``rate`` (rad/s; :func:`.closed_loop.close_loop`:
        inputs the axis's commands, noises, feedforward, gravity torque and loop-break
        injection; outputs angle, rate, torque command, axis torque), for ``controller``
        (default the design's). Raises :class:`MarginalModeError` when it is unstable.

        Parameters
        ----------
        axis : int
            Axis index (0 outer, 1 middle, 2 inner).
        rate : float
            Rate (rad/s).
        controller : Controller | None
            The controller; None for the design's (its Youla filter at ``rate`` included).

        Returns
        -------
        LinearModel
            The closed loop.
        """
        model = close_loop(self.open_loop(axis).plant_at(rate), controller or self.loop_controller(axis, rate), axis)
        check_stable(model)
        return model

    def interval_ppm(self, axis: int, rate: float) -> float:
        """The 1-deg interval rate stability (ppm) of :meth:`analyze`, total only: the broadband
        sources share one Lyapunov equation (their input covariance is diagonal, so the output
        covariances add) and the harmonics one batched frequency response. For the tuner, which
        needs the total at many candidates.

        Parameters
        ----------
        axis : int
            Axis index (0 outer, 1 middle, 2 inner).
        rate : float
            Rate (rad/s).

        Returns
        -------
        float
            Rate stability (ppm).
        """
        check_rate(self.design, rate)
        interval = self.design.rate_test.interval
        model = self.linear_model(axis, rate)
        steps = interval / abs(rate) / model.period
        sources = self.sources(axis, rate)
        broadband = [s for s in sources if s.kind == "broadband"]
        columns = [model.input_index(s.input) for s in broadband]
        rms = np.array([s.rms for s in broadband])
        b, d = model.B[:, columns] * rms, model.D[:, columns] * rms
        p = discrete_lyapunov(model.A, b @ b.T)
        variance = broadband_interval_variance(model, p, b, d, steps)
        harmonics = [s for s in sources if s.kind != "broadband"]
        if harmonics:
            h = model.frequency_response(np.array([abs(s.order * rate) for s in harmonics]))
            for k, source in enumerate(harmonics):
                if source.kind == "unbalance":
                    angle = self.unbalance_response(model, axis, rate)[0]
                else:
                    angle = h[k, 0, model.input_index(source.input)]
                var_pos = 0.5 * abs(source.phasor * angle) ** 2
                variance += 2.0 * var_pos * (1.0 - math.cos(source.order * interval))
        return units.ppm(math.sqrt(max(variance, 0.0)) / interval)

    def sweep_model(self, axis: int, rates: Sequence[float] | np.ndarray) -> LoopSweep:
        """The batched closed-form sweep of ``axis`` over ``rates`` for any controller.

        Parameters
        ----------
        axis : int
            Axis index (0 outer, 1 middle, 2 inner).
        rates : Sequence[float] | np.ndarray
            Rates (rad/s).

        Returns
        -------
        LoopSweep
            The sweep.
        """
        for rate in rates:
            check_rate(self.design, rate)
        return LoopSweep(self, axis, rates)

    def interval_ppms(self, axis: int, rates: Sequence[float] | np.ndarray) -> np.ndarray:
        """:meth:`interval_ppm` at every rate of ``rates`` at once (batched; the rates of one
        band of the Youla filter together, where the axis has one).

        Parameters
        ----------
        axis : int
            Axis index (0 outer, 1 middle, 2 inner).
        rates : Sequence[float] | np.ndarray
            Rates (rad/s).

        Returns
        -------
        np.ndarray
            Rate stability (ppm) per rate.
        """
        schedule = self.model.axes[axis].youla
        if schedule is None:
            return self.sweep_model(axis, rates).ppm(self.controller(axis))
        rates = np.asarray(rates, dtype=float)
        bands = np.array([schedule.band(r) for r in rates])
        out = np.empty(rates.size)
        for band in np.unique(bands):
            picked = np.flatnonzero(bands == band)
            controller = self.loop_controller(axis, float(rates[picked[0]]))
            out[picked] = self.sweep_model(axis, rates[picked]).ppm(controller)
        return out

    def analyze(self, axis: int, rate: float, interval: float | None = None) -> RateResult:
        """Closed-form rate stability of ``axis`` at ``rate`` (rad/s) over ``interval`` (rad).

        Parameters
        ----------
        axis : int
            Axis index (0 outer, 1 middle, 2 inner).
        rate : float
            Rate (rad/s).
        interval : float | None
            Interval (rad); None for ``rate_test.interval``.

        Returns
        -------
        RateResult
            The result, by source.
        """
        check_rate(self.design, rate)
        interval = self.design.rate_test.interval if interval is None else interval
        model = self.linear_model(axis, rate)
        period = model.period
        lag = interval / abs(rate)
        contributions = []
        lyapunov: dict[str, np.ndarray] = {}
        sources = self.sources(axis, rate)
        harmonic = [s for s in sources if s.kind == "harmonic"]
        # One batched solve for every harmonic's frequency (each is solved on its own as before).
        h_all = model.frequency_response([abs(s.order * rate) for s in harmonic])
        responses = dict(zip(map(id, harmonic), h_all, strict=True))
        for source in sources:
            j = model.input_index(source.input)
            b, d = model.B[:, [j]], model.D[:, [j]]
            if source.kind == "broadband":
                if source.input not in lyapunov:
                    lyapunov[source.input] = discrete_lyapunov(model.A, b @ b.T)
                p = lyapunov[source.input]
                var_pos = _autocovariance(model, p, b, d, 0, 0, 0) * source.rms**2
                var_rate = _autocovariance(model, p, b, d, 0, 1, 1) * source.rms**2
                r_t = _interpolated_r(model, p, b, d, lag / period) * source.rms**2
                contributions.append(Contribution(source, var_pos, var_rate, 2.0 * (var_pos - r_t)))
            else:
                omega = abs(source.order * rate)
                if source.kind == "unbalance":
                    h = self.unbalance_response(model, axis, rate)
                else:
                    h = responses[id(source)][:, j]
                response = (source.phasor * h[0], source.phasor * h[1])
                var_pos = 0.5 * abs(response[0]) ** 2
                var_rate = 0.5 * abs(response[1]) ** 2
                # Over T the harmonic's phase advances by order * theta0 exactly.
                interval_var = 2.0 * var_pos * (1.0 - math.cos(source.order * interval))
                freq = omega / (2 * math.pi)
                contributions.append(
                    Contribution(source, var_pos, var_rate, interval_var, freq, _alias(freq, period), response)
                )
        return RateResult(axis, rate, interval, contributions, model, period)

    def sweep(self, rates: Sequence[float] | np.ndarray, axes: Sequence[int] = (0, 1, 2)) -> list[RateResult]:
        """The closed-form result of each axis in ``axes`` at each of ``rates`` (rad/s), axis by axis.

        Parameters
        ----------
        rates : Sequence[float] | np.ndarray
            Rates (rad/s).
        axes : Sequence[int]
            Axis indices.

        Returns
        -------
        list[RateResult]
            The results, axis by axis.
        """
        return [self.analyze(axis, rate) for axis in axes for rate in rates]


def broadband_only(model: TableModel) -> TableModel:
    """The same table with every harmonic source removed (sensor harmonics, ripple, cogging,
    unbalance residual): only the broadband noises of Eq. 7-9 remain.

    Parameters
    ----------
    model : TableModel
        The table model.

    Returns
    -------
    TableModel
        The model without harmonics.
    """
    axes = []
    for ax in model.axes:
        sensor = ax.sensor.without_harmonics()
        drive = dataclasses.replace(
            ax.drive, ripple_peak=0.0, ripple_fraction=0.0, cogging_fraction=0.0, ripple_residual=1.0
        )
        axes.append(dataclasses.replace(ax, sensor=sensor, drive=drive))
    return dataclasses.replace(model, axes=tuple(axes), unbalance=dataclasses.replace(model.unbalance, fraction=1.0))


def without_ring_friction(model: TableModel) -> TableModel:
    """The same table with the rings' friction removed: the servo loop by itself, which must be
    stable whatever the friction does (the rings' falling friction at low rates may make the
    linearized loop unstable and the nonlinear one stick and slip; a loop unstable without it
    diverges).

    Parameters
    ----------
    model : TableModel
        The table model.

    Returns
    -------
    TableModel
        The model without ring friction.
    """
    axes = [
        dataclasses.replace(
            ax, rings=dataclasses.replace(ax.rings, starting_torque=0.0, running_torque=0.0, stiffness=0.0, damping=0.0)
        )
        for ax in model.axes
    ]
    return dataclasses.replace(model, axes=tuple(axes))


def check_servo_stable(design: Design, axes: Sequence[int], rates: Sequence[float]) -> None:
    """Raise :class:`MarginalModeError` naming the first axis and rate (rad/s) at which the
    servo loop without the rings' friction (:func:`without_ring_friction`) is unstable: a
    simulation there would diverge (before any is started).

    Parameters
    ----------
    design : Design
        The design.
    axes : Sequence[int]
        Axis indices.
    rates : Sequence[float]
        Rates (rad/s).
    """
    analyzer = RateAnalyzer(design, model=without_ring_friction(table_model(design)))
    for axis in dict.fromkeys(axes):
        for rate in rates:
            try:
                analyzer.interval_ppm(axis, float(rate))
            except MarginalModeError as exc:
                raise MarginalModeError(
                    f"{AXIS_NAMES[axis]} axis at {rate / units.DEG:g} deg/s: the servo loop itself (without the rings'"
                    f" friction) is unstable, so a simulation would diverge ({exc}); change the servo's bandwidths"
                    " (servo.*) or simulation.servo_period_s"
                ) from None


#: Design keys (dotted prefixes) that change only what the disturbances are, never the plant
#: the loop closes around: the view, the Table 4 budgets, the motor type and the drive's
#: ripple, cogging and noise, the unbalance feedforward's fraction (the plant is linearized
#: with every harmonic out and the feedforward whole: :func:`broadband_only`). The sensor
#: kinds add their own (:func:`sources_only`).
SOURCE_KEYS = (
    "simulation.disturbances",
    "rate_budget.",
    "motor.type",
    "motor.noise_ftlb_rms",
    "motor.ripple_compensation_residual",
    "motor.types.",
    "servo.unbalance_compensation_fraction",
)


def sources_only(key: str) -> bool:
    """Whether the design key ``key`` changes only what the disturbances are (:data:`SOURCE_KEYS`,
    each sensor kind's ``source_keys``, and ``sensor.type`` itself while every registered kind
    is a static reading): a design that differs from another only in such keys has the same
    linearized plants.

    Parameters
    ----------
    key : str
        A dotted design key.

    Returns
    -------
    bool
        Whether it changes only the sources.
    """
    sensors = [k.key(rel) for k in kinds(SensorKind) for rel in k.source_keys]
    if all(k.static_reading for k in kinds(SensorKind)):  # one sensor for another: the same plant
        sensors.append("sensor.type")
    return any(key == p or (p.endswith(".") and key.startswith(p)) for p in (*SOURCE_KEYS, *sensors))


def sweep_rates(design: Design) -> np.ndarray:
    """The Fig. 6 operating points: ``sweep_points`` log-spaced rates, rate_min to rate_max (rad/s).

    Parameters
    ----------
    design : Design
        The design.

    Returns
    -------
    np.ndarray
        Rates (rad/s).
    """
    t = design.rate_test
    return np.geomspace(t.rate_min, t.rate_max, t.sweep_points)


def result_summary(result: RateResult, goal_ppm: float = 1.0) -> dict:
    """JSON-ready metrics (edge units: ppm, arcsec, deg/s, Hz) with every source's share.

    Parameters
    ----------
    result : RateResult
        The closed-form result.
    goal_ppm : float
        Goal (ppm).

    Returns
    -------
    dict
        The metrics (edge units) and each source's share.
    """

    contributions = {}
    for c in result.contributions:
        contributions[c.source.name] = {
            "kind": c.source.kind,
            "description": c.source.description,
            "instantaneous_ppm": units.ppm(math.sqrt(c.rate_variance) / abs(result.rate)),
            "position_jitter_arcsec": math.sqrt(c.position_variance) / units.ARCSEC,
            "average_ppm": units.ppm(math.sqrt(c.position_variance) / result.interval),
            "interval_ppm": units.ppm(math.sqrt(max(c.interval_variance, 0.0)) / result.interval),
            "frequency_hz": c.frequency,
            "aliased_frequency_hz": c.aliased_frequency,
        }
    return {
        "axis": result.axis_name,
        "rate_dps": result.rate / units.DEG,
        "interval_deg": result.interval / units.DEG,
        "method": "analytic",
        "instantaneous_rate_stability_ppm": result.instantaneous_ppm,
        "position_jitter_arcsec": result.position_jitter / units.ARCSEC,
        "average_rate_stability_ppm": result.average_ppm,
        "interval_rate_stability_ppm": result.interval_ppm,
        "dominant_source": result.dominant(),
        "goal_ppm": goal_ppm,
        "meets_goal": bool(result.interval_ppm <= goal_ppm),
        "contributions": contributions,
    }
