"""The axis state estimator of Fig. 4: a steady-state Kalman filter on the axis model.

Model per servo period T (torque held over the period, the axis a rigid inertia J):

- ``two_state`` (Fig. 4): x = [angle, rate], ``x+ = A x + B (u + w)``;
- ``three_state``: x = [angle, rate, disturbance torque], the disturbance a random walk,
  ``A = [[1, T, T^2/2J], [0, 1, T/J], [0, 0, 1]]``.

``y = angle + v``. The gains are the steady-state Kalman gains from the noise budgets: torque
noise variance q (N^2 m^2, per sample) and sensor noise variance r (rad^2), never typed in.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.math import DiscreteAlgebraicRiccatiEquation
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, LinearSystem, Multiplexer

__all__ = [
    "MIN_TRACKING_INDEX",
    "AxisEstimator",
    "alpha_beta_gains",
    "EstimatorDesignError",
    "EstimatorParams",
    "kalman_gains",
    "model_matrices",
    "tracking_index",
]


def model_matrices(period: float, inertia: float, kind: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The discrete axis model of the estimator (Fig. 4): a rigid inertia with the torque held over
    the period, ``x+ = A x + B u``, ``y = C x``; two-state ``x = [angle, rate]``, three-state with
    the disturbance torque a random walk.

    Parameters
    ----------
    period : float
        Servo period T (s).
    inertia : float
        Model inertia J (kg m^2).
    kind : str
        ``"two_state"`` or ``"three_state"``.

    Returns
    -------
    A : numpy.ndarray
        (n, n).
    B : numpy.ndarray
        (n,): per N m of torque.
    C : numpy.ndarray
        (n,): the angle.

    Raises
    ------
    ValueError
        For another kind.
    """
    t, j = period, inertia
    if kind == "two_state":
        a = np.array([[1.0, t], [0.0, 1.0]])
        b = np.array([t * t / (2 * j), t / j])
        c = np.array([1.0, 0.0])
    elif kind == "three_state":
        a = np.array([[1.0, t, t * t / (2 * j)], [0.0, 1.0, t / j], [0.0, 0.0, 1.0]])
        b = np.array([t * t / (2 * j), t / j, 0.0])
        c = np.array([1.0, 0.0, 0.0])
    else:
        raise ValueError(f"unknown estimator kind {kind!r}")
    return a, b, c


#: The smallest tracking index the three-state Riccati solve accepts: below it the filter
#: barely weighs its measurement, and Drake's DARE finds the problem numerically
#: unstabilizable (it aborts; seen near 1e-7 at the default period).
MIN_TRACKING_INDEX = 1e-6


class EstimatorDesignError(ValueError):
    """The Kalman gains cannot be designed for these noise levels and period."""


def tracking_index(period: float, inertia: float, torque_variance, sensor_variance: float):
    """Kalata's tracking index ``lambda = sigma_a T^2 / sigma_v`` of the axis model: the
    acceleration noise ``sigma_a = sqrt(torque_variance) / J`` (rad/s^2) against the sensor
    noise ``sigma_v`` (rad); the steady-state gains depend on nothing else.

    Parameters
    ----------
    period : float
        Servo period T (s).
    inertia : float
        Model inertia J (kg m^2).
    torque_variance : float or complex
        Per-sample variance of the torque noise (N^2 m^2); complex for a complex-step
        derivative.
    sensor_variance : float
        Variance of the sensor noise (rad^2).

    Returns
    -------
    float or complex
        The tracking index (dimensionless).
    """
    return np.sqrt(torque_variance) / inertia * period**2 / math.sqrt(sensor_variance)


def alpha_beta_gains(period: float, lam) -> np.ndarray:
    """Steady-state gains ``[alpha, beta / T]`` of the two-state filter (the discrete white
    noise acceleration model) from the tracking index: with ``s = sqrt(lam^2 + 8 lam)`` and
    ``r = 4 / (4 + lam + s)``, ``alpha = 1 - r^2`` and ``beta = 2 (1 - r)^2`` (Kalata's
    solution of the Riccati equation, written without cancellation for any ``lam > 0``).

    Parameters
    ----------
    period : float
        Servo period T (s).
    lam : float or complex
        Tracking index (:func:`tracking_index`); complex for a complex-step derivative.

    Returns
    -------
    numpy.ndarray
        ``[alpha, beta / T]`` (dimensionless, 1/s).
    """
    s = np.sqrt(lam * lam + 8.0 * lam)
    one_minus_r = (lam + s) / (4.0 + lam + s)
    r = 1.0 - one_minus_r
    return np.array([one_minus_r * (1.0 + r), 2.0 * one_minus_r**2 / period])


def _prior_covariance(a: np.ndarray, c: np.ndarray, q: np.ndarray, r: float, gain: np.ndarray) -> np.ndarray:
    """The a-priori covariance of the filter with ``gain``: ``P = F P F' + A L r L' A' + Q``,
    ``F = A (I - L C)`` (a linear equation, solved exactly by vectorisation)."""
    n = len(gain)
    f = a @ (np.eye(n) - np.outer(gain, c))
    rhs = r * np.outer(a @ gain, a @ gain) + q
    p = np.linalg.solve(np.eye(n * n) - np.kron(f, f), rhs.ravel()).reshape(n, n)
    return 0.5 * (p + p.T)


def kalman_gains(
    period: float,
    inertia: float,
    torque_variance: float,
    sensor_variance: float,
    kind: str = "two_state",
    disturbance_variance: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Steady-state Kalman gain L and a-priori covariance P of the axis model (the update is
    ``x = x- + L (y - C x-)``). Two-state: the exact closed form of the tracking index
    (:func:`tracking_index`, :func:`alpha_beta_gains`), valid for any positive variances.
    Three-state: Drake's DARE (by duality), for tracking indices of at least
    :data:`MIN_TRACKING_INDEX`.

    Parameters
    ----------
    period : float
        Servo period T (s).
    inertia : float
        Model inertia J (kg m^2).
    torque_variance : float
        Per-sample variance of the torque noise held over the period (N^2 m^2).
    sensor_variance : float
        Variance of the sensor noise (rad^2).
    kind : str, optional
        ``"two_state"`` or ``"three_state"``.
    disturbance_variance : float, optional
        Per-sample increment of the random-walk disturbance (N^2 m^2; three-state only).

    Returns
    -------
    gain : numpy.ndarray
        L (n,): per rad of innovation.
    covariance : numpy.ndarray
        P (n, n), the a-priori covariance (SI).

    Raises
    ------
    EstimatorDesignError
        For a non-positive variance, period or inertia, or a degenerate three-state design.
    """
    if not (torque_variance > 0.0 and sensor_variance > 0.0 and period > 0.0 and inertia > 0.0):
        raise EstimatorDesignError(
            f"the Kalman design needs positive noise variances, period and inertia (got torque {torque_variance!r},"
            f" sensor {sensor_variance!r}, period {period!r}, inertia {inertia!r})"
        )
    a, b, c = model_matrices(period, inertia, kind)
    q = torque_variance * np.outer(b, b)
    lam = tracking_index(period, inertia, torque_variance, sensor_variance)
    if kind == "two_state":
        gain = alpha_beta_gains(period, lam)
        return gain, _prior_covariance(a, c, q, sensor_variance, gain)
    q[2, 2] += disturbance_variance
    if lam < MIN_TRACKING_INDEX:
        raise EstimatorDesignError(
            f"the three-state Kalman design is degenerate: tracking index {lam:.3g} < {MIN_TRACKING_INDEX:g}"
            " (the filter would hardly use its measurement)"
        )
    # Solved in states scaled by what one sample of torque noise does to each (the angle, rate
    # and torque entries of Q span 20 orders of magnitude; the disturbance is a torque), and
    # Q's rank-one part gets 1e-12 on its diagonal so the solver's LDL^T check sees it positive
    # (Drake aborts the process on a roundoff-negative pivot).
    sigma = np.sqrt(torque_variance)
    scale = sigma * np.where(np.abs(b) > 0, np.abs(b), 1.0)
    a_s = a * scale[None, :] / scale[:, None]
    c_s = c * scale
    q_s = q / np.outer(scale, scale) + 1e-12 * np.eye(len(b))
    try:
        p_s = DiscreteAlgebraicRiccatiEquation(a_s.T, c_s[:, None], q_s, np.array([[sensor_variance]]))
    except (RuntimeError, SystemExit) as exc:  # pydrake reports a failed precondition as SystemExit
        raise EstimatorDesignError(f"the three-state Kalman design failed (tracking index {lam:.3g}): {exc}") from None
    p = p_s * np.outer(scale, scale)
    gain = p @ c / (c @ p @ c + sensor_variance)
    return gain, p


@dataclasses.dataclass(frozen=True)
class EstimatorParams:
    """Estimator parameters (SI): period, axis inertia used by the model, kind, Kalman gains,
    and the variances they were designed for."""

    period: float
    inertia: float
    kind: str
    gains: tuple[float, ...]
    torque_variance: float
    sensor_variance: float
    disturbance_variance: float = 0.0

    @classmethod
    def design(
        cls,
        period: float,
        inertia: float,
        kind: str,
        torque_variance: float,
        sensor_variance: float,
        disturbance_variance: float = 0.0,
    ) -> EstimatorParams:
        """Parameters whose gains are the steady-state Kalman gains for these variances."""
        gain, _ = kalman_gains(period, inertia, torque_variance, sensor_variance, kind, disturbance_variance)
        return cls(
            period,
            inertia,
            kind,
            tuple(float(g) for g in gain),
            torque_variance,
            sensor_variance,
            disturbance_variance,
        )

    @property
    def size(self) -> int:
        """The number of states: 2 (two_state) or 3 (three_state)."""
        return 2 if self.kind == "two_state" else 3

    def steady_estimate(self, angle: float, rate: float, model_torque: float) -> np.ndarray:
        """The exact estimate on a steady operating point at ``angle`` (rad) and ``rate``
        (rad/s) while the model torque ``model_torque`` (N m, applied less compensation)
        acts: the angle, the rate and (three-state) the disturbance ``-model_torque`` that
        balances it."""
        return np.array([angle, rate, -model_torque][: self.size])


class AxisEstimator(Diagram):
    """Two- or three-state estimator (Fig. 4), discrete at the servo period, from Drake
    primitives (a discrete ``LinearSystem``; no Python runs per step).

    The state is the posterior estimate of the previous tick; each tick predicts with the
    torque applied over the last period and corrects with the innovation of the new sample:

        x+ = (I - L C) (A x + B u) + L y,    y = measured_angle, u = applied - compensation.

    The outputs are the prediction ``A x + B u`` for the present tick, the estimate the servo
    uses to compute the torque it applies from now on (its one-sample computation delay):
    ``estimated_angle`` (rad), ``estimated_rate`` (rad/s), ``estimated_disturbance`` (N m; zero
    for the two-state filter). Inputs ``measured_angle`` (rad), ``applied_torque`` (N m, held
    by the drive over the last period) and ``compensation_torque`` (N m, the part of that
    period's command that cancels disturbances the model omits; the model uses the difference,
    ``u = applied - compensation``).
    """

    def __init__(self, params: EstimatorParams):
        super().__init__()
        self.params = params
        a, _, _ = model_matrices(params.period, params.inertia, params.kind)
        self._a = a
        builder = DiagramBuilder()
        inputs = builder.AddNamedSystem("y, u, compensation", Multiplexer(3))
        self._filter = builder.AddNamedSystem("Kalman filter", LinearSystem(*self.coefficients(params), params.period))
        outputs = builder.AddNamedSystem("estimates", Demultiplexer(3, 1))
        builder.Connect(inputs.get_output_port(), self._filter.get_input_port())
        builder.Connect(self._filter.get_output_port(), outputs.get_input_port())
        builder.ExportInput(inputs.get_input_port(0), "measured_angle")
        builder.ExportInput(inputs.get_input_port(1), "applied_torque")
        builder.ExportInput(inputs.get_input_port(2), "compensation_torque")
        for i, name in enumerate(("estimated_angle", "estimated_rate", "estimated_disturbance")):
            builder.ExportOutput(outputs.get_output_port(i), name)
        builder.BuildInto(self)

    @staticmethod
    def coefficients(params: EstimatorParams) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, C, D)`` of the filter's ``LinearSystem`` for ``params``."""
        a, b, c = model_matrices(params.period, params.inertia, params.kind)
        gain = np.array(params.gains)
        ilc = np.eye(params.size) - np.outer(gain, c)
        pick = np.zeros((3, params.size))
        pick[: params.size, : params.size] = np.eye(params.size)
        model_b = ilc @ b
        return (
            ilc @ a,
            np.column_stack([gain, model_b, -model_b]),
            pick @ a,
            np.column_stack([np.zeros(3), pick @ b, -(pick @ b)]),
        )

    def coefficient_targets(self, params: EstimatorParams) -> list[tuple[LinearSystem, tuple]]:
        """The filter's ``LinearSystem`` with its ``(A, B, C, D)`` for ``params`` (same kind,
        period and inertia): what retuning a built Diagram replaces."""
        return [(self._filter, self.coefficients(params))]

    def set_estimate(self, context, estimate, model_torque: float = 0.0) -> None:
        """Make the estimate for the next tick ``estimate`` (angle, rate[, disturbance]) when
        the model torque ``u`` (N m; applied less compensation) acts over the last period: the
        posterior is set one period back along the model, ``x = A^-1 (estimate - B u)``."""
        x = np.asarray(estimate, dtype=float)[: self.params.size]
        _, b, _ = model_matrices(self.params.period, self.params.inertia, self.params.kind)
        sub = self._filter.GetMyMutableContextFromRoot(context)
        sub.get_mutable_discrete_state(0).SetFromVector(np.linalg.solve(self._a, x - b * model_torque))

    def set_steady_estimate(self, context, angle: float, rate: float, model_torque: float) -> None:
        """Put the filter in the root ``context`` on the steady estimate of
        :meth:`EstimatorParams.steady_estimate`."""
        self.set_estimate(context, self.params.steady_estimate(angle, rate, model_torque), model_torque)

    def posterior(self, context) -> np.ndarray:
        """The posterior estimate of the previous tick, held in the root ``context``."""
        return self._filter.GetMyContextFromRoot(context).get_discrete_state(0).CopyToVector()
