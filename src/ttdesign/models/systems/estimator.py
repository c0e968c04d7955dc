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

import numpy as np
from pydrake.math import DiscreteAlgebraicRiccatiEquation
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, LinearSystem, Multiplexer

__all__ = ["EstimatorParams", "model_matrices", "kalman_gains", "AxisEstimator"]


def model_matrices(period: float, inertia: float, kind: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Discrete axis model ``(A, B, C)`` for ``kind`` two_state or three_state (SI)."""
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


def kalman_gains(
    period: float,
    inertia: float,
    torque_variance: float,
    sensor_variance: float,
    kind: str = "two_state",
    disturbance_variance: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Steady-state Kalman gain L and a-priori covariance P (Drake's DARE, by duality).

    ``torque_variance`` (N^2 m^2) is the per-sample variance of torque noise held over the
    period; ``disturbance_variance`` (N^2 m^2) the per-sample increment of the random-walk
    disturbance (three_state only). The update is ``x = x- + L (y - C x-)``.
    """
    a, b, c = model_matrices(period, inertia, kind)
    q = torque_variance * np.outer(b, b)
    if kind == "three_state":
        q[2, 2] += disturbance_variance
    # Solved in states scaled by what one sample of torque noise does to each (the angle, rate
    # and torque entries of Q span 20 orders of magnitude; the disturbance is a torque), and
    # Q's rank-one part gets 1e-12 on its diagonal so the solver's LDL^T check sees it positive
    # (Drake aborts the process on a roundoff-negative pivot).
    sigma = max(np.sqrt(torque_variance), 1e-300)
    scale = sigma * np.where(np.abs(b) > 0, np.abs(b), 1.0)
    a_s = a * scale[None, :] / scale[:, None]
    c_s = c * scale
    q_s = q / np.outer(scale, scale) + 1e-12 * np.eye(len(b))
    p_s = DiscreteAlgebraicRiccatiEquation(a_s.T, c_s[:, None], q_s, np.array([[sensor_variance]]))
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
        return 2 if self.kind == "two_state" else 3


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

    def posterior(self, context) -> np.ndarray:
        """The posterior estimate of the previous tick, held in the root ``context``."""
        return self._filter.GetMyContextFromRoot(context).get_discrete_state(0).CopyToVector()
